"""Tests of usblkit.dubins against OMPL, closed forms and geometric properties.

Independent references:

* OMPL's ``DubinsStateSpace.distance`` (PyPI ``ompl``) on 11 000 random pose pairs, a third of
  them at close range (d < 2 rho, where CCC words win);
* closed forms: straight line = d, half loop = pi rho, pure arc on the start circle = rho phi,
  almost full loop = 2 pi rho + dx, a hand-built RSR;
* properties that follow from the geometry, not from our formulas: the path ends at the goal,
  a fine polyline has the reported length (Schur's chord bound), scaling, L >= Euclidean
  distance, mirror and reversal symmetry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from usblkit import dubins
from usblkit.dubins import (
    WORDS,
    DubinsPath,
    all_word_lengths,
    path,
    shortest_lengths,
    shortest_path,
)

ob = pytest.importorskip("ompl.base")

TAU = 2.0 * math.pi


def ompl_lengths(starts: np.ndarray, goals: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Loop of OMPL calls, one state space per distinct radius."""
    out = np.empty(len(starts))
    spaces = {}
    for i, (s, g, r) in enumerate(zip(starts, goals, rho, strict=True)):
        if r not in spaces:
            sp = ob.DubinsStateSpace(float(r))
            spaces[r] = (sp, sp.allocState(), sp.allocState())
        sp, a, b = spaces[r]
        a.setX(s[0])
        a.setY(s[1])
        a.setYaw(s[2])
        b.setX(g[0])
        b.setY(g[1])
        b.setYaw(g[2])
        out[i] = sp.distance(a, b)
    return out


