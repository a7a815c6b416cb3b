"""The compiled clearance kernel makes the NumPy planner's decisions, so routes are bitwise equal.

``usblkit._kernels.shortest_clear_words`` (used by the planner once the compiled kernels are
loaded, as in the explorer server) against ``planning.geometry._shortest_clear_words`` (NumPy):
the same word and the same length for every leg, also for legs that graze a circle within the
tolerance, and the same routes from :func:`usblkit.planning.plan_route`.

Where the bitwise claim holds. Both repeat the same operations; the kernel's sin, cos and
arctan2 are the C library's (Numba calls libm), NumPy's are its own ufunc loops. On x86-64
without AVX-512 (and on the emulated older-CPU path, ``tools/test-emulated-cpu``) those loops
are the C library's too, and the claim is bit for bit. With AVX-512, NumPy dispatches float64
trigonometry to SIMD routines (SVML) that may differ from libm in the last ulp; a leg whose
clearance lies within such an ulp of the tolerance may then get another word. So the tests
assert the portable claim everywhere (the same word for all but a rounding-edge fraction of
legs, the same length where the word is the same, routes of the same order and length to
1e-12) and the bitwise claim where its premise is checked to hold (:data:`SAME_TRIG`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from usblkit import _kernels, dubins
from usblkit.planning import geometry, plan_route

pytestmark = pytest.mark.skipif(not _kernels.available(), reason="Numba is not installed")


def _numpy_trig_is_libm() -> bool:
    """NumPy's float64 sin, cos and arctan2 equal the C library's (Python's math) bit for bit."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-20.0, 20.0, 4096)
    y = rng.uniform(-20.0, 20.0, 4096)
    return (
        np.array_equal(np.sin(x), [math.sin(v) for v in x])
        and np.array_equal(np.cos(x), [math.cos(v) for v in x])
        and np.array_equal(np.arctan2(x, y), [math.atan2(a, b) for a, b in zip(x, y, strict=True)])
    )


#: The premise of the bitwise claim (see the module docstring).
SAME_TRIG = _numpy_trig_is_libm()
#: Legs allowed another word where the premise fails: those at a rounding edge (a clearance
#: within an ulp of the tolerance: a few in 10⁴ random legs would already be a surprise).
EDGE_FRACTION = 1e-3


def _assert_same_decisions(c0: Any, w0: Any, c1: Any, w1: Any) -> None:
    same = w1 == w0
    assert np.mean(~same) <= EDGE_FRACTION, np.flatnonzero(~same)
    assert_array_equal(c1[same], c0[same])
    if SAME_TRIG:
        assert_array_equal(w1, w0)
        assert_array_equal(c1, c0)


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
    _assert_same_decisions(c0, w0, c1, w1)


def test_grazing_legs_decide_alike(monkeypatch: pytest.MonkeyPatch) -> None:
    # straight legs tangent to a circle of radius 10 at y = 10 +- 1e-9 .. 1e-6: the tolerance edge
    rho, tol = 2.0, 1e-9
    offsets = np.concatenate([-np.logspace(-12, -6, 40), [0.0], np.logspace(-12, -6, 40)])
    y = 10.0 + offsets
    A = np.column_stack([np.full(y.size, -30.0), y, np.zeros(y.size)])
    B = np.column_stack([np.full(y.size, 30.0), y, np.zeros(y.size)])
    (c0, w0), (c1, w1) = _both(A, B, np.zeros((1, 2)), np.array([10.0]), rho, tol, monkeypatch)
    # the edge is decided by a straight segment at heading 0 (cos 0 and sin 0 are exact in every
    # implementation), so even the portable claim leaves no leg another word here (81 < 1e3)
    _assert_same_decisions(c0, w0, c1, w1)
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
    assert got.order == ref.order
    assert got.length == pytest.approx(ref.length, rel=1e-12, abs=0.0)  # test_golden.ROUTE_LENGTH
    if SAME_TRIG:
        assert got.length == ref.length
        assert_array_equal(got.sample(0.5), ref.sample(0.5))
