r"""A bank of iterated EKFs, one per AUV, and their posterior CRLB (on :mod:`usblkit.filtering`).

The state of each filter is the horizontal position and the dead-reckoning drift velocity (the
DVL bias), X = [x, y, b_x, b_y]; the drift follows the constant-velocity (Wiener-velocity)
model and the dead-reckoning displacement drives the prediction (:func:`ekf_predict`); the USBL
phases (and the range when the timing noise is on) update it through the nonlinear model of
Eqs. (13)-(15) (:func:`usblkit.mission.usbl_measurement_model`), re-linearised at the updated
estimate while the step is large enough to matter (iterated EKF,
:func:`usblkit.filtering.iterated_update`), so that a precise fix after a large prior error
does not leave its second-order linearisation error behind with a collapsed covariance.

The posterior CRLB (Tichavský et al.): for linear-Gaussian dynamics and additive Gaussian
measurement noise the information recursion J⁺ = (Q + F J⁻¹ Fᵀ)⁻¹ + Hᵀ R⁻¹ H equals a Kalman
covariance recursion with the Jacobians evaluated at the TRUE state; the bank runs it on the
realised fix schedule and geometry (:func:`usblkit.filtering.pcrlb_predict`,
:func:`usblkit.filtering.pcrlb_update`).

.. note:: A constant-velocity model of the AUV's *absolute* motion treats the deterministic
   centripetal acceleration of a circling AUV (v²/r = 0.2 m/s² for 1 m/s on a 5 m circle) as
   white noise, which makes the filter inconsistent (NEES off its χ² law). Here the dead
   reckoning supplies the motion and the constant-velocity model describes its error, which is
   exact for any trajectory: with zero noise the estimate equals the truth and the NEES follows
   its χ² law (tests/test_mission_estimation.py, tests/test_mission_simulate.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usblkit import filtering
from usblkit._types import ArrayLike, FloatArray
from usblkit.mission.config import DeadReckoningModel
from usblkit.mission.measurement import Fix, Sensor

__all__ = [
    "FilterBank",
    "ekf_predict",
    "ekf_update",
    "process_noise",
    "transition_matrix",
]

IEKF_MAX_ITER = 6  # iterated-EKF re-linearisations per fix (rarely more than 2 needed)
IEKF_TOL = 1e-3  # [m]: stop when the estimate moved less than this (or see _SecondOrderSmall)


def transition_matrix(time_step: float) -> FloatArray:
    """F = [[I, -Δt I], [0, I]] of the state [x, y, b_x, b_y] (the drift integrates)."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = -time_step
    return F


