r"""Mission simulation over time: a USV tracks a moving AUV formation with TDMA USBL fixes.

The paper analyses snapshots; this module joins every model of the package in a fixed-step
simulation of a whole mission (beyond the paper; docs/mission.md):

* **Formation motion** (:func:`formation_trajectory`): the AUVs' task points move rigidly along
  waypoints at the formation speed (§2.1 of [1]: the formation "moves uniformly"); each AUV
  circles its task point (§4.1: "each AUV needs to make a circular path") at its depth.
* **Dead reckoning** (:func:`dead_reckoning`): each AUV integrates DVL/INS displacements with a
  white position random walk and a velocity bias that itself drifts as a random walk.
* **USV** as a Dubins car: it follows a closed tour from :func:`usblkit.planning.plan_route`
  through every AUV circle, from and back to its start pose relative to the formation; at the
  end of a tour it repeats the tour translated with the formation, joined by a connector from
  :func:`usblkit.dubins.shortest_path`, and it re-plans (reaching the new tour's anchor by a
  connector) when the formation has moved more than a threshold since the last plan
  (fall-backs: ``touch`` mode, then a half-turn loiter). Tours are planned and translated for
  the formation half a tour ahead (its motion is the known mission plan).
* **TDMA USBL cycle**: AUVs are interrogated round-robin, one slot at a time; a slot lasts the
  two-way travel time 2S/c plus the transponder turnaround delay and a guard time (for a silent
  AUV, the two-way time of its predicted range). An AUV answers only within the communication
  range r_c and when its echo margin (Eq. 1, with a log-normal fading draw) is positive. A fix
  is simulated by :func:`usblkit.usbl.simulate_measurements` with the phase σ of the link budget
  (``sigma_model="snr"``: :func:`usblkit.acoustics.phase_noise_from_snr`) plus GPS, heading,
  depth and timing noise.
* **EKF** per AUV (:func:`ekf_predict`, :func:`ekf_update`, :func:`usbl_measurement_model`): the
  state is the horizontal position and the dead-reckoning drift velocity (the DVL bias),
  X = [x, y, b_x, b_y]; the drift follows the constant-velocity (Wiener-velocity) model and the
  dead-reckoning displacement drives the prediction; the USBL phases (and the range when the
  timing noise is on) update it through the nonlinear model of Eqs. (13)-(15), re-linearised
  at the updated estimate when the step is large enough to matter (iterated EKF [4]), so
  that a precise fix after a large prior error does not leave its second-order linearisation
  error behind with a collapsed covariance.
* **Posterior CRLB** (Tichavský et al. [2]): for linear-Gaussian dynamics and additive Gaussian
  measurement noise the information recursion J⁺ = (Q + F J⁻¹ Fᵀ)⁻¹ + Hᵀ R⁻¹ H equals a
  Kalman covariance recursion with the Jacobians evaluated at the TRUE state; it is run on the
  realised fix schedule and geometry.

.. note:: The brief asks for a constant-velocity EKF. A CV model of the AUV's *absolute* motion
   treats the deterministic centripetal acceleration of a circling AUV (v²/r = 0.2 m/s² for
   1 m/s on a 5 m circle) as white noise, which makes the filter inconsistent (NEES off its χ²
   law). Here the dead reckoning supplies the motion and the constant-velocity model describes
   its error, which is exact for any trajectory: with zero noise the estimate equals the truth
   and the NEES follows its χ² law (tests/test_mission.py).

Why hand-written: the simulation is the glue of this package's own models; the EKF is the
textbook one (filterpy's notation x, P, F, Q, H, R, K) written out batched over AUVs with
NumPy, because filterpy is one filter per object and unmaintained, and the PCRLB recursion shares
the same code.

References
----------
[1] Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks (shared/seed).
[2] P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér-Rao bounds for discrete-time
    nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1386-1396, 1998.
    doi:10.1109/78.668800
[3] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, Estimation with Applications to Tracking and
    Navigation, Wiley, 2001, §5.4 (NEES), §6.2 (Joseph form).
[4] B. M. Bell, F. W. Cathey, "The iterated Kalman filter update as a Gauss-Newton method",
    IEEE Trans. Autom. Control 38(2), 294-297, 1993. doi:10.1109/9.250476
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from usblkit import acoustics, dubins, planning, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import (
    as_float_array,
    check_last_axis,
    check_nonnegative,
    check_positive,
)
from usblkit.fisher import measurement_jacobian
from usblkit.scenario import Mission, Scenario
from usblkit.vocab import SIGMA_MODELS, check_choice

__all__ = [
    "FIX",
    "NEGATIVE_MARGIN",
    "OUT_OF_RANGE",
    "SLOT_BUSY",
    "STATUS_NAMES",
    "DeadReckoning",
    "MissionResult",
    "dead_reckoning",
    "ekf_predict",
    "ekf_update",
    "formation_trajectory",
    "simulate_mission",
    "simulate_scenario",
    "usbl_measurement_model",
]

#: Per-AUV, per-step status codes of :attr:`MissionResult.status`.
FIX, OUT_OF_RANGE, NEGATIVE_MARGIN, SLOT_BUSY = 0, 1, 2, 3
STATUS_NAMES = ("fix", "out_of_range", "negative_echo_margin", "slot_busy")
_IEKF_MAX_ITER = 6  # iterated-EKF re-linearisations per fix (rarely more than 2 needed)
_IEKF_TOL = 1e-3  # [m]: stop when the estimate moved less than this (or see the loop)


# --------------------------------------------------------------------------------------------
# Truth: formation motion
# --------------------------------------------------------------------------------------------


def formation_trajectory(
    auv_xyz: ArrayLike,
    times: ArrayLike,
    *,
    waypoints: ArrayLike,
    formation_speed: float,
    circle_radius: float,
    circle_speed: float,
) -> tuple[FloatArray, FloatArray]:
    r"""True AUV positions of a formation that moves along waypoints while each AUV circles.

    The formation offset o(t) runs along the polyline ``waypoints`` at ``formation_speed`` from
    the first waypoint and holds at the last. AUV k's task point is T_k(t) = P_k + o(t) (P_k its
    scenario position) and the AUV circles it counter-clockwise,

    .. math:: p_k(t) = T_k(t) + r\,(\cos\theta_k(t), \sin\theta_k(t)), \quad
              \theta_k(t) = 2\pi k/m + (v_c / r)\,t,

    at constant depth z_k (§2.1 and §4.1 of [1]).

    Parameters
    ----------
    auv_xyz : array_like, shape (m, 3)
        Scenario AUV positions (task-point centres) and depths [m].
    times : array_like, shape (T,)
        Times [s], >= 0.
    waypoints : array_like, shape (n, 2)
        Formation offsets (east, north) [m], n >= 1.
    formation_speed : float
        Speed of the formation along the waypoints [m/s], >= 0.
    circle_radius : float
        Radius r of each AUV's task circle [m], >= 0 (0: the AUV sits on its task point).
    circle_speed : float
        AUV speed along its circle v_c [m/s], >= 0.

    Returns
    -------
    positions : ndarray, shape (T, m, 3)
        True AUV positions [m].
    task_points : ndarray, shape (T, m, 2)
        Task-point centres [m] (what the USV plans around).
    """
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if auv.ndim != 2:
        raise ValueError(f"auv_xyz must have shape (m, 3); got {auv.shape}")
    check_nonnegative("auv_xyz depth (z)", auv[:, 2], unit="m")
    t = check_nonnegative("times", times, unit="s").reshape(-1)
    w = check_last_axis("waypoints", as_float_array("waypoints", waypoints), 2).reshape(-1, 2)
    if w.shape[0] == 0:
        raise ValueError("waypoints must hold at least one (east, north) offset")
    v_f = float(check_nonnegative("formation_speed", formation_speed, unit="m/s"))
    r = float(check_nonnegative("circle_radius", circle_radius, unit="m"))
    v_c = float(check_nonnegative("circle_speed", circle_speed, unit="m/s"))

    seg = np.hypot(*np.diff(w, axis=0).T) if w.shape[0] > 1 else np.zeros(0)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.minimum(v_f * t, cum[-1])
    if w.shape[0] > 1 and cum[-1] > 0.0:
        offset = np.stack([np.interp(s, cum, w[:, 0]), np.interp(s, cum, w[:, 1])], axis=-1)
    else:
        offset = np.broadcast_to(w[0], (t.size, 2))
    task = auv[None, :, :2] + offset[:, None, :]
    m = auv.shape[0]
    pos = np.empty((t.size, m, 3))
    pos[..., 2] = auv[None, :, 2]
    if r > 0.0:
        theta = 2.0 * math.pi * np.arange(m) / m + (v_c / r) * t[:, None]
        pos[..., 0] = task[..., 0] + r * np.cos(theta)
        pos[..., 1] = task[..., 1] + r * np.sin(theta)
    else:
        pos[..., :2] = task
    return pos, task


# --------------------------------------------------------------------------------------------
# Dead reckoning
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DeadReckoning:
    """The AUVs' own navigation (what they report), from :func:`dead_reckoning`.

    Attributes
    ----------
    increments : ndarray, shape (T - 1, m, 2)
        Measured displacement over each step d_n [m].
    positions : ndarray, shape (T, m, 2)
        Dead-reckoned positions p_dr(0) + Σ d [m] (no fixes).
    bias : ndarray, shape (T, m, 2)
        True DVL velocity bias b_n [m/s] (the filter's second state).
    initial_error : ndarray, shape (m, 2)
        p_dr(0) - p(0) [m].
    """

    increments: FloatArray
    positions: FloatArray
    bias: FloatArray
    initial_error: FloatArray


def dead_reckoning(
    true_xy: ArrayLike,
    *,
    time_step: float,
    random_walk: float,
    bias: float,
    bias_walk: float,
    initial_sigma: float,
    rng: np.random.Generator,
) -> DeadReckoning:
    r"""Simulate DVL/INS dead reckoning along true horizontal tracks (vectorized over all steps).

    .. math::
        d_n = p_{n+1} - p_n + \Delta t\, b_n + q\sqrt{\Delta t}\,\xi_n, \qquad
        b_{n+1} = b_n + q_b \sqrt{\Delta t}\,\eta_n,

    with ξ, η standard normal, b_0 ~ N(0, σ_b² I) and p_dr(0) = p_0 + N(0, σ_0² I). The position
    error is a random walk (white velocity noise) plus the integral of a drifting bias.

    Parameters
    ----------
    true_xy : array_like, shape (T, m, 2)
        True horizontal positions at the steps [m].
    time_step : float
        Δt [s], > 0.
    random_walk : float
        q, position random-walk coefficient [m/√s], >= 0.
    bias : float
        σ_b, standard deviation of the initial velocity bias [m/s], >= 0.
    bias_walk : float
        q_b, bias random-walk coefficient [m/s/√s], >= 0.
    initial_sigma : float
        σ_0, initial position error [m], >= 0.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    DeadReckoning
    """
    p = check_last_axis("true_xy", as_float_array("true_xy", true_xy), 2)
    if p.ndim != 3 or p.shape[0] < 1:
        raise ValueError(f"true_xy must have shape (T, m, 2) with T >= 1; got {p.shape}")
    dt = float(check_positive("time_step", time_step, unit="s"))
    q = float(check_nonnegative("random_walk", random_walk, unit="m/sqrt(s)"))
    sb = float(check_nonnegative("bias", bias, unit="m/s"))
    qb = float(check_nonnegative("bias_walk", bias_walk, unit="m/s/sqrt(s)"))
    s0 = float(check_nonnegative("initial_sigma", initial_sigma, unit="m"))
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    T, m = p.shape[0], p.shape[1]
    e0 = s0 * rng.standard_normal((m, 2))
    b = np.empty((T, m, 2))
    b[0] = sb * rng.standard_normal((m, 2))
    if T > 1:
        b[1:] = b[0] + np.cumsum(qb * math.sqrt(dt) * rng.standard_normal((T - 1, m, 2)), axis=0)
    xi = rng.standard_normal((T - 1, m, 2))
    inc = np.diff(p, axis=0) + dt * b[:-1] + q * math.sqrt(dt) * xi
    pos = np.empty((T, m, 2))
    pos[0] = p[0] + e0
    pos[1:] = pos[0] + np.cumsum(inc, axis=0)
    return DeadReckoning(increments=inc, positions=pos, bias=b, initial_error=e0)


# --------------------------------------------------------------------------------------------
# EKF (batched over AUVs) and the measurement model
# --------------------------------------------------------------------------------------------


def _transition(dt: float) -> FloatArray:
    F = np.eye(4)
    F[0, 2] = F[1, 3] = -dt
    return F


def _process_noise(dt: float, random_walk: float, bias_walk: float) -> FloatArray:
    return np.diag([random_walk**2 * dt] * 2 + [bias_walk**2 * dt] * 2)


def ekf_predict(
    x: ArrayLike,
    P: ArrayLike,
    increment: ArrayLike,
    *,
    time_step: float,
    random_walk: float,
    bias_walk: float,
) -> tuple[FloatArray, FloatArray]:
    r"""EKF prediction with the dead-reckoning displacement as the control input.

    State X = [x, y, b_x, b_y] (position [m], drift velocity [m/s]):

    .. math::
        \hat x^- = F \hat x + [d; 0], \quad F = \begin{bmatrix} I & -\Delta t I \\ 0 & I
        \end{bmatrix}, \quad P^- = F P F^\mathsf{T} + Q, \quad
        Q = \mathrm{diag}(q^2\Delta t\, I,\; q_b^2 \Delta t\, I)

    the exact discretisation of the model of :func:`dead_reckoning` (its drift b is a Wiener
    velocity: the constant-velocity model).

    Parameters
    ----------
    x : array_like, shape (..., 4)
        State estimates.
    P : array_like, shape (..., 4, 4)
        Covariances.
    increment : array_like, shape (..., 2)
        Dead-reckoning displacement d over the step [m].
    time_step, random_walk, bias_walk : float
        Δt [s], q [m/√s], q_b [m/s/√s] as in :func:`dead_reckoning`.

    Returns
    -------
    x, P : ndarray
        Predicted state and covariance (new arrays).
    """
    dt = float(check_positive("time_step", time_step, unit="s"))
    F = _transition(dt)
    Q = _process_noise(dt, float(random_walk), float(bias_walk))
    x = np.asarray(x, dtype=float)
    xn = x @ F.T
    xn[..., :2] += np.asarray(increment, dtype=float)
    Pn = F @ np.asarray(P, dtype=float) @ F.T + Q
    return xn, Pn


def _kf_update(
    x: FloatArray, P: FloatArray, y: FloatArray, H: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    PHt = P @ H.T
    try:
        K = np.linalg.solve(H @ PHt + R, PHt.T).T
    except np.linalg.LinAlgError:  # H P Hᵀ + R exactly singular: zero noise and zero prior
        return x, P  # uncertainty: the measurement carries no new information
    A = np.eye(P.shape[0]) - K @ H
    Pn = A @ P @ A.T + K @ R @ K.T
    return x + K @ y, 0.5 * (Pn + Pn.T)


def ekf_update(
    x: ArrayLike, P: ArrayLike, residual: ArrayLike, H: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    r"""Kalman measurement update in Joseph form (one measurement vector).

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
        Posterior state and covariance.
    """
    x, P, y, H, R = (np.asarray(a, dtype=float) for a in (x, P, residual, H, R))
    return _kf_update(x, P, y, H, R)


def usbl_measurement_model(
    auv_xy: ArrayLike,
    *,
    usv_xy: ArrayLike,
    heading: ArrayLike,
    depth: ArrayLike,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: ArrayLike,
    range_noise: float | None = None,
    gps_noise: float = 0.0,
    heading_noise: float = 0.0,
    depth_noise: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Predicted USBL measurement of an AUV, its Jacobian and effective noise covariance.

    The measurement is the array-frame phase pair (and the slant range when ``range_noise`` is
    given), Eqs. (13)-(15) of [1] with the array rotated by the USV heading ψ:

    .. math:: h(p) = K\,R(-\psi)\,q/S, \quad q = p - g, \quad S = \sqrt{|q|^2 + z^2}

    with g the USV's GPS position. H = ∂h/∂p = -R(-ψ) H_usv with H_usv from
    :func:`usblkit.fisher.measurement_jacobian` (corrected Eqs. 25-26). The GPS position,
    reported heading and reported depth are noisy nuisance inputs; to first order they add

    .. math:: R = \mathrm{diag}(\sigma^2, \sigma^2[, \sigma_S^2]) + \sigma_g^2 G G^\mathsf{T}
              + \sigma_\psi^2 g_\psi g_\psi^\mathsf{T} + \sigma_z^2 g_z g_z^\mathsf{T},

    G = ∂h/∂g = -H, g_ψ = ∂h/∂ψ = (h_y, -h_x), g_z = ∂h/∂z (checked by finite differences in
    the tests). All inputs broadcast over a leading batch shape B.

    Parameters
    ----------
    auv_xy : array_like, shape (*B, 2)
        AUV horizontal position where the model is evaluated [m].
    usv_xy : array_like, shape (*B, 2)
        USV position [m].
    heading : array_like, shape B
        USV heading ψ [rad], CCW from +x.
    depth : array_like, shape B
        AUV depth z [m], > 0.
    frequency, spacing, sound_speed : float
        Array parameters [Hz], [m], [m/s].
    phase_noise : array_like, shape B
        σ of each phase difference [rad], >= 0.
    range_noise : float, optional
        σ_S of the slant range [m]; None: phases only.
    gps_noise, heading_noise, depth_noise : float
        σ_g [m] per axis, σ_ψ [rad], σ_z [m].

    Returns
    -------
    h : ndarray, shape (*B, p)
        Predicted measurement ([rad, rad] or [rad, rad, m]), p = 2 or 3.
    H : ndarray, shape (*B, p, 2)
        ∂h/∂(x, y) of the AUV [rad/m; -].
    R : ndarray, shape (*B, p, p)
        Effective measurement covariance.
    """
    p = np.asarray(auv_xy, dtype=float)
    g = np.asarray(usv_xy, dtype=float)
    psi = np.asarray(heading, dtype=float)
    z = np.asarray(depth, dtype=float)
    sig = np.asarray(phase_noise, dtype=float)
    B = np.broadcast_shapes(p.shape[:-1], g.shape[:-1], psi.shape, z.shape, sig.shape)
    p, g = np.broadcast_to(p, (*B, 2)), np.broadcast_to(g, (*B, 2))
    psi, z, sig = (np.broadcast_to(a, B) for a in (psi, z, sig))
    arr = {"frequency": frequency, "spacing": spacing, "sound_speed": sound_speed}
    auv = np.concatenate([p, z[..., None]], axis=-1)[..., None, :]
    h_world = usbl.phase_differences(g, auv, **arr)[..., 0, :]
    H_usv = measurement_jacobian(g, auv, **arr)[..., 0, :, :]
    c, s = np.cos(psi), np.sin(psi)
    Rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # R(-psi)
    h = np.einsum("...ij,...j->...i", Rot, h_world)
    Hp = -(Rot @ H_usv)
    q = p - g
    S = np.sqrt(np.sum(q * q, axis=-1) + z * z)
    K = 2.0 * math.pi * frequency * spacing / sound_speed
    gz = np.einsum("...ij,...j->...i", Rot, -K * q * (z / S**3)[..., None])
    gpsi = np.stack([h[..., 1], -h[..., 0]], axis=-1)
    diag = [sig**2, sig**2]
    if range_noise is not None:
        h = np.concatenate([h, S[..., None]], axis=-1)
        Hp = np.concatenate([Hp, (q / S[..., None])[..., None, :]], axis=-2)
        gz = np.concatenate([gz, (z / S)[..., None]], axis=-1)
        gpsi = np.concatenate([gpsi, np.zeros((*B, 1))], axis=-1)
        diag.append(np.full(B, float(range_noise) ** 2))
    n = h.shape[-1]
    R = np.zeros((*B, n, n))
    idx = np.arange(n)
    R[..., idx, idx] = np.stack(diag, axis=-1)
    R = (
        R
        + gps_noise**2 * (Hp @ np.swapaxes(Hp, -1, -2))
        + heading_noise**2 * gpsi[..., :, None] * gpsi[..., None, :]
        + depth_noise**2 * gz[..., :, None] * gz[..., None, :]
    )
    return h, Hp, R


def _model_scalar(
    px: float,
    py: float,
    gx: float,
    gy: float,
    psi: float,
    z: float,
    K: float,
    sigma: float,
    range_noise: float | None,
    gps_noise: float,
    heading_noise: float,
    depth_noise: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`usbl_measurement_model` for one AUV in plain floats (the per-fix fast path).

    Identical to the public function to rounding (tests/test_mission.py checks it).
    """
    u, v = px - gx, py - gy
    S2 = u * u + v * v + z * z
    S = math.sqrt(S2)
    c, s = math.cos(psi), math.sin(psi)
    ua, va = c * u + s * v, -s * u + c * v  # array-frame offset
    h0, h1 = K * ua / S, K * va / S
    g = K / (S2 * S)
    # world Jacobian d(K q/S)/dp = (K/S^3)(S^2 I - q q^T), then rotated by R(-psi)
    a00, a01, a11 = g * (S2 - u * u), -g * u * v, g * (S2 - v * v)
    H00, H01 = c * a00 + s * a01, c * a01 + s * a11
    H10, H11 = -s * a00 + c * a01, -s * a01 + c * a11
    gz0, gz1 = -K * ua * z / (S2 * S), -K * va * z / (S2 * S)
    if range_noise is None:
        h = np.array([h0, h1])
        Hp = np.array([[H00, H01], [H10, H11]])
        gpsi = np.array([h1, -h0])
        gz = np.array([gz0, gz1])
        R = np.diag([sigma * sigma, sigma * sigma])
    else:
        h = np.array([h0, h1, S])
        Hp = np.array([[H00, H01], [H10, H11], [u / S, v / S]])
        gpsi = np.array([h1, -h0, 0.0])
        gz = np.array([gz0, gz1, z / S])
        R = np.diag([sigma * sigma, sigma * sigma, range_noise * range_noise])
    if gps_noise:
        R += gps_noise * gps_noise * (Hp @ Hp.T)
    if heading_noise:
        R += heading_noise * heading_noise * np.outer(gpsi, gpsi)
    if depth_noise:
        R += depth_noise * depth_noise * np.outer(gz, gz)
    return h, Hp, R


# --------------------------------------------------------------------------------------------
# USV route following
# --------------------------------------------------------------------------------------------


@dataclass
class _Track:
    """A sampled route the USV follows by arclength (internal, mutable)."""

    poses: FloatArray  # (N, 3), headings unwrapped
    cum: FloatArray  # (N,) cumulative chord length [m]
    kind: str  # "tour" | "tour-touch" | "loiter"

    @classmethod
    def from_poses(cls, poses: FloatArray, kind: str) -> _Track:
        poses = np.asarray(poses, dtype=float).copy()
        poses[:, 2] = np.unwrap(poses[:, 2])
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
        return cls(poses, cum, kind)

    @property
    def length(self) -> float:
        return float(self.cum[-1])

    def pose(self, s: float) -> FloatArray:
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self.cum, s, side="right")) - 1
        i = min(max(i, 0), len(self.cum) - 2)
        seg = self.cum[i + 1] - self.cum[i]
        w = (s - self.cum[i]) / seg if seg > 0.0 else 0.0
        out = self.poses[i] + w * (self.poses[i + 1] - self.poses[i])
        out[2] = (out[2] + math.pi) % (2.0 * math.pi) - math.pi
        return out


def _plan_tour(
    pose: FloatArray,
    task_xy: FloatArray,
    min_spacing: FloatArray,
    *,
    turning_radius: float,
    mode: str,
    standoff: float,
    angle_samples: int,
    step: float,
) -> _Track:
    """A closed tour from ``pose`` through every AUV circle and back (fall-backs on failure)."""
    circles = np.column_stack([task_xy, min_spacing])
    modes = [mode] + (["touch"] if mode != "touch" else [])
    for md in modes:
        try:
            route = planning.plan_route(
                pose,
                pose,
                circles,
                turning_radius=turning_radius,
                mode=md,  # type: ignore[arg-type]
                r_m=standoff,
                angle_samples=angle_samples,
                refine=False,
            )
        except ValueError:
            continue
        return _Track.from_poses(route.sample(step), "tour" if md == mode else "tour-touch")
    # loiter: a half turn to the left (a pure arc: the goal lies on the start turning circle)
    x, y, h = (float(v) for v in pose)
    rho = turning_radius
    goal = (x - 2.0 * rho * math.sin(h), y + 2.0 * rho * math.cos(h), h + math.pi)
    half = dubins.shortest_path((x, y, h), goal, turning_radius=rho)
    return _Track.from_poses(np.asarray(half.sample(step)), "loiter")


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------


def _nees(err: FloatArray, P: FloatArray) -> FloatArray:
    """eᵀ P⁻¹ e over leading axes; NaN where P is singular."""
    out = np.full(err.shape[:-1], np.nan)
    ok = np.linalg.cond(P) < 1e12
    if np.any(ok):
        sol = np.linalg.solve(P[ok], err[ok][..., None])[..., 0]
        out[ok] = np.einsum("...i,...i->...", err[ok], sol)
    return out


@dataclass(frozen=True)
class MissionResult:
    """Everything a mission simulation produced (SI units, radians); see :func:`simulate_mission`.

    Shapes: T time steps, m AUVs, n_s TDMA slots.

    Attributes
    ----------
    times : (T,) [s]
    true_position : (T, m, 3) true AUV positions [m].
    task_point : (T, m, 2) task-point centres [m].
    dr_position : (T, m, 2) the AUVs' own dead reckoning (no fixes) [m].
    true_bias : (T, m, 2) true dead-reckoning drift velocity [m/s].
    estimate : (T, m, 4) EKF state [x, y, b_x, b_y] after the step's fixes.
    covariance : (T, m, 4, 4) EKF covariance.
    pcrlb : (T, m, 4, 4) posterior CRLB of the state (same motion model, realised fixes).
    status : (T, m) int8, :data:`FIX`, :data:`OUT_OF_RANGE`, :data:`NEGATIVE_MARGIN` or
        :data:`SLOT_BUSY` (no slot of this AUV ended in this step: the channel served others).
    usv_pose : (T, 3) true USV pose (x, y, heading) [m, m, rad].
    slot_auv, slot_step : (n_s,) int, the AUV and the step of each slot.
    slot_start, slot_reply, slot_end : (n_s,) [s]; ``slot_reply`` is NaN when no reply came.
    slot_outcome : (n_s,) int8, FIX / OUT_OF_RANGE / NEGATIVE_MARGIN.
    slot_range : (n_s,) true slant range [m]; slot_echo_margin (n_s,) EM incl. fading [dB];
    slot_sigma : (n_s,) phase σ of the fix [rad] (NaN without a reply).
    replan_times : (n_r,) [s]; replan_kind : tuple of "tour", "tour-touch" or "loiter".
    names : tuple of AUV names.
    parameters : dict of the inputs (for provenance).
    """

    times: FloatArray
    true_position: FloatArray
    task_point: FloatArray
    dr_position: FloatArray
    true_bias: FloatArray
    estimate: FloatArray
    covariance: FloatArray
    pcrlb: FloatArray
    status: np.ndarray
    usv_pose: FloatArray
    slot_auv: np.ndarray
    slot_step: np.ndarray
    slot_start: FloatArray
    slot_reply: FloatArray
    slot_end: FloatArray
    slot_outcome: np.ndarray
    slot_range: FloatArray
    slot_echo_margin: FloatArray
    slot_sigma: FloatArray
    replan_times: FloatArray
    replan_kind: tuple[str, ...]
    names: tuple[str, ...]
    parameters: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def position_error(self) -> FloatArray:
        """(T, m, 2) true minus estimated horizontal position [m]."""
        return self.true_position[..., :2] - self.estimate[..., :2]

    @property
    def state_error(self) -> FloatArray:
        """(T, m, 4) true minus estimated state."""
        truth = np.concatenate([self.true_position[..., :2], self.true_bias], axis=-1)
        return truth - self.estimate

    def nees(self, *, full_state: bool = False) -> FloatArray:
        """(T, m) normalised estimation error squared, position (2 dof) or full state (4 dof)."""
        if full_state:
            return _nees(self.state_error, self.covariance)
        return _nees(self.position_error, self.covariance[..., :2, :2])

    def summary(self) -> dict[str, Any]:
        """Headline statistics per AUV and overall (SI units)."""
        from scipy.stats import chi2

        err = np.hypot(*np.moveaxis(self.position_error, -1, 0))  # (T, m)
        dr_err = np.hypot(*np.moveaxis(self.true_position[..., :2] - self.dr_position, -1, 0))
        sig = np.sqrt(np.trace(self.covariance[..., :2, :2], axis1=-2, axis2=-1))
        bound = np.sqrt(np.trace(self.pcrlb[..., :2, :2], axis1=-2, axis2=-1))
        nees = self.nees()
        duration = float(self.times[-1] - self.times[0]) if self.times.size > 1 else 0.0
        per_auv = []
        for k, name in enumerate(self.names):
            mine = self.slot_auv == k
            n_fix = int(np.sum(self.slot_outcome[mine] == FIX))
            n_slots = int(np.sum(mine))
            per_auv.append(
                {
                    "name": name,
                    "rms_error_m": float(np.sqrt(np.mean(err[:, k] ** 2))),
                    "p95_error_m": float(np.percentile(err[:, k], 95)),
                    "max_error_m": float(np.max(err[:, k])),
                    "final_error_m": float(err[-1, k]),
                    "dead_reckoning_rms_error_m": float(np.sqrt(np.mean(dr_err[:, k] ** 2))),
                    "dead_reckoning_final_error_m": float(dr_err[-1, k]),
                    "ekf_rms_sigma_m": float(np.sqrt(np.mean(sig[:, k] ** 2))),
                    "pcrlb_rms_m": float(np.sqrt(np.mean(bound[:, k] ** 2))),
                    "interrogations": n_slots,
                    "fixes": n_fix,
                    "fix_rate": n_fix / n_slots if n_slots else 0.0,
                    "fixes_per_hour": n_fix / duration * 3600.0 if duration > 0 else 0.0,
                    "missed_out_of_range": int(np.sum(self.slot_outcome[mine] == OUT_OF_RANGE)),
                    "missed_negative_margin": int(
                        np.sum(self.slot_outcome[mine] == NEGATIVE_MARGIN)
                    ),
                    "mean_nees": (
                        float(np.nanmean(nees[:, k])) if np.isfinite(nees[:, k]).any() else math.nan
                    ),
                }
            )
        valid = nees[np.isfinite(nees)]
        n = int(valid.size)
        lo, hi = (
            (float(chi2.ppf(0.025, 2 * n) / n), float(chi2.ppf(0.975, 2 * n) / n))
            if n
            else (math.nan, math.nan)
        )
        return {
            "duration_s": duration,
            "time_step_s": float(self.times[1] - self.times[0]) if self.times.size > 1 else 0.0,
            "auvs": len(self.names),
            "slots": int(self.slot_auv.size),
            "fixes": int(np.sum(self.slot_outcome == FIX)),
            "replans": len(self.replan_kind),
            "replan_kinds": {k: self.replan_kind.count(k) for k in sorted(set(self.replan_kind))},
            "rms_error_m": float(np.sqrt(np.mean(err**2))),
            "p95_error_m": float(np.percentile(err, 95)),
            "dead_reckoning_rms_error_m": float(np.sqrt(np.mean(dr_err**2))),
            "pcrlb_rms_m": float(np.sqrt(np.mean(bound**2))),
            "fix_rate": float(np.mean(self.slot_outcome == FIX)) if self.slot_auv.size else 0.0,
            "mean_nees": float(np.mean(valid)) if n else math.nan,
            "nees_samples": n,
            "nees_dof": 2,
            # 95 % interval of the mean of n INDEPENDENT chi2(2) samples; consecutive steps are
            # correlated, so this is only indicative for one run (the tests use independent runs)
            "nees_chi2_95_interval_independent": [lo, hi],
            "per_auv": per_auv,
        }


# --------------------------------------------------------------------------------------------
# The simulation
# --------------------------------------------------------------------------------------------


def simulate_mission(
    auv_xyz: ArrayLike,
    *,
    min_spacing: ArrayLike,
    usv_start: ArrayLike,
    mission: Mission,
    link: Mapping[str, Any],
    frequency: float,
    spacing: float,
    sound_speed: float,
    noise: usbl.MeasurementNoise,
    sigma_model: str = "constant",
    snr_samples: int = 100,
    turnaround_delay: float = 0.0,
    turning_radius: float,
    usv_speed: float,
    planner_mode: str = "avoid",
    rng: np.random.Generator,
    names: Sequence[str] | None = None,
    duration: float | None = None,
) -> MissionResult:
    """Simulate a USV tracking an AUV formation with TDMA USBL fixes and per-AUV EKFs.

    See the module docstring and docs/mission.md for the models.

    Parameters
    ----------
    auv_xyz : array_like, shape (m, 3)
        Task-point centres and depths of the AUVs at the start [m] (depth > 0).
    min_spacing : array_like, shape (m,)
        Mission minimum horizontal spacing r̂_k [m] (planner circles, SPEC §6).
    usv_start : array_like, shape (3,)
        Start pose of the USV (x [m], y [m], heading [rad]).
    mission : usblkit.scenario.Mission
        Mission parameters (SI).
    link : mapping
        Keyword arguments of :func:`usblkit.acoustics.echo_margin`
        (``Scenario.link_budget_kwargs()``).
    frequency, spacing, sound_speed : float
        USBL array [Hz], [m], [m/s].
    noise : usblkit.usbl.MeasurementNoise
        Measurement noise; ``noise.phase`` is the constant σ of ``sigma_model="constant"``.
    sigma_model : {"constant", "snr"}
        Phase σ: constant, or :func:`usblkit.acoustics.phase_noise_from_snr` of the received
        SNR (EM + DT, with the fading draw) and ``snr_samples``.
    snr_samples : int
        N of :func:`usblkit.acoustics.phase_noise_from_snr`.
    turnaround_delay : float
        Transponder turnaround delay τ [s].
    turning_radius, usv_speed : float
        USV Dubins radius r_s [m] and speed [m/s].
    planner_mode : {"avoid", "touch"}
        Mode of :func:`usblkit.planning.plan_route`.
    rng : numpy.random.Generator
        Source of randomness; two independent child streams are spawned (dead reckoning;
        fading and measurement noise).
    names : sequence of str, optional
        AUV names.
    duration : float, optional
        Override ``mission.duration`` [s].

    Returns
    -------
    MissionResult
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    if not isinstance(mission, Mission):
        raise ValueError(f"mission must be a usblkit.scenario.Mission; got {type(mission)}")
    check_choice("sigma_model", sigma_model, SIGMA_MODELS)
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if auv.ndim != 2 or auv.shape[0] < 1:
        raise ValueError(f"auv_xyz must have shape (m, 3) with m >= 1; got {auv.shape}")
    check_positive("auv_xyz depth (z)", auv[:, 2], unit="m")
    m = auv.shape[0]
    r_hat = check_nonnegative("min_spacing", min_spacing, unit="m").reshape(-1)
    if r_hat.shape != (m,):
        raise ValueError(f"min_spacing must have shape ({m},); got {r_hat.shape}")
    start = check_last_axis("usv_start", as_float_array("usv_start", usv_start), 3).reshape(3)
    rho = float(check_positive("turning_radius", turning_radius, unit="m"))
    v_usv = float(check_positive("usv_speed", usv_speed, unit="m/s"))
    c = float(check_positive("sound_speed", sound_speed, unit="m/s"))
    tau = float(check_nonnegative("turnaround_delay", turnaround_delay, unit="s"))
    T_total = float(mission.duration if duration is None else duration)
    check_positive("duration", T_total, unit="s")
    dt = mission.time_step
    n_steps = max(1, int(round(T_total / dt)))
    times: FloatArray = np.arange(n_steps + 1, dtype=float) * dt
    arr = {"frequency": frequency, "spacing": spacing, "sound_speed": c}
    usbl.UsblArray(frequency, spacing, c)  # validates d < lambda/2
    names_t = tuple(names) if names is not None else tuple(f"AUV {k + 1}" for k in range(m))

    r_comm = (
        float(acoustics.detection_range(**link))
        if mission.communication_range is None
        else float(mission.communication_range)
    )
    dt_threshold = float(link["detection_threshold"])
    rng_dr, rng_link = rng.spawn(2)

    # ---- truth and dead reckoning: vectorized over all steps ---------------------------
    pos, task = formation_trajectory(
        auv,
        times,
        waypoints=np.asarray(mission.waypoints, dtype=float),
        formation_speed=mission.formation_speed,
        circle_radius=mission.circle_radius,
        circle_speed=mission.circle_speed,
    )
    dr = dead_reckoning(
        pos[..., :2],
        time_step=dt,
        random_walk=mission.dr_random_walk,
        bias=mission.dvl_bias,
        bias_walk=mission.dvl_bias_walk,
        initial_sigma=mission.initial_position_sigma,
        rng=rng_dr,
    )

    # ---- pass 1: the USV, a Dubins car on closed tours (deterministic) -------------------
    usv_pose = np.empty((n_steps + 1, 3))
    replan_t: list[float] = []
    replan_k: list[str] = []
    sample_step = min(0.5, rho / 8.0, 0.5 * v_usv * dt)

    lead = 0  # steps ahead at which the formation is anticipated: half a tour

    def ahead(n: int) -> int:
        return min(n + lead, n_steps)

    def replan(pose: FloatArray, n: int) -> _Track:
        track = _plan_tour(
            pose,
            task[ahead(n)],
            r_hat,
            turning_radius=rho,
            mode=planner_mode,
            standoff=mission.standoff,
            angle_samples=mission.plan_angle_samples,
            step=sample_step,
        )
        replan_t.append(float(times[n]))
        replan_k.append(track.kind)
        return track

    # tours start and end at the USV's start pose relative to the formation (its centroid)
    anchor_rel = start[:2] - task[0].mean(axis=0)

    def anchor(n: int) -> FloatArray:
        return np.append(task[ahead(n)].mean(axis=0) + anchor_rel, start[2])

    def connect(pose: FloatArray, path_poses: FloatArray, kind: str) -> _Track:
        link_path = dubins.shortest_path(pose, path_poses[0], turning_radius=rho)
        parts = [path_poses]
        if link_path.length > 1e-9:
            parts.insert(0, np.asarray(link_path.sample(sample_step))[:-1])
        return _Track.from_poses(np.concatenate(parts, axis=0), kind)

    def half_tour(tour: _Track) -> int:
        return int(round(0.5 * tour.length / v_usv / dt)) if tour.kind != "loiter" else 0

    tour = replan(start, 0)  # the closed tour as planned, for the formation at ahead(n)
    track = tour
    lead = half_tour(tour)
    plan_offset = task[0, 0].copy()
    s_usv = 0.0
    usv_pose[0] = track.pose(0.0)
    for n in range(1, n_steps + 1):
        s_usv += v_usv * dt
        moved = math.dist(task[ahead(n), 0], plan_offset) > mission.replan_distance
        if moved or (s_usv >= track.length and track.kind == "loiter"):
            pose_now = track.pose(s_usv)
            left = max(s_usv - track.length, 0.0)
            tour = replan(anchor(n), n)
            plan_offset = task[ahead(n), 0].copy()
            lead = half_tour(tour)
            track = connect(pose_now, tour.poses, tour.kind)
            s_usv = min(left, track.length)
        elif s_usv >= track.length:
            # the tour is done: repeat it translated with the formation (the circles move
            # rigidly) as it will be half a tour ahead, joined by a Dubins connector
            left = s_usv - track.length
            shift = np.append(task[ahead(n), 0] - plan_offset, 0.0)
            track = connect(track.pose(track.length), tour.poses + shift, tour.kind)
            s_usv = min(left, track.length)
        usv_pose[n] = track.pose(s_usv)

    # ---- pass 2: geometry and link budget of every (step, AUV), vectorized ---------------
    d_xy = pos[..., :2] - usv_pose[:, None, :2]
    S_all = np.sqrt(np.sum(d_xy * d_xy, axis=-1) + pos[..., 2] ** 2)  # (T, m)
    em_all = acoustics.echo_margin(S_all, **link)
    # phase_noise_from_snr accepts SNR in [-300, 300] dB; the paper's SL = 500 dB gives ~360 dB
    # at 800 m, where sigma ~ 1e-18 rad either way, and a silent AUV needs no sigma
    sigma_all = (
        acoustics.phase_noise_from_snr(
            np.clip(em_all + dt_threshold, -300.0, 300.0), n_samples=snr_samples
        )
        if sigma_model == "snr"
        else np.full(S_all.shape, noise.phase)
    )
    range_noise = 0.5 * c * noise.timing if noise.timing > 0.0 else None
    nuis = {"gps_noise": noise.gps, "heading_noise": noise.heading, "depth_noise": noise.depth}
    # measurement information at the TRUE state for the PCRLB (the phase term added per fix)
    _, H_true, R_true = usbl_measurement_model(
        pos[..., :2],
        usv_xy=usv_pose[:, None, :2],
        heading=usv_pose[:, None, 2],
        depth=pos[..., 2],
        phase_noise=0.0,
        range_noise=range_noise,
        **nuis,
        **arr,
    )
    n_meas = H_true.shape[-2]
    K_arr = usbl.UsblArray(frequency, spacing, c).wavenumber_spacing
    phase_block = np.zeros((n_meas, n_meas))
    phase_block[0, 0] = phase_block[1, 1] = 1.0

    # ---- pass 3: TDMA, EKF and PCRLB (sequential) ----------------------------------------
    F = _transition(dt)
    Q = _process_noise(dt, mission.dr_random_walk, mission.dvl_bias_walk)
    x = np.zeros((m, 4))
    x[:, :2] = dr.positions[0]
    P0 = np.diag([mission.initial_position_sigma**2] * 2 + [mission.dvl_bias**2] * 2)
    P = np.broadcast_to(P0, (m, 4, 4)).copy()
    Pc = P.copy()  # PCRLB recursion (covariance form)
    est = np.empty((n_steps + 1, m, 4))
    cov = np.empty((n_steps + 1, m, 4, 4))
    crlb = np.empty((n_steps + 1, m, 4, 4))
    status = np.full((n_steps + 1, m), SLOT_BUSY, dtype=np.int8)
    slots: list[tuple[int, int, float, float, float, int, float, float, float]] = []
    H = np.zeros((n_meas, 4))
    zeros4 = np.zeros(4)
    zeros_meas = np.zeros(n_meas)
    t_free = 0.0
    turn = 0

    for n in range(n_steps + 1):
        t_n = float(times[n])
        if n > 0:  # prediction, batched over AUVs
            x = x @ F.T
            x[:, :2] += dr.increments[n - 1]
            P = F @ P @ F.T + Q
            Pc = F @ Pc @ F.T + Q
        usv_xy = usv_pose[n, :2]
        # every slot that starts by this step uses this step's geometry
        while t_free <= t_n + 1e-9:
            k = turn
            turn = (turn + 1) % m
            S_true = float(S_all[n, k])
            fade = mission.fading * float(rng_link.standard_normal())
            em = float(em_all[n, k]) + fade
            outcome = OUT_OF_RANGE if S_true > r_comm else NEGATIVE_MARGIN if em < 0.0 else FIX
            t0 = t_free
            if outcome == FIX:
                # phase_noise_from_snr scales as 10^(-SNR/20): the fade multiplies sigma
                sigma = float(sigma_all[n, k]) * (
                    10.0 ** (-fade / 20.0) if sigma_model == "snr" else 1.0
                )
                t_reply = t0 + 2.0 * S_true / c + tau
                t_end = t_reply + mission.guard_time
                # the fix, with every noise of the measurement model (fresh draws per fix:
                # fixes that share a step must not share GPS, heading, depth or timing errors)
                meas = usbl.simulate_measurements(
                    usv_xy,
                    pos[n, k][None, :],
                    noise=replace(noise, phase=sigma),
                    rng=rng_link,
                    frequency=frequency,
                    spacing=spacing,
                    sound_speed=c,
                    heading=usv_pose[n, 2],
                    turnaround_delay=tau,
                )
                z = meas.phase_differences[0]
                if range_noise is not None:
                    z = np.append(z, meas.slant_range[0])
                # iterated EKF: the model at the estimate, the GPS fix, the reported heading
                # and depth, re-linearised at the updated estimate while it moves (>1 mm)
                gps = meas.usv_position
                prior = x[k].copy()
                xi = prior
                for _ in range(_IEKF_MAX_ITER):
                    h, Hp, R = _model_scalar(
                        float(xi[0]),
                        float(xi[1]),
                        float(gps[0]),
                        float(gps[1]),
                        float(meas.usv_heading),
                        float(meas.depth[0]),
                        K_arr,
                        sigma,
                        range_noise,
                        noise.gps,
                        noise.heading,
                        noise.depth,
                    )
                    H[:, :2] = Hp
                    # x_{i+1} = x⁻ + K_i (z - h(x_i) - H_i (x⁻ - x_i))   (Bell & Cathey 1993)
                    x_new, P_new = _kf_update(prior, P[k], z - h - H @ (prior - xi), H, R)
                    step_len = math.hypot(x_new[0] - xi[0], x_new[1] - xi[1])
                    xi = x_new
                    # the neglected second-order term of h is ~ K |step|² / S²: stop when it
                    # is < 1 % of the phase noise, or when the step is below 1 mm
                    second = K_arr * step_len**2 / (S_true * S_true)
                    if step_len < _IEKF_TOL or second < 0.01 * math.sqrt(R[0, 0]):
                        break
                x[k], P[k] = xi, P_new
                # PCRLB: the same information at the truth
                H[:, :2] = H_true[n, k]
                _, Pc[k] = _kf_update(
                    zeros4, Pc[k], zeros_meas, H, R_true[n, k] + sigma**2 * phase_block
                )
                status[n, k] = FIX
            else:
                sigma = math.nan
                t_reply = math.nan
                # the USV listens for the two-way time of the predicted range, then gives up
                S_hat = math.sqrt(
                    (x[k, 0] - usv_xy[0]) ** 2 + (x[k, 1] - usv_xy[1]) ** 2 + pos[n, k, 2] ** 2
                )
                t_end = t0 + 2.0 * min(S_hat, r_comm) / c + tau + mission.guard_time
                if status[n, k] != FIX:
                    status[n, k] = outcome
            slots.append((k, n, t0, t_reply, t_end, outcome, S_true, em, sigma))
            t_free = t_end
        est[n] = x
        cov[n] = P
        crlb[n] = Pc

    sl = np.array(slots, dtype=float).reshape(-1, 9)
    params = {
        "auv_xyz": auv.tolist(),
        "min_spacing": r_hat.tolist(),
        "usv_start": start.tolist(),
        "communication_range_m": r_comm,
        "sigma_model": sigma_model,
        "turning_radius_m": rho,
        "usv_speed_m_s": v_usv,
        "planner_mode": planner_mode,
        "duration_s": float(times[-1]),
    }
    return MissionResult(
        times=times,
        true_position=pos,
        task_point=task,
        dr_position=dr.positions,
        true_bias=dr.bias,
        estimate=est,
        covariance=cov,
        pcrlb=crlb,
        status=status,
        usv_pose=usv_pose,
        slot_auv=sl[:, 0].astype(np.intp),
        slot_step=sl[:, 1].astype(np.intp),
        slot_start=sl[:, 2],
        slot_reply=sl[:, 3],
        slot_end=sl[:, 4],
        slot_outcome=sl[:, 5].astype(np.int8),
        slot_range=sl[:, 6],
        slot_echo_margin=sl[:, 7],
        slot_sigma=sl[:, 8],
        replan_times=np.array(replan_t),
        replan_kind=tuple(replan_k),
        names=names_t,
        parameters=params,
    )


def simulate_scenario(
    scenario: Scenario,
    *,
    seed: int | np.random.SeedSequence | None = None,
    duration: float | None = None,
) -> MissionResult:
    """:func:`simulate_mission` with every input taken from a validated scenario.

    Parameters
    ----------
    scenario : usblkit.scenario.Scenario
        Needs at least one ``[[auv]]`` with depth > 0; the USV starts at ``[usv.start]`` (or,
        without one, 50 m south of the formation's centroid heading east).
    seed : int or numpy.random.SeedSequence, optional
        Seed of the run (default ``[mission].seed``).
    duration : float, optional
        Override ``[mission].duration_s`` [s].

    Returns
    -------
    MissionResult
    """
    if not scenario.auvs:
        raise ValueError("the scenario has no [[auv]]: a mission needs at least one AUV")
    auv = np.array([[a.x, a.y, a.depth] for a in scenario.auvs])
    if np.any(auv[:, 2] <= 0.0):
        raise ValueError("every [[auv]].depth_m must be > 0 for a USBL mission")
    u = scenario.usbl
    start = scenario.usv.start
    if start is not None:
        start_pose = start.as_array()
    else:
        cx, cy = auv[:, :2].mean(axis=0)
        start_pose = np.array([cx, cy - 50.0, 0.0])
    ss = (
        seed
        if isinstance(seed, np.random.SeedSequence)
        else np.random.SeedSequence(scenario.mission.seed if seed is None else int(seed))
    )
    return simulate_mission(
        auv,
        min_spacing=[a.min_spacing for a in scenario.auvs],
        usv_start=start_pose,
        mission=scenario.mission,
        link=scenario.link_budget_kwargs(),
        noise=usbl.MeasurementNoise(
            phase=u.phase_noise,
            timing=u.timing_noise,
            depth=u.depth_noise,
            gps=u.gps_noise,
            heading=u.heading_noise,
            sound_speed_error=u.sound_speed_error,
        ),
        sigma_model=u.sigma_model,
        snr_samples=u.snr_samples,
        turnaround_delay=u.turnaround_delay,
        turning_radius=scenario.usv.turning_radius,
        usv_speed=scenario.usv.speed,
        planner_mode=scenario.planner.mode,
        rng=np.random.default_rng(ss),
        names=[a.name or f"AUV {k + 1}" for k, a in enumerate(scenario.auvs)],
        duration=duration,
        **scenario.array_kwargs(),
    )
