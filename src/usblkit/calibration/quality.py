r"""Quality of a calibration as crews read it: by heading cluster, the residual scatter and the
vendors' site warnings.

**Heading clusters.** The pings are grouped by the vessel's heading into the eight compass
sectors of 45° (N, NE, ... NW; clockwise from north, as crews name them). For each sector: the
number of pings, the RMS and the mean of the whitened residuals W_i (y_i - h_i(θ̂)) per
component (phase x, phase y, travel time; RMS 1 and mean 0 within 1/sqrt(n) when the model and
the stated noise are right), and the transponder as the sector's pings fix it: the mean of the
per-ping fixes minus the estimate (east, north, depth) with the nominal installation (before)
and the calibrated one (after), and the spread of the fixes after. A good calibration fixes
the transponder at the same place from every heading; a residual misalignment shows as
offsets that turn with the heading (a yaw error: along-track ones of opposite sign on
opposite headings).

**Residual scatter.** Over all pings: the residual RMS per component before and after, the
whitened residuals' mean, standard deviation, largest absolute value and share beyond 3
(0.27 % for Gaussian noise), and the scatter of the per-ping fixes after the calibration about
the estimate (standard deviation per axis and the horizontal DRMS).

**Site warnings** (the vendors' advice: Kongsberg HiPAP and Sonardyne CASIUS manuals): lines
farther than half the water depth from the transponder (the elevation gets low, refraction
and the sound-speed error grow) and water shallower than 50 m. The water depth is taken as
the transponder's depth (a seabed transponder).

The per-ping fix with a sound-speed scale s: a uniform scale leaves the rays unchanged and
divides the phases and the time by s (:mod:`usblkit.calibration.model`), so the fix of
(s Δφ, s T) in the nominal profile is the fix in the scaled water.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import usbl
from usblkit._types import FloatArray
from usblkit.calibration.model import CalibrationState, measurement_covariance, whitening
from usblkit.calibration.records import CalibrationRecords
from usblkit.calibration.solve import CalibrationResult, observed_data

__all__ = [
    "MIN_DEPTH",
    "SECTORS",
    "CalibrationQuality",
    "HeadingCluster",
    "ResidualReport",
    "calibration_quality",
    "compass_heading",
    "farthest_distance",
    "site_warnings",
]

#: the compass sectors of the clusters, centred every 45° clockwise from north
SECTORS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
#: the shallowest water the vendors calibrate in [m]
MIN_DEPTH = 50.0


def compass_heading(heading: FloatArray) -> FloatArray:
    """Heading [rad, CCW from east] as a compass heading [deg, clockwise from north, 0-360)."""
    return np.mod(90.0 - np.degrees(heading), 360.0)


@dataclass(frozen=True)
class HeadingCluster:
    """The pings of one compass sector (module docstring); lengths and offsets in m.

    Attributes
    ----------
    name : str
        The sector (:data:`SECTORS`).
    heading_deg : float
        Its centre, clockwise from north [deg].
    n_pings : int
    rms_whitened, mean_whitened : tuple of float
        Of the whitened residuals (phase x, phase y, travel time) [1].
    offset_before, offset_after : tuple of float
        Mean per-ping fix minus the estimate (east, north, depth) [m], with the nominal and
        with the calibrated installation.
    spread_after : tuple of float
        Standard deviation of the per-ping fixes after the calibration (east, north, depth) [m].
    """

    name: str
    heading_deg: float
    n_pings: int
    rms_whitened: tuple[float, float, float]
    mean_whitened: tuple[float, float, float]
    offset_before: tuple[float, float, float]
    offset_after: tuple[float, float, float]
    spread_after: tuple[float, float, float]

    @property
    def horizontal_offset_before(self) -> float:
        """Size of the east-north offset before [m]."""
        return math.hypot(*self.offset_before[:2])

    @property
    def horizontal_offset_after(self) -> float:
        """Size of the east-north offset after [m]."""
        return math.hypot(*self.offset_after[:2])


@dataclass(frozen=True)
class ResidualReport:
    """The residuals of all pings (module docstring).

    Attributes
    ----------
    rms_before, rms_after : tuple of float
        Residual RMS (phase x [rad], phase y [rad], travel time [s]) at the start and at the
        estimate.
    whitened_mean, whitened_std : tuple of float
        Of the whitened residuals at the estimate, per component [1].
    max_abs_whitened : float
    share_beyond_3 : float
        Share of the whitened residuals beyond 3 in absolute value (0.0027 for Gaussian noise).
    fix_scatter : tuple of float
        Standard deviation of the per-ping fixes after the calibration (east, north, depth) [m].
    drms : float
        Horizontal RMS of the per-ping fixes about the estimate [m].
    """

    rms_before: tuple[float, float, float]
    rms_after: tuple[float, float, float]
    whitened_mean: tuple[float, float, float]
    whitened_std: tuple[float, float, float]
    max_abs_whitened: float
    share_beyond_3: float
    fix_scatter: tuple[float, float, float]
    drms: float


@dataclass(frozen=True, eq=False)
class CalibrationQuality:
    """Everything of :func:`calibration_quality`, with the per-ping fixes for the figure.

    Attributes
    ----------
    clusters : tuple of HeadingCluster
        The non-empty sectors, in compass order.
    residuals : ResidualReport
    fixes_before, fixes_after : ndarray, (N, 3)
        Per-ping fixes of the transponder minus the estimate [m] (NaN: no fix).
    sector : ndarray of int, (N,)
        Index into :data:`SECTORS` of every ping.
    whitened : ndarray, (N, 3)
        Whitened residuals at the estimate.
    """

    clusters: tuple[HeadingCluster, ...]
    residuals: ResidualReport
    fixes_before: FloatArray
    fixes_after: FloatArray
    sector: np.ndarray
    whitened: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-ping arrays)."""
        r = self.residuals
        return {
            "heading_clusters": [
                {
                    "sector": c.name,
                    "heading_deg_from_north": c.heading_deg,
                    "n_pings": c.n_pings,
                    "rms_whitened": list(c.rms_whitened),
                    "mean_whitened": list(c.mean_whitened),
                    "offset_before_m": list(c.offset_before),
                    "offset_after_m": list(c.offset_after),
                    "horizontal_offset_before_m": c.horizontal_offset_before,
                    "horizontal_offset_after_m": c.horizontal_offset_after,
                    "spread_after_m": list(c.spread_after),
                }
                for c in self.clusters
            ],
            "residuals": {
                "rms_before": dict(zip(_COMPONENTS, r.rms_before, strict=True)),
                "rms_after": dict(zip(_COMPONENTS, r.rms_after, strict=True)),
                "whitened_mean": list(r.whitened_mean),
                "whitened_std": list(r.whitened_std),
                "max_abs_whitened": r.max_abs_whitened,
                "share_beyond_3": r.share_beyond_3,
                "fix_scatter_m": list(r.fix_scatter),
                "fix_drms_m": r.drms,
            },
        }