def angle_diff(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    return np.abs((np.asarray(a) - np.asarray(b) + math.pi) % TAU - math.pi)


def random_pairs(rng: np.random.Generator, n: int, rho: np.ndarray, dmax: float | None):
    """Start poses in a box; goals uniform in a box, or within dmax * rho of the start."""
    starts = np.column_stack(
        [rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(-math.pi, math.pi, n)]
    )
    if dmax is None:
        offset = rng.uniform(-10, 10, (n, 2)) * rho[:, None]
    else:
        r = dmax * rho * np.sqrt(rng.uniform(0, 1, n))
        a = rng.uniform(-math.pi, math.pi, n)
        offset = np.column_stack([r * np.cos(a), r * np.sin(a)])
    goals = np.column_stack([starts[:, :2] + offset, rng.uniform(-3 * math.pi, 3 * math.pi, n)])
    return starts, goals


# ------------------------------------------------------------------------------------------
# OMPL oracle
# ------------------------------------------------------------------------------------------
def test_against_ompl_random_pairs():
    rng = np.random.default_rng(20260513)
    radii = np.array([0.5, 1.0, 3.0, 17.3])
    blocks = [(4000, None), (3000, 4.0), (3000, 2.0), (1000, 0.5)]
    starts, goals, rho = [], [], []
    for n, dmax in blocks:
        r = rng.choice(radii, n)
        s, g = random_pairs(rng, n, r, dmax)
        starts.append(s)
        goals.append(g)
        rho.append(r)
    S, G, R = np.concatenate(starts), np.concatenate(goals), np.concatenate(rho)
    assert len(S) >= 10_000

    ours, words = shortest_lengths(S, G, turning_radius=R)
    ref = ompl_lengths(S, G, R)
    # No exclusions were needed: the random set hits none of OMPL's degenerate cases (see the
    # tests below). Observed max relative difference ~2e-14.
    assert_allclose(ours, ref, rtol=1e-9, atol=0)
    # Every word is the optimum somewhere in the set, so all six formulas were compared.
    assert set(np.unique(words)) == set(range(6))
    close = np.hypot(*(G[:, :2] - S[:, :2]).T) < 2 * R
    assert np.isin(words[close], [4, 5]).sum() > 100  # CCC optima at close range


@pytest.mark.parametrize(
    ("start", "goal"),
    [
        ((0, 0, 0), (0, 0, 0)),
        ((1, 2, 3), (1, 2, 3 + TAU)),
        ((0, 0, 0), (5, 0, 0)),
        ((0, 0, 0), (0, 2, math.pi)),
        ((0, 0, 0), (-0.01, 0, 0)),
        ((0, 0, math.pi / 2), (4, 0, -math.pi / 2)),
        ((0, 0, 0), (0.5, 0.1, math.pi)),
        ((0, 0, 0), (0, 0, math.pi)),
        ((2, -1, 0.3), (2.5, -0.5, -2.9)),
    ],
)
def test_hand_picked_against_ompl(start, goal):
    rho = np.ones(1)
    ref = ompl_lengths(np.array([start], float), np.array([goal], float), rho)[0]
    assert_allclose(shortest_path(start, goal, turning_radius=1.0).length, ref, rtol=1e-9)


def test_ompl_early_exit_is_wrong_for_a_goal_just_behind():
    # OMPL returns the straight path (0, d, 0) whenever d < 1e-6 and |alpha - beta| < 1e-6,
    # even when the goal is *behind* the start. Excluded from the comparison for this reason:
    # that LSL path drives forward and ends 2d away from the goal, and any forward path to a
    # point behind the start must turn by more than pi/2, so it is longer than pi rho / 2.
    start, goal, rho = (0.0, 0.0, 0.0), (-1e-8, 0.0, 0.0), 2.0
    (omp,) = ompl_lengths(np.array([start]), np.array([goal]), np.array([rho]))
    assert omp == pytest.approx(1e-8)
    ours = shortest_path(start, goal, turning_radius=rho)
    assert ours.length > math.pi * rho / 2
    assert_allclose(ours.length, TAU * rho + 1e-8, rtol=1e-12)  # two half turns + d
    assert_allclose(ours.endpoint(), goal, atol=1e-12)


def test_ompl_mod2pi_snap_is_wrong_for_a_goal_just_behind_on_the_circle():
    # OMPL's mod2pi sends angles within 5e-7 rad below 2 pi to 0. For a goal on the start's
    # left circle 1e-9 rad *behind* the start, that turns the ~2 pi rho arc into ~0: OMPL's
    # length is below pi rho / 2, impossible for a goal behind the start (see above). Ours keeps
    # the arc (our snap tolerance is 1e-10 rad).
    rho, eps = 2.0, 1e-9
    phi = TAU - eps
    goal = (rho * math.sin(phi), 2 * rho * math.sin(phi / 2) ** 2, phi)
    (omp,) = ompl_lengths(np.array([[0.0, 0, 0]]), np.array([goal]), np.array([rho]))
    assert omp < 1e-6
    ours = shortest_path((0, 0, 0), goal, turning_radius=rho)
    assert_allclose(ours.length, rho * phi, rtol=1e-12)
    assert_allclose(ours.endpoint()[:2], goal[:2], atol=1e-12)


def test_ompl_loses_half_the_digits_on_a_pure_arc():
    # OMPL computes the LSL straight as sqrt(p^2) with p^2 = 2 + d^2 - 2cos(a-b) + 2d(sa-sb):
    # for a goal on the start circle p^2 is a rounding residue ~1e-16, so p ~ 1e-8 instead of
    # 0. Ours takes p = hypot(centre difference), exact to rounding. This is why the on-circle
    # cases are checked against the closed form rho * phi, not against OMPL.
    rng = np.random.default_rng(7)
    n, rho = 300, 1.7
    S = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    phi = rng.uniform(0.1, 3.0, n)
    h = S[:, 2]
    cx, cy = S[:, 0] - rho * np.sin(h), S[:, 1] + rho * np.cos(h)
    G = np.column_stack([cx + rho * np.sin(h + phi), cy - rho * np.cos(h + phi), h + phi])
    ours, _ = shortest_lengths(S, G, turning_radius=rho)
    omp = ompl_lengths(S, G, np.full(n, rho))
    assert np.max(np.abs(ours - rho * phi)) < 1e-12 * rho
    assert np.max(np.abs(omp - rho * phi)) > 1e-9 * rho


# ------------------------------------------------------------------------------------------
# Closed forms and degenerate cases
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi, -math.pi, math.pi - 1e-15, TAU - 1e-15, 1e3])
@pytest.mark.parametrize("shift", [0.0, TAU, -TAU])
def test_straight_ahead_is_the_distance(yaw, shift):
    rho, dist = 1.5, 7.25
    start = (3.0, -4.0, yaw)
    goal = (3.0 + dist * math.cos(yaw), -4.0 + dist * math.sin(yaw), yaw + shift)
    p = shortest_path(start, goal, turning_radius=rho)
    assert_allclose(p.length, dist, rtol=1e-12)
    L, _ = shortest_lengths(start, goal, turning_radius=rho)
    assert_allclose(L, dist, rtol=1e-12)


