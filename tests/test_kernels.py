"""Tests of usblkit._kernels: the compiled Monte Carlo kernels against NumPy oracles.

Oracle: whole-array NumPy versions of the three estimators and of the power sums
(``tests/oracles/montecarlo_numpy.py``), swapped into the estimator registry so that the same
driver runs them. The library's kernels (the compiled ones) are also tested against
usblkit.usbl's inverses and scipy.optimize.least_squares in test_montecarlo*.py. Both are
written in the same order of operations and the compiled loops use NumPy's pairwise summation,
so every comparison here is exact (``assert_array_equal``), not a tolerance.

The claim holds on every SIMD path, not only this CPU's: the Monte Carlo kernels use only
+, -, *, / and sqrt (correctly rounded in every instruction set, scalar or vector), Numba fuses
no multiply-add without ``fastmath`` and NumPy none across separate ufunc calls, and NumPy's
pairwise sum has the same blocking on every dispatch target. ``tools/test-emulated-cpu`` runs
these tests again on NumPy's baseline loops and a generic-CPU Numba build.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from _montecarlo_helpers import call_trials
from oracles.montecarlo_numpy import oracle_sums
from usblkit import _kernels, usbl
from usblkit import montecarlo as mc
from usblkit.montecarlo import trials

PAPER = usbl.UsblArray(10e3, 0.04, 1500.0)
FIELDS = [f.name for f in dataclasses.fields(mc.TrialResult)]


ORACLE_MODELS = {
    name: dataclasses.replace(mc.estimator_model(name), sums=oracle_sums(name))
    for name in mc.ESTIMATORS
}


def both(**kw) -> tuple[mc.TrialResult, mc.TrialResult]:
    """The run with the NumPy oracles and the library's run (compiled kernels)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(trials, "estimator_model", ORACLE_MODELS.__getitem__)
        a = call_trials(PAPER, **kw)
    b = call_trials(PAPER, **kw)
    return a, b


def assert_same(a: mc.TrialResult, b: mc.TrialResult) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert_array_equal(x, y, err_msg=name, strict=True)
        else:
            assert x == y, name


CASES = [
    # (estimator, m, extra): paper settings, noisy settings with failures, split points
    ("known-depth", 1, {}),
    ("known-depth", 3, {}),
    ("known-depth", 2, {"phase_noise": 0.3}),  # directions above the horizon: failures
    ("range", 1, {}),
    ("range", 2, {"timing_noise": 1e-4}),
    ("shared-offset", 1, {}),
    ("shared-offset", 2, {}),
    ("shared-offset", 4, {}),
    ("shared-offset", 3, {"phase_noise": 0.3}),  # non-convergence and invalid starts
    ("shared-offset", 2, {"max_iter": 2}),  # most samples stop unconverged
]


@pytest.mark.parametrize(("estimator", "m", "extra"), CASES)
def test_compiled_run_is_bitwise_the_numpy_oracle_run(estimator, m, extra):
    p = np.array([0.0, 10.0, 700.0, 1500.0, 2200.0, 3000.0])
    a, b = both(
        horizontal_distance=p,
        depth=800.0,
        estimator=estimator,
        n_auv=m,
        n_samples=300,
        seed=5,
        **extra,
    )
    assert_same(a, b)
    assert _kernels.loaded()
    if extra.get("phase_noise") == 0.3 or "max_iter" in extra:
        assert a.n_failed.sum() > 0  # the failure paths were exercised


@pytest.mark.parametrize("estimator", ["known-depth", "range", "shared-offset"])
def test_points_split_over_blocks_and_threads(estimator):
    # n > block: each point is cut into several blocks (rows of 1000 and a short one of 200),
    # so the pairwise sums run over rows longer than 128 elements and of odd lengths
    kw = {"block_size": 1000, "n_jobs": 2, "chunk_size": 3000}
    a, b = both(
        horizontal_distance=[300.0, 2000.0],
        depth=500.0,
        estimator=estimator,
        n_auv=2,
        n_samples=3200,
        seed=2,
        **kw,
    )
    assert_same(a, b)


def test_explicit_geometry_with_usv_offsets():
    rng = np.random.default_rng(4)
    xyz = np.concatenate([rng.uniform(-900, 900, (5, 3, 2)), rng.uniform(100, 900, (5, 3, 1))], -1)
    usv = rng.uniform(-50, 50, (5, 2))
    for estimator in ("known-depth", "range", "shared-offset"):
        a, b = both(auv_xyz=xyz, usv_xy=usv, estimator=estimator, n_samples=257, seed=9)
        assert_same(a, b)


