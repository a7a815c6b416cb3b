r"""Post-processing of USBL fixes: a Kalman filter and an RTS smoother per target, self-tuned.

Each target's fixes (:class:`usblkit.formats.fieldlog.FixSeries`) are filtered with the 2-D
constant-velocity model (:func:`usblkit.smoothing.constant_velocity`, white acceleration of
spectral density q) at the fix times, with the fix as a direct position measurement
:math:`z = [I\ 0] x + v`, :math:`R = \sigma^2 I` (the fix's accuracy per axis), and smoothed
with the RTS smoother (:func:`usblkit.smoothing.rts_smoother`). The prior is the first fix with
its covariance and a zero velocity of standard deviation ``speed_sigma``.

**Process noise q, estimated per target** (:func:`estimate_acceleration_psd`), on a log grid
(:data:`Q_GRID`, 1e-6..1e2 m²/s³, four values per decade; the filter and the RTS smoother run
once, batched over the grid) refined by the vertex of the parabola in :math:`\log_{10} q`
through the best grid value and its two neighbours. Two criteria:

* ``cv`` (the default): leave-one-out cross-validation of the smoother, the q that minimises
  the mean squared prediction error of each fix from all the others,
  :math:`\frac1N\sum_k \|e_k\|^2`, :math:`e_k = z_k - H\hat x_{k|-k} = R_k C_k^{-1} r_k`,
  :math:`r_k = z_k - H\hat x^s_k`, :math:`C_k = R_k - H P^s_k H^\mathsf{T}` (the deletion
  identity of the linear-Gaussian smoother, [3]; tested against re-running the smoother without
  the fix), among the q whose held-out fixes are consistent with the model: the mean of
  :math:`e_k^\mathsf{T} \operatorname{cov}(e_k)^{-1} e_k = r_k^\mathsf{T} C_k^{-1} r_k` not
  above the upper end of its 95 % interval (:func:`nis_interval`).
* ``ml``: maximum likelihood over the innovations, by the prediction-error decomposition of the
  Kalman filter ([1] §5.2.6, [2] §12.3),
  :math:`\ell(q) = -\tfrac12 \sum_{k \ge 1} (\log\det(2\pi S_k) + \nu_k^\mathsf{T}
  S_k^{-1}\nu_k)`, :math:`S_k = H P_k^- H^\mathsf{T} + R_k`.

Both find q when the constant-velocity model is right (tests: within a factor 1.6 of the true q
on 400 fixes). When it is wrong they differ: on AUVs circling 5 m at 1 m/s seen through 4.8 m
fixes (the shipped example) the likelihood prefers a straight line through the circle (q →
1e-6, smoothed NEES ≈ 50), while the cross-validation follows the turn (q ≈ 0.3-0.6, NEES ≈ 1.8,
within its 95 % interval); hence the default. (Not EM: with one parameter the direct search over
the grid is cheaper and exact to its refinement.)

**Outliers: an innovation gate.** The filter rejects a fix whose normalised innovation squared
:math:`\nu^\mathsf{T} S^{-1} \nu` exceeds the χ²(2) quantile of probability :data:`GATE_PROBABILITY`
(0.9999: 18.4; a fix of the model is rejected once in 10 000); the likelihood is then
re-maximised without the rejected fixes (once) so that an outlier does not inflate q.

**Consistency: the NIS.** For each target, the mean normalised innovation squared of the fixes
used, :math:`\overline{\epsilon} = \frac1N \sum \nu^\mathsf{T} S^{-1} \nu`, is reported with
its 95 % interval under the model, :math:`[\chi^2_{2N}(0.025), \chi^2_{2N}(0.975)] / N` ([1]
§5.4.2): outside it, the model (or the fixes' σ) does not fit.

:class:`OnlineTrack` is the same filter one fix at a time (``usblkit live``): the same prior,
model, gate and steps (:func:`usblkit.smoothing.kalman_step`, which
:func:`usblkit.smoothing.kalman_filter` loops over) with a given q, so after the same fixes it
holds :func:`track_fixes`' filtered estimate; with a lag L it also gives the fixed-lag smoothed
estimate at the oldest fix of the last L seconds (the RTS pass over that window: exact for the
data so far), and the NIS of its last N fixes with :func:`nis_interval`. Its covariance is also
the posterior CRLB of the model: for a linear-Gaussian model the information recursion equals
the Kalman covariance recursion (Tichavský, Muravchik, Nehorai, IEEE Trans. SP 46(5), 1998), so
σ of the filter is the PCRLB of the fixes received.

The measurement is linear in the state (the USBL box has already turned its phases and travel
time into a position), so the EKF of the mission simulation reduces here to the linear filter;
the nonlinear phase model is in :mod:`usblkit.mission`.

References
----------
[1] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, Estimation with Applications to Tracking and
    Navigation, Wiley, 2001.
[2] S. Särkkä, Bayesian Filtering and Smoothing, Cambridge University Press,
    2013.
[3] P. de Jong, "A cross-validation filter for time series models", Biometrika 75(3),
    594-600, 1988. doi:10.1093/biomet/75.3.594
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from usblkit import smoothing
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.formats.fieldlog import FixSeries

__all__ = [
    "OnlineTrack",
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
        if self.nis is None:
            return math.nan, (math.nan, math.nan), 0
        nis = np.asarray(self.nis, dtype=float)
        rejected = np.zeros(nis.shape, bool) if self.rejected is None else self.rejected
        used = np.isfinite(nis) & ~rejected
        if not np.any(used):
            return math.nan, (math.nan, math.nan), 0
        n = int(np.sum(used))
        return float(np.mean(nis[used])), nis_interval(n), n


def nis_interval(n: int, dim: int = 2, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided interval of the mean of n χ²(dim) variables (module docstring)."""
    a = 0.5 * (1.0 - probability)
    lo, hi = stats.chi2.ppf([a, 1.0 - a], dim * n) / n
    return float(lo), float(hi)


