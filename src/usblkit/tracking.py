r"""Post-processing of USBL fixes: a Kalman filter and an RTS smoother per target.

Each target's fixes (:class:`usblkit.formats.fieldlog.FixSeries`) are filtered with the 2-D
constant-velocity model (:func:`usblkit.smoothing.constant_velocity`, white acceleration of
spectral density q) at the fix times, with the fix as a direct position measurement
:math:`z = [I\ 0] x + v`, :math:`R = \sigma^2 I` (the fix's accuracy per axis), and smoothed
with the RTS smoother (:func:`usblkit.smoothing.rts_smoother`). The prior is the first fix with
its covariance and a zero velocity of standard deviation ``speed_sigma``.

The measurement is linear in the state (the USBL box has already turned its phases and travel
time into a position), so the EKF of the mission simulation reduces here to the linear filter;
the nonlinear phase model is in :mod:`usblkit.mission`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usblkit import smoothing
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.formats.fieldlog import FixSeries

__all__ = ["Track", "track_fixes", "track_series"]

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
    m0 = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
    P0 = np.diag([sg[0] ** 2, sg[0] ** 2, speed_sigma**2, speed_sigma**2])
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
