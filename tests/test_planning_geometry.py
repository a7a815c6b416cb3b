"""Tests of usblkit.planning.geometry: contact poses, radii, exact clearance, leg lengths.

Independent reference: dense sampling of the Dubins legs.
"""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from _planning_helpers import RS
from usblkit import dubins
from usblkit import planning as P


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
