r"""Kalman filtering on raw NumPy arrays: prediction, Joseph update, iterated update, PCRLB, NEES.

The textbook recursions (filterpy's notation x, P, F, Q, H, R, K [3]), as pure functions that
broadcast over leading batch axes where the algebra allows it. :mod:`usblkit.mission` runs one
filter per AUV with them; nothing here knows about USBL, AUVs or scenarios (an import-linter
contract keeps this module on NumPy alone).

Why hand-written: filterpy holds one filter per mutable object and is unmaintained; Stone Soup
carries a full tracking framework. The four equations below are shorter than either adapter.

References
----------
[1] P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér-Rao bounds for discrete-time
    nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1386-1396, 1998.
    doi:10.1109/78.668800
[2] B. M. Bell, F. W. Cathey, "The iterated Kalman filter update as a Gauss-Newton method",
    IEEE Trans. Autom. Control 38(2), 294-297, 1993. doi:10.1109/9.250476
[3] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, Estimation with Applications to Tracking and
    Navigation, Wiley, 2001, §5.4 (NEES), §6.2 (Joseph form).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["iterated_update", "kf_predict", "kf_update", "nees", "pcrlb_predict", "pcrlb_update"]

FloatArray = NDArray[np.float64]
#: ``model(x) -> (h, H, R)``: the predicted measurement, its Jacobian and noise at state x.
MeasurementModel = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray]]
#: ``converged(x_previous, x_new, R) -> bool``: stop the iterated update.
Convergence = Callable[[FloatArray, FloatArray, FloatArray], bool]


def kf_predict(
    x: ArrayLike, P: ArrayLike, F: ArrayLike, Q: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    r"""Kalman prediction, batched over leading axes.

    .. math:: \hat x^- = F \hat x, \qquad P^- = F P F^\mathsf{T} + Q

    Parameters
    ----------
    x : array_like, shape (..., n)
        State estimates.
    P : array_like, shape (..., n, n)
        Covariances.
    F : array_like, shape (n, n)
        Transition matrix.
    Q : array_like, shape (n, n)
        Process noise covariance.

    Returns
    -------
    x, P : ndarray
        Predicted states and covariances (new arrays).
    """
    F = np.asarray(F, dtype=float)
    xn = np.asarray(x, dtype=float) @ F.T
    Pn = F @ np.asarray(P, dtype=float) @ F.T + np.asarray(Q, dtype=float)
    return xn, Pn


def _joseph(
    x: FloatArray, P: FloatArray, y: FloatArray, H: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    PHt = P @ H.T
    try:
        K = np.linalg.solve(H @ PHt + R, PHt.T).T  # K = P Hᵀ (H P Hᵀ + R)⁻¹
    except np.linalg.LinAlgError:  # H P Hᵀ + R exactly singular: zero noise and zero prior
        return x, P  # uncertainty: the measurement carries no new information
    A = np.eye(P.shape[0]) - K @ H
    Pn = A @ P @ A.T + K @ R @ K.T  # Joseph form: PSD for any gain
    return x + K @ y, 0.5 * (Pn + Pn.T)


def kf_update(
    x: ArrayLike, P: ArrayLike, residual: ArrayLike, H: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    r"""Kalman measurement update in Joseph form (one measurement vector), §6.2 of [3].

    .. math::
        S = H P H^\mathsf{T} + R, \quad K = P H^\mathsf{T} S^{-1}, \quad
        \hat x^+ = \hat x + K y, \quad P^+ = (I - K H) P (I - K H)^\mathsf{T} + K R K^\mathsf{T}

    Parameters
    ----------
    x : array_like, shape (n,)
        Prior state.
    P : array_like, shape (n, n)
        Prior covariance.
    residual : array_like, shape (p,)
        Innovation y = z - h(x̂).
    H : array_like, shape (p, n)
        Measurement Jacobian at the prior.
    R : array_like, shape (p, p)
        Measurement noise covariance (may be singular if H P Hᵀ is not).

    Returns
    -------
    x, P : ndarray
        Posterior state and covariance; the prior unchanged when S is exactly singular.
    """
    x, P, y, H, R = (np.asarray(a, dtype=float) for a in (x, P, residual, H, R))
    return _joseph(x, P, y, H, R)


def iterated_update(
    x: ArrayLike,
    P: ArrayLike,
    z: ArrayLike,
    model: MeasurementModel,
    *,
    max_iter: int,
    converged: Convergence,
) -> tuple[FloatArray, FloatArray]:
    r"""Iterated EKF update: Gauss-Newton on the measurement, re-linearised at each iterate [2].

    .. math:: \hat x_{i+1} = \hat x^- + K_i\,(z - h(\hat x_i) - H_i (\hat x^- - \hat x_i)),
              \qquad \hat x_0 = \hat x^-

    with H_i, R_i = ``model`` at x̂_i and K_i the Joseph gain of :func:`kf_update` at the
    prior covariance. One iteration is the ordinary EKF update.

    Parameters
    ----------
    x : array_like, shape (n,)
        Prior state x̂⁻.
    P : array_like, shape (n, n)
        Prior covariance.
    z : array_like, shape (p,)
        Measurement.
    model : callable
        ``model(x) -> (h (p,), H (p, n), R (p, p))``.
    max_iter : int
        Iterations at most, >= 1.
    converged : callable
        ``converged(x_i, x_{i+1}, R_i) -> bool``; True stops after that iteration.

    Returns
    -------
    x, P : ndarray
        The last iterate and its covariance.
    """
    if max_iter < 1:
        raise ValueError(f"max_iter must be >= 1; got {max_iter}")
    prior = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    z = np.asarray(z, dtype=float)
    xi = prior
    Pi = P
    for _ in range(max_iter):
        h, H, R = model(xi)
        x_new, Pi = _joseph(prior, P, z - h - H @ (prior - xi), H, R)
        done = converged(xi, x_new, R)
        xi = x_new
        if done:
            break
    return xi, Pi


def pcrlb_predict(bound: ArrayLike, F: ArrayLike, Q: ArrayLike) -> FloatArray:
    r"""Prediction of the posterior CRLB (covariance form), batched over leading axes [1].

    For linear-Gaussian dynamics the information recursion J⁻ = (Q + F J⁻¹ Fᵀ)⁻¹ is, in
    covariance form, B⁻ = F B Fᵀ + Q: the Kalman prediction of :func:`kf_predict`.

    Parameters
    ----------
    bound : array_like, shape (..., n, n)
        Bound B = J⁻¹ after the previous step.
    F, Q : array_like, shape (n, n)
        Transition matrix and process noise covariance.

    Returns
    -------
    ndarray, shape (..., n, n)
    """
    F = np.asarray(F, dtype=float)
    return F @ np.asarray(bound, dtype=float) @ F.T + np.asarray(Q, dtype=float)


def pcrlb_update(bound: ArrayLike, H: ArrayLike, R: ArrayLike) -> FloatArray:
    r"""Measurement step of the posterior CRLB: J⁺ = J⁻ + Hᵀ R⁻¹ H, in covariance form [1].

    With additive Gaussian noise the information added by a measurement is Hᵀ R⁻¹ H with H the
    Jacobian at the TRUE state; in covariance form this is the Joseph update of
    :func:`kf_update` (whose state part is irrelevant here). Several measurements in one step
    are applied one after the other.

    Parameters
    ----------
    bound : array_like, shape (n, n)
        B⁻ = (J⁻)⁻¹.
    H : array_like, shape (p, n)
        Measurement Jacobian at the true state.
    R : array_like, shape (p, p)
        Measurement noise covariance.

    Returns
    -------
    ndarray, shape (n, n)
        B⁺ = (J⁺)⁻¹ (B⁻ unchanged when H B Hᵀ + R is exactly singular).
    """
    B, H, R = (np.asarray(a, dtype=float) for a in (bound, H, R))
    n, p = B.shape[0], H.shape[0]
    return _joseph(np.zeros(n), B, np.zeros(p), H, R)[1]


def nees(error: ArrayLike, P: ArrayLike) -> FloatArray:
    r"""Normalised estimation error squared ε = eᵀ P⁻¹ e over leading axes, §5.4 of [3].

    For a consistent filter ε ~ χ²(n). NaN where P is singular (condition number >= 1e12).

    Parameters
    ----------
    error : array_like, shape (..., n)
        True minus estimated state.
    P : array_like, shape (..., n, n)
        The filter's covariance.

    Returns
    -------
    ndarray, shape (...)
    """
    err = np.asarray(error, dtype=float)
    P = np.asarray(P, dtype=float)
    out = np.full(err.shape[:-1], np.nan)
    ok = np.linalg.cond(P) < 1e12
    if np.any(ok):
        sol = np.linalg.solve(P[ok], err[ok][..., None])[..., 0]
        out[ok] = np.einsum("...i,...i->...", err[ok], sol)
    return out
