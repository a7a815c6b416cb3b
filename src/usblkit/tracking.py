r"""Post-processing of USBL fixes: a Kalman filter and an RTS smoother per target.

Each target's fixes (:class:`usblkit.formats.fieldlog.FixSeries`) are filtered with the 2-D
constant-velocity model (:func:`usblkit.smoothing.constant_velocity`, white acceleration of
spectral density q) at the fix times, with the fix as a direct position measurement
:math:`z = [I\ 0] x + v`, :math:`R = \sigma^2 I` (the fix's accuracy per axis), and smoothed
with the RTS smoother (:func:`usblkit.smoothing.rts_smoother`). The prior is the first fix with
its covariance and a zero velocity of standard deviation ``speed_sigma``.

:class:`OnlineTrack` is the same filter one fix at a time (``usblkit live``): the same prior,
model and steps (:func:`usblkit.smoothing.kalman_step`, which
:func:`usblkit.smoothing.kalman_filter`
loops over), so after the same fixes it holds :func:`track_fixes`' filtered estimate; with a
lag L it also gives the fixed-lag smoothed estimate at the oldest fix of the last L seconds
(the RTS pass over that window, [3] of :mod:`usblkit.smoothing` §8.2: exact for the data so
far), and its consistency: the normalised innovation squared
:math:`\epsilon_\nu = \nu^\mathsf{T} S^{-1} \nu`, :math:`\nu = z - H\hat x^-`,
:math:`S = H P^- H^\mathsf{T} + R`, which is χ²(2) for a consistent filter and independent from
fix to fix (the innovations of a Kalman filter are white; Bar-Shalom, Li & Kirubarajan 2001,
§5.4.2), so the mean of the last N is checked against the χ²(2N)/N interval. Its covariance is
also the posterior CRLB of the model: for a linear-Gaussian model the information recursion
equals the Kalman covariance recursion (Tichavský et al. 1998), so σ of the filter is the
PCRLB.

The measurement is linear in the state (the USBL box has already turned its phases and travel
time into a position), so the EKF of the mission simulation reduces here to the linear filter;
the nonlinear phase model is in :mod:`usblkit.mission`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from usblkit import smoothing
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.formats.fieldlog import FixSeries

__all__ = ["OnlineTrack", "Track", "track_fixes", "track_series"]

_H = np.hstack([np.eye(2), np.zeros((2, 2))])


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


def _prior(fix: FloatArray, sigma: float, speed_sigma: float) -> tuple[FloatArray, FloatArray]:
    """The prior of a track: the first fix with its covariance, zero velocity of σ speed_sigma."""
    m0 = np.array([fix[0], fix[1], 0.0, 0.0])
    P0 = np.diag([sigma**2, sigma**2, speed_sigma**2, speed_sigma**2])
    return m0, P0


def track_fixes(
    time: ArrayLike,
    fixes: ArrayLike,
    sigma: ArrayLike,
    *,
    acceleration_psd: float,
    speed_sigma: float = 2.0,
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
    m0, P0 = _prior(z[0], sg[0], speed_sigma)
    # the first fix is the prior itself: measure from the second one on
    ok = np.ones(t.size, dtype=bool)
    ok[0] = False
    f = smoothing.kalman_filter(
        z,
        available=ok,
        model=smoothing.StateSpaceModel(F, Q, _H, R),
        prior_mean=m0,
        prior_covariance=P0,
    )
    return f, smoothing.rts_smoother(f)


def track_series(
    series: Sequence[FixSeries], *, acceleration_psd: float, speed_sigma: float = 2.0
) -> list[Track]:
    """:func:`track_fixes` on every target's fix series."""
    out = []
    for s in series:
        f, sm = track_fixes(
            s.time, s.east_north, s.sigma, acceleration_psd=acceleration_psd,
            speed_sigma=speed_sigma,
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
    nis_window : int
        N, the fixes of the consistency check.
    """

    target: str
    acceleration_psd: float
    speed_sigma: float = 2.0
    lag: float = 0.0
    nis_window: int = 50
    time: float = math.nan
    mean: FloatArray = field(default_factory=lambda: np.full(4, np.nan))
    covariance: FloatArray = field(default_factory=lambda: np.full((4, 4), np.nan))
    fixes: int = 0
    last_fix: FloatArray = field(default_factory=lambda: np.full(2, np.nan))
    last_sigma: float = math.nan
    depth: float = math.nan
    nis: deque[float] = field(default_factory=deque)
    _window: deque[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]] = (
        field(default_factory=deque)
    )

    def update(self, time: float, fix: FloatArray, sigma: float, depth: float = math.nan) -> float:
        """Take one fix (east, north [m], σ per axis [m]) at ``time`` [s], later than the last;
        its NIS (NaN for the first fix, which is the prior)."""
        z = np.asarray(fix, dtype=float)
        nis = math.nan
        if self.fixes == 0:
            x, P = _prior(z, sigma, self.speed_sigma)
            xp, Pp, F = x, P, np.eye(4)
        else:
            dt = time - self.time
            if not dt >= 0.0:
                raise ValueError(f"fix times must be non-decreasing; got {time} after {self.time}")
            Fs, Qs = smoothing.constant_velocity(dt, acceleration_psd=self.acceleration_psd)
            F = np.asarray(Fs)
            R = sigma**2 * np.eye(2)
            xp, Pp, x, P = smoothing.kalman_step(
                self.mean, self.covariance, (F, np.asarray(Qs), np.zeros(4)), (z, _H, R)
            )
            nu = z - _H @ xp
            S = _H @ Pp @ _H.T + R
            nis = float(nu @ np.linalg.solve(S, nu))
            self.nis.append(nis)
            while len(self.nis) > self.nis_window:
                self.nis.popleft()
        self.time, self.mean, self.covariance = float(time), x, P
        self.fixes += 1
        self.last_fix, self.last_sigma, self.depth = z, float(sigma), float(depth)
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
        result = smoothing.FilterResult(xp, Pp, xf, Pf, F[1:])
        sm = smoothing.rts_smoother(result)
        return float(t[0]), sm.mean[0], sm.covariance[0]

    def consistency(self, confidence: float = 0.95) -> tuple[float, float, float]:
        """Mean NIS of the last N fixes and its χ²(2N)/N interval (NaN before two fixes)."""
        n = len(self.nis)
        if n == 0:
            return math.nan, math.nan, math.nan
        from scipy.stats import chi2

        a = 0.5 * (1.0 - confidence)
        lo, hi = chi2.ppf([a, 1.0 - a], 2 * n) / n
        return float(np.mean(self.nis)), float(lo), float(hi)
