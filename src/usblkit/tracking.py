r"""Post-processing of USBL fixes: a Kalman filter and an RTS smoother per target, self-tuned.

Each target's fixes (:class:`usblkit.formats.fieldlog.FixSeries`) are filtered with the 2-D
constant-velocity model (:func:`usblkit.smoothing.constant_velocity`, white acceleration of
spectral density q) at the fix times, with the fix as a direct position measurement
:math:`z = [I\ 0] x + v`, :math:`R = \sigma^2 I` (the fix's accuracy per axis), and smoothed
with the RTS smoother (:func:`usblkit.smoothing.rts_smoother`). The prior is the first fix with
its covariance and a zero velocity of standard deviation ``speed_sigma``.

**Process noise q, by maximum likelihood over the innovations** (:func:`estimate_acceleration_psd`):
by default q is the maximiser of the log-likelihood of the fixes given q, by the
prediction-error decomposition of the Kalman filter ([1] §5.2.6, [2] §12.3),

.. math::
    \ell(q) = -\tfrac12 \sum_{k \ge 1} \bigl(\log\det(2\pi S_k) + \nu_k^\mathsf{T} S_k^{-1}
    \nu_k\bigr), \quad S_k = H P_k^- H^\mathsf{T} + R_k,

evaluated for 33 values of q on a log grid (:data:`Q_GRID`, 1e-6..1e2 m²/s³, four per decade)
in one run batched over the grid, then refined by the vertex of the parabola in
:math:`\log_{10} q` through the best grid point and its two neighbours. (Not EM: the one
parameter makes the direct maximisation cheaper and exact to the grid's refinement.)

**Outliers: an innovation gate.** The filter rejects a fix whose normalised innovation squared
:math:`\nu^\mathsf{T} S^{-1} \nu` exceeds the χ²(2) quantile of probability :data:`GATE_PROBABILITY`
(0.9999: 18.4; a fix of the model is rejected once in 10 000); the likelihood is then
re-maximised without the rejected fixes (once) so that an outlier does not inflate q.

**Consistency: the NIS.** For each target, the mean normalised innovation squared of the fixes
used, :math:`\overline{\epsilon} = \frac1N \sum \nu^\mathsf{T} S^{-1} \nu`, is reported with
its 95 % interval under the model, :math:`[\chi^2_{2N}(0.025), \chi^2_{2N}(0.975)] / N` ([1]
§5.4.2): outside it, the model (or the fixes' σ) does not fit.

The measurement is linear in the state (the USBL box has already turned its phases and travel
time into a position), so the EKF of the mission simulation reduces here to the linear filter;
the nonlinear phase model is in :mod:`usblkit.mission`.

References
----------
[1] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, Estimation with Applications to Tracking and
    Navigation, Wiley, 2001.
[2] S. Särkkä, Bayesian Filtering and Smoothing, Cambridge University Press, 2013.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from usblkit import smoothing
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.formats.fieldlog import FixSeries

__all__ = [
    "GATE_PROBABILITY",
    "Q_GRID",
    "Track",
    "estimate_acceleration_psd",
    "nis_interval",
    "track_fixes",
    "track_series",
]

_H = np.hstack([np.eye(2), np.zeros((2, 2))])
#: The grid of q [m²/s³] the likelihood is evaluated on (then refined).
Q_GRID = np.logspace(-6.0, 2.0, 33)
#: Probability of the χ²(2) innovation gate.
GATE_PROBABILITY = 0.9999
GATE = float(stats.chi2.ppf(GATE_PROBABILITY, 2))


@dataclass(frozen=True, eq=False)
class Track:
    """Filtered and smoothed track of one target at its fix times (N fixes).

    Attributes
    ----------
    target : str
    time : (N,) [s]
    fixes : (N, 2) raw fix positions (east, north) [m]; ``sigma`` (N,) their σ per axis [m]
    depth : (N,) [m]
    filtered, smoothed : (N, 4) [x, y, v_x, v_y] [m, m/s]
    filtered_covariance, smoothed_covariance : (N, 4, 4)
    acceleration_psd : float
        The q used [m²/s³].
    q_estimated : bool
        Whether q was estimated (module docstring) or given.
    nis : (N,)
        Normalised innovation squared of each fix (NaN for the first, the prior).
    rejected : (N,) bool
        Fixes the innovation gate rejected.
    """

    target: str
    time: FloatArray
    fixes: FloatArray
    sigma: FloatArray
    depth: FloatArray
    filtered: FloatArray
    filtered_covariance: FloatArray
    smoothed: FloatArray
    smoothed_covariance: FloatArray
    acceleration_psd: float = math.nan
    q_estimated: bool = False
    nis: FloatArray | None = None
    rejected: np.ndarray | None = None

    def mean_nis(self) -> tuple[float, tuple[float, float], int]:
        """(mean NIS of the fixes used, its 95 % interval, their number) (module docstring)."""
        used = np.isfinite(self.nis) & ~self.rejected if self.nis is not None else None
        if used is None or not np.any(used):
            return math.nan, (math.nan, math.nan), 0
        n = int(np.sum(used))
        return float(np.mean(self.nis[used])), nis_interval(n), n


def nis_interval(n: int, dim: int = 2, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided interval of the mean of n χ²(dim) variables (module docstring)."""
    a = 0.5 * (1.0 - probability)
    lo, hi = stats.chi2.ppf([a, 1.0 - a], dim * n) / n
    return float(lo), float(hi)


