"""Tests of usblkit.mission.estimation: prediction vs Monte Carlo, update vs information form,
the filter bank against the filtering functions it composes."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from usblkit import mission


def test_ekf_prediction_matches_monte_carlo_drift():
    n_auv, T, dt, q, sb, qb, s0 = 20000, 30, 1.0, 0.1, 0.05, 0.01, 2.0
    truth = np.zeros((T, n_auv, 2))
    dr = mission.dead_reckoning(
        truth,
        time_step=dt,
        random_walk=q,
        bias=sb,
        bias_walk=qb,
        initial_sigma=s0,
        rng=np.random.default_rng(7),
    )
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
