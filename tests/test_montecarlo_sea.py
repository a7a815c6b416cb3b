"""Tests of usblkit.montecarlo.sea: Monte Carlo of the at-sea fix against its bound.

The ray-traced fix is efficient to first order, so MC/bound = 1 within 4 standard errors at
small noise; the straight-ray fix's bias is the deterministic refraction bias (computed
independently from the noise-free measurements); the draws are defined by seed and block size.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import ocean, usbl
from usblkit.beyond import refraction_bias
from usblkit.fisher import SeaNoise
from usblkit.montecarlo import run_sea_trials
from usblkit.usbl import UsblArray

MUNK = ocean.SoundSpeedProfile.munk(max_depth=2000.0, spacing=25.0)
ARRAY = {"frequency": 10e3, "spacing": 0.04}
SEA_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)  # its nominal c is not used at sea
AUV = np.array([[[0.0, 0.0, 800.0]], [[1000.0, 300.0, 800.0]], [[2500.0, -500.0, 800.0]]])
NOISE = SeaNoise(phase=2e-3, timing=2e-5, roll_pitch=1e-3, heading=2e-3, misalignment=1e-3,
                 sound_speed=0.5)  # fmt: skip
INST = usbl.Installation(lever_arm=(1.0, 0.5, -3.0))


def test_ray_traced_fix_meets_the_bound_with_every_nuisance() -> None:
    r = run_sea_trials(AUV, antenna_xyz=[0.0, 0.0, -1.0], profile=MUNK, noise=NOISE,
                       installation=INST, heading=0.3, n_samples=2000, seed=1, **ARRAY)  # fmt: skip
    assert np.all(np.abs(r.ratio - 1.0) < 4 * r.ratio_std_error), (r.ratio, r.ratio_std_error)
    assert np.all(r.n_failed == 0)
    assert np.all(np.linalg.norm(r.bias, axis=-1) < 4 * np.sqrt(r.bound[:, None] / 2000))


def test_straight_ray_fix_is_biased_by_refraction() -> None:
    small = SeaNoise(phase=1e-4, timing=1e-6)
    r = run_sea_trials(AUV[1:], antenna_xyz=[0.0, 0.0, 0.0], profile=MUNK, noise=small,
                       processor="straight", n_samples=200, seed=2, **ARRAY)  # fmt: skip
    p = np.hypot(AUV[1:, 0, 0], AUV[1:, 0, 1])
    ref = refraction_bias(
        MUNK, depth=800.0, horizontal_distance=p, array_depth=0.0, array=SEA_ARRAY
    )
    assert_allclose(np.linalg.norm(r.bias[:, 0], axis=-1), ref["bias_3d_m"], rtol=2e-3)
    assert np.all(r.mean_square_error > 100 * r.bound)


def test_seed_and_block_size_define_the_draws() -> None:
    kw = {"antenna_xyz": [0.0, 0.0, -1.0], "profile": MUNK, "noise": NOISE, "installation": INST,
          **ARRAY}  # fmt: skip
    a = run_sea_trials(AUV[:1], n_samples=50, seed=3, block_size=16, **kw)
    b = run_sea_trials(AUV[:1], n_samples=50, seed=3, block_size=16, **kw)
    c = run_sea_trials(AUV[:1], n_samples=50, seed=4, block_size=16, **kw)
    assert_allclose(a.covariance, b.covariance, rtol=0)
    assert not np.allclose(a.covariance, c.covariance)
    with pytest.raises(ValueError, match="noise.phase and noise.timing must be > 0"):
        run_sea_trials(
            AUV, noise=SeaNoise(phase=0.01), antenna_xyz=[0, 0, 0], profile=MUNK, **ARRAY
        )
    with pytest.raises(ValueError, match="processor must be one of"):
        run_sea_trials(AUV, processor="bent", **kw)  # type: ignore[arg-type]
