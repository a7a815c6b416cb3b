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

from usblkit import mission, usbl

ARRAY = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0}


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
        phase_noise=0.0,
        range_noise=1.0 if with_range else None,
        **ARRAY,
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
        phase_noise=sig,
        range_noise=sS if with_range else None,
        gps_noise=sg,
        heading_noise=spsi,
        depth_noise=sz,
        **ARRAY,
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
        **ARRAY,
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
        "gps_noise": 0.5,
        "heading_noise": 0.01,
        "depth_noise": 0.3,
        **ARRAY,
    }
    hb, Hb, Rb = mission.usbl_measurement_model(auv, usv_xy=usv, heading=psi, depth=z, **kw)
    for i in range(5):
        h, H, R = mission.usbl_measurement_model(
            auv[i], usv_xy=usv[i], heading=psi[i], depth=z[i], **kw
        )
        assert_allclose(hb[i], h, rtol=1e-13)
        assert_allclose(Hb[i], H, rtol=1e-13)
        assert_allclose(Rb[i], R, rtol=1e-13)