def _prior(z: FloatArray, sg: FloatArray, speed_sigma: float) -> tuple[FloatArray, FloatArray]:
    m0 = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
    P0 = np.diag([sg[0] ** 2, sg[0] ** 2, speed_sigma**2, speed_sigma**2])
    return m0, P0


def _batched_filter(
    t: FloatArray, z: FloatArray, sg: FloatArray, use: np.ndarray, q: FloatArray,
    speed_sigma: float,
) -> tuple[FloatArray, smoothing.FilterResult]:  # fmt: skip
    """The filter for every q at once (batched over the grid): ℓ(q) of the module docstring
    and the FilterResult with a leading q axis (for the batched RTS smoother)."""
    m0, P0 = _prior(z, sg, speed_sigma)
    F, Q1 = smoothing.constant_velocity(np.diff(t), acceleration_psd=1.0)
    nq, T = q.size, t.size
    x = np.broadcast_to(m0, (nq, 4)).copy()
    P = np.broadcast_to(P0, (nq, 4, 4)).copy()
    xp, xf = np.empty((nq, T, 4)), np.empty((nq, T, 4))
    Pp, Pf = np.empty((nq, T, 4, 4)), np.empty((nq, T, 4, 4))
    xp[:, 0] = xf[:, 0] = x
    Pp[:, 0] = Pf[:, 0] = P
    ll = np.zeros(nq)
    qq = q[:, None, None]
    eye = np.eye(2)
    for k in range(1, T):  # the filter's recursion; batched over the q grid
        Fk = F[k - 1]
        x = x @ Fk.T
        P = Fk @ P @ Fk.T + qq * Q1[k - 1]
        xp[:, k], Pp[:, k] = x, P
        if use[k]:
            S = P[:, :2, :2] + sg[k] ** 2 * eye
            nu = z[k] - x[:, :2]
            det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
            adj = np.stack(
                [np.stack([S[:, 1, 1], -S[:, 0, 1]], -1), np.stack([-S[:, 1, 0], S[:, 0, 0]], -1)],
                -2,
            )
            Si = adj / det[:, None, None]
            w = np.einsum("qij,qj->qi", Si, nu)
            ll -= 0.5 * (np.log(det) + np.einsum("qi,qi->q", nu, w) + 2.0 * math.log(2.0 * math.pi))
            K = np.einsum("qij,qjk->qik", P[:, :, :2], Si)  # P Hᵀ S⁻¹, (q, 4, 2)
            x = x + np.einsum("qij,qj->qi", K, nu)
            P = P - K @ P[:, :2, :]
            P = 0.5 * (P + np.swapaxes(P, -1, -2))
        xf[:, k], Pf[:, k] = x, P
    Fb = np.broadcast_to(F, (nq, *F.shape))
    return ll, smoothing.FilterResult(xp, Pp, xf, Pf, Fb)