@pytest.mark.parametrize("sense", [1, -1])
def test_half_loop_is_pi_rho(sense):
    rho = 2.5
    p = shortest_path((0, 0, 0), (0, sense * 2 * rho, math.pi), turning_radius=rho)
    assert_allclose(p.length, math.pi * rho, rtol=1e-12)


@pytest.mark.parametrize("dx", [1e-6, 0.01, 0.3])
def test_almost_full_loop(dx):
    # Goal just behind the start, same heading: half turn, straight dx back, half turn.
    rho = 1.0
    p = shortest_path((0, 0, 0), (-dx, 0, 0), turning_radius=rho)
    assert_allclose(p.length, TAU * rho + dx, rtol=1e-12)


def test_hand_built_rsr():
    # North-facing at the origin to south-facing at (4 rho, 0): R quarter, 2 rho, R quarter.
    rho = 3.0
    p = shortest_path((0, 0, math.pi / 2), (4 * rho, 0, -math.pi / 2), turning_radius=rho)
    assert p.word == "RSR"
    assert_allclose(p.segment_lengths, (math.pi / 2 * rho, 2 * rho, math.pi / 2 * rho))


@pytest.mark.parametrize("yaw_shift", [0.0, TAU, -2 * TAU, 1e-12, -1e-12])
def test_coincident_poses_have_zero_length(yaw_shift):
    start = (4.0, -1.0, 2.0)
    goal = (4.0, -1.0, 2.0 + yaw_shift)
    assert shortest_path(start, goal, turning_radius=1.0).length < 1e-11
    L, _ = shortest_lengths(start, goal, turning_radius=1.0)
    assert L < 1e-11


PHIS = [1e-12, 1e-9, 1e-6, 0.3, 1.0, math.pi - 1e-9, math.pi, 4.0, TAU - 1e-6, TAU - 1e-9]


@pytest.mark.parametrize("phi", PHIS)
@pytest.mark.parametrize("sense", [1, -1])
def test_goal_on_start_circle_is_a_pure_arc(phi, sense):
    # The pydubins trap: a goal on the start turning circle must not grow a 2 pi rho loop.
    rho, h0 = 1.7, -2.4
    start = (3.0, 5.0, h0)
    cx, cy = 3.0 - sense * rho * math.sin(h0), 5.0 + sense * rho * math.cos(h0)
    h1 = h0 + sense * phi
    goal = (cx + sense * rho * math.sin(h1), cy - sense * rho * math.cos(h1), h1)
    p = shortest_path(start, goal, turning_radius=rho)
    assert_allclose(p.length, rho * phi, rtol=1e-9, atol=1e-12 * rho)
    L, _ = shortest_lengths(start, goal, turning_radius=rho)
    assert_allclose(L, rho * phi, rtol=1e-9, atol=1e-12 * rho)
    assert_allclose(p.endpoint()[:2], goal[:2], atol=1e-9 * rho)


