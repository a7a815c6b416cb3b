"""Tests of usblkit.filtering, each against an independent form of the same equation.

- kf_predict: F x and F P Fᵀ + Q written out by hand, batched = one at a time;
- kf_update: the information form (P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹, x⁺ = x + P⁺ Hᵀ R⁻¹ y); the
  singular fall-back;
- iterated_update: one iteration = kf_update; on a nonlinear (range) measurement the fixed
  point is the MAP estimate found by scipy.optimize.least_squares;
- pcrlb_predict/pcrlb_update: the information recursion J⁺ = (Q + F J⁻¹ Fᵀ)⁻¹ + Hᵀ R⁻¹ H;
- nees: eᵀ P⁻¹ e by hand, NaN for a singular P, χ² mean by Monte Carlo.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import least_squares

from usblkit import filtering


def _spd(rng, n):
    A = rng.standard_normal((n, n))
    return A @ A.T + np.eye(n)


def test_kf_predict_by_hand_and_batched():
    rng = np.random.default_rng(1)
    F, Q = rng.standard_normal((3, 3)), _spd(rng, 3)
    x = rng.standard_normal((5, 3))
    P = np.stack([_spd(rng, 3) for _ in range(5)])
    xn, Pn = filtering.kf_predict(x, P, F, Q)
    for i in range(5):
        expect_x = [sum(F[r, c] * x[i, c] for c in range(3)) for r in range(3)]
        assert_allclose(xn[i], expect_x, rtol=1e-13)
        assert_allclose(Pn[i], F @ P[i] @ F.T + Q, rtol=1e-13)


def test_kf_update_equals_information_form():
    rng = np.random.default_rng(5)
    P, R = _spd(rng, 4), _spd(rng, 3) * 0.1
    x, y, H = rng.standard_normal(4), rng.standard_normal(3), rng.standard_normal((3, 4))
    xn, Pn = filtering.kf_update(x, P, y, H, R)
    P_info = np.linalg.inv(np.linalg.inv(P) + H.T @ np.linalg.inv(R) @ H)
    assert_allclose(Pn, P_info, rtol=1e-10, atol=1e-12)
    assert_allclose(xn, x + P_info @ H.T @ np.linalg.solve(R, y), rtol=1e-10, atol=1e-12)
    assert_allclose(Pn, Pn.T, rtol=0, atol=0)  # symmetrised


def test_kf_update_singular_innovation_keeps_the_prior():
    x, P = np.array([1.0, 2.0]), np.diag([0.0, 0.0])
    xn, Pn = filtering.kf_update(x, P, [0.5], [[1.0, 0.0]], [[0.0]])
    assert_allclose(xn, x)
    assert_allclose(Pn, P)


def test_iterated_update_one_iteration_is_the_kalman_update():
    rng = np.random.default_rng(2)
    P, R = _spd(rng, 2), 0.5 * np.eye(2)
    x, z, H = rng.standard_normal(2), rng.standard_normal(2), rng.standard_normal((2, 2))
    xi, Pi = filtering.iterated_update(
        x, P, z, lambda s: (H @ s, H, R), max_iter=1, converged=lambda a, b, r: False
    )
    xk, Pk = filtering.kf_update(x, P, z - H @ x, H, R)
    assert_allclose(xi, xk, rtol=1e-14)
    assert_allclose(Pi, Pk, rtol=1e-14)


def test_iterated_update_reaches_the_map_estimate():
    # range and bearing-free nonlinear measurement z = |x - a_j| from two beacons
    beacons = np.array([[0.0, 0.0], [10.0, 0.0]])
    truth = np.array([4.0, 6.0])
    z = np.hypot(*(truth - beacons).T) + np.array([0.05, -0.03])
    prior, P = np.array([6.5, 3.5]), np.diag([4.0, 4.0])
    R = np.diag([0.01, 0.01])

    def model(x):
        d = x - beacons
        r = np.hypot(*d.T)
        return r, d / r[:, None], R

    x_iekf, _ = filtering.iterated_update(
        prior, P, z, model, max_iter=50, converged=lambda a, b, r: np.hypot(*(b - a)) < 1e-12
    )

    def residuals(x):  # the MAP objective: whitened prior and measurement residuals
        return np.concatenate([(x - prior) / 2.0, (np.hypot(*(x - beacons).T) - z) / 0.1])

    x_map = least_squares(residuals, prior, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    assert_allclose(x_iekf, x_map, atol=1e-8)
    # one EKF step is measurably off the MAP estimate (so the test can fail)
    x_ekf, _ = filtering.iterated_update(
        prior, P, z, model, max_iter=1, converged=lambda a, b, r: True
    )
    assert np.hypot(*(x_ekf - x_map)) > 1e-3


def test_iterated_update_validates_max_iter():
    with pytest.raises(ValueError, match="max_iter"):
        filtering.iterated_update(
            [0.0], [[1.0]], [0.0], lambda x: (x, np.eye(1), np.eye(1)), max_iter=0,
            converged=lambda a, b, r: True,
        )  # fmt: skip


def test_pcrlb_equals_the_information_recursion():
    rng = np.random.default_rng(8)
    F, Q = np.eye(3) + 0.1 * rng.standard_normal((3, 3)), 0.2 * _spd(rng, 3)
    J = np.linalg.inv(_spd(rng, 3))
    B = np.linalg.inv(J)
    for _ in range(5):
        H, R = rng.standard_normal((2, 3)), _spd(rng, 2)
        J = np.linalg.inv(Q + F @ np.linalg.inv(J) @ F.T) + H.T @ np.linalg.inv(R) @ H
        B = filtering.pcrlb_update(filtering.pcrlb_predict(B, F, Q), H, R)
        assert_allclose(B, np.linalg.inv(J), rtol=1e-9, atol=1e-12)


def test_nees_by_hand_singular_and_chi2_mean():
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    e = np.array([0.3, -0.7])
    assert_allclose(filtering.nees(e, P), e @ np.linalg.inv(P) @ e, rtol=1e-13)
    assert math.isnan(float(filtering.nees(e, np.zeros((2, 2)))))
    rng = np.random.default_rng(4)
    n = 40000
    L = np.linalg.cholesky(P)
    eps = filtering.nees(rng.standard_normal((n, 2)) @ L.T, np.broadcast_to(P, (n, 2, 2)))
    assert abs(eps.mean() - 2.0) < 4.0 * 2.0 / math.sqrt(n)  # chi2(2): mean 2, sd 2