def _cv_score(
    z: FloatArray, sg: FloatArray, use: np.ndarray, sm: smoothing.SmootherResult
) -> tuple[FloatArray, FloatArray]:
    r"""Mean squared leave-one-out residual of the fixes used and their mean normalised square
    :math:`r^\mathsf{T} C^{-1} r`, for every q (module docstring)."""
    r = z - sm.mean[..., :2]  # (q, T, 2)
    R = sg[:, None, None] ** 2 * np.eye(2)
    C = R - sm.covariance[..., :2, :2]  # covariance of the smoothed residual
    w = np.linalg.solve(C, r[..., None])[..., 0]
    e = np.einsum("tij,qtj->qti", R, w)
    k = np.flatnonzero(use)
    k = k[k > 0]  # the first fix is the prior, not a measurement
    mse = np.mean(np.sum(e[:, k] ** 2, axis=-1), axis=-1)
    nis = np.mean(np.sum(r[:, k] * w[:, k], axis=-1), axis=-1)
    return np.asarray(mse, dtype=float), np.asarray(nis, dtype=float)


def _refine(grid: FloatArray, score: FloatArray) -> float:
    """The vertex of the parabola in log10 q through the best grid point and its neighbours."""
    lg = np.log10(grid)
    i = int(np.argmax(score))
    if i == 0 or i == lg.size - 1:
        return float(grid[i])
    y0, y1, y2 = score[i - 1], score[i], score[i + 1]
    h = lg[1] - lg[0]
    denom = y0 - 2.0 * y1 + y2
    shift = 0.5 * h * (y0 - y2) / denom if denom < 0 else 0.0
    return float(10.0 ** (lg[i] + np.clip(shift, -h, h)))


#: Largest number of (q, fix) pairs filtered at once (memory: ~0.8 kB each).
_BATCH = 200_000