def process_noise(time_step: float, random_walk: float, bias_walk: float) -> FloatArray:
    """Q = diag(q² Δt I, q_b² Δt I) of :func:`usblkit.mission.dead_reckoning`."""
    dt = time_step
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

    the exact discretisation of the model of :func:`usblkit.mission.dead_reckoning` (its drift
    b is a Wiener velocity: the constant-velocity model); :func:`usblkit.filtering.kf_predict`
    plus the control input.

    Parameters
    ----------
    x : array_like, shape (..., 4)
        State estimates.
    P : array_like, shape (..., 4, 4)
        Covariances.
    increment : array_like, shape (..., 2)
        Dead-reckoning displacement d over the step [m].
    time_step, random_walk, bias_walk : float
        Δt [s], q [m/√s], q_b [m/s/√s] as in :func:`usblkit.mission.dead_reckoning`.

    Returns
    -------
    x, P : ndarray
        Predicted state and covariance (new arrays).
    """
    dt = float(time_step)  # a scalar: checked without the array machinery (called every step)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"time_step must be in (0, inf) s; got {dt:g}")
    F = transition_matrix(dt)
    xn, Pn = filtering.kf_predict(x, P, F, process_noise(dt, float(random_walk), float(bias_walk)))
    xn[..., :2] += np.asarray(increment, dtype=float)
    return xn, Pn


#: Kalman update in Joseph form (:func:`usblkit.filtering.kf_update`; the old mission name).
ekf_update = filtering.kf_update


@dataclass(frozen=True)
class _SecondOrderSmall:
    """IEKF stop: the step is < 1 mm, or the neglected second-order term of h, ~ K |step|²/S²,
    is < 1 % of the phase noise."""

    K: float  # 2 pi f d / c [rad]
    slant_range: float  # S [m]

    def __call__(self, x_prev: FloatArray, x_new: FloatArray, R: FloatArray) -> bool:
        step = math.hypot(x_new[0] - x_prev[0], x_new[1] - x_prev[1])
        second = self.K * step**2 / (self.slant_range * self.slant_range)
        return step < IEKF_TOL or second < 0.01 * math.sqrt(R[0, 0])


class FilterBank:
    """One iterated EKF and one PCRLB recursion per AUV, advanced together.

    The bank owns its running arrays (``x`` (m, 4), ``P`` and ``bound`` (m, 4, 4)); the
    simulation predicts all AUVs at once each step and updates one AUV per fix.

    Parameters
    ----------
    initial_position : array_like, shape (m, 2)
        The AUVs' own dead-reckoned start positions [m] (the filters' prior means).
    model : DeadReckoningModel
        The dead reckoning the filters assume: Δt [s], q [m/√s], q_b [m/s/√s], and the prior σ
        of position σ_0 [m] and of drift σ_b [m/s].
    sensor : Sensor
        Evaluates each fix's model (:func:`usblkit.mission.usbl_measurement_model`).
    wavenumber_spacing : float
        K = 2πfd/c [rad] (the IEKF's stopping rule).
    """

    def __init__(
        self,
        initial_position: ArrayLike,
        *,
        model: DeadReckoningModel,
        sensor: Sensor,
        wavenumber_spacing: float,
    ) -> None:
        p0 = np.asarray(initial_position, dtype=float)
        m = p0.shape[0]
        self.x = np.zeros((m, 4))
        self.x[:, :2] = p0
        P0 = np.diag([model.initial_sigma**2] * 2 + [model.bias**2] * 2)
        time_step, random_walk, bias_walk = model.time_step, model.random_walk, model.bias_walk
        self.P = np.broadcast_to(P0, (m, 4, 4)).copy()
        self.bound = self.P.copy()  # PCRLB recursion (covariance form)
        self.time_step, self.random_walk, self.bias_walk = time_step, random_walk, bias_walk
        self.F = transition_matrix(time_step)
        self.Q = process_noise(time_step, random_walk, bias_walk)
        self.sensor = sensor
        self.K = wavenumber_spacing

    def predict(self, increment: FloatArray) -> None:
        """Every AUV's filter and bound over one step, with the dead-reckoning increments (m, 2)."""
        self.x, self.P = ekf_predict(
            self.x,
            self.P,
            increment,
            time_step=self.time_step,
            random_walk=self.random_walk,
            bias_walk=self.bias_walk,
        )
        self.bound = filtering.pcrlb_predict(self.bound, self.F, self.Q)

    def update(
        self,
        k: int,
        fix: Fix,
        *,
        slant_range: float,
        true_information: tuple[FloatArray, FloatArray],
    ) -> None:
        """Update AUV k's filter by ``fix`` (iterated EKF) and its bound (information at truth)."""

        def model(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            return self.sensor.model(x, fix)

        self.x[k], self.P[k] = filtering.iterated_update(
            self.x[k].copy(),
            self.P[k],
            fix.z,
            model,
            max_iter=IEKF_MAX_ITER,
            converged=_SecondOrderSmall(self.K, slant_range),
        )
        self.bound[k] = filtering.pcrlb_update(self.bound[k], *true_information)

    def predicted_range(self, k: int, usv_xy: FloatArray, depth: float) -> float:
        """Slant range [m] from the USV to AUV k's estimate at ``depth``."""
        dx, dy = self.x[k, 0] - usv_xy[0], self.x[k, 1] - usv_xy[1]
        return math.sqrt(dx**2 + dy**2 + depth**2)
