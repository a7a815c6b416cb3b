"""The result of a Monte Carlo run: :class:`TrialResult`, statistics of one estimator."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.usbl import UsblArray

__all__ = ["TrialResult"]


def _det(c: FloatArray) -> FloatArray:
    """det of (..., D, D): the 2x2 formula for D = 2, else LAPACK."""
    if c.shape[-1] == 2:
        return c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] ** 2
    return np.asarray(np.linalg.det(c), dtype=float)


@dataclass(frozen=True)
class TrialResult:
    """Monte Carlo statistics of one estimator over a batch of P geometries ("points").

    E is the number of estimates per sample: m for the per-AUV estimators (one per AUV), 1 for
    ``"shared-offset"``. Errors are estimate - truth of the AUV position [m], D components:
    horizontal (D = 2) for the paper's estimators, east, north and depth (D = 3) for the
    ``"sea-*"`` models.

    Attributes
    ----------
    estimator : str
    n_samples : int
        Monte Carlo samples per point (before dropping failures, see ``n_failed``).
    seed, block_size : int
        Define the random streams (with the layout); see the module docstring.
    usv_xy : ndarray, shape (P, 2)
        USV positions [m].
    auv_xyz : ndarray, shape (P, m, 3)
        AUV positions [m].
    array : usblkit.usbl.UsblArray
        The run's array (f [Hz], d [m], c [m/s]).
    phase_noise, timing_noise : float
        The run's noise [rad], [s].
    n_valid : ndarray of int, shape (P, E)
        Samples that entered the statistics of each estimate.
    bias : ndarray, shape (P, E, D)
        Sample mean error [m].
    covariance : ndarray, shape (P, E, D, D)
        Sample covariance of the error (ddof = 1) [m²].
    bound_covariance : ndarray, shape (P, E, D, D)
        The CRLB the estimator should meet [m²] (:func:`usblkit.montecarlo.bound_covariance`;
        at sea with the nuisance terms).
    point_error_sq : ndarray, shape (P,)
        epsilon_p² = trace of the covariance (var x + var y [+ var z]), averaged over the E
        estimates [m²].
    bound : ndarray, shape (P,)
        trace of ``bound_covariance``, averaged over the E estimates [m²].
    ratio : ndarray, shape (P,)
        ``point_error_sq / bound``; 1 for an efficient estimator.
    ratio_std_error : ndarray, shape (P,)
        Standard error of ``ratio`` estimated from the sample (see
        :func:`usblkit.montecarlo.run_trials`).
    n_failed : ndarray of int, shape (P,)
        Samples dropped, summed over the E estimates: ``"known-depth"`` where noise puts the
        direction at or above the horizon (a² + b² >= 1), ``"shared-offset"`` where Gauss-Newton
        did not converge in ``max_iter`` steps, ``"sea-*"`` where a fix has no ray. ``"range"``
        never fails.
    """

    estimator: str
    n_samples: int
    seed: int
    block_size: int
    usv_xy: FloatArray
    auv_xyz: FloatArray
    array: UsblArray
    phase_noise: float
    timing_noise: float
    n_valid: np.ndarray
    bias: FloatArray
    covariance: FloatArray
    bound_covariance: FloatArray
    point_error_sq: FloatArray
    bound: FloatArray
    ratio: FloatArray
    ratio_std_error: FloatArray
    n_failed: np.ndarray
    fourth_central_moment: FloatArray = field(repr=False)

    @property
    def n_points(self) -> int:
        """P, the number of geometries."""
        return int(self.auv_xyz.shape[0])

    @property
    def n_auv(self) -> int:
        """m, AUVs per geometry."""
        return int(self.auv_xyz.shape[1])

    @property
    def horizontal_distance(self) -> FloatArray:
        """Mean over the AUVs of their horizontal distance from the USV, shape (P,) [m]."""
        q = self.auv_xyz[..., :2] - self.usv_xy[:, None, :]
        return np.hypot(q[..., 0], q[..., 1]).mean(axis=-1)

    @property
    def depth(self) -> FloatArray:
        """Mean AUV depth, shape (P,) [m]."""
        return self.auv_xyz[..., 2].mean(axis=-1)

    @property
    def dims(self) -> int:
        """D, the components of the errors (2 or 3)."""
        return int(self.bias.shape[-1])

    @property
    def bias_norm(self) -> FloatArray:
        """Largest ‖bias‖ over the E estimates, shape (P,) [m]."""
        b = self.bias
        if self.dims == 2:
            return np.hypot(b[..., 0], b[..., 1]).max(axis=-1)
        return np.sqrt((b * b).sum(axis=-1)).max(axis=-1)

    @property
    def mean_square_error(self) -> FloatArray:
        """E‖e‖² (bias included), averaged over the E estimates, shape (P,) [m²].

        What a biased processor pays (e.g. ``"sea-straight"`` in refracting water).
        """
        n = self.n_valid
        tr = np.trace(self.covariance, axis1=-2, axis2=-1) * (n - 1.0) / n
        return (tr + (self.bias * self.bias).sum(axis=-1)).mean(axis=-1)

    @property
    def point_error(self) -> FloatArray:
        """epsilon_p = sqrt(point_error_sq), shape (P,) [m]."""
        return np.sqrt(self.point_error_sq)

    @property
    def point_error_std_error(self) -> FloatArray:
        """Standard error of ``point_error`` (delta method: SE(eps²) / (2 eps)) [m]."""
        return self.ratio_std_error * self.bound / (2.0 * self.point_error)

    @property
    def bound_point_error(self) -> FloatArray:
        """sqrt(bound), the bound on epsilon_p, shape (P,) [m]."""
        return np.sqrt(self.bound)

    @property
    def log10_det_information(self) -> FloatArray:
        """Empirical lg det of the information, -log10 det(covariance), shape (P, E)."""
        return -np.log10(_det(self.covariance))

    @property
    def log10_det_information_std_error(self) -> FloatArray:
        """Standard error of ``log10_det_information`` for Gaussian errors: sqrt(4/n)/ln 10."""
        return np.sqrt(4.0 / self.n_valid) / math.log(10.0)

    @property
    def bound_log10_det_information(self) -> FloatArray:
        """lg det of the bound's information, -log10 det(bound_covariance), shape (P, E)."""
        return -np.log10(_det(self.bound_covariance))

    def to_records(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per point.

        Keys: ``horizontal_distance_m``, ``depth_m``, ``n_auv``, ``point_error_sq_m2``,
        ``bound_m2``, ``ratio``, ``ratio_std_error``, ``bias_m`` (largest ‖bias‖ over the
        estimates), ``n_failed``. Statistics without valid samples are None.
        """
        p, z, b = self.horizontal_distance, self.depth, self.bias_norm

        def num(x: float) -> float | None:  # NaN (no valid samples) -> None, valid JSON
            return float(x) if math.isfinite(x) else None

        return [
            {
                "horizontal_distance_m": float(p[i]),
                "depth_m": float(z[i]),
                "n_auv": self.n_auv,
                "point_error_sq_m2": num(self.point_error_sq[i]),
                "bound_m2": float(self.bound[i]),
                "ratio": num(self.ratio[i]),
                "ratio_std_error": num(self.ratio_std_error[i]),
                "bias_m": num(b[i]),
                "n_failed": int(self.n_failed[i]),
            }
            for i in range(self.n_points)
        ]