def estimate_acceleration_psd(
    time: ArrayLike, fixes: ArrayLike, sigma: ArrayLike, *, speed_sigma: float = 2.0,
    use: ArrayLike | None = None, method: str = "cv",
) -> float:  # fmt: skip
    """The process noise q [m²/s³] of one target's fixes (module docstring).

    Parameters
    ----------
    time, fixes, sigma : array_like, shapes (N,), (N, 2), (N,)
        As :func:`track_fixes`.
    speed_sigma : float
        Prior σ of each velocity component [m/s].
    use : array_like of bool, shape (N,), optional
        The fixes that enter the score (default all).
    method : {"cv", "ml"}
        ``cv``: the smallest leave-one-out prediction error of the smoother; ``ml``: the
        largest likelihood of the innovations.

    Returns
    -------
    float
        q̂ in [1e-6, 1e2]; the grid's end when the optimum is there (fewer than 3 fixes:
        1e-2).
    """
    if method not in ("cv", "ml"):
        raise ValueError(f"method must be 'cv' or 'ml'; got {method!r}")
    t = np.asarray(time, dtype=float)
    z = np.asarray(fixes, dtype=float)
    sg = check_positive("sigma", sigma, unit="m")
    u = np.ones(t.size, dtype=bool) if use is None else np.asarray(use, dtype=bool)
    if int(np.sum(u[1:])) < 2:
        return 1e-2
    chunk = max(1, _BATCH // max(t.size, 1))
    score = np.empty(Q_GRID.size)
    cv_nis = np.empty(Q_GRID.size)
    for j in range(0, Q_GRID.size, chunk):  # chunks of the grid: bounded memory
        qs = Q_GRID[j : j + chunk]
        ll, f = _batched_filter(t, z, sg, u, qs, speed_sigma)
        if method == "ml":
            score[j : j + chunk] = ll
        else:
            mse, nis = _cv_score(z, sg, u, smoothing.rts_smoother(f))
            score[j : j + chunk], cv_nis[j : j + chunk] = -mse, nis
    if method == "cv":
        # only the q under which the held-out fixes are consistent are candidates
        upper = nis_interval(int(np.sum(u[1:])))[1]
        ok = cv_nis <= upper
        if np.any(ok) and not np.all(ok):
            score = np.where(ok, score, -np.inf)
            first = int(np.argmax(ok))
            if first > 0 and score[first] >= np.max(score):
                return float(Q_GRID[first])  # the optimum is at the boundary of the candidates
    return _refine(Q_GRID, score)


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
    method: str = "cv",
) -> list[Track]:
    """:func:`track_fixes` on every target's fix series.

    ``acceleration_psd`` None (the default) estimates q per target by ``method`` (module
    docstring), else uses the given q for all; ``gate`` is the NIS gate (default the χ²(2)
    quantile of :data:`GATE_PROBABILITY`; None: no gate).
    """
    out = []
    for s in series:  # a short loop over the targets
        q = acceleration_psd
        if q is None:
            q = estimate_acceleration_psd(
                s.time, s.east_north, s.sigma, speed_sigma=speed_sigma, method=method
            )
        f, sm = track_fixes(
            s.time, s.east_north, s.sigma, acceleration_psd=q, speed_sigma=speed_sigma,
            gate=gate,
        )  # fmt: skip
        if acceleration_psd is None and f.rejected is not None and np.any(f.rejected):
            use = ~f.rejected
            q = estimate_acceleration_psd(
                s.time, s.east_north, s.sigma, speed_sigma=speed_sigma, use=use, method=method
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


@dataclass
class OnlineTrack:
    """:func:`track_fixes`' filter one fix at a time, with a fixed-lag smoother and its NIS
    (module docstring).

    Attributes
    ----------
    target : str
    acceleration_psd : float
        q [m²/s³].
    speed_sigma : float
        Prior σ of each velocity component [m/s].
    lag : float
        L [s] of the fixed-lag smoother (0: none).
    gate : float or None
        The innovation gate (:data:`GATE`, as ``track``; None: none).
    nis_window : int
        N, the fixes of the consistency check.
    """

    target: str
    acceleration_psd: float
    speed_sigma: float = 2.0
    lag: float = 0.0
    gate: float | None = GATE
    nis_window: int = 50
    time: float = math.nan
    mean: FloatArray = field(default_factory=lambda: np.full(4, np.nan))
    covariance: FloatArray = field(default_factory=lambda: np.full((4, 4), np.nan))
    fixes: int = 0
    rejected: int = 0
    depth: float = math.nan
    nis: deque[float] = field(default_factory=deque)
    _window: deque[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = (
        field(default_factory=deque)
    )

    def update(self, time: float, fix: FloatArray, sigma: float, depth: float = math.nan) -> float:
        """Take one fix (east, north [m], σ per axis [m]) at ``time`` [s], not earlier than the
        last; its NIS (NaN for the first fix, which is the prior)."""
        z = np.asarray(fix, dtype=float)
        nis, rejected = math.nan, False
        if self.fixes == 0:
            x, P = _prior(z[None], np.array([sigma]), self.speed_sigma)
            xp, Pp, F = x, P, np.eye(4)
        else:
            dt = time - self.time
            if not dt >= 0.0:
                raise ValueError(f"fix times must be non-decreasing; got {time} after {self.time}")
            Fs, Qs = smoothing.constant_velocity(dt, acceleration_psd=self.acceleration_psd)
            F = np.asarray(Fs)
            R = sigma**2 * np.eye(2)
            xp, Pp, x, P, nis, rejected = smoothing.kalman_step(
                self.mean, self.covariance, (F, np.asarray(Qs), np.zeros(4)), (z, _H, R),
                gate=self.gate,
            )  # fmt: skip
            self.rejected += rejected
            if not rejected:
                self.nis.append(nis)
                while len(self.nis) > self.nis_window:
                    self.nis.popleft()
        self.time, self.mean, self.covariance = float(time), x, P
        self.fixes += 1
        self.depth = float(depth)
        if self.lag > 0.0:
            self._window.append((float(time), xp, Pp, x, P, F))
            while self._window and self._window[0][0] < time - self.lag:
                self._window.popleft()
        return nis

    def smoothed(self) -> tuple[float, FloatArray, FloatArray]:
        """The fixed-lag estimate: (time [s], mean (4,), covariance (4, 4)) at the oldest fix of
        the last ``lag`` seconds, from every fix so far (the filtered one without a lag)."""
        if self.lag <= 0.0 or len(self._window) < 2:
            return self.time, self.mean, self.covariance
        t, xp, Pp, xf, Pf, F = (np.asarray(a) for a in zip(*self._window, strict=True))
        sm = smoothing.rts_smoother(smoothing.FilterResult(xp, Pp, xf, Pf, F[1:]))
        return float(t[0]), sm.mean[0], sm.covariance[0]

    def consistency(self, probability: float = 0.95) -> tuple[float, float, float]:
        """Mean NIS of the last N fixes used and its interval (:func:`nis_interval`; NaN before
        one)."""
        n = len(self.nis)
        if n == 0:
            return math.nan, math.nan, math.nan
        lo, hi = nis_interval(n, 2, probability)
        return float(np.mean(self.nis)), lo, hi
