r"""Linear-Gaussian filtering and Rauch-Tung-Striebel smoothing of a track.

Survey crews post-process USBL tracks: a forward Kalman filter gives the estimate at each fix
from the fixes so far; the Rauch-Tung-Striebel (RTS) smoother [1] runs backwards over the
filter's output and gives the estimate from *all* fixes, the minimum-variance estimate of the
state sequence (the solution of the batch least-squares problem below).

Model, for steps :math:`k = 0, \dots, T-1`:

.. math::
    x_0 \sim \mathcal N(m_0, P_0), \quad
    x_{k+1} = F_k x_k + u_k + w_k,\ w_k \sim \mathcal N(0, Q_k), \quad
    z_k = H_k x_k + v_k,\ v_k \sim \mathcal N(0, R_k)\ \text{(where a fix exists)}.

Forward filter (Joseph-form update, [2] §5.2.3, §6.2):

.. math::
    \hat x_{k}^- = F_{k-1} \hat x_{k-1} + u_{k-1}, \quad P_k^- = F_{k-1} P_{k-1} F_{k-1}^\mathsf{T}
    + Q_{k-1}, \\
    K = P^- H^\mathsf{T} (H P^- H^\mathsf{T} + R)^{-1}, \quad
    \hat x = \hat x^- + K (z - H \hat x^-), \quad
    P = (I - K H) P^- (I - K H)^\mathsf{T} + K R K^\mathsf{T}.

RTS smoother ([1], Eqs. (3.29)-(3.31) in the notation of [3] §8.2):

.. math::
    C_k = P_k F_k^\mathsf{T} (P_{k+1}^-)^{-1}, \quad
    \hat x_k^s = \hat x_k + C_k (\hat x_{k+1}^s - \hat x_{k+1}^-), \quad
    P_k^s = P_k + C_k (P_{k+1}^s - P_{k+1}^-) C_k^\mathsf{T}.

The tests compare both with the independent information-form solution of the same problem:
the block-tridiagonal normal equations :math:`\Lambda X = \eta` of the quadratic cost
:math:`\|x_0 - m_0\|^2_{P_0^{-1}} + \sum_k \|x_{k+1} - F_k x_k - u_k\|^2_{Q_k^{-1}} +
\sum_k \|z_k - H_k x_k\|^2_{R_k^{-1}}`, whose solution is the smoothed mean and whose inverse
:math:`\Lambda^{-1}` has the smoothed covariances on its diagonal blocks.

The forward pass is :mod:`usblkit.filtering` (the package's one Kalman prediction and Joseph
update); the backward pass is NumPy, batched over leading axes. Hand-written because filterpy's
``rts_smoother`` needs filterpy's mutable filter objects and is unmaintained, and the three
lines of the recursion are shorter than an adapter.

References
----------
[1] H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of linear dynamic
    systems", AIAA Journal 3(8), 1445-1450, 1965. doi:10.2514/3.3166

[2] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, Estimation with Applications to Tracking and
    Navigation, Wiley, 2001.

[3] S. Särkkä, Bayesian Filtering and Smoothing, Cambridge University Press, 2013.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usblkit import filtering
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_nonnegative

__all__ = [
    "FilterResult",
    "SmootherResult",
    "StateSpaceModel",
    "constant_velocity",
    "kalman_filter",
    "kalman_step",
    "rts_smoother",
]


@dataclass(frozen=True, eq=False)
class StateSpaceModel:
    """The linear-Gaussian model of one track: x_{k+1} = F_k x_k + u_k + w_k, z_k = H_k x_k + v_k.

    Attributes
    ----------
    transition : array_like, shape (T - 1, n, n)
        F_k from step k to k + 1.
    process_noise : array_like, shape (T - 1, n, n)
        Q_k, the covariance of w_k.
    observation : array_like, shape (T, p, n) or (p, n)
        H_k.
    measurement_noise : array_like, shape (T, p, p)
        R_k, the covariance of v_k (symmetric positive definite where a measurement exists).
    control : array_like, shape (T - 1, n), optional
        Known input u_k.
    """

    transition: ArrayLike
    process_noise: ArrayLike
    observation: ArrayLike
    measurement_noise: ArrayLike
    control: ArrayLike | None = None


@dataclass(frozen=True, eq=False)
class FilterResult:
    """Forward-filter output; shapes (..., T, n), (..., T, n, n) and ``transition``
    (..., T - 1, n, n).

    ``predicted_*`` is the estimate before step k's fix (the prior at k = 0), ``filtered_*``
    after it (equal to the prediction where there was no fix).
    """

    predicted_mean: FloatArray
    predicted_covariance: FloatArray
    filtered_mean: FloatArray
    filtered_covariance: FloatArray
    transition: FloatArray
    #: Normalised innovation squared :math:`\nu^\mathsf{T} S^{-1} \nu` at each step (NaN
    #: without a measurement), and the steps whose measurement the gate rejected.
    innovation_nis: FloatArray | None = None
    rejected: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class SmootherResult:
    """RTS output: smoothed means (..., T, n), covariances (..., T, n, n) and gains C_k
    (..., T - 1, n, n)."""

    mean: FloatArray
    covariance: FloatArray
    gain: FloatArray


def constant_velocity(
    time_step: ArrayLike, *, acceleration_psd: float
) -> tuple[FloatArray, FloatArray]:
    r"""Transition and process noise of the 2-D constant-velocity (white-noise acceleration)
    model, state :math:`[x, y, v_x, v_y]`.

    .. math::
        F = \begin{bmatrix} I & \Delta t I \\ 0 & I \end{bmatrix}, \quad
        Q = q \begin{bmatrix} \Delta t^3/3\, I & \Delta t^2/2\, I \\ \Delta t^2/2\, I &
        \Delta t\, I \end{bmatrix}

    ([2] §6.2.2, the exact discretisation for an acceleration of spectral density q).

    Parameters
    ----------
    time_step : array_like, shape (...)
        Δt [s], >= 0.
    acceleration_psd : float
        q [m²/s³], >= 0.

    Returns
    -------
    F, Q : ndarray, shape (..., 4, 4)
    """
    dt = check_nonnegative("time_step", time_step, unit="s")
    q = float(check_nonnegative("acceleration_psd", acceleration_psd, unit="m^2/s^3"))
    eye = np.eye(2)
    F = np.zeros((*dt.shape, 4, 4))
    F[..., :2, :2] = F[..., 2:, 2:] = eye
    F[..., :2, 2:] = dt[..., None, None] * eye
    Q = np.zeros_like(F)
    d = dt[..., None, None]
    Q[..., :2, :2] = q * d**3 / 3.0 * eye
    Q[..., :2, 2:] = Q[..., 2:, :2] = q * d**2 / 2.0 * eye
    Q[..., 2:, 2:] = q * d * eye
    return F, Q


def _sym(P: FloatArray) -> FloatArray:
    return np.asarray(0.5 * (P + np.swapaxes(P, -1, -2)), dtype=float)


def kalman_filter(
    measurements: ArrayLike,
    *,
    available: ArrayLike,
    model: StateSpaceModel,
    prior_mean: ArrayLike,
    prior_covariance: ArrayLike,
    gate: float | None = None,
) -> FilterResult:
    r"""Forward Kalman filter of one track (module docstring), on :mod:`usblkit.filtering`.

    Each step is :func:`usblkit.filtering.kf_predict` (plus the control input) and, where a
    measurement exists, :func:`usblkit.filtering.kf_update` (Joseph form). One track at a time:
    the targets of a survey have fixes at different times, so there is no common step to batch
    over (:func:`rts_smoother` batches).

    Parameters
    ----------
    measurements : array_like, shape (T, p)
        z_k (any value, NaN included, where ``available`` is False).
    available : array_like of bool, shape (T,)
        Whether step k has a measurement.
    model : StateSpaceModel
        F_k, Q_k, H_k, R_k and the optional control input u_k.
    prior_mean : array_like, shape (n,)
        m_0, the state at step 0 before its measurement.
    prior_covariance : array_like, shape (n, n)
        P_0.
    gate : float, optional
        Innovation gate: a measurement whose normalised innovation squared
        :math:`\nu^\mathsf{T} S^{-1} \nu`, :math:`S = H P^- H^\mathsf{T} + R`, exceeds it is not
        used (the step is a prediction only) and is flagged in ``rejected``; ``None``: every
        measurement is used. For a χ² gate of probability p on p-dimensional measurements,
        ``scipy.stats.chi2.ppf(p, p_dim)``.

    Returns
    -------
    FilterResult
    """
    transition, process_noise, control = model.transition, model.process_noise, model.control
    observation, measurement_noise = model.observation, model.measurement_noise
    ok = np.asarray(available, dtype=bool)
    z = np.asarray(measurements, dtype=float)
    if z.ndim != 2 or ok.shape != z.shape[:1]:
        raise ValueError(
            f"measurements must have shape (T, p) and available (T,); got {z.shape}, {ok.shape}"
        )
    z = as_float_array("measurements", np.where(ok[:, None], z, 0.0))  # NaN allowed if absent
    F = as_float_array("transition", transition)
    Q = as_float_array("process_noise", process_noise)
    R = as_float_array("measurement_noise", measurement_noise)
    x = as_float_array("prior_mean", prior_mean)
    P = as_float_array("prior_covariance", prior_covariance)
    T, n = z.shape[0], x.shape[-1]
    H = np.broadcast_to(as_float_array("observation", observation), (*z.shape, n))
    if F.shape != (T - 1, n, n) or Q.shape != (T - 1, n, n):
        raise ValueError(
            f"transition and process_noise must have shape ({T - 1}, {n}, {n}); "
            f"got {F.shape}, {Q.shape}"
        )
    u = np.zeros((T - 1, n)) if control is None else as_float_array("control", control)
    xp, xf = np.empty((T, n)), np.empty((T, n))
    Pp, Pf = np.empty((T, n, n)), np.empty((T, n, n))
    nis = np.full(T, np.nan)
    rejected = np.zeros(T, dtype=bool)
    for k in range(T):
        step = (F[k - 1], Q[k - 1], u[k - 1]) if k > 0 else None
        fix = (z[k], H[k], R[k]) if ok[k] else None
        xp[k], Pp[k], x, P, nis[k], rejected[k] = kalman_step(x, P, step, fix, gate=gate)
        xf[k], Pf[k] = x, P
    return FilterResult(xp, Pp, xf, Pf, F, nis, rejected)


def kalman_step(
    x: FloatArray,
    P: FloatArray,
    transition: tuple[FloatArray, FloatArray, FloatArray] | None,
    measurement: tuple[FloatArray, FloatArray, FloatArray] | None,
    *,
    gate: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, bool]:
    """One step of :func:`kalman_filter`: predict, then update (the filter one fix at a time).

    Parameters
    ----------
    x, P : ndarray, shapes (n,), (n, n)
        The estimate after the previous step.
    transition : (F, Q, u) or None
        The step's transition (n, n), process noise (n, n) and control (n,); None: no
        prediction (the first step).
    measurement : (z, H, R) or None
        The step's measurement (p,), observation (p, n) and noise (p, p); None: no fix.
    gate : float, optional
        The innovation gate of :func:`kalman_filter`.

    Returns
    -------
    x⁻, P⁻, x, P, nis, rejected
        The prediction, the estimate after the step's fix, its normalised innovation squared
        (NaN without a fix) and whether the gate rejected it.
    """
    if transition is not None:
        F, Q, u = transition
        x, P = filtering.kf_predict(x, P, F, Q)
        x = x + u
    xp, Pp = x, P
    nis, rejected = math.nan, False
    if measurement is not None:
        z, H, R = measurement
        y = z - H @ x
        S = H @ P @ H.T + R
        nis = float(y @ np.linalg.solve(S, y))
        if gate is not None and not nis <= gate:
            rejected = True
        else:
            x, P = filtering.kf_update(x, P, y, H, R)
    return xp, Pp, x, P, nis, rejected


def rts_smoother(result: FilterResult) -> SmootherResult:
    """Rauch-Tung-Striebel backward pass over a :class:`FilterResult` (module docstring).

    Returns
    -------
    SmootherResult
        Smoothed means and covariances at every step; the last equals the filtered one.
    """
    xf, Pf = result.filtered_mean, result.filtered_covariance
    xp, Pp, F = result.predicted_mean, result.predicted_covariance, result.transition
    T = xf.shape[-2]
    xs, Ps = xf.copy(), Pf.copy()
    C = np.zeros((*Pf.shape[:-3], max(T - 1, 0), *Pf.shape[-2:]))
    for k in range(T - 2, -1, -1):
        # C_k = P_k F_kᵀ (P⁻_{k+1})⁻¹ = ((P⁻_{k+1})⁻¹ F_k P_k)ᵀ, P⁻ symmetric
        Ck = np.swapaxes(
            np.linalg.solve(Pp[..., k + 1, :, :], F[..., k, :, :] @ Pf[..., k, :, :]), -1, -2
        )
        C[..., k, :, :] = Ck
        dx = xs[..., k + 1, :] - xp[..., k + 1, :]
        xs[..., k, :] = xf[..., k, :] + np.einsum("...ij,...j->...i", Ck, dx)
        dP = Ps[..., k + 1, :, :] - Pp[..., k + 1, :, :]
        Ps[..., k, :, :] = _sym(Pf[..., k, :, :] + Ck @ dP @ np.swapaxes(Ck, -1, -2))
    return SmootherResult(xs, Ps, C)