def test_goal_within_snap_tolerance_behind_counts_as_reached():
    # Documented tolerance: an arc within 1e-10 rad of a full turn is rounding noise of 0.
    rho = 1.0
    phi = TAU - 1e-12
    goal = (rho * math.sin(phi), 2 * rho * math.sin(phi / 2) ** 2, phi)
    p = shortest_path((0, 0, 0), goal, turning_radius=rho)
    assert p.length < 1e-10
    assert np.max(np.abs(p.endpoint()[:2] - goal[:2])) < 1e-10 * rho


@pytest.mark.parametrize("offset", [0.0, 2.220446049250313e-16, -1e-13, 1e-11])
def test_tangent_circles_do_not_grow_loops(offset):
    # Found by hypothesis: (near-)coincident poses make the start's left and the goal's right
    # circles tangent (|v| = 2). Without the tangency snap, p = sqrt(|v|^2 - 4) of a rounding
    # residue is ~1e-8, the arcs shift by as much and wrap to 2 pi: LSR and RSL came out as
    # 4 pi rho loops in NumPy and as 0 in math. Both must be (near) zero.
    rho, start, goal = 1.5, (0.0, 0.0, 7.0), (0.0, offset, 7.0)
    _, total = all_word_lengths(start, goal, turning_radius=rho)
    for k, word in ((1, "LSR"), (2, "RSL")):
        assert total[k] < 1e-9 * rho
        assert path(start, goal, turning_radius=rho, word=word).length < 1e-9 * rho


def test_close_range_goal_takes_a_ccc_word():
    # d < 2 rho, goal heading reversed: a CCC word is optimal (cross-checked with OMPL above).
    p = shortest_path((0, 0, 0), (0.5, 0.1, math.pi), turning_radius=1.0)
    assert p.word in ("RLR", "LRL")
    assert p.segment_lengths[1] > math.pi  # middle arc of an optimal CCC exceeds pi (Dubins)


def test_short_ccc_branch_is_reported_per_word():
    # Both middle-circle branches are evaluated; for this pair the short one (p < pi rho) is
    # the shorter LRL, although (Dubins) it is never the overall optimum.
    rng = np.random.default_rng(5)
    S, G = random_pairs(rng, 2000, np.ones(2000), 2.0)
    seg, total = all_word_lengths(S, G, turning_radius=1.0)
    ccc_mid = seg[:, 4:, 1]
    finite = np.isfinite(ccc_mid)
    assert np.any(ccc_mid[finite] < math.pi)  # short branches occur per word ...
    L, words = shortest_lengths(S, G, turning_radius=1.0)
    best_mid = seg[np.arange(len(S)), words, 1]
    assert np.all(best_mid[words >= 4] > math.pi)  # ... but never as the optimum


# ------------------------------------------------------------------------------------------
# Properties (hypothesis)
# ------------------------------------------------------------------------------------------
coord = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)
yaw = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
pose = st.tuples(coord, coord, yaw)
radius = st.floats(0.1, 10.0, allow_nan=False, allow_infinity=False)
prop = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_reaches(p: DubinsPath, goal, rho: float) -> None:
    end = p.endpoint()
    assert np.hypot(end[0] - goal[0], end[1] - goal[1]) <= 1e-9 * rho
    assert angle_diff(end[2], goal[2]) <= 1e-9


@prop
@given(pose, pose, radius)
def test_shortest_path_ends_at_goal(start, goal, rho):
    p = shortest_path(start, goal, turning_radius=rho)
    assert_reaches(p, goal, rho)
    last = p.sample(0.25 * rho)[-1]
    assert np.hypot(*(last[:2] - np.array(goal[:2]))) <= 1e-9 * rho
    assert angle_diff(last[2], goal[2]) <= 1e-9


