"""Tests of the stages of usblkit.montecarlo, each alone: geometry, registry, kernels,
streams, statistics.

Independent references: :mod:`usblkit.fisher` for the nominal information, the inverses of
:mod:`usblkit.usbl` per sample for the kernels, ``SeedSequence.spawn`` for the streams, NumPy's
mean / ``np.cov`` / a direct fourth moment for the power sums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from oracles.montecarlo_numpy import cell_sums
from usblkit import fisher, usbl
from usblkit.montecarlo import (
    BOUND_MODELS,
    ESTIMATOR_MODELS,
    ESTIMATORS,
    TRIAL_MODELS,
    EstimatorModel,
    estimator_model,
    ring_geometry,
)
from usblkit.montecarlo.estimators import Estimates, KernelInputs, kernel_arrays
from usblkit.montecarlo.geometry import nominal_geometry
from usblkit.montecarlo.statistics import PowerSums, error_moments
from usblkit.montecarlo.streams import (
    Block,
    Draws,
    block_generator,
    block_layout,
    chunk_blocks,
    draw,
)
from usblkit.usbl import UsblArray

PAPER = UsblArray(10e3, 0.04, 1500.0)
K = 2 * math.pi * 10e3 * 0.04 / 1500.0


def test_registry_covers_the_vocabulary():
    assert tuple(ESTIMATOR_MODELS) == tuple(TRIAL_MODELS)
    assert tuple(BOUND_MODELS) == tuple(ESTIMATORS)
    for name in ESTIMATOR_MODELS:
        model = estimator_model(name)
        assert isinstance(model, EstimatorModel)
        assert model.dims == (3 if ESTIMATOR_MODELS.get(name).at_sea else 2)
        assert (name in ESTIMATORS) is not ESTIMATOR_MODELS.get(name).at_sea
    assert estimator_model("shared-offset").n_estimates(4) == 1
    assert estimator_model("known-depth").n_estimates(4) == 4


def test_nominal_geometry_information_is_fishers():
    xyz = ring_geometry([0.0, 500.0, 2500.0], 800.0, n_auv=3)
    usv = np.zeros((3, 2))
    g, width = nominal_geometry(xyz, usv)
    sigma = 0.01
    J = fisher.per_auv_fisher_information(usv, xyz, array=PAPER, phase_noise=sigma)  # (P, m, 2, 2)
    scale = sigma**2 / K**2
    assert_allclose(g.info_xx[..., 0].T, J[..., 0, 0] * scale, rtol=1e-12)
    assert_allclose(g.info_xy[..., 0].T, J[..., 0, 1] * scale, rtol=1e-12, atol=1e-30)
    assert_allclose(g.info_yy[..., 0].T, J[..., 1, 1] * scale, rtol=1e-12)
    C = fisher.crlb(fisher.fisher_information(usv, xyz, array=PAPER, phase_noise=sigma))
    assert_allclose(g.inv_xx[:, 0] * scale, C[:, 0, 0], rtol=1e-12)  # units sigma²/K²
    assert_allclose((width * sigma / K) ** 2, C[:, 0, 0] + C[:, 1, 1], rtol=1e-12)
    sub = g.points(1, 3)
    assert_array_equal(sub.depth, g.depth[:, 1:3])
    assert_array_equal(sub.inv_yy, g.inv_yy[1:3])


def _inputs(p, z, m, sigma=0.01, timing=0.0):
    xyz = ring_geometry(p, z, n_auv=m)
    g, width = nominal_geometry(xyz, np.zeros((xyz.shape[0], 2)))
    return xyz, KernelInputs(
        arrays=kernel_arrays(g, (1e-10 * width * sigma / K)[:, None]),
        sigma_a=sigma / K,
        sigma_S=1500.0 * timing / 2,
        max_iter=50,
    )


@pytest.mark.parametrize("name", ESTIMATORS)
def test_kernels_are_pure_and_match_the_usbl_inverses(name):
    rng = np.random.default_rng(4)
    xyz, inputs = _inputs(np.array([300.0, 1800.0]), 700.0, 3, timing=2e-4)
    phase = rng.standard_normal((2, 3, 2, 50))
    draws = Draws(phase=phase.copy(), range=rng.standard_normal((3, 2, 50)))
    geo_before = {k: v.copy() for k, v in inputs.arrays.items()}
    model = estimator_model(name)
    est = model.kernel(inputs, draws, 0)
    sums = model.sums(inputs, draws, 0)
    assert_array_equal(draws.phase, phase)  # the draws are not consumed
    for k, v in inputs.arrays.items():
        assert_array_equal(v, geo_before[k])
    assert est.valid is None
    assert_array_equal(sums[1], est.x.sum(-1))  # the fused sums are those of the estimates
    assert_array_equal(sums[5], (est.y * est.y).sum(-1))
    dphi = usbl.phase_differences(np.zeros((2, 2)), xyz, array=PAPER)  # (P, m, 2)
    noisy = dphi.transpose(1, 0, 2)[..., None, :] + 0.01 * np.moveaxis(phase, 0, -1)
    if name == "known-depth":
        ref = usbl.position_from_phases_and_depth(noisy, xyz[..., 2].T[..., None], array=PAPER)
        err = ref - xyz.transpose(1, 0, 2)[:, :, None, :2]
        assert_allclose(est.x, err[..., 0], rtol=1e-9, atol=1e-9)
        assert_allclose(est.y, err[..., 1], rtol=1e-9, atol=1e-9)
    elif name == "range":
        S = usbl.slant_range(np.zeros((2, 2)), xyz).T[..., None] + 0.15 * draws.range
        ref = usbl.position_from_phases_and_range(noisy, S, array=PAPER)[..., :2]
        err = ref - xyz.transpose(1, 0, 2)[:, :, None, :2]
        assert_allclose(est.x, err[..., 0], rtol=1e-9, atol=1e-9)
        assert_allclose(est.y, err[..., 1], rtol=1e-9, atol=1e-9)
    else:  # one shared offset: the residual phases at the estimate are orthogonal to H
        assert est.x.shape == (1, 2, 50)
        moved = xyz.transpose(1, 0, 2)[:, :, None, :].copy()
        moved = np.broadcast_to(moved, (3, 2, 50, 3)).copy()
        moved[..., 0] += est.x[0]
        moved[..., 1] += est.y[0]
        pred = usbl.phase_differences(np.zeros(2), moved, array=PAPER)
        eps = 1e-3
        grad = []
        for axis in (0, 1):
            shifted = moved.copy()
            shifted[..., axis] += eps
            d = (usbl.phase_differences(np.zeros(2), shifted, array=PAPER) - pred) / eps
            grad.append(((noisy - pred) * d).sum(axis=(0, -1)))
        # stationary point of the least-squares cost: gradient ~ 0 relative to its scale
        scale = (np.abs(noisy - pred) * np.abs(d)).sum(axis=(0, -1))
        assert np.all(np.abs(grad) < 1e-5 * scale)


def test_block_layout_covers_every_sample_once():
    for P, n, block in [(7, 100, 250), (3, 1000, 256), (1, 2, 1), (5, 3, 3)]:
        layout = block_layout(P, n, block)
        counts = np.zeros(P, dtype=int)
        for b in layout:
            assert b.size <= max(block, n)
            counts[b.p0 : b.p1] += b.samples
        assert_array_equal(counts, n)
        chunks = chunk_blocks(layout, 3 * layout[0].size)
        assert [j for c in chunks for j in c] == list(range(len(layout)))


def test_block_generator_is_the_spawned_child_and_draws_phase_first():
    kids = np.random.SeedSequence(42).spawn(5)
    for j in (0, 3):
        ref = np.random.Generator(np.random.PCG64(kids[j]))
        a = ref.standard_normal((2, 2, 3, 4))
        b = ref.standard_normal((2, 3, 4))
        d = draw(block_generator(42, j), 2, Block(0, 3, 4), range_noise=True)
        assert_array_equal(d.phase, a)
        assert d.range is not None
        assert_array_equal(d.range, b)
    assert draw(block_generator(1, 0), 2, Block(0, 1, 4), range_noise=False).range is None


def test_power_sums_and_moments_match_numpy():
    rng = np.random.default_rng(9)
    ex = rng.normal(0.3, 2.0, (2, 3, 400))
    ey = 0.5 * ex + rng.normal(-0.1, 1.0, (2, 3, 400))
    valid = rng.random((2, 3, 400)) > 0.1
    sums = cell_sums(Estimates(ex, ey, valid))
    assert sums.data.shape == (9, 2, 3)
    assert_array_equal(sums.count, valid.sum(-1))
    assert_allclose(sums.field("sum_x"), np.where(valid, ex, 0).sum(-1), rtol=1e-12)
    mom = error_moments(PowerSums(sums.data))
    for e in range(2):
        for k in range(3):
            v = valid[e, k]
            err = np.stack([ex[e, k][v], ey[e, k][v]], axis=-1)
            mean = err.mean(axis=0)
            assert_allclose(mom.bias[e, k], mean, rtol=1e-10)
            assert_allclose(mom.covariance[e, k], np.cov(err.T, ddof=1), rtol=1e-10)
            d2 = ((err - mean) ** 2).sum(-1)
            assert_allclose(mom.fourth_central_moment[e, k], np.mean(d2**2), rtol=1e-9)
    all_valid = cell_sums(Estimates(ex, ey, None))
    assert_array_equal(all_valid.count, 400)


def test_merge_cells_sums_each_points_cells_in_order():
    rng = np.random.default_rng(2)
    cells = [PowerSums(rng.random((9, 1, 2))), PowerSums(rng.random((9, 1, 1)))]
    merged = PowerSums.merge_cells(cells, np.array([0, 1, 1]), 2)  # (9, P, E)
    assert merged.data.shape == (9, 2, 1)
    assert_allclose(merged.data[:, 0, 0], cells[0].data[:, 0, 0])
    assert_allclose(merged.data[:, 1, 0], cells[0].data[:, 0, 1] + cells[1].data[:, 0, 0])
