"""The planner's compiled clearance checks against their NumPy oracle.

``usblkit._kernels.leg_distances`` and ``shortest_clear_words`` (the planner's only
implementation) against ``tests/oracles/planning_clearance.py`` (the whole-array NumPy version
the planner ran before, same order of operations): the same distances to rounding, the same word
and length for every leg, also for legs that graze a circle at the tolerance, and the same
routes from :func:`usblkit.planning.plan_route`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from oracles import planning_clearance as oracle
from usblkit import _kernels, dubins
from usblkit.planning import geometry, plan_route


def _random_legs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    A = np.column_stack([rng.uniform(-60, 60, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    B = np.column_stack([rng.uniform(-60, 60, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    return A, B


@pytest.mark.parametrize("rho", [1.0, 5.0, 20.0])
def test_leg_distances_are_the_numpy_distances(rho: float) -> None:
    rng = np.random.default_rng(7)
    A, B = _random_legs(rng, 3000)
    segs, totals = dubins.all_word_lengths_flat(A, B, rho)
    w = rng.integers(0, 6, A.shape[0])
    ok = np.isfinite(totals[np.arange(A.shape[0]), w])
    A, seg, w = A[ok], segs[np.arange(A.shape[0]), w][ok], w[ok]
    centres = rng.uniform(-40, 40, (5, 2))
    turns = geometry._WORD_TURNS[w]
    got = _kernels.leg_distances(A, turns, seg, rho=rho, centres=centres)
    ref = oracle.min_distance(A, turns, seg, rho, centres[None, :, 0], centres[None, :, 1])
    # libm's sin/cos/atan2 in the loop, NumPy's (SIMD) in the oracle: equal to a few ulps
    assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def _both(A: Any, B: Any, centres: Any, radii: Any, rho: float, tol: float) -> Any:
    segs, totals = dubins.all_word_lengths_flat(A, B, rho)
    ref = oracle.shortest_clear_words(A, B, segs, totals, centres, radii, rho=rho, tolerance=tol)
    got = geometry._shortest_clear_words(A, B, segs, totals, centres, radii, rho=rho, tolerance=tol)
    return ref, got


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("rho", [1.0, 5.0, 20.0])
def test_same_word_and_length_for_random_legs(seed: int, rho: float) -> None:
    rng = np.random.default_rng(seed)
    A, B = _random_legs(rng, 4000)
    centres = rng.uniform(-40, 40, (5, 2))
    radii = rng.uniform(2, 15, 5)
    (c0, w0), (c1, w1) = _both(A, B, centres, radii, rho, 1e-9)
    assert 0.05 < np.mean(np.isinf(c0)) < 0.95  # both outcomes are exercised
    assert_array_equal(w1, w0)
    assert_array_equal(c1, c0)


def test_grazing_legs_decide_alike() -> None:
    # straight legs tangent to a circle of radius 10 at y = 10 +- 1e-12 .. 1e-6: the tolerance
    # edge (1e-9) lies inside the sweep, 3 decades from the rounding of the distance (1e-15)
    rho, tol = 2.0, 1e-9
    offsets = np.concatenate([-np.logspace(-12, -6, 40), [0.0], np.logspace(-12, -6, 40)])
    y = 10.0 + offsets
    A = np.column_stack([np.full(y.size, -30.0), y, np.zeros(y.size)])
    B = np.column_stack([np.full(y.size, 30.0), y, np.zeros(y.size)])
    (c0, w0), (c1, w1) = _both(A, B, np.zeros((1, 2)), np.array([10.0]), rho, tol)
    assert_array_equal(w1, w0)
    assert_array_equal(c1, c0)
    assert np.any(w0 == 0)  # some go straight ...
    assert np.any(w0 != 0)  # ... some detour


def _numpy_planner(monkeypatch: pytest.MonkeyPatch) -> None:
    """Swap the oracle into the planner (what it ran before the compiled loops)."""

    def distances(starts, turns, segments, *, rho, centres):  # type: ignore[no-untyped-def]
        c = np.asarray(centres, dtype=float).reshape(-1, 2)
        s, t, g = np.reshape(starts, (-1, 3)), np.reshape(turns, (-1, 3)), segments
        return oracle.min_distance(s, t, np.reshape(g, (-1, 3)), rho, c[None, :, 0], c[None, :, 1])

    monkeypatch.setattr(geometry, "_shortest_clear_words", oracle.shortest_clear_words)
    monkeypatch.setattr(geometry._kernels, "leg_distances", distances)


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_routes_are_those_of_the_numpy_planner(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    m = 3 + seed % 3
    circles = np.column_stack([rng.uniform(-60, 60, (m, 2)), rng.uniform(2, 8, m)])
    start, goal = np.array([-120.0, -100.0, 0.3]), np.array([120.0, 110.0, -1.0])
    got = plan_route(start, goal, circles, turning_radius=6.0, mode="avoid")
    with monkeypatch.context() as mp:
        _numpy_planner(mp)
        ref = plan_route(start, goal, circles, turning_radius=6.0, mode="avoid")
    assert got.order == ref.order
    assert got.directions == ref.directions
    assert got.length == ref.length
    assert_array_equal(got.sample(0.5), ref.sample(0.5))