_COMPONENTS = ("phase_x_rad", "phase_y_rad", "travel_time_s")


def _fixes(records: CalibrationRecords, state: CalibrationState) -> FloatArray:
    """Per-ping fix of the transponder with ``state``'s installation and scale, (N, 3) [m]."""
    s = records.setup
    att = records.attitude
    lever = np.asarray(s.lever_arm) + np.asarray(state.lever_arm_correction)
    scale = state.sound_speed_scale
    return usbl.position_from_phases_and_time_at_sea(
        scale * records.phase_differences[:, None, :],
        scale * records.travel_time[:, None],
        antenna_xyz=records.antenna,
        array=s.array,
        profile=s.profile,
        attitude=usbl.Attitude(roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2]),
        installation=usbl.Installation(misalignment=state.misalignment, lever_arm=tuple(lever)),
    )[:, 0]


def _triple(a: FloatArray) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def calibration_quality(
    records: CalibrationRecords, result: CalibrationResult
) -> CalibrationQuality:
    """Heading clusters and the residual report of a solved run (module docstring).

    Parameters
    ----------
    records : CalibrationRecords
        The run that was solved.
    result : CalibrationResult
        Its :func:`usblkit.calibration.calibrate` result.
    """
    est = result.state
    tx = np.asarray(est.transponder)
    W = whitening(measurement_covariance(records, est))
    z = np.einsum("nij,nj->ni", W, observed_data(records) - _predicted(records, result))
    before = _fixes(records, result.start) - tx
    after = _fixes(records, est) - tx
    sector = (np.floor(np.mod(compass_heading(records.attitude[:, 2]) + 22.5, 360.0) / 45.0)
              .astype(int) % 8)  # fmt: skip
    counts = np.bincount(sector, minlength=8)
    clusters = []
    for k in np.flatnonzero(counts):  # the eight sectors, not the pings
        on = sector == k
        clusters.append(
            HeadingCluster(
                name=SECTORS[k],
                heading_deg=45.0 * k,
                n_pings=int(counts[k]),
                rms_whitened=_triple(np.sqrt(np.mean(z[on] ** 2, axis=0))),
                mean_whitened=_triple(np.mean(z[on], axis=0)),
                offset_before=_triple(np.nanmean(before[on], axis=0)),
                offset_after=_triple(np.nanmean(after[on], axis=0)),
                spread_after=_triple(_spread(after[on])),
            )
        )
    rms = np.sqrt(np.mean(result.residuals_before**2, axis=0))
    report = ResidualReport(
        rms_before=_triple(rms),
        rms_after=_triple(np.sqrt(np.mean(result.residuals_after**2, axis=0))),
        whitened_mean=_triple(z.mean(axis=0)),
        whitened_std=_triple(z.std(axis=0, ddof=1)),
        max_abs_whitened=float(np.max(np.abs(z))),
        share_beyond_3=float(np.mean(np.abs(z) > 3.0)),
        fix_scatter=_triple(np.nanstd(after, axis=0, ddof=1)),
        drms=float(np.sqrt(np.nanmean(np.sum(after[:, :2] ** 2, axis=1)))),
    )
    return CalibrationQuality(tuple(clusters), report, before, after, sector, z)


