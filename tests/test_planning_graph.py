"""Tests of usblkit.planning.graph: the layered graph, its leg matrices and exact pruning.

Independent references: leg lengths computed pose by pair with :func:`leg_lengths`, the
minimum over every visiting order (itertools) for the Held–Karp tables, and the unpruned
graph's optimum for the pruning.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from _planning_helpers import RS, random_instance
from usblkit import planning as P
from usblkit.planning.graph import SearchProblem, build_graph, subset_tables
from usblkit.planning.search import chain_dp, held_karp


def problem(s, g, c, *, avoid, exact=True, fixed_order=None):
    c = np.asarray(c, dtype=float)
    radii = P.circle_radii(c[:, 2], r_m=0.0, turning_radius=RS)
    return SearchProblem(
        start=np.asarray(s, dtype=float),
        goal=np.asarray(g, dtype=float),
        centres=c[:, :2].copy(),
        radii=radii,
        rho=RS,
        avoid=avoid,
        tol=1e-9 * max(float(radii.max()), RS),
        fixed_order=fixed_order,
        exact=exact,
    )


@pytest.mark.parametrize(
    ("avoid", "exact", "m", "expected"),
    [
        (True, True, 3, True),
        (True, True, 2, False),
        (False, True, 5, False),
        (True, False, 4, False),
    ],
)
def test_subset_bound_rule(avoid, exact, m, expected):
    c = [(30.0 * k, 0.0, 1.0) for k in range(m)]
    pb = problem((0, -50, 0), (0, 50, 0), c, avoid=avoid, exact=exact)
    assert pb.prunes_by_subset_bound is expected


def test_unpruned_matrices_are_the_leg_lengths():
    rng = np.random.default_rng(3)
    s, g, c = random_instance(rng, 2)
    pb = problem(s, g, c, avoid=False)
    gr = build_graph(pb, 8, 1, math.inf)
    assert len(gr.poses) == 2
    for (i, j), mat in gr.M.items():
        ref = np.array(
            [[P.leg_lengths(a, b, turning_radius=RS)[0] for b in gr.poses[j]] for a in gr.poses[i]]
        )
        assert_array_equal(mat, ref)
    assert_array_equal(gr.S0[0], [P.leg_lengths(s, p, turning_radius=RS)[0] for p in gr.poses[0]])


def test_avoid_mode_drops_nodes_inside_other_circles():
    c = [(0.0, 0.0, 5.0), (7.0, 0.0, 5.0), (60.0, 0.0, 4.0)]  # circles 0 and 1 overlap
    pb = problem((-40, -40, 0), (40, 40, 0), c, avoid=True)
    gr = build_graph(pb, 24, 1, math.inf)
    for k in range(3):
        d = np.hypot(
            gr.poses[k][:, None, 0] - pb.centres[None, :, 0],
            gr.poses[k][:, None, 1] - pb.centres[None, :, 1],
        )
        others = np.delete(d - pb.radii, k, axis=1)
        assert np.all(others >= -pb.tol)
    assert gr.poses[0].shape[0] < 48
    assert gr.poses[2].shape[0] == 48


def test_subset_tables_are_minima_over_orders():
    rng = np.random.default_rng(5)
    m, n = 3, 4
    S0 = [rng.uniform(1, 10, n) for _ in range(m)]
    M = {(i, j): rng.uniform(1, 10, (n, n)) for i in range(m) for j in range(m) if i != j}
    T = subset_tables(S0, M, m)
    for k in range(m):
        for rest in itertools.permutations([j for j in range(m) if j != k]):
            for r in range(len(rest) + 1):
                order = (*rest[:r], k)
                mask = sum(1 << j for j in order)
                ref = np.full(n, np.inf)
                for perm in itertools.permutations(order[:-1]):
                    cost = S0[(*perm, k)[0]]
                    for a, b in itertools.pairwise((*perm, k)):
                        cost = np.min(cost[:, None] + M[(a, b)], axis=0)
                    ref = np.minimum(ref, cost)
                assert_allclose(T[(mask, k)], ref, rtol=0, atol=0)


@pytest.mark.parametrize(("mode", "m"), [("avoid", 3), ("touch", 2)])
def test_pruning_keeps_the_optimum(mode, m):
    """Legs pruned against a bound >= the optimum never remove the optimal route."""
    rng = np.random.default_rng(21 + m)
    s, g, c = random_instance(rng, m)
    pb = problem(s, g, c, avoid=mode == "avoid")
    full = build_graph(pb, 24, 1, math.inf)
    best = held_karp(full, m)[0]
    pruned = build_graph(pb, 24, 1, best[0])
    assert sum(np.isinf(v).sum() for v in pruned.M.values()) > sum(
        np.isinf(v).sum() for v in full.M.values()
    )
    got = held_karp(pruned, m)[0]
    assert_allclose(got[0], best[0], rtol=1e-12)
    assert_allclose(chain_dp(got[1], pruned.S0, pruned.M, pruned.G)[0], got[0], rtol=1e-12)
