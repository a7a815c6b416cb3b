r"""The calibration estimate: weighted nonlinear least squares over the run's pings.

.. math:: \hat\theta = \arg\min_\theta \sum_i \rho\big(\lVert W_i\,(y_i - h_i(\theta))\rVert^2\big),
          \qquad W_i R_i W_i^\mathsf{T} = I

with h and R_i of :mod:`usblkit.calibration.model`, solved by
:func:`scipy.optimize.least_squares` (trust-region reflective, the exact Jacobian, bounds that
keep the misalignment within the model's ±45° and the transponder below the array; ``loss``
any of SciPy's robust losses, applied to each whitened residual). R_i depends weakly on theta
(through the attitude and antenna Jacobians): it is evaluated at the start, then once more at
the first solution and the problem solved again (iteratively reweighted; the second pass
changes the estimate by a small fraction of its standard deviation).

The start is the median of the per-ping fixes of the nominal installation
(:func:`usblkit.usbl.position_from_phases_and_time_at_sea`, ray-traced), zero misalignment,
s = 1 and no lever-arm correction.

Outputs: the estimate, its covariance from the solver's Jacobian at the solution scaled by the
reduced chi-square (a-posteriori), and the CRLB of the same problem (the inverse Fisher
information at the estimate with the stated noise, a-priori). Before solving, the Fisher
information at the start is checked for rank: a pattern that cannot observe the unknowns
raises :class:`~usblkit.calibration.model.UnobservableError` naming the rank and parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from scipy.optimize import least_squares

from usblkit import usbl
from usblkit._types import FloatArray
from usblkit.calibration.model import (
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    CalibrationState,
    Observability,
    Unknowns,
    UnobservableError,
    fisher_information,
    jacobian,
    measurement_covariance,
    observability,
    predict,
    whitening,
)
from usblkit.calibration.records import CalibrationRecords

__all__ = [
    "CalibrationResult",
    "calibrate",
    "check_observable",
    "initial_state",
    "observed_data",
    "with_depth",
]

Loss = Literal["linear", "soft_l1", "huber", "cauchy", "arctan"]


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes
    ----------
    state : CalibrationState
        The estimate (fixed parameters at their given values).
    unknowns : Unknowns
    covariance : ndarray, (p, p)
        A-posteriori covariance: reduced chi-square times (JᵀJ)⁻¹ of the whitened problem at
        the solution (units of :data:`PARAMETER_UNITS`, squared).
    crlb : ndarray, (p, p)
        Inverse Fisher information of the same pattern at the estimate, stated noise.
    chi2_reduced : float
        Sum of squared whitened residuals over (3 N - p) at the solution (1 if the stated noise
        is right).
    start : CalibrationState
        The starting point (the nominal installation).
    residuals_before, residuals_after : ndarray, (N, 3)
        y - h at the start and at the solution ((rad, rad, s) per ping).
    bearing : ndarray, (N,)
        Azimuth of the transponder estimate from each ping's antenna [rad], CCW from east.
    n_pings : int
    evaluations : int
        Model evaluations of the solver (both passes).
    observability : Observability
        Rank of the information at the solution.
    """

    state: CalibrationState
    unknowns: Unknowns
    covariance: FloatArray
    crlb: FloatArray
    chi2_reduced: float
    start: CalibrationState
    residuals_before: FloatArray
    residuals_after: FloatArray
    bearing: FloatArray
    n_pings: int
    evaluations: int
    observability: Observability

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the estimated parameters."""
        return self.unknowns.names

    @property
    def estimate(self) -> FloatArray:
        """The estimated entries of theta, (p,)."""
        return self.state.vector()[self.unknowns.mask]

    @property
    def sigma(self) -> FloatArray:
        """A-posteriori 1σ per estimated parameter, (p,)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def crlb_sigma(self) -> FloatArray:
        """CRLB 1σ per estimated parameter, (p,)."""
        return np.sqrt(np.diag(self.crlb))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (SI; angles also in degrees)."""
        units = dict(zip(PARAMETER_NAMES, PARAMETER_UNITS, strict=True))
        params = {}
        for name, v, s, b in zip(
            self.names, self.estimate, self.sigma, self.crlb_sigma, strict=True
        ):
            entry = {"value": v, "sigma": s, "crlb_sigma": b, "unit": units[name]}
            if units[name] == "rad":
                entry |= {"value_deg": math.degrees(v), "sigma_deg": math.degrees(s),
                          "crlb_sigma_deg": math.degrees(b)}  # fmt: skip
            params[name] = entry
        return {
            "parameters": params,
            "fixed": {
                n: v
                for n, v, k in zip(
                    PARAMETER_NAMES, self.state.vector(), self.unknowns.mask, strict=True
                )
                if not k
            },  # fmt: skip
            "covariance": self.covariance,
            "crlb": self.crlb,
            "chi2_reduced": self.chi2_reduced,
            "n_pings": self.n_pings,
            "evaluations": self.evaluations,
            "rank": self.observability.rank,
            "condition": self.observability.condition,
            "rms_residual_before": _rms(self.residuals_before),
            "rms_residual_after": _rms(self.residuals_after),
        }


def _rms(r: FloatArray) -> dict[str, float]:
    return {
        "phase_x_rad": float(np.sqrt(np.mean(r[:, 0] ** 2))),
        "phase_y_rad": float(np.sqrt(np.mean(r[:, 1] ** 2))),
        "travel_time_s": float(np.sqrt(np.mean(r[:, 2] ** 2))),
    }


def observed_data(records: CalibrationRecords) -> FloatArray:
    """y_i = (Delta phi_x, Delta phi_y, T) of every ping, (N, 3)."""
    return np.concatenate([records.phase_differences, records.travel_time[:, None]], axis=-1)


def initial_state(records: CalibrationRecords, *, depth: float | None = None) -> CalibrationState:
    """The start: median per-ping fix with the nominal installation (``depth`` if known)."""
    s = records.setup
    att = records.attitude
    fix = usbl.position_from_phases_and_time_at_sea(
        records.phase_differences[:, None, :],
        records.travel_time[:, None],
        antenna_xyz=records.antenna,
        array=s.array,
        profile=s.profile,
        attitude=usbl.Attitude(roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2]),
        installation=usbl.Installation(lever_arm=s.lever_arm),
    )[:, 0]
    good = np.all(np.isfinite(fix), axis=-1)
    if np.count_nonzero(good) < 3:
        raise ValueError(
            "records: fewer than 3 pings give a fix with the nominal installation (directions "
            "above the horizon or rays that turn): check the phase columns and the profile"
        )
    xyz = np.median(fix[good], axis=0)
    if depth is not None:
        xyz[2] = depth
    return CalibrationState(tuple(xyz))


def _bounds(records: CalibrationRecords, unknowns: Unknowns) -> tuple[FloatArray, FloatArray]:
    array_depth = float(np.max(records.antenna[:, 2])) + 1e-3
    lo = np.array([-np.inf, -np.inf, array_depth, -0.78, -0.78, -0.78, 0.8, -20.0, -20.0, -20.0])
    hi = np.array([np.inf, np.inf, np.inf, 0.78, 0.78, 0.78, 1.25, 20.0, 20.0, 20.0])
    m = unknowns.mask
    return lo[m], hi[m]


@dataclass(frozen=True)
class _Pass:
    state: CalibrationState
    jac: FloatArray
    cost: float
    nfev: int


def _solve_pass(
    records: CalibrationRecords,
    unknowns: Unknowns,
    start: CalibrationState,
    weights_at: CalibrationState,
    loss: Loss,
    f_scale: float,
) -> _Pass:
    y = observed_data(records)
    W = whitening(measurement_covariance(records, weights_at))
    mask = unknowns.mask
    full0 = start.vector()

    def state_of(p: FloatArray) -> CalibrationState:
        full = full0.copy()
        full[mask] = p
        return CalibrationState.from_vector(full)

    def residual(p: FloatArray) -> FloatArray:
        r = y - predict(records, state_of(p))
        return np.einsum("nij,nj->ni", W, r).ravel()

    def jac(p: FloatArray) -> FloatArray:
        H = jacobian(records, state_of(p))[..., mask]
        return -(W @ H).reshape(-1, int(mask.sum()))

    lo, hi = _bounds(records, unknowns)
    x0 = np.clip(full0[mask], lo + 1e-9, hi - 1e-9)
    sol = least_squares(
        residual, x0, jac=jac, bounds=(lo, hi), method="trf", loss=loss, f_scale=f_scale,
        x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200,
    )  # fmt: skip
    return _Pass(state_of(sol.x), np.asarray(sol.jac), float(sol.cost), int(sol.nfev))


def check_observable(
    records: CalibrationRecords, state: CalibrationState, unknowns: Unknowns, *, rtol: float = 1e-6
) -> Observability:
    """The rank of the pattern's information at ``state``; raise if not full.

    Raises
    ------
    UnobservableError
        Naming the rank and the parameters the pattern cannot separate.
    """
    obs = observability(fisher_information(records, state, unknowns), unknowns.names, rtol=rtol)
    if not obs.full_rank:
        raise UnobservableError(obs)
    return obs


def calibrate(
    records: CalibrationRecords,
    unknowns: Unknowns | None = None,
    *,
    start: CalibrationState | None = None,
    loss: Loss = "linear",
    f_scale: float = 3.0,
) -> CalibrationResult:
    """Estimate the transponder position and the installation from a calibration run.

    Parameters
    ----------
    records : CalibrationRecords
        The pings, with the run set-up (array, profile, noise; the transponder depth when it
        is not estimated).
    unknowns : Unknowns, optional
        What to estimate (default: horizontal position and misalignment; depth known).
    start : CalibrationState, optional
        Starting point (default :func:`initial_state`).
    loss : {"linear", "soft_l1", "huber", "cauchy", "arctan"}
        SciPy's loss on each whitened residual; ``linear`` is the maximum-likelihood estimator
        for Gaussian noise.
    f_scale : float
        Soft margin of a robust loss, in standard deviations.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    UnobservableError
        The pattern's Fisher information is rank-deficient for the unknowns.
    ValueError
        Depth not estimated and not given in the set-up; no usable ping.
    """
    unk = unknowns or Unknowns()
    depth = records.setup.transponder_depth
    if not unk.depth and depth is None and start is None:
        raise ValueError(
            "transponder depth: not estimated (solve for it) and not given (transponder_depth_m)"
        )
    st0 = start or initial_state(records, depth=None if unk.depth else depth)
    check_observable(records, st0, unk)
    first = _solve_pass(records, unk, st0, st0, loss, f_scale)
    second = _solve_pass(records, unk, first.state, first.state, loss, f_scale)
    est = second.state
    p = int(unk.mask.sum())
    dof = max(3 * records.n_pings - p, 1)
    chi2 = 2.0 * second.cost / dof
    obs = check_observable(records, est, unk)
    y = observed_data(records)
    tx = np.asarray(est.transponder)
    bearing = np.arctan2(tx[1] - records.antenna[:, 1], tx[0] - records.antenna[:, 0])
    return CalibrationResult(
        state=est,
        unknowns=unk,
        covariance=np.asarray(chi2 * np.linalg.inv(second.jac.T @ second.jac), dtype=float),
        crlb=np.asarray(np.linalg.inv(fisher_information(records, est, unk)), dtype=float),
        chi2_reduced=chi2,
        start=st0,
        residuals_before=y - predict(records, st0),
        residuals_after=y - predict(records, est),
        bearing=bearing,
        n_pings=records.n_pings,
        evaluations=first.nfev + second.nfev,
        observability=obs,
    )


def with_depth(records: CalibrationRecords, depth: float) -> CalibrationRecords:
    """The records with a known transponder depth [m] in the set-up."""
    return replace(records, setup=replace(records.setup, transponder_depth=depth))
