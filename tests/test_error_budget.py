"""Tests of usblkit.error_budget, the ``error-budget`` command and the beyond-the-paper stage.

Oracles: the root sum of squares equals sqrt(trace J⁻¹) of the at-sea Fisher information;
hand-derived closed forms in isovelocity water (phase term (S σ/K) sqrt(2 + cot² e), heading
term σ_ψ p); the exact non-linear fix with a perturbed truth for the linearised sound-speed
term (the CLI: tests/cli/test_cli_error_budget.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import fisher, ocean, usbl
from usblkit.error_budget import SOURCES, error_budget
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04}
SEA_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)  # its nominal c is not used at sea
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
ISO = ocean.SoundSpeedProfile.isovelocity(1500.0)
MUNK = ocean.SoundSpeedProfile.munk(max_depth=3000.0, spacing=20.0)
NOISE = fisher.SeaNoise(
    phase=0.01, timing=1e-4, roll_pitch=1e-3, heading=2e-3, misalignment=1.5e-3, sound_speed=1.0
)
S = np.array([100.0, 700.0, 2500.0])
E = np.radians([10.0, 40.0, 85.0])


def test_isovelocity_closed_forms() -> None:
    b = error_budget(slant_range=S, elevation=E, profile=ISO, noise=NOISE, array=SEA_ARRAY)
    Eg, Sg = np.meshgrid(E, S, indexing="ij")
    k = SOURCES.index
    assert_allclose(
        b.sigma[k("phase noise")], Sg * 0.01 / K * np.sqrt(2 + 1 / np.tan(Eg) ** 2), rtol=1e-9
    )
    assert_allclose(b.sigma[k("heading")], 2e-3 * Sg * np.cos(Eg), rtol=1e-9)
    assert_allclose(b.sigma[k("timing noise")], 1500.0 * 0.5e-4, rtol=1e-9)
    assert_allclose(b.bias[k("refraction ignored")], 0.0, atol=1e-8)
    assert_allclose(b.percent_sigma, 100 * b.sigma / S, rtol=1e-15)


def test_total_is_the_at_sea_bound_and_bias_is_the_straight_ray_fix() -> None:
    b = error_budget(
        slant_range=S, elevation=E, profile=MUNK, noise=NOISE, array_depth=5.0, array=SEA_ARRAY
    )
    for i, e in enumerate(E):
        for j, s in enumerate(S):
            auv = [[s * math.cos(e), 0.0, 5.0 + s * math.sin(e)]]
            J = fisher.sea_per_auv_fisher_information(
                [0, 0, 5.0], auv, profile=MUNK, noise=NOISE, array=SEA_ARRAY
            )
            assert_allclose(
                b.total_sigma[i, j], math.sqrt(np.trace(np.linalg.inv(J[0]))), rtol=1e-8
            )
            m = usbl.sea_measurements([0, 0, 5.0], auv, profile=MUNK, array=SEA_ARRAY)
            fix = usbl.position_from_phases_and_time_at_sea(
                m.phase_differences, m.travel_time, antenna_xyz=[0, 0, 5.0], profile=MUNK,
                straight_rays=True, array=SEA_ARRAY,
            )  # fmt: skip
            assert_allclose(b.bias[-1, i, j], np.linalg.norm(fix - auv), rtol=1e-9)


def test_sound_speed_term_matches_the_nonlinear_fix() -> None:
    """Truth in a profile 0.1 m/s faster, processor in the nominal one: |error| / 0.1."""
    s, e = 1500.0, math.radians(35.0)
    auv = [[s * math.cos(e), 0.0, 5.0 + s * math.sin(e)]]
    dc = 0.1
    m = usbl.sea_measurements([0, 0, 5.0], auv, profile=MUNK.shifted(dc), array=SEA_ARRAY)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=[0, 0, 5.0], profile=MUNK, array=SEA_ARRAY
    )
    b = error_budget(
        slant_range=[s], elevation=[e], profile=MUNK, noise=fisher.SeaNoise(sound_speed=1.0),
        array_depth=5.0, array=SEA_ARRAY,
    )  # fmt: skip
    assert_allclose(
        np.linalg.norm(fix - auv) / dc, b.sigma[SOURCES.index("sound-speed error"), 0, 0], rtol=1e-3
    )


def test_shadow_and_below_the_profile_are_nan() -> None:
    shallow = ocean.SoundSpeedProfile(depth=[0.0, 100.0], speed=[1500.0, 1480.0])
    b = error_budget(
        slant_range=[50.0, 3000.0], elevation=np.radians([1.0, 60.0]), profile=shallow,
        noise=NOISE, array=SEA_ARRAY,
    )  # fmt: skip
    assert np.all(np.isnan(b.sigma[:, 0, 1]))  # 1 deg at 3 km: the AUV is in the shadow
    assert np.all(np.isnan(b.sigma[:, 1, 1]))  # 60 deg at 3 km: 2.6 km deep, below the table
    assert np.all(np.isfinite(b.sigma[:, :, 0]))
    with pytest.raises(ValueError, match=r"elevation must be in \(0, 1.5708\] rad"):
        error_budget(slant_range=[1.0], elevation=[0.0], profile=ISO, noise=NOISE, array=SEA_ARRAY)


def test_refraction_bias_vs_distance_and_depth() -> None:
    """Isovelocity: zero; Munk at 800 m: the numbers of docs/ocean.md; a (depth, distance) grid."""
    from usblkit.beyond import refraction_bias

    iso = refraction_bias(ISO, depth=800.0, horizontal_distance=[0.0, 1000.0, 3000.0],
                          array_depth=0.0, array=SEA_ARRAY)  # fmt: skip
    assert_allclose(iso["bias_3d_m"], 0.0, atol=1e-6)
    munk = ocean.SoundSpeedProfile.munk()
    b = refraction_bias(munk, depth=np.array([[300.0], [800.0]]),
                        horizontal_distance=[1000.0, 3000.0], array_depth=0.0,
                        array=SEA_ARRAY)  # fmt: skip
    assert np.shape(b["bias_3d_m"]) == (2, 2)
    assert_allclose(b["horizontal_bias_m"][1], [36.9, 104.6], atol=0.1)
    assert_allclose(b["vertical_bias_m"][1], [-9.0, -209.0], atol=0.1)
    assert b["bias_3d_m"][0][1] > b["bias_3d_m"][0][0]  # grows with distance at 300 m too
