"""The compiled clearance kernel makes the NumPy planner's decisions, so routes are bitwise equal.

``usblkit._kernels.shortest_clear_words`` (used by the planner once the compiled kernels are
loaded, as in the explorer server) against ``planning.geometry._shortest_clear_words`` (NumPy):
the same word and the same length for every leg, also for legs that graze a circle within the
tolerance, and the same routes from :func:`usblkit.planning.plan_route`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from usblkit import _kernels, dubins
from usblkit.planning import geometry, plan_route

pytestmark = pytest.mark.skipif(not _kernels.available(), reason="Numba is not installed")


def _numpy_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_kernels, "loaded", lambda: False)


def _both(
    A: Any, B: Any, centres: Any, radii: Any, rho: float, tol: float, monkeypatch: Any
) -> Any:
    segs, totals = dubins.all_word_lengths_flat(A, B, rho)
    with monkeypatch.context() as mp:
        _numpy_only(mp)
        ref = geometry._shortest_clear_words(
            A, B, segs, totals, centres, radii, rho=rho, tolerance=tol
        )
    got = _kernels.shortest_clear_words(
        A, B, segs, totals, centres, radii, geometry._WORD_TURNS, rho=rho, tolerance=tol
    )
    return ref, got


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("rho", [1.0, 5.0, 20.0])
def test_same_word_and_length_for_random_legs(
    seed: int, rho: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    n = 4000
    A = np.column_stack([rng.uniform(-60, 60, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    B = np.column_stack([rng.uniform(-60, 60, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    centres = rng.uniform(-40, 40, (5, 2))
    radii = rng.uniform(2, 15, 5)
    (c0, w0), (c1, w1) = _both(A, B, centres, radii, rho, 1e-9, monkeypatch)
    assert 0.05 < np.mean(np.isinf(c0)) < 0.95  # both outcomes are exercised
    assert_array_equal(w1, w0)
    assert_array_equal(c1, c0)


def test_grazing_legs_decide_alike(monkeypatch: pytest.MonkeyPatch) -> None:
    # straight legs tangent to a circle of radius 10 at y = 10 +- 1e-9 .. 1e-6: the tolerance edge
    rho, tol = 2.0, 1e-9
    offsets = np.concatenate([-np.logspace(-12, -6, 40), [0.0], np.logspace(-12, -6, 40)])
    y = 10.0 + offsets
    A = np.column_stack([np.full(y.size, -30.0), y, np.zeros(y.size)])
    B = np.column_stack([np.full(y.size, 30.0), y, np.zeros(y.size)])
    (c0, w0), (c1, w1) = _both(A, B, np.zeros((1, 2)), np.array([10.0]), rho, tol, monkeypatch)
    assert_array_equal(w1, w0)
    assert_array_equal(c1, c0)
    assert np.any(w0 == 0)  # some go straight ...
    assert np.any(w0 != 0)  # ... some detour


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_routes_are_bitwise_those_of_the_numpy_planner(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    m = 3 + seed % 3
    circles = np.column_stack([rng.uniform(-60, 60, (m, 2)), rng.uniform(2, 8, m)])
    start, goal = np.array([-120.0, -100.0, 0.3]), np.array([120.0, 110.0, -1.0])
    with monkeypatch.context() as mp:
        _numpy_only(mp)
        ref = plan_route(start, goal, circles, turning_radius=6.0, mode="avoid", angle_samples=36)
    _kernels.compile_all()
    assert _kernels.loaded()
    got = plan_route(start, goal, circles, turning_radius=6.0, mode="avoid", angle_samples=36)
    assert got.length == ref.length
    assert got.order == ref.order
    assert_array_equal(got.sample(0.5), ref.sample(0.5))
