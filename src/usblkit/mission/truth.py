r"""Truth of a mission: the formation's motion and the AUVs' own dead reckoning.

* :func:`formation_trajectory`: the AUVs' task points move rigidly along waypoints at the
  formation speed (§2.1 of [1]: the formation "moves uniformly"); each AUV circles its task
  point (§4.1: "each AUV needs to make a circular path") at its depth.
* :func:`dead_reckoning`: each AUV integrates DVL/INS displacements with a white position
  random walk and a velocity bias that itself drifts as a random walk.

Both are vectorized over all time steps (no loop over steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative
from usblkit.mission.config import DeadReckoningModel, MissionSetup

__all__ = ["DeadReckoning", "Truth", "dead_reckoning", "formation_trajectory", "simulate_truth"]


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
    true_xy: ArrayLike, *, model: DeadReckoningModel, rng: np.random.Generator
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
    model : DeadReckoningModel
        Δt [s], q [m/√s], σ_b [m/s], q_b [m/s/√s], σ_0 [m].
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    DeadReckoning
    """
    p = check_last_axis("true_xy", as_float_array("true_xy", true_xy), 2)
    if p.ndim != 3 or p.shape[0] < 1:
        raise ValueError(f"true_xy must have shape (T, m, 2) with T >= 1; got {p.shape}")
    if not isinstance(model, DeadReckoningModel):
        raise ValueError(f"model must be a DeadReckoningModel; got {type(model).__name__}")
    dt, q, sb, qb, s0 = (
        model.time_step,
        model.random_walk,
        model.bias,
        model.bias_walk,
        model.initial_sigma,
    )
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


@dataclass(frozen=True)
class Truth:
    """What really happens, from :func:`simulate_truth`.

    Attributes
    ----------
    position : ndarray, shape (T, m, 3)
        True AUV positions [m].
    task_point : ndarray, shape (T, m, 2)
        Task-point centres [m] (the formation's plan).
    dead_reckoning : DeadReckoning
        The AUVs' own navigation.
    """

    position: FloatArray
    task_point: FloatArray
    dead_reckoning: DeadReckoning


def simulate_truth(setup: MissionSetup, times: FloatArray, rng: np.random.Generator) -> Truth:
    """Formation motion (:func:`formation_trajectory`) and dead reckoning at ``times`` [s]."""
    cfg = setup.config
    pos, task = formation_trajectory(
        setup.fleet.xyz,
        times,
        waypoints=np.asarray(cfg.waypoints, dtype=float),
        formation_speed=cfg.formation_speed,
        circle_radius=cfg.circle_radius,
        circle_speed=cfg.circle_speed,
    )
    dr = dead_reckoning(pos[..., :2], model=setup.dead_reckoning, rng=rng)
    return Truth(position=pos, task_point=task, dead_reckoning=dr)
