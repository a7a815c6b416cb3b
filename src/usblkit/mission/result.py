"""The outcome of a mission simulation: :class:`MissionResult` and its headline summary."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usblkit import consistency, filtering
from usblkit._types import FloatArray
from usblkit.mission.tdma import FIX, NEGATIVE_MARGIN, OUT_OF_RANGE

__all__ = ["MissionResult"]


@dataclass(frozen=True)
class MissionResult:
    """Everything a mission simulation produced (SI units, radians; :func:`simulate_scenario`).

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
            return filtering.nees(self.state_error, self.covariance)
        return filtering.nees(self.position_error, self.covariance[..., :2, :2])

    def summary(self) -> dict[str, Any]:
        """Headline statistics per AUV and overall (SI units).

        The NEES interval is the 95 % χ² interval of the mean NEES for the run's *effective*
        sample size (:func:`usblkit.consistency.nees_interval`): consecutive steps are strongly
        correlated (τ ≈ 80-320 steps at 1 s on the paper scenario), so the interval of N
        independent samples would be ~√τ times too narrow.
        """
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
        nees_stats = _nees_consistency(nees)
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
            **nees_stats,
            "per_auv": per_auv,
        }


def _nees_consistency(nees: FloatArray) -> dict[str, Any]:
    """Effective sample size and the 95 % interval of the mean NEES (2 dof) of one run."""
    try:
        iv = consistency.nees_interval(nees, dof=2, confidence=0.95)
    except ValueError:  # fewer than two finite, varying values per AUV: no interval
        return {
            "nees_autocorrelation_time_steps": [],
            "nees_effective_samples": math.nan,
            "nees_chi2_95_interval_effective_samples": [math.nan, math.nan],
            "nees_consistent_95": None,
        }
    return {
        "nees_autocorrelation_time_steps": list(iv.autocorrelation_time),
        "nees_effective_samples": iv.effective_samples,
        "nees_chi2_95_interval_effective_samples": [iv.lower, iv.upper],
        "nees_consistent_95": iv.consistent,
    }
