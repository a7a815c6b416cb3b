"""Tests of usblkit.planning (§3.4 and §4.1 of [1]).

Independent references: the Dubins RSL word for the paper's closed form (Fig. 4); geometric
tangency for unequal radii; dense sampling for the exact clearance; a brute-force search (fine
angle grid, every visiting order enumerated with itertools, no pruning, no refinement) for
optimality; per-order DP for the Held–Karp search; scaling and rotation invariance.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from usblkit import dubins
from usblkit import planning as P
from usblkit.reproduce import paper_example

RS = 3.0


# ------------------------------------------------------------------ helpers
def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def random_instance(rng, m, *, rs=RS, clearance=None):
    """m separated circles in a box and start/goal poses well outside all of them."""
    box = 20.0 * math.sqrt(m) + 20.0
    clearance = 2.5 * rs if clearance is None else clearance
    while True:
        c: list[tuple[float, float, float]] = []
        while len(c) < m:
            x, y, r = rng.uniform(0, box), rng.uniform(0, box), rng.uniform(2.0, 5.0)
            if all(math.hypot(x - a, y - b) > max(r, rs) + max(q, rs) + 1.0 for a, b, q in c):
                c.append((x, y, r))
        circ = np.array(c)
        s = np.r_[rng.uniform(0, box, 2), rng.uniform(-np.pi, np.pi)]
        g = np.r_[rng.uniform(0, box, 2), rng.uniform(-np.pi, np.pi)]
        R = np.maximum(circ[:, 2], rs)
        if all(np.all(np.hypot(*(p[:2] - circ[:, :2]).T) > R + clearance) for p in (s, g)):
            return s, g, circ


def brute_force(start, goal, circles, *, rs=RS, mode="touch", samples=360):
    """Shortest route over a uniform contact grid, every order enumerated, no pruning.

    Touch mode uses only usblkit.dubins; avoid mode uses planning.leg_lengths for the
    collision-free word (its exact clearance is checked against sampling below).
    """
    c = np.asarray(circles, float)
    m = len(c)
    R = np.maximum(c[:, 2], rs)
    th = 2 * np.pi * np.arange(samples) / samples
    TH, D = np.r_[th, th], np.r_[np.ones(samples), -np.ones(samples)]
    poses = [
        np.stack(
            [c[k, 0] + R[k] * np.cos(TH), c[k, 1] + R[k] * np.sin(TH), TH + D * np.pi / 2],
            axis=-1,
        )
        for k in range(m)
    ]
    if mode == "touch":

        def L(a, b):
            return dubins.shortest_lengths(a, b, turning_radius=rs)[0]
    else:
        kw = {"centres": c[:, :2], "radii": R, "tolerance": 1e-9 * max(R.max(), rs)}

        def L(a, b):
            return P.leg_lengths(a, b, turning_radius=rs, **kw)[0]

    S0 = [L(np.asarray(start)[None], poses[k]) for k in range(m)]
    G = [L(poses[k], np.asarray(goal)[None]) for k in range(m)]
    rows = range(0, 2 * samples, 96)  # chunks of rows keep the memory small
    M = {
        (i, j): np.concatenate([L(poses[i][r : r + 96, None], poses[j][None]) for r in rows])
        for i in range(m)
        for j in range(m)
        if i != j
    }
    best = (math.inf, None)
    for order in itertools.permutations(range(m)):
        cost = S0[order[0]]
        for a, b in itertools.pairwise(order):
            cost = np.min(cost[:, None] + M[a, b], axis=0)
        total = float(np.min(cost + G[order[-1]]))
        if total < best[0]:
            best = (total, order)
    return best


def assert_route_valid(route, start, goal, circles, *, mode, rs=RS, r_m=0.0):
    """Every constraint of a returned route, checked from its public attributes."""
    c = np.asarray(circles, float)
    R = np.maximum(np.maximum(c[:, 2], r_m), rs)
    assert_allclose(route.radii, R, rtol=0, atol=0)
    assert sorted(route.order) == list(range(len(c)))
    legs = route.legs
    assert len(legs) == len(c) + 1
    # endpoints: start, contacts, goal, chained
    assert_allclose(legs[0].start, start[:2].tolist() + [float(wrap(start[2]))], atol=1e-12)
    way = [np.asarray(start, float), *route.contacts, np.asarray(goal, float)]
    for i, leg in enumerate(legs):
        assert leg.turning_radius == rs  # every leg's radius is r_s
        assert_allclose(leg.start[:2], way[i][:2], atol=1e-9)
        assert abs(wrap(leg.start[2] - way[i][2])) < 1e-9
        end = leg.endpoint()
        assert_allclose(end[:2], way[i + 1][:2], atol=1e-6 * R.max())
        assert abs(wrap(end[2] - way[i + 1][2])) < 1e-6
    # contacts: on the circle, heading tangent
    for k, p, d in zip(route.order, route.contacts, route.directions, strict=True):
        rad = np.hypot(p[0] - c[k, 0], p[1] - c[k, 1])
        assert abs(rad - R[k]) <= 1e-6 * R[k]
        theta = math.atan2(p[1] - c[k, 1], p[0] - c[k, 0])
        assert abs(wrap(p[2] - theta - d * np.pi / 2)) < 1e-9
    # the sampled route against every circle
    pts = route.sample(0.02)
    assert_allclose(pts[0, :2], start[:2], atol=1e-9)
    assert_allclose(pts[-1, :2], goal[:2], atol=1e-6)
    gap = np.hypot(pts[:, None, 0] - c[None, :, 0], pts[:, None, 1] - c[None, :, 1]) - R
    if mode == "avoid":
        assert gap.min() >= -1e-7 * R.max()
        assert np.all(route.min_clearance >= -1e-7 * R.max())
        assert np.all(route.min_clearance <= 1e-9 * R.max())  # touched
    # exact clearance agrees with the samples (samples lie on the path: never below it)
    assert np.all(gap.min(axis=0) >= route.min_clearance - 1e-9)
    assert np.all(gap.min(axis=0) <= route.min_clearance + 0.02)
    # polyline length ≈ reported length
    poly = np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T))
    assert poly <= route.length + 1e-9
    assert poly >= route.length * (1 - 1e-4)


# ------------------------------------------------------------------ §3.4 closed form
def fig4_case(rng):
    r3 = rng.uniform(0.0, 5.0)
    dh = rng.uniform(-np.pi, np.pi)
    xy = rng.uniform(-40, 40, 2)
    return xy, r3, dh


def test_fig4_closed_form_equals_dubins_rsl():
    """Eqs. (34)-(37) corrected vs the Dubins RSL word (r1 = r2 = rho) on random configurations."""
    rng = np.random.default_rng(34)
    n_checked = 0
    for _ in range(300):
        xy, r3, dh = fig4_case(rng)
        rho = rng.uniform(0.5, 6.0)
        sol = P.tangent_path(
            xy, auv_radius=r3, start_radius=rho, end_radius=rho, heading_change=dh
        )
        if not np.isfinite(sol.length):
            continue
        start = (0.0, 0.0, np.pi / 2)
        goal = (*sol.target, np.pi / 2 + dh)
        rsl = dubins.path(start, goal, turning_radius=rho, word="RSL")
        assert_allclose(sol.length, rsl.length, rtol=1e-10, atol=1e-9)
        assert_allclose(
            [sol.phi1 * rho, sol.tangent_length, sol.phi2 * rho],
            rsl.segment_lengths,
            rtol=1e-9,
            atol=1e-8,
        )
        # A and B are the ends of the straight segment of the RSL word
        assert_allclose(sol.point_a, rsl.segment(1).start[:2], atol=1e-8)
        assert_allclose(sol.point_b, rsl.segment(1).end[:2], atol=1e-8)
        n_checked += 1
    assert n_checked > 200


def test_fig4_unequal_radii_is_tangent_path():
    """r1 != r2: A on circle 1, B on circle 2, AB tangent to both, headings consistent."""
    rng = np.random.default_rng(35)
    for _ in range(200):
        xy, r3, dh = fig4_case(rng)
        r1, r2 = rng.uniform(0.5, 6.0, 2)
        sol = P.tangent_path(
            xy, auv_radius=r3, start_radius=r1, end_radius=r2, heading_change=dh
        )
        if not np.isfinite(sol.length):
            continue
        c1 = np.array([r1, 0.0])
        c2 = np.array(xy) - (r3 + r2) * np.array([np.cos(dh), np.sin(dh)])
        a, b, td = sol.point_a, sol.point_b, sol.target
        u = np.array([np.sin(sol.phi1), np.cos(sol.phi1)])  # heading after the right turn
        assert_allclose(np.linalg.norm(a - c1), r1, rtol=1e-12)
        assert_allclose(np.linalg.norm(b - c2), r2, rtol=1e-10)
        assert_allclose(b - a, sol.tangent_length * u, atol=1e-8)
        assert abs(np.dot(a - c1, u)) < 1e-9 * r1  # tangent at A
        assert abs(np.dot(b - c2, u)) < 1e-8 * max(r2, 1)  # tangent at B
        # T_d on the AUV circle and on circle 2; final heading = start heading + (beta - delta)
        assert_allclose(np.linalg.norm(td - np.array(xy)), r3, atol=1e-9)
        assert_allclose(np.linalg.norm(td - c2), r2, rtol=1e-10)
        assert abs(wrap(-sol.phi1 + sol.phi2 - dh)) < 1e-9
        # corrected Eq. (37) slope condition and the corrected tangent-length formula
        C = xy[1] - (r3 + r2) * np.sin(dh)
        D = xy[0] - (r3 + r2) * np.cos(dh) - r1
        assert_allclose(C * np.sin(sol.phi1) - D * np.cos(sol.phi1), r1 + r2, atol=1e-8)
        if abs(np.cos(sol.phi1)) > 1e-3:
            assert_allclose(
                (C - (r1 + r2) * np.sin(sol.phi1)) / np.cos(sol.phi1),
                sol.tangent_length,
                rtol=1e-7,
                atol=1e-7,
            )


def test_fig4_printed_equations_are_wrong():
    """The printed sin(delta - beta) in Eq. (36) and the '+' in the length do not hold."""
    xy, r3, r1, r2, dh = np.array([12.0, 25.0]), 3.0, 3.0, 3.0, 0.7
    sol = P.tangent_path(xy, auv_radius=r3, start_radius=r1, end_radius=r2, heading_change=dh)
    phi1, phi2 = float(sol.phi1), float(sol.phi2)
    # printed Eq. (36): y_B with sin(delta - beta)
    yb_printed = xy[1] - (r3 + r2) * np.sin(-dh) - r2 * np.sin(phi2 - dh)
    assert abs(yb_printed - sol.point_b[1]) > 1.0
    # printed length term (C + (r1 + r2) sin phi1) / cos phi1
    C = xy[1] - (r3 + r2) * np.sin(dh)
    printed = (C + (r1 + r2) * np.sin(phi1)) / np.cos(phi1)
    assert abs(printed - sol.tangent_length) > 1.0
    rsl = dubins.path(
        (0, 0, np.pi / 2), (*sol.target, np.pi / 2 + dh), turning_radius=3.0, word="RSL"
    )
    assert_allclose(sol.length, rsl.length, rtol=1e-12)


def test_fig4_no_inner_tangent_is_nan():
    sol = P.tangent_path(
        [4.0, 0.5], auv_radius=0.0, start_radius=3.0, end_radius=3.0, heading_change=0.0
    )
    assert np.isnan(sol.length)


# ------------------------------------------------------------------ geometry
def test_contact_poses_tangent():
    p = P.contact_poses([1.0, 2.0], 3.0, [0.0, np.pi / 2], [1, -1])
    assert_allclose(p, [[4.0, 2.0, np.pi / 2], [1.0, 5.0, 0.0]], atol=1e-12)


def test_circle_radii():
    assert_allclose(P.circle_radii([1.0, 4.0, 7.0], r_m=5.0, turning_radius=3.0), [5, 5, 7])
    assert_allclose(P.circle_radii([1.0, 4.0], r_m=0.0, turning_radius=3.0), [3, 4])


def test_leg_clearance_matches_dense_sampling():
    """Exact point-to-arc/segment distances vs 2 cm sampling of the same Dubins legs."""
    rng = np.random.default_rng(7)
    n = 60
    starts = np.c_[rng.uniform(0, 30, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    goals = np.c_[rng.uniform(0, 30, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    centres = rng.uniform(-5, 35, (5, 2))
    radii = rng.uniform(1, 6, 5)
    segs, totals = dubins.all_word_lengths(starts, goals, turning_radius=RS)
    for w in range(6):
        ok = np.isfinite(totals[:, w])
        clr = P.leg_clearance(
            starts[ok],
            np.full(ok.sum(), w),
            segs[ok, w],
            turning_radius=RS,
            centres=centres,
            radii=radii,
        )
        for i, row in zip(np.flatnonzero(ok), clr, strict=True):
            leg = dubins.DubinsPath(dubins.WORDS[w], tuple(segs[i, w]), RS, tuple(starts[i]))
            pts = leg.sample(0.02)
            d = np.hypot(pts[:, None, 0] - centres[:, 0], pts[:, None, 1] - centres[:, 1])
            sampled = d.min(axis=0) - radii
            assert np.all(sampled >= row - 1e-9)  # samples never below the exact minimum
            assert np.all(sampled <= row + 0.011)  # and within half a step of it


def test_leg_lengths_avoids_and_prefers_shortest():
    """A circle on the straight line start->goal forces a longer, collision-free word."""
    s, g = np.array([0.0, 0.0, 0.0]), np.array([40.0, 0.0, 0.0])
    free, w0 = P.leg_lengths(s, g, turning_radius=RS)
    assert_allclose(free, 40.0)
    blocked, w1 = P.leg_lengths(
        s, g, turning_radius=RS, centres=[[20.0, 0.5]], radii=[2.0], tolerance=1e-9
    )
    assert blocked > 40.0 or not np.isfinite(blocked)
    segs, totals = dubins.all_word_lengths(s, g, turning_radius=RS)
    if np.isfinite(blocked):
        assert_allclose(blocked, totals[int(w1)])
        clr = P.leg_clearance(
            s[None],
            [int(w1)],
            segs[None, int(w1)],
            turning_radius=RS,
            centres=[[20.0, 0.5]],
            radii=[2.0],
        )
        assert clr.min() >= -1e-9
    # pruning cap: legs longer than max_length are not evaluated
    capped, wc = P.leg_lengths(s, g, turning_radius=RS, max_length=39.0)
    assert np.isinf(capped)
    assert wc == -1


# ------------------------------------------------------------------ the paper example
@pytest.fixture(scope="module")
def paper_routes():
    pb = paper_example()
    return pb, {mode: pb.plan(mode=mode) for mode in ("avoid", "touch")}


def test_paper_example_constants():
    pb = paper_example()
    assert pb.start == (20.0, 0.0, math.radians(60))
    assert pb.goal == (45.0, 20.0, math.radians(60))
    assert pb.circles == ((25.0, 10.0, 3.0), (25.0, 23.0, 4.0), (36.0, 40.0, 3.0))
    assert pb.turning_radius == 3.0


@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_paper_example_route_is_valid(paper_routes, mode):
    pb, routes = paper_routes
    r = routes[mode]
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode=mode)
    assert r.order == (0, 1, 2)


def test_paper_example_lengths(paper_routes):
    """Regression values (both confirmed by the 720-sample brute force in the slow tier)."""
    _, routes = paper_routes
    assert_allclose(routes["avoid"].length, 67.2817, atol=2e-4)
    assert_allclose(routes["touch"].length, 66.5019, atol=2e-4)
    assert routes["touch"].length <= routes["avoid"].length  # fewer constraints


def test_route_to_dict_is_json(paper_routes):
    _, routes = paper_routes
    d = routes["avoid"].to_dict()
    assert {"length_m", "order", "contacts", "min_clearance_m"} <= d.keys()
    assert d["order"] == [0, 1, 2]
    assert [c["circle"] for c in d["contacts"]] == [0, 1, 2]
    assert {"circle", "x_m", "y_m", "heading_rad"} <= d["contacts"][0].keys()
    assert len(d["min_clearance_m"]) == 3
    json.dumps(d)
    assert_allclose(d["length_m"], routes["avoid"].length)


def test_deterministic():
    pb = paper_example()
    a, b = pb.plan(), pb.plan()
    assert a.to_dict() == b.to_dict()


# ------------------------------------------------------------------ optimality
@pytest.mark.parametrize(("seed", "mode"), [(1, "touch"), (2, "avoid"), (3, "touch")])
def test_optimal_vs_brute_force_small(seed, mode):
    rng = np.random.default_rng(seed)
    s, g, c = random_instance(rng, 2)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode)
    assert_route_valid(route, s, g, c, mode=mode)
    best, order = brute_force(s, g, c, mode=mode, samples=240)
    assert route.length <= best * (1 + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_optimal_vs_brute_force_paper_720(mode):
    pb = paper_example()
    route = pb.plan(mode=mode)
    best, order = brute_force(
        np.array(pb.start), np.array(pb.goal), pb.circles, mode=mode, samples=720
    )
    assert order == route.order
    assert route.length <= best * (1 + 1e-3)
    assert route.length >= best * (1 - 1e-3)  # the grid optimum is close to the true one


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_optimal_vs_brute_force_m3(seed, mode):
    rng = np.random.default_rng(100 + seed)
    s, g, c = random_instance(rng, 3)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode)
    assert_route_valid(route, s, g, c, mode=mode)
    best, _ = brute_force(s, g, c, mode=mode, samples=360)
    assert route.length <= best * (1 + 1e-3)


@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_held_karp_equals_per_order_dp(mode):
    """Exact search over orders == min over every fixed order (discrete, no refinement)."""
    rng = np.random.default_rng(11)
    m = 3 if mode == "avoid" else 4
    s, g, c = random_instance(rng, m)
    kw = {"turning_radius": RS, "mode": mode, "refine": False, "angle_samples": 24}
    exact = P.plan_route(s, g, c, **kw)
    per_order = [
        P.plan_route(s, g, c, fixed_order=o, **kw).length for o in itertools.permutations(range(m))
    ]
    assert_allclose(exact.length, min(per_order), rtol=1e-12)
    assert exact.info["method"].startswith("exact")


def test_heuristic_matches_exact_small():
    rng = np.random.default_rng(12)
    s, g, c = random_instance(rng, 5)
    ex = P.plan_route(s, g, c, turning_radius=RS, mode="touch", search="exact")
    he = P.plan_route(s, g, c, turning_radius=RS, mode="touch", search="heuristic")
    assert he.info["method"].startswith("heuristic")
    assert he.length >= ex.length * (1 - 1e-6)
    assert he.length <= ex.length * 1.02
    assert_route_valid(he, s, g, c, mode="touch")


def test_fixed_order():
    pb = paper_example()
    best = pb.plan(mode="touch")
    r = pb.plan(mode="touch", fixed_order=(2, 0, 1))
    assert r.order == (2, 0, 1)
    assert r.info["method"] == "fixed order"
    assert r.length > best.length
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode="touch")


def test_refinement_never_worse_than_grid():
    pb = paper_example()
    coarse = pb.plan(refine=False)
    fine = pb.plan()
    assert fine.length <= coarse.length + 1e-12
    assert_allclose(coarse.length, coarse.info["discrete_length_m"], rtol=1e-12)


def test_r_m_enlarges_circles():
    pb = paper_example()
    r = pb.plan(r_m=5.0, mode="touch")
    assert_allclose(r.radii, [5.0, 5.0, 5.0])
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode="touch", r_m=5.0)


def test_no_circles_is_one_dubins_leg():
    s, g = (0.0, 0.0, 0.3), (20.0, 5.0, -1.0)
    r = P.plan_route(s, g, np.empty((0, 3)), turning_radius=RS)
    assert len(r.legs) == 1
    assert r.order == ()
    assert_allclose(r.length, dubins.shortest_path(s, g, turning_radius=RS).length)


@settings(max_examples=8, deadline=None)
@given(scale=st.floats(0.2, 5.0), quarter=st.integers(0, 3))
def test_scaling_and_rotation_invariance(scale, quarter):
    """L(k·problem) = k·L(problem); a rotation by a multiple of 90° (grid-aligned) keeps L."""
    pb = paper_example()
    base = pb.plan(mode="touch", angle_samples=24).length
    a = quarter * np.pi / 2
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    def tf(p):
        xy = scale * (rot @ np.asarray(p[:2], float))
        return np.r_[xy, p[2] + a]

    circ = np.array([np.r_[scale * (rot @ np.array(c[:2])), scale * c[2]] for c in pb.circles])
    r = P.plan_route(
        tf(pb.start),
        tf(pb.goal),
        circ,
        turning_radius=scale * RS,
        mode="touch",
        angle_samples=24,
    )
    assert_allclose(r.length, scale * base, rtol=1e-6)


# ------------------------------------------------------------------ infeasible and bad input
def test_start_or_goal_inside_circle_raises():
    pb = paper_example()
    with pytest.raises(ValueError, match="start .* inside circle 0"):
        P.plan_route((25.0, 11.0, 0.0), pb.goal, pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="goal .* inside circle 2"):
        P.plan_route(pb.start, (36.0, 41.0, 0.0), pb.circles, turning_radius=RS)
    # touch mode allows it
    r = P.plan_route((25.0, 11.0, 0.0), pb.goal, pb.circles, turning_radius=RS, mode="touch")
    assert_route_valid(r, np.array([25.0, 11.0, 0.0]), np.array(pb.goal), pb.circles, mode="touch")


def test_blocked_goal_raises():
    """Goal 1.27 m from a circle, heading away from it: no Dubins leg reaches it outside."""
    s = np.array([18.36577773, 8.21142278, -0.31202696])
    g = np.array([43.51196731, 12.60252467, -2.81473318])
    c = np.array(
        [
            [48.64549525, 12.41212174, 3.86956143],
            [4.59068375, 45.49652232, 4.36129492],
            [13.0793896, 47.89198901, 2.1757041],
        ]
    )
    with pytest.raises(ValueError, match="goal .* cannot be reached"):
        P.plan_route(s, g, c, turning_radius=RS)
    r = P.plan_route(s, g, c, turning_radius=RS, mode="touch")
    assert np.isfinite(r.length)


def test_circle_covered_by_others_raises():
    circles = [(0.0, 0.0, 10.0), (1.0, 0.0, 3.0)]
    with pytest.raises(ValueError, match="circle 1 .* inside other circles"):
        P.plan_route((-30.0, 0.0, 0.0), (30.0, 0.0, 0.0), circles, turning_radius=RS)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"turning_radius": 0.0}, "turning_radius"),
        ({"turning_radius": -1.0}, "turning_radius"),
        ({"turning_radius": float("nan")}, "turning_radius"),
        ({"turning_radius": RS, "mode": "fly"}, "mode"),
        ({"turning_radius": RS, "search": "dfs"}, "search"),
        ({"turning_radius": RS, "angle_samples": 2}, "angle_samples"),
        ({"turning_radius": RS, "r_m": -1.0}, "r_m"),
        ({"turning_radius": RS, "fixed_order": (0, 1)}, "fixed_order"),
        ({"turning_radius": RS, "fixed_order": (0, 1, 1)}, "fixed_order"),
    ],
)
def test_bad_arguments(kwargs, match):
    pb = paper_example()
    with pytest.raises(ValueError, match=match):
        P.plan_route(pb.start, pb.goal, pb.circles, **kwargs)


def test_bad_arrays():
    pb = paper_example()
    with pytest.raises(ValueError, match="start"):
        P.plan_route((0.0, float("nan"), 0.0), pb.goal, pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="goal"):
        P.plan_route(pb.start, (1.0, 2.0), pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="circles"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0)], turning_radius=RS)
    with pytest.raises(ValueError, match="circles"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0, float("inf"))], turning_radius=RS)
    with pytest.raises(ValueError, match="radii_hat"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0, -1.0)], turning_radius=RS)


def test_auto_search_switches_to_heuristic_beyond_exact_limit():
    rng = np.random.default_rng(13)
    s, g, c = random_instance(rng, 4)
    auto = P.plan_route(s, g, c, turning_radius=RS, mode="touch", exact_limit=3)
    assert auto.info["method"].startswith("heuristic")
    exact = P.plan_route(s, g, c, turning_radius=RS, mode="touch")
    assert exact.info["method"].startswith("exact")
    assert auto.length >= exact.length * (1 - 1e-6)
    assert_route_valid(auto, s, g, c, mode="touch")


@pytest.mark.parametrize(
    ("seed", "mode", "m"), [(21, "avoid", 4), (22, "touch", 4), (23, "avoid", 3)]
)
def test_pruned_search_equals_brute_force_on_the_same_grid(seed, mode, m):
    """Coarse bound + leg pruning + Held–Karp give exactly the unpruned grid optimum."""
    rng = np.random.default_rng(seed)
    s, g, c = random_instance(rng, m)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode, refine=False, angle_samples=72)
    best, order = brute_force(s, g, c, mode=mode, samples=72)
    assert_allclose(route.length, best, rtol=1e-12)
    assert route.order == order