def _block_geometry(m: int, k: int) -> dict[str, np.ndarray]:
    """Geometry arrays of k ring points as run_trials builds them (m, k) / (k,)."""
    p = np.linspace(0.0, 2500.0, k)
    xyz = mc.ring_geometry(p, 800.0, n_auv=m)  # (k, m, 3)
    q, z = xyz[..., :2], xyz[..., 2]
    S = np.sqrt((q * q).sum(-1) + z * z)
    geo = {"qx": q[..., 0], "qy": q[..., 1], "z": z, "S": S}
    geo |= {"gx": q[..., 0] / S, "gy": q[..., 1] / S}
    c = (S * S + z * z) / S**4
    geo["jxx"] = (1.0 - c * q[..., 0] ** 2) / (S * S)
    geo["jxy"] = -c * q[..., 0] * q[..., 1] / (S * S)
    geo["jyy"] = (1.0 - c * q[..., 1] ** 2) / (S * S)
    out = {key: np.ascontiguousarray(v.T) for key, v in geo.items()}
    Jxx, Jxy, Jyy = out["jxx"].sum(0), out["jxy"].sum(0), out["jyy"].sum(0)
    det = Jxx * Jyy - Jxy**2
    out |= {"ixx": Jyy / det, "ixy": -Jxy / det, "iyy": Jxx / det}
    out["tol2"] = (1e-4 * np.sqrt((Jxx + Jyy) / det) * 1e-3) ** 2
    return out


def test_error_kernels_agree_with_their_sums():
    # the pure functions returning estimates and the fused ones returning power sums
    m, k, s = 3, 4, 133
    W = np.random.default_rng(1).standard_normal((2, m, k, s))
    geo = _block_geometry(m, k)
    kw = {"sigma_a": 2e-3, "geometry": geo}
    for est in (_kernels.KNOWN_DEPTH, _kernels.RANGE):
        block = _kernels.PerAuvBlock(W, None, estimator=est, sigma_S=0.0, **kw)
        ex, ey, valid = _kernels.per_auv_errors(block)
        sums = _kernels.per_auv_sums(block)
        assert_array_equal(sums[0], valid.sum(-1))
        assert_array_equal(sums[1], np.where(valid, ex, 0.0).sum(-1))
        r = ex * ex + ey * ey
        assert_array_equal(sums[8], (r * r).sum(-1))
    shared = _kernels.SharedOffsetBlock(W, max_iter=50, **kw)
    dx, dy, ok = _kernels.shared_offset_errors(shared)
    sums = _kernels.shared_offset_sums(shared)
    assert ok.all()
    assert_array_equal(sums[0, 0], np.full(k, float(s)))
    assert_array_equal(sums[1, 0], dx.sum(-1))
    assert_array_equal(sums[4, 0], (dx * dy).sum(-1))
    # the estimates are the known-depth inverse for the per-AUV kernel
    a = W * kw["sigma_a"] + np.stack([geo["gx"], geo["gy"]])[..., None]
    f = geo["z"][..., None] / np.sqrt(1.0 - (a[0] * a[0] + a[1] * a[1]))
    kd = _kernels.PerAuvBlock(W, None, estimator=_kernels.KNOWN_DEPTH, sigma_S=0.0, **kw)
    ex, ey, _ = _kernels.per_auv_errors(kd)
    assert_array_equal(ex, a[0] * f - geo["qx"][..., None])
    assert_array_equal(ey, a[1] * f - geo["qy"][..., None])


def test_pairwise_sums_are_numpys():
    from usblkit import _compiled

    rng = np.random.default_rng(0)
    stack = np.empty((3, 64), dtype=np.int64)
    for n in [*range(1, 300), 1000, 4096, 16383, 16384, 100_001]:
        A = rng.standard_normal((3, n)) * np.exp(5.0 * rng.standard_normal((3, n)))
        out = np.empty(3)
        _compiled.pairwise_rows(A, n, out, stack, np.empty((64, 3)))
        assert_array_equal(out, A.sum(axis=-1), err_msg=str(n))


def test_bad_noise_block_is_rejected():
    geo = _block_geometry(1, 1)
    with pytest.raises(ValueError, match="noise must be"):
        _kernels.shared_offset_sums(
            _kernels.SharedOffsetBlock(np.zeros((2, 1, 1)), sigma_a=0.1, geometry=geo, max_iter=2)
        )