@prop
@given(pose, pose, radius)
def test_every_feasible_word_ends_at_goal(start, goal, rho):
    seg, total = all_word_lengths(start, goal, turning_radius=rho)
    for k, word in enumerate(WORDS):
        if np.isfinite(total[k]):
            p = path(start, goal, turning_radius=rho, word=word)
            assert_reaches(p, goal, rho)
            diff = np.abs(np.array(p.segment_lengths) - seg[k])
            flip = np.abs(diff - TAU * rho) < 1e-9 * rho
            if np.any(flip):
                # Exactly at a degeneracy threshold (e.g. centre distance == 1e-10 rho, which
                # hypothesis finds) math and NumPy round to opposite sides, and the word's
                # true length itself jumps by 2 pi rho there. Both must still be valid paths.
                batch = DubinsPath(word, tuple(seg[k]), rho, tuple(map(float, start)))
                assert_reaches(batch, goal, rho)
                diff[flip] = 0.0
            assert np.all(diff <= 1e-9 * rho + 1e-9 * seg[k]), (p.segment_lengths, seg[k])
        else:
            with pytest.raises(ValueError, match="infeasible"):
                path(start, goal, turning_radius=rho, word=word)


@prop
@given(pose, pose, radius)
def test_fine_polyline_has_the_path_length(start, goal, rho):
    p = shortest_path(start, goal, turning_radius=rho)
    step = 0.01 * rho
    pts = p.sample(step)
    poly = np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T))
    # Chords never exceed the arc, and (Schur) a chord over an arc length h of a curve with
    # curvature <= 1/rho is at least 2 rho sin(h / 2 rho) >= h - h^3 / (24 rho^2).
    assert poly <= p.length * (1 + 1e-12) + 1e-12 * rho
    assert p.length - poly <= p.length * step**2 / (24 * rho**2) + 1e-9 * rho


@prop
@given(pose, pose, radius, st.floats(0.1, 10.0))
def test_scaling(start, goal, rho, k):
    L = shortest_path(start, goal, turning_radius=rho).length
    ks = tuple(k * c for c in start[:2]) + (start[2],)
    kg = tuple(k * c for c in goal[:2]) + (goal[2],)
    Lk = shortest_path(ks, kg, turning_radius=k * rho).length
    assert_allclose(Lk, k * L, rtol=1e-9, atol=1e-9 * k * rho)


@prop
@given(pose, pose, radius)
def test_length_at_least_euclidean(start, goal, rho):
    L = shortest_path(start, goal, turning_radius=rho).length
    d = math.hypot(goal[0] - start[0], goal[1] - start[1])
    # Slack: the degeneracy tolerances accept an end pose within 1e-10 rho of the goal.
    assert L >= d - 1e-9 * rho - 1e-12 * d


@prop
@given(pose, pose, radius)
def test_mirror_and_reversal_symmetry(start, goal, rho):
    L = shortest_path(start, goal, turning_radius=rho).length
    # Mirror y -> -y swaps left and right turns.
    m = shortest_path(
        (start[0], -start[1], -start[2]), (goal[0], -goal[1], -goal[2]), turning_radius=rho
    ).length
    # Driving the path backwards from the goal (heading + pi) to the start (heading + pi).
    r = shortest_path(
        (goal[0], goal[1], goal[2] + math.pi),
        (start[0], start[1], start[2] + math.pi),
        turning_radius=rho,
    ).length
    assert_allclose(m, L, rtol=1e-9, atol=1e-9 * rho)
    assert_allclose(r, L, rtol=1e-9, atol=1e-9 * rho)


