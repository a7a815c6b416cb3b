"""Tests of usblkit.planning.search: Held–Karp = min over per-order DPs; the heuristic."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _planning_helpers import RS, assert_route_valid, random_instance
from usblkit import planning as P


@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_held_karp_equals_per_order_dp(mode):
    """Exact search over orders == min over every fixed order (discrete, no refinement)."""
    rng = np.random.default_rng(11)
    m = 3 if mode == "avoid" else 4
    s, g, c = random_instance(rng, m)
    kw = {"turning_radius": RS, "mode": mode}
    grid = {"refine": False, "angle_samples": 24}
    exact = P.plan_route(s, g, c, options=P.PlannerOptions(**grid), **kw)
    per_order = [
        P.plan_route(s, g, c, options=P.PlannerOptions(fixed_order=o, **grid), **kw).length
        for o in itertools.permutations(range(m))
    ]
    assert_allclose(exact.length, min(per_order), rtol=1e-12)
    assert exact.info["method"].startswith("exact")


def test_heuristic_matches_exact_small():
    rng = np.random.default_rng(12)
    s, g, c = random_instance(rng, 5)
    ex = P.plan_route(
        s, g, c, turning_radius=RS, mode="touch", options=P.PlannerOptions(search="exact")
    )
    he = P.plan_route(
        s, g, c, turning_radius=RS, mode="touch", options=P.PlannerOptions(search="heuristic")
    )
    assert he.info["method"].startswith("heuristic")
    assert he.length >= ex.length * (1 - 1e-6)
    assert he.length <= ex.length * 1.02
    assert_route_valid(he, s, g, c, mode="touch")


def _random_graph(rng, m, n):
    from usblkit.planning.graph import Graph

    S0 = tuple(rng.uniform(1, 10, n) for _ in range(m))
    G = tuple(rng.uniform(1, 10, n) for _ in range(m))
    M = {(i, j): rng.uniform(1, 10, (n, n)) for i in range(m) for j in range(m) if i != j}
    return Graph(angles=(), dirs=(), poses=(), S0=S0, G=G, M=M)


def test_chain_dp_equals_enumeration_of_nodes():
    from usblkit.planning.search import chain_dp

    rng = np.random.default_rng(8)
    g = _random_graph(rng, 3, 4)
    order = (2, 0, 1)
    length, nodes = chain_dp(order, g.S0, g.M, g.G)
    best = math.inf
    for a, b, c in itertools.product(range(4), repeat=3):
        v = g.S0[2][a] + g.M[(2, 0)][a, b] + g.M[(0, 1)][b, c] + g.G[1][c]
        if v < best:
            best, arg = v, [a, b, c]
    assert_allclose(length, best, rtol=1e-14)
    assert nodes == arg


@pytest.mark.parametrize("m", [2, 4])
def test_held_karp_and_heuristic_on_random_matrices(m):
    from usblkit.planning.search import chain_dp, held_karp, heuristic_orders

    rng = np.random.default_rng(30 + m)
    g = _random_graph(rng, m, 5)
    ref = min(chain_dp(o, g.S0, g.M, g.G)[0] for o in itertools.permutations(range(m)))
    exact = held_karp(g, m)
    assert_allclose(exact[0][0], ref, rtol=1e-12)
    assert [c[0] for c in exact] == sorted(c[0] for c in exact)
    heur = heuristic_orders(g, m)
    assert heur[0][0] >= ref * (1 - 1e-12)
    assert_allclose(chain_dp(heur[0][1], g.S0, g.M, g.G)[0], heur[0][0], rtol=1e-14)
