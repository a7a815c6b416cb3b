"""Tests of the mission at sea (usblkit.mission.sea): the sensor's model reduces to the paper's
FixSensor model in the paper's water and array, its Jacobian is the finite difference of its
value, noise-free fixes are the at-sea measurement, and a short mission in the Munk profile
shows the cost of a straight-ray EKF (NEES and RMS) against the ray-traced one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import ocean, usbl
from usblkit.mission import simulate_scenario
from usblkit.mission.config import SeaConditions
from usblkit.mission.measurement import Fix, FixSensor
from usblkit.mission.sea import SeaFix, SeaFixSensor
from usblkit.scenario import load_scenario
from usblkit.usbl import UsblArray

NOISE = usbl.MeasurementNoise(phase=0.01, timing=1e-4, depth=0.5, gps=0.3, heading=0.002)
ISO = ocean.SoundSpeedProfile.isovelocity(1500.0)
MUNK = ocean.SoundSpeedProfile.munk(max_depth=2000.0, spacing=20.0)
ARR = usbl.UsblArray(frequency=10e3, spacing=0.04, sound_speed=1500.0)


def test_sea_sensor_model_is_the_papers_in_the_papers_water() -> None:
    sea = SeaFixSensor(NOISE, True, 0.0, ARR, SeaConditions(profile=ISO))
    paper = FixSensor(NOISE, 0.5 * 1500.0 * 1e-4, 0.0, ARR)
    fix = Fix(z=np.zeros(3), usv_xy=np.array([3.0, -2.0]), heading=0.6, depth=800.0, sigma=0.01)
    x = np.array([250.0, 120.0, 0.0, 0.0])
    for a, b in zip(sea.model(x, fix), paper.model(x, fix), strict=True):
        assert_allclose(a, b, rtol=1e-10, atol=1e-14)


def test_sea_sensor_jacobian_and_noise_free_fix() -> None:
    cond = SeaConditions(profile=MUNK, installation=usbl.Installation(lever_arm=(1.0, 0.5, -3.0),
                         misalignment=(0.01, 0.0, -0.02)))  # fmt: skip
    sensor = SeaFixSensor(dataclasses.replace(NOISE, roll_pitch=1e-3), True, 0.0, ARR, cond)
    fix = SeaFix(z=np.zeros(3), usv_xy=np.array([0.0, 0.0]), heading=0.3, depth=800.0,
                 sigma=0.01, roll=0.02, pitch=-0.01)  # fmt: skip
    x = np.array([900.0, -400.0, 0.0, 0.0])
    h, H, R = sensor.model(x, fix)
    for j in range(2):
        e = np.zeros(4)
        e[j] = 1e-3
        fd = (sensor.model(x + e, fix)[0] - sensor.model(x - e, fix)[0]) / 2e-3
        assert_allclose(H[:, j], fd, rtol=1e-6)
    assert np.all(np.linalg.eigvalsh(R) > 0)
    quiet = SeaFixSensor(usbl.MeasurementNoise(phase=0.0), True, 0.0, ARR, cond)
    fx = quiet.measure(np.array([0.0, 0.0, 0.3]), np.array([900.0, -400.0, 800.0]), 0.0,
                       np.random.default_rng(0))  # fmt: skip
    # no vessel motion here: the true attitude is level (the reported one carries AHRS noise)
    truth = usbl.sea_measurements([0.0, 0.0, 0.0], [[900.0, -400.0, 800.0]],
                                  attitude=usbl.Attitude(heading=0.3),
                                  profile=MUNK, array=UsblArray(10e3, 0.04, 1500.0),
                                  installation=cond.installation)  # fmt: skip
    assert_allclose(fx.z[:2], truth.phase_differences[0], rtol=1e-14)
    assert_allclose(fx.z[2], quiet.range_speed * truth.travel_time[0], rtol=1e-14)
    assert abs(fx.roll) < 5e-3  # AHRS noise only (1 mrad)


def _sea_scenario(model: str, profile: str = "munk", duration: float = 240.0):  # type: ignore[no-untyped-def]
    return load_scenario("paper").with_overrides(
        {
            "environment.sound_speed_profile": profile,
            "usbl.lever_arm_up_m": -3.0,
            "usbl.timing_noise_s": 1e-4,
            "usbl.heading_noise_deg": 0.1,
            "usv.roll_amplitude_deg": 3.0,
            "usv.pitch_amplitude_deg": 2.0,
            "usv.roll_pitch_noise_deg": 0.05,
            "mission.duration_s": duration,
            "mission.ekf_ray_model": model,
        }
    )


def _nees_and_rms(duration: float) -> dict[str, tuple[float, float]]:
    res = {
        m: simulate_scenario(_sea_scenario(m, duration=duration))
        for m in ("ray-traced", "straight")
    }
    assert res["straight"].parameters["ekf_ray_model"] == "straight"
    stats = {}
    for m, r in res.items():
        half = r.times.size // 2
        err = np.linalg.norm(r.position_error[half:], axis=-1)
        stats[m] = (float(np.nanmean(r.nees()[half:])), float(np.sqrt(np.mean(err**2))))
    return stats


def test_straight_ray_ekf_pays_for_ignoring_refraction() -> None:
    """Fast tier: one minute of the Munk mission (USV near the AUVs, 800 m down)."""
    stats = _nees_and_rms(60.0)
    (nees_ray, rms_ray), (nees_str, rms_str) = stats["ray-traced"], stats["straight"]
    assert nees_str > 100 * nees_ray
    assert rms_str > 10 * rms_ray


@pytest.mark.slow
def test_ray_traced_ekf_is_consistent_and_straight_is_not() -> None:
    stats = _nees_and_rms(240.0)
    (nees_ray, rms_ray), (nees_str, rms_str) = stats["ray-traced"], stats["straight"]
    assert nees_ray < 4.0  # 2 dof: consistent (mean 2 expected; a 2-minute average)
    assert nees_str > 1000.0
    assert rms_str > 10 * rms_ray


def test_ray_model_is_irrelevant_in_isovelocity_water() -> None:
    a = simulate_scenario(_sea_scenario("ray-traced", "isovelocity-1500"), duration=60.0)
    b = simulate_scenario(_sea_scenario("straight", "isovelocity-1500"), duration=60.0)
    assert_allclose(a.estimate, b.estimate, rtol=0, atol=0)


def test_sea_conditions_validation() -> None:
    with pytest.raises(ValueError, match="ray_model must be one of"):
        SeaConditions(profile=ISO, ray_model="bent")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="roll_amplitude must be in"):
        SeaConditions(profile=ISO, roll_amplitude=-1.0)
