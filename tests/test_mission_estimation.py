"""Tests of usblkit.mission.estimation: prediction vs Monte Carlo, update vs information form,
the filter bank against the filtering functions it composes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import filtering, mission, usbl
from usblkit.mission.estimation import FilterBank, process_noise, transition_matrix
from usblkit.mission.measurement import FixSensor


def test_ekf_prediction_matches_monte_carlo_drift():
    n_auv, T, dt, q, sb, qb, s0 = 20000, 30, 1.0, 0.1, 0.05, 0.01, 2.0
    truth = np.zeros((T, n_auv, 2))
    model = mission.DeadReckoningModel(
        time_step=dt, random_walk=q, bias=sb, bias_walk=qb, initial_sigma=s0
    )
    dr = mission.dead_reckoning(truth, model=model, rng=np.random.default_rng(7))
    x = np.zeros((n_auv, 4))
    x[:, :2] = dr.positions[0]
    P = np.diag([s0**2, s0**2, sb**2, sb**2])
    for k in range(T - 1):
        x, P = mission.ekf_predict(
            x, P, dr.increments[k], time_step=dt, random_walk=q, bias_walk=qb
        )
    err = np.concatenate([truth[-1] - x[:, :2], dr.bias[-1] - x[:, 2:]], axis=-1)
    C = np.cov(err.T)
    # each entry of a sample covariance has SE <= sqrt((P_ii P_jj + P_ij^2)/n)
    se = np.sqrt((np.outer(np.diag(P), np.diag(P)) + P**2) / n_auv)
    assert np.all(np.abs(C - P) <= 4.0 * se)


def test_ekf_update_equals_information_form():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((4, 4))
    P = A @ A.T + np.eye(4)
    x = rng.standard_normal(4)
    H = rng.standard_normal((3, 4))
    B = rng.standard_normal((3, 3))
    R = B @ B.T + 0.1 * np.eye(3)
    y = rng.standard_normal(3)
    xn, Pn = mission.ekf_update(x, P, y, H, R)
    info = np.linalg.inv(P) + H.T @ np.linalg.inv(R) @ H
    P_info = np.linalg.inv(info)
    assert_allclose(Pn, P_info, rtol=1e-10, atol=1e-12)
    # x+ = x + P+ Hᵀ R⁻¹ y  (the information-form gain)
    assert_allclose(xn, x + P_info @ H.T @ np.linalg.solve(R, y), rtol=1e-10, atol=1e-12)


ARR = usbl.UsblArray(frequency=10e3, spacing=0.04, sound_speed=1500.0)


def _bank(sensor, p0, *, s0=5.0, sb=0.01):
    model = mission.DeadReckoningModel(
        time_step=1.0, random_walk=0.05, bias=sb, bias_walk=0.001, initial_sigma=s0
    )
    return FilterBank(
        p0,
        model=model,
        sensor=sensor,
        wavenumber_spacing=ARR.wavenumber_spacing,
    )


def test_transition_and_process_noise_by_hand():
    F = transition_matrix(2.0)
    x = np.array([1.0, 2.0, 0.1, -0.3])
    assert_allclose(F @ x, [1.0 - 0.2, 2.0 + 0.6, 0.1, -0.3])  # drift b integrates as -dt b
    assert_allclose(np.diag(process_noise(2.0, 0.5, 0.1)), [0.5, 0.5, 0.02, 0.02])


def test_bank_predict_is_ekf_predict_and_pcrlb_predict():
    sensor = FixSensor(usbl.MeasurementNoise(), None, 0.0, ARR)
    bank = _bank(sensor, np.array([[0.0, 0.0], [5.0, 1.0]]))
    x0, P0, B0 = bank.x.copy(), bank.P.copy(), bank.bound.copy()
    inc = np.array([[1.0, 0.5], [-0.2, 0.3]])
    bank.predict(inc)
    x, P = mission.ekf_predict(x0, P0, inc, time_step=1.0, random_walk=0.05, bias_walk=0.001)
    assert_allclose(bank.x, x, rtol=0)
    assert_allclose(bank.P, P, rtol=0)
    F, Q = transition_matrix(1.0), process_noise(1.0, 0.05, 0.001)
    assert_allclose(bank.bound, filtering.pcrlb_predict(B0, F, Q), rtol=0)


def test_bank_update_moves_to_the_truth_and_only_that_auv():
    # a precise noise-free fix, 5 m prior error at 600 m depth: the iterated update lands on
    # the truth (one EKF step would leave the second-order error ~ |e|^2 / (2 S) ~ 2 cm)
    sensor = FixSensor(usbl.MeasurementNoise(timing=1e-6), 0.5 * 1500.0 * 1e-6, 0.0, ARR)
    truth = np.array([[130.0, -70.0, 600.0], [0.0, 40.0, 300.0]])
    bank = _bank(sensor, truth[:, :2] + np.array([[3.0, -4.0], [1.0, 1.0]]))
    other = (bank.x[1].copy(), bank.P[1].copy(), bank.bound[1].copy())
    pose = np.array([20.0, 15.0, 0.7])
    fix = sensor.measure(pose, truth[0], 1e-9, np.random.default_rng(0))
    S = float(np.linalg.norm(truth[0] - np.append(pose[:2], 0.0)))
    _, H_true, R_true = sensor.model(np.append(truth[0, :2], [0.0, 0.0]), fix)
    bank.update(0, fix, slant_range=S, true_information=(H_true, R_true))
    assert_allclose(bank.x[0, :2], truth[0, :2], atol=1e-5)
    assert np.trace(bank.P[0, :2, :2]) < 1e-6
    assert_allclose(
        bank.bound[0],
        filtering.pcrlb_update(np.diag([25.0, 25.0, 1e-4, 1e-4]), H_true, R_true),
        rtol=1e-12,
    )
    for a, b in zip(other, (bank.x[1], bank.P[1], bank.bound[1]), strict=True):
        assert_allclose(a, b, rtol=0)
    assert_allclose(
        bank.predicted_range(1, pose[:2], 300.0),
        math.sqrt((bank.x[1, 0] - 20.0) ** 2 + (bank.x[1, 1] - 15.0) ** 2 + 300.0**2),
    )


def test_ekf_predict_validates_the_time_step():
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="time_step must be in"):
            mission.ekf_predict(np.zeros(4), np.eye(4), np.zeros(2), time_step=bad,
                                random_walk=0.1, bias_walk=0.01)  # fmt: skip