def _prior(z: FloatArray, sg: FloatArray, speed_sigma: float) -> tuple[FloatArray, FloatArray]:
    m0 = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
    P0 = np.diag([sg[0] ** 2, sg[0] ** 2, speed_sigma**2, speed_sigma**2])
    return m0, P0


def _log_likelihood(
    t: FloatArray, z: FloatArray, sg: FloatArray, use: np.ndarray, q: FloatArray,
    speed_sigma: float,
) -> FloatArray:  # fmt: skip
    """ℓ(q) of the module docstring for every q at once (the filter batched over q)."""
    m0, P0 = _prior(z, sg, speed_sigma)
    F, Q1 = smoothing.constant_velocity(np.diff(t), acceleration_psd=1.0)
    nq = q.size
    x = np.broadcast_to(m0, (nq, 4)).copy()
    P = np.broadcast_to(P0, (nq, 4, 4)).copy()
    ll = np.zeros(nq)
    qq = q[:, None, None]
    for k in range(1, t.size):  # the filter's recursion; batched over the q grid
        Fk = F[k - 1]
        x = x @ Fk.T
        P = Fk @ P @ Fk.T + qq * Q1[k - 1]
        if not use[k]:
            continue
        S = P[:, :2, :2] + sg[k] ** 2 * np.eye(2)
        nu = z[k] - x[:, :2]
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        Si = np.stack([np.stack([S[:, 1, 1], -S[:, 0, 1]], -1),
                       np.stack([-S[:, 1, 0], S[:, 0, 0]], -1)], -2) / det[:, None, None]  # fmt: skip
        w = np.einsum("qij,qj->qi", Si, nu)
        ll -= 0.5 * (np.log(det) + np.einsum("qi,qi->q", nu, w) + 2.0 * math.log(2.0 * math.pi))
        K = np.einsum("qij,qjk->qik", P[:, :, :2], Si)  # P Hᵀ S⁻¹, (q, 4, 2)
        x = x + np.einsum("qij,qj->qi", K, nu)
        P = P - K @ P[:, :2, :]
        P = 0.5 * (P + np.swapaxes(P, -1, -2))
    return ll


def estimate_acceleration_psd(
    time: ArrayLike, fixes: ArrayLike, sigma: ArrayLike, *, speed_sigma: float = 2.0,
    use: ArrayLike | None = None,
) -> float:  # fmt: skip
    """The maximum-likelihood q [m²/s³] of one target's fixes (module docstring).

    Parameters
    ----------
    time, fixes, sigma : array_like, shapes (N,), (N, 2), (N,)
        As :func:`track_fixes`.
    speed_sigma : float
        Prior σ of each velocity component [m/s].
    use : array_like of bool, shape (N,), optional
        The fixes that enter the likelihood (default all).

    Returns
    -------
    float
        q̂ in [1e-6, 1e2]; the grid's end when the maximum is there (fewer than 3 fixes:
        the grid's geometric middle, 1e-2).
    """
    t = np.asarray(time, dtype=float)
    z = np.asarray(fixes, dtype=float)
    sg = check_positive("sigma", sigma, unit="m")
    u = np.ones(t.size, dtype=bool) if use is None else np.asarray(use, dtype=bool)
    if int(np.sum(u[1:])) < 2:
        return 1e-2
    lg = np.log10(Q_GRID)
    ll = _log_likelihood(t, z, sg, u, Q_GRID, speed_sigma)
    i = int(np.argmax(ll))
    if i == 0 or i == lg.size - 1:
        return float(Q_GRID[i])
    y0, y1, y2 = ll[i - 1], ll[i], ll[i + 1]
    h = lg[1] - lg[0]
    denom = y0 - 2.0 * y1 + y2
    shift = 0.5 * h * (y0 - y2) / denom if denom < 0 else 0.0
    return float(10.0 ** (lg[i] + np.clip(shift, -h, h)))


