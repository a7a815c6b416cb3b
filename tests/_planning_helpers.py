"""Shared helpers of the planning tests: random instances, brute force, route checks."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.testing import assert_allclose

from usblkit import dubins
from usblkit import planning as P

RS = 3.0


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
