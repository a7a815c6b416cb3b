"""Tests of usblkit.mission.measurement.

- usbl_measurement_model: central finite differences for H and every nuisance term of R, the
  noise-free phases of usblkit.usbl.simulate_measurements, batched = one at a time;
- link_geometry: the link budget of usblkit.acoustics at the slant range;
- FixSensor: noise-free fixes equal the model; its noise matches R by Monte Carlo.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import acoustics, mission, usbl
from usblkit.mission.measurement import Fix, FixSensor, link_geometry
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0}
ARR = usbl.UsblArray(**ARRAY)


MODEL_POINT = {
    "auv": np.array([130.0, -70.0]),
    "usv": np.array([20.0, 15.0]),
    "psi": 0.7,
    "z": 600.0,
}


def _h(auv, usv, psi, z, with_range):
    h, _, _ = mission.usbl_measurement_model(
        auv,
        usv_xy=usv,
        heading=psi,
        depth=z,
        array=ARR,
        phase_noise=0.0,
        range_noise=1.0 if with_range else None,
    )
    return h


@pytest.mark.parametrize("with_range", [False, True])
def test_measurement_model_against_finite_differences(with_range):
    a, g, psi, z = MODEL_POINT["auv"], MODEL_POINT["usv"], MODEL_POINT["psi"], MODEL_POINT["z"]
    sig, sg, spsi, sz, sS = 0.01, 0.7, 0.02, 0.4, 0.3
    h, H, R = mission.usbl_measurement_model(
        a,
        usv_xy=g,
        heading=psi,
        depth=z,
        array=ARR,
        phase_noise=sig,
        range_noise=sS if with_range else None,
        noise=usbl.MeasurementNoise(gps=sg, heading=spsi, depth=sz),
    )
    eps = 1e-4

    def fd(fun):
        cols = []
        for i in range(2):
            e = np.zeros(2)
            e[i] = eps
            cols.append((fun(e) - fun(-e)) / (2 * eps))
        return np.stack(cols, axis=-1)

    H_fd = fd(lambda e: _h(a + e, g, psi, z, with_range))
    G_fd = fd(lambda e: _h(a, g + e, psi, z, with_range))
    gpsi = (_h(a, g, psi + eps, z, with_range) - _h(a, g, psi - eps, z, with_range)) / (2 * eps)
    gz = (_h(a, g, psi, z + eps, with_range) - _h(a, g, psi, z - eps, with_range)) / (2 * eps)
    assert_allclose(H, H_fd, rtol=1e-6, atol=1e-12)
    diag = [sig**2, sig**2] + ([sS**2] if with_range else [])
    R_expect = (
        np.diag(diag)
        + sg**2 * G_fd @ G_fd.T
        + spsi**2 * np.outer(gpsi, gpsi)
        + sz**2 * np.outer(gz, gz)
    )
    assert_allclose(R, R_expect, rtol=1e-6, atol=1e-14)
    # h equals the noise-free array-frame phases (and range) of usbl.simulate_measurements
    meas = usbl.simulate_measurements(
        g,
        np.array([[a[0], a[1], z]]),
        noise=usbl.MeasurementNoise(),
        rng=np.random.default_rng(0),
        heading=psi,
        array=UsblArray(**ARRAY),
    )
    expect = meas.phase_differences[0]
    if with_range:
        expect = np.append(expect, meas.slant_range[0])
    assert_allclose(h, expect, rtol=1e-12)


def test_measurement_model_batched_equals_loop():
    rng = np.random.default_rng(3)
    auv = rng.uniform(-300, 300, (5, 2))
    usv = rng.uniform(-50, 50, (5, 2))
    psi = rng.uniform(-3, 3, 5)
    z = rng.uniform(100, 900, 5)
    kw = {
        "phase_noise": 0.01,
        "range_noise": 0.2,
        "noise": usbl.MeasurementNoise(gps=0.5, heading=0.01, depth=0.3),
        "array": ARR,
    }
    hb, Hb, Rb = mission.usbl_measurement_model(auv, usv_xy=usv, heading=psi, depth=z, **kw)
    for i in range(5):
        h, H, R = mission.usbl_measurement_model(
            auv[i], usv_xy=usv[i], heading=psi[i], depth=z[i], **kw
        )
        assert_allclose(hb[i], h, rtol=1e-13)
        assert_allclose(Hb[i], H, rtol=1e-13)
        assert_allclose(Rb[i], R, rtol=1e-13)


LINK = acoustics.LinkBudget(
    source_level=185.0,
    target_strength=10.0,
    n_transducers=4,
    detection_threshold=10.0,
    frequency=10e3,
    wind_speed=5.0,
    shipping=0.5,
)


@pytest.mark.parametrize("sigma_model", ["constant", "snr"])
def test_link_geometry_is_the_link_budget_at_the_slant_range(sigma_model):
    rng = np.random.default_rng(2)
    pos = np.concatenate([rng.uniform(-400, 400, (6, 3, 2)), rng.uniform(50, 900, (6, 3, 1))], -1)
    usv = np.column_stack([rng.uniform(-50, 50, (6, 2)), rng.uniform(-3, 3, 6)])
    noise = usbl.MeasurementNoise(phase=0.02, gps=0.5, heading=0.01, depth=0.3)
    g = link_geometry(
        pos, usv, link=LINK, noise=noise, fix=mission.FixModel(sigma_model, 50),
        range_noise=0.4, array=ARR,
    )  # fmt: skip
    S = np.sqrt(np.sum((pos[..., :2] - usv[:, None, :2]) ** 2, axis=-1) + pos[..., 2] ** 2)
    assert_allclose(g.slant_range, S, rtol=1e-14)
    assert_allclose(g.echo_margin, acoustics.echo_margin(S, link=LINK), rtol=1e-14)
    expect = (
        acoustics.phase_noise_from_snr(g.echo_margin + 10.0, n_samples=50)
        if sigma_model == "snr"
        else np.full(S.shape, 0.02)
    )
    assert_allclose(g.sigma, expect, rtol=1e-14)
    n, k, sigma = 4, 2, 0.013
    _, H, R = mission.usbl_measurement_model(
        pos[n, k, :2], usv_xy=usv[n, :2], heading=usv[n, 2], depth=pos[n, k, 2],
        array=ARR, phase_noise=sigma, range_noise=0.4, noise=noise,
    )  # fmt: skip
    H4, R4 = g.fix_information(n, k, sigma)
    assert_allclose(H4[:, :2], H, rtol=1e-12)
    assert_allclose(H4[:, 2:], 0.0)
    assert_allclose(R4, R, rtol=1e-12, atol=1e-18)


def test_noise_free_fix_equals_the_model_at_the_truth():
    quiet = FixSensor(usbl.MeasurementNoise(), 0.15, 0.0, ARR)
    auv = np.array([130.0, -70.0, 600.0])
    pose = np.array([20.0, 15.0, 0.7])
    fix = quiet.measure(pose, auv, 0.0, np.random.default_rng(0))
    assert isinstance(fix, Fix)
    assert_allclose(fix.usv_xy, pose[:2])
    assert (fix.heading, fix.depth) == (0.7, 600.0)
    h, H, R = quiet.model(np.array([130.0, -70.0, 0.3, -0.2]), fix)
    assert_allclose(fix.z, h, rtol=1e-12)
    assert H.shape == (3, 4)
    assert_allclose(H[:, 2:], 0.0)


def test_fix_noise_matches_the_model_covariance():
    # Monte Carlo of the innovation with every noise on (small: first order holds) vs R
    noise = usbl.MeasurementNoise(phase=0.01, gps=0.3, heading=0.005, depth=0.3, timing=1e-4)
    sensor = FixSensor(noise, 0.5 * 1500.0 * 1e-4, 0.0, ARR)
    auv, pose = np.array([130.0, -70.0, 600.0]), np.array([20.0, 15.0, 0.7])
    rng = np.random.default_rng(11)
    n = 3000
    # the innovation: each fix against the model at the truth with the fix's own reported GPS
    # position, heading and depth (the nuisance inputs whose errors R accounts for)
    x_true = np.append(auv[:2], [0.0, 0.0])
    fixes = [sensor.measure(pose, auv, 0.01, rng) for _ in range(n)]
    innov = np.array([f.z - sensor.model(x_true, f)[0] for f in fixes])
    _, _, R = sensor.model(x_true, Fix(np.zeros(3), pose[:2], 0.7, 600.0, 0.01))
    C = np.cov(innov.T)
    se = np.sqrt((np.outer(np.diag(R), np.diag(R)) + R**2) / n)
    assert np.all(np.abs(C - R) <= 5.0 * se), (C, R)
    assert np.all(np.abs(innov.mean(axis=0)) <= 5.0 * np.sqrt(np.diag(R) / n))