def track_fixes(
    time: ArrayLike,
    fixes: ArrayLike,
    sigma: ArrayLike,
    *,
    acceleration_psd: float,
    speed_sigma: float = 2.0,
    gate: float | None = None,
) -> tuple[smoothing.FilterResult, smoothing.SmootherResult]:
    """Filter and smooth one target's position fixes (module docstring).

    Parameters
    ----------
    time : array_like, shape (N,)
        Fix times [s], non-decreasing.
    fixes : array_like, shape (N, 2)
        Positions (east, north) [m].
    sigma : array_like, shape (N,)
        Standard deviation per axis of each fix [m], > 0.
    acceleration_psd : float
        q [m²/s³].
    speed_sigma : float
        Prior standard deviation of each velocity component [m/s].
    gate : float, optional
        Innovation gate on the NIS (:func:`usblkit.smoothing.kalman_filter`); None: no gate.

    Returns
    -------
    FilterResult, SmootherResult
    """
    t = np.asarray(time, dtype=float)
    z = np.asarray(fixes, dtype=float)
    sg = check_positive("sigma", sigma, unit="m")
    check_nonnegative("speed_sigma", speed_sigma, unit="m/s")
    dt = np.diff(t)
    if t.size == 0 or np.any(dt < 0):
        raise ValueError("fix times must be non-empty and non-decreasing")
    F, Q = smoothing.constant_velocity(dt, acceleration_psd=acceleration_psd)
    R = sg[:, None, None] ** 2 * np.eye(2)
    m0, P0 = _prior(z, sg, speed_sigma)
    # the first fix is the prior itself: measure from the second one on
    ok = np.ones(t.size, dtype=bool)
    ok[0] = False
    f = smoothing.kalman_filter(
        z,
        available=ok,
        model=smoothing.StateSpaceModel(F, Q, _H, R),
        prior_mean=m0,
        prior_covariance=P0,
        gate=gate,
    )
    return f, smoothing.rts_smoother(f)


def track_series(
    series: Sequence[FixSeries],
    *,
    acceleration_psd: float | None = None,
    speed_sigma: float = 2.0,
    gate: float | None = GATE,
) -> list[Track]:
    """:func:`track_fixes` on every target's fix series.

    ``acceleration_psd`` None (the default) estimates q per target (module docstring), else
    uses the given q for all; ``gate`` is the NIS gate (default the χ²(2) quantile of
    :data:`GATE_PROBABILITY`; None: no gate).
    """
    out = []
    for s in series:  # a short loop over the targets
        q = acceleration_psd
        if q is None:
            q = estimate_acceleration_psd(s.time, s.east_north, s.sigma, speed_sigma=speed_sigma)
        f, sm = track_fixes(
            s.time, s.east_north, s.sigma, acceleration_psd=q, speed_sigma=speed_sigma,
            gate=gate,
        )  # fmt: skip
        if acceleration_psd is None and f.rejected is not None and np.any(f.rejected):
            use = ~f.rejected
            q = estimate_acceleration_psd(
                s.time, s.east_north, s.sigma, speed_sigma=speed_sigma, use=use
            )
            f, sm = track_fixes(
                s.time, s.east_north, s.sigma, acceleration_psd=q, speed_sigma=speed_sigma,
                gate=gate,
            )  # fmt: skip
        out.append(
            Track(
                s.target,
                s.time,
                s.east_north,
                s.sigma,
                s.depth,
                f.filtered_mean,
                f.filtered_covariance,
                sm.mean,
                sm.covariance,
                float(q),
                acceleration_psd is None,
                f.innovation_nis,
                f.rejected,
            )  # fmt: skip
        )
    return out