@prop
@given(st.lists(st.tuples(pose, pose), min_size=1, max_size=20), radius)
def test_scalar_and_batch_agree(pairs, rho):
    S = np.array([p[0] for p in pairs])
    G = np.array([p[1] for p in pairs])
    L, words = shortest_lengths(S, G, turning_radius=rho)
    _, total = all_word_lengths(S, G, turning_radius=rho)
    for i, (s, g) in enumerate(pairs):
        p = shortest_path(s, g, turning_radius=rho)
        assert_allclose(L[i], p.length, rtol=1e-12, atol=1e-12 * rho)
        # Same word unless two words tie to rounding.
        if p.word != WORDS[words[i]]:
            assert_allclose(total[i, p.word_code], L[i], rtol=1e-12, atol=1e-12 * rho)


# ------------------------------------------------------------------------------------------
# Batch API, path objects and validation
# ------------------------------------------------------------------------------------------
def test_batch_broadcasting_and_codes():
    rng = np.random.default_rng(1)
    S = np.column_stack([rng.uniform(-5, 5, (4, 2)), rng.uniform(-3, 3, 4)])[:, None, :]
    G = np.column_stack([rng.uniform(-5, 5, (3, 2)), rng.uniform(-3, 3, 3)])[None, :, :]
    rho = np.array([1.0, 2.0, 0.5])
    L, words = shortest_lengths(S, G, turning_radius=rho)
    seg, total = all_word_lengths(S, G, turning_radius=rho)
    assert L.shape == words.shape == (4, 3)
    assert words.dtype == np.int8
    assert seg.shape == (4, 3, 6, 3)
    assert total.shape == (4, 3, 6)
    for i in range(4):
        for j in range(3):
            p = shortest_path(S[i, 0], G[0, j], turning_radius=rho[j])
            assert_allclose(L[i, j], p.length, rtol=1e-12)
    assert_allclose(total, seg.sum(-1))
    assert_allclose(L, total.min(-1))
    # LSL and RSR always exist; infeasible words are inf in every segment.
    assert np.all(np.isfinite(total[..., [0, 3]]))
    inf = ~np.isfinite(total)
    assert_array_equal(np.isinf(seg).all(-1), inf)


def test_reconstruct_from_batch_segments():
    start, goal, rho = (1.0, 2.0, 0.3), (4.0, -1.0, 2.5), 1.2
    seg, total = all_word_lengths(start, goal, turning_radius=rho)
    k = int(np.argmin(total))
    p = DubinsPath(WORDS[k], tuple(seg[k]), rho, start)
    assert_reaches(p, goal, rho)


def test_path_object():
    rho = 2.0
    p = shortest_path((0, 0, math.pi / 2), (4 * rho, 0, -math.pi / 2), turning_radius=rho)
    segs = [p.segment(i) for i in range(3)]
    assert [s.kind for s in segs] == ["R", "S", "R"]
    assert_allclose(segs[0].end, segs[1].start)
    assert_allclose(segs[1].end, segs[2].start)
    assert_allclose(segs[0].end, (rho, rho, 0.0), atol=1e-12)
    assert_allclose(segs[2].end[:2], (4 * rho, 0), atol=1e-12)
    assert_allclose(sum(s.length for s in segs), p.length)
    pts = p.sample(0.1)
    assert pts.shape == (math.ceil(p.length / 0.1) + 1, 3)
    assert_allclose(pts[0], (0, 0, math.pi / 2), atol=1e-15)
    assert_allclose(p.pose_at(p.segment_lengths[0]), (rho, rho, 0.0), atol=1e-12)
    assert_allclose(p.pose_at([0.0, p.length])[1], p.endpoint())
    zero = shortest_path((1, 1, 1), (1, 1, 1), turning_radius=1.0)
    assert zero.length == 0.0
    assert zero.sample(0.5).shape == (1, 3)


def test_dubins_path_validation():
    with pytest.raises(ValueError, match="word must be one of"):
        DubinsPath("LLL", (1.0, 1.0, 1.0), 1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="turning_radius"):
        DubinsPath("LSL", (1.0, 1.0, 1.0), 0.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="segment_lengths"):
        DubinsPath("LSL", (1.0, -1.0, 1.0), 1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="start must be a finite pose"):
        DubinsPath("LSL", (1.0, 1.0, 1.0), 1.0, (0.0, math.nan, 0.0))
    p = DubinsPath("LSL", (1.0, 1.0, 1.0), 1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="segment index"):
        p.segment(3)
    with pytest.raises(ValueError, match="arclength"):
        p.pose_at(3.5)
    with pytest.raises(ValueError, match="step"):
        p.sample(0.0)


