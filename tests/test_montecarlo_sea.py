"""Tests of the at-sea models of the Monte Carlo driver (usblkit.montecarlo.sea).

The ray-traced fix is efficient to first order, so MC/bound = 1 within 4 standard errors at
small noise; the straight-ray fix's bias is the deterministic refraction bias (computed
independently from the noise-free measurements); the draws are defined by seed and block size;
with zero attitude, no installation error and isovelocity water the at-sea model is the
paper's (the ``"range"`` estimator on the same draws).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import ocean, usbl
from usblkit.beyond import refraction_bias
from usblkit.montecarlo import SeaSetup, TrialDesign, TrialGeometry, run_trials
from usblkit.usbl import MeasurementNoise

MUNK = ocean.SoundSpeedProfile.munk(max_depth=2000.0, spacing=25.0)
ARRAY = usbl.UsblArray(10e3, 0.04, 1500.0)
AUV = np.array([[[0.0, 0.0, 800.0]], [[1000.0, 300.0, 800.0]], [[2500.0, -500.0, 800.0]]])
NOISE = MeasurementNoise(phase=2e-3, timing=2e-5, roll_pitch=1e-3, heading=2e-3, misalignment=1e-3,
                 sound_speed=0.5)  # fmt: skip
INST = usbl.Installation(lever_arm=(1.0, 0.5, -3.0))


def test_ray_traced_fix_meets_the_bound_with_every_nuisance() -> None:
    sea = SeaSetup(
        profile=MUNK, attitude=usbl.Attitude(heading=0.3), installation=INST, antenna_depth=-1.0
    )
    r = run_trials(TrialGeometry.of(AUV), array=ARRAY, noise=NOISE, estimator="sea-ray-traced",
                   sea=sea, design=TrialDesign(n_samples=2000, seed=1))  # fmt: skip
    assert r.dims == 3
    assert np.all(np.abs(r.ratio - 1.0) < 4 * r.ratio_std_error), (r.ratio, r.ratio_std_error)
    assert np.all(r.n_failed == 0)
    assert np.all(np.linalg.norm(r.bias, axis=-1) < 4 * np.sqrt(r.bound[:, None] / 2000))


def test_straight_ray_fix_is_biased_by_refraction() -> None:
    small = MeasurementNoise(phase=1e-4, timing=1e-6)
    design = TrialDesign(n_samples=200, seed=2)
    r = run_trials(TrialGeometry.of(AUV[1:]), array=ARRAY, noise=small, estimator="sea-straight",
                   sea=SeaSetup(profile=MUNK), design=design)  # fmt: skip
    p = np.hypot(AUV[1:, 0, 0], AUV[1:, 0, 1])
    ref = refraction_bias(MUNK, depth=800.0, horizontal_distance=p, array_depth=0.0, array=ARRAY)
    assert_allclose(np.linalg.norm(r.bias[:, 0], axis=-1), ref["bias_3d_m"], rtol=2e-3)
    assert np.all(r.mean_square_error > 100 * r.bound)


@pytest.mark.parametrize("model", ["sea-straight", "sea-ray-traced"])
def test_paper_model_is_the_sea_model_level_in_isovelocity_water(model: str) -> None:
    # zero attitude, no installation error, isovelocity water at the array's sound speed
    # (the default SeaSetup), paper noise: the horizontal errors are those of the paper's
    # "range" estimator on the same phase and range draws, and the bound is its bound
    geo = TrialGeometry.ring([0.0, 700.0, 2000.0], 800.0, n_auv=2)
    noise = usbl.MeasurementNoise(phase=0.01, timing=1e-4)
    design = TrialDesign(n_samples=300, seed=5, block_size=500)
    paper = run_trials(geo, array=ARRAY, noise=noise, estimator="range", design=design)
    sea = run_trials(geo, array=ARRAY, noise=noise, estimator=model, design=design)
    tol = 1e-12 if model == "sea-straight" else 1e-9  # eigenrays are solved iteratively
    scale = np.sqrt(paper.bound)[:, None, None]  # errors in bound widths
    assert_allclose(sea.bias[..., :2] / scale, paper.bias / scale, rtol=0, atol=tol)
    var = scale[..., None] ** 2
    assert_allclose(sea.covariance[..., :2, :2] / var, paper.covariance / var, rtol=0, atol=tol)
    bound = sea.bound_covariance[..., :2, :2]
    assert_allclose(bound / var, paper.bound_covariance / var, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(sea.n_valid, paper.n_valid)


def test_seed_and_block_size_define_the_draws() -> None:
    geo = TrialGeometry.of(AUV[:1])
    sea = SeaSetup(profile=MUNK, installation=INST, antenna_depth=-1.0)
    kw = {"array": ARRAY, "noise": NOISE, "estimator": "sea-ray-traced", "sea": sea}
    a = run_trials(geo, design=TrialDesign(n_samples=50, seed=3, block_size=16), **kw)
    b = run_trials(geo, design=TrialDesign(n_samples=50, seed=3, block_size=16), **kw)
    c = run_trials(geo, design=TrialDesign(n_samples=50, seed=4, block_size=16), **kw)
    assert_allclose(a.covariance, b.covariance, rtol=0)
    assert not np.allclose(a.covariance, c.covariance)
    with pytest.raises(ValueError, match="noise.phase and noise.timing must be > 0"):
        run_trials(geo, array=ARRAY, noise=MeasurementNoise(phase=0.01), estimator="sea-straight")
    bad = SeaSetup(attitude=usbl.Attitude(heading=[0.0, 0.1]))
    with pytest.raises(ValueError, match=r"sea.attitude.heading must be a scalar.*shape \(2,\)"):
        run_trials(geo, array=ARRAY, noise=NOISE, estimator="sea-straight", sea=bad)
    with pytest.raises(ValueError, match="estimator must be one of"):
        run_trials(geo, array=ARRAY, noise=NOISE, estimator="sea-bent")  # type: ignore[arg-type]