def _spread(fixes: FloatArray) -> FloatArray:
    """Standard deviation per axis of a sector's fixes (NaN for one ping)."""
    if fixes.shape[0] < 2:
        return np.full(3, np.nan)
    return np.asarray(np.nanstd(fixes, axis=0, ddof=1))


def _predicted(records: CalibrationRecords, result: CalibrationResult) -> FloatArray:
    return observed_data(records) - result.residuals_after


def farthest_distance(antenna: FloatArray, transponder: tuple[float, float, float]) -> float:
    """Largest horizontal distance of the antenna positions (N, 3) from the transponder [m]."""
    d = np.hypot(antenna[:, 0] - transponder[0], antenna[:, 1] - transponder[1])
    return float(np.max(d))


def site_warnings(*, farthest: float, depth: float) -> tuple[str, ...]:
    """The vendors' warnings (module docstring) for a run that goes ``farthest`` [m] from a
    seabed transponder at ``depth`` [m]; empty if none."""
    out = []
    if farthest > 0.5 * depth:
        out.append(
            f"the vessel goes {farthest:.4g} m from the transponder, farther than half the "
            f"water depth ({0.5 * depth:.4g} m of {depth:.4g} m): the vendors advise lines "
            "within ½ the water depth (lower elevations: refraction and the sound-speed error "
            "grow)"
        )
    if depth < MIN_DEPTH:
        out.append(
            f"the water is {depth:.4g} m deep: the vendors advise no calibration in water "
            f"shallower than {MIN_DEPTH:g} m"
        )
    return tuple(out)