@pytest.mark.parametrize(
    ("start", "goal", "rho", "match"),
    [
        ((0, 0, math.nan), (1, 1, 0), 1.0, "start must be finite"),
        ((0, 0, 0), (1, math.inf, 0), 1.0, "goal must be finite"),
        ((0, 0, 0), (1, 1), 1.0, r"goal must be a pose \(x, y, yaw\)"),
        ((0, 0, 0), (1, 1, 0), 0.0, r"turning_radius must be in \(0, inf\) m; got 0.0"),
        ((0, 0, 0), (1, 1, 0), -2.0, "turning_radius"),
        ((0, 0, 0), (1, 1, 0), math.nan, "turning_radius"),
        ((0, 0, 0), ("a", 1, 0), 1.0, "goal must be a pose"),
    ],
)
def test_scalar_validation(start, goal, rho, match):
    with pytest.raises(ValueError, match=match):
        shortest_path(start, goal, turning_radius=rho)
    with pytest.raises(ValueError, match=match):
        path(start, goal, turning_radius=rho, word="LSL")


def test_batch_validation():
    with pytest.raises(ValueError, match="starts must be finite"):
        shortest_lengths([[0, 0, np.nan]], [[1, 1, 0]], turning_radius=1.0)
    with pytest.raises(ValueError, match=r"goals must have shape \(\.\.\., 3\)"):
        shortest_lengths([[0, 0, 0]], [[1, 1]], turning_radius=1.0)
    with pytest.raises(ValueError, match="turning_radius must be in"):
        all_word_lengths([[0, 0, 0]], [[1, 1, 0]], turning_radius=[1.0, -1.0])
    with pytest.raises(ValueError, match="must broadcast"):
        shortest_lengths(np.zeros((3, 3)), np.zeros((2, 3)), turning_radius=1.0)


def test_path_word_errors():
    with pytest.raises(ValueError, match="word must be one of"):
        path((0, 0, 0), (5, 0, 0), turning_radius=1.0, word="SLS")
    # Start L and goal R circles overlap (goal close, reversed), so LSR does not exist.
    with pytest.raises(ValueError, match=r"'LSR' is infeasible.*overlap"):
        path((0, 0, 0), (0.0, 0.5, math.pi), turning_radius=1.0, word="LSR")
    with pytest.raises(ValueError, match=r"'RLR' is infeasible.*more than 4"):
        path((0, 0, 0), (20, 0, 0), turning_radius=1.0, word="rlr")
    assert path((0, 0, 0), (5, 0, 0), turning_radius=1.0, word="lsl").word == "LSL"


def test_flat_batch_entries_are_bitwise_all_word_lengths():
    # the planner's unchecked entries: same segments and totals, bit for bit
    rng = np.random.default_rng(11)
    n = 20_000  # > one block; spread and close pairs (CCC feasible, LSR/RSL infeasible)
    s = np.column_stack([rng.uniform(-8, 8, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    g = np.column_stack([rng.uniform(-8, 8, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    seg, total = dubins.all_word_lengths(s, g, turning_radius=1.7)
    seg_f, total_f = dubins.all_word_lengths_flat(s, g, 1.7)
    np.testing.assert_array_equal(seg_f, seg, strict=True)
    np.testing.assert_array_equal(total_f, total, strict=True)
    np.testing.assert_array_equal(dubins.word_totals_flat(s, g, 1.7), total, strict=True)
    assert np.isinf(total).any()
    assert np.isfinite(total[:, 4:]).any()  # CCC words were exercised
