r"""A simulated mission as a field log and as GIS layers.

:func:`mission_fixes` turns every successful TDMA slot of a mission into the position fix a
USBL box would output: the AUV's offset from the USV at the reply time plus an error drawn from
the fix's own covariance, the Cramér-Rao bound of one ping,

.. math::
    C = (H^\mathsf{T} R^{-1} H)^{-1},

with H and R of :func:`usblkit.mission.usbl_measurement_model` (the phase pair, and the slant
range when the scenario has timing noise, with that slot's phase σ) at the true geometry: the
error of an efficient single-ping estimator. The accuracy written to the log is
:math:`\sigma = \sqrt{\operatorname{tr} C / 2}` per axis (a scalar is all the sentences carry;
:math:`E[e^\mathsf{T} e] / \sigma^2 = 2` holds exactly, and the ellipse is near-circular under a
USV that stays within tens of metres of AUVs hundreds of metres deep).

:func:`mission_features` builds the GeoJSON/KML layers of a mission: the USV track, each
AUV's true, estimated and dead-reckoned tracks, its EKF estimates at the fix steps with their
2σ covariance ellipses, and its task circle at the start and at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats.features import GeoFeature, circle_ring, ellipse_ring, local_feature
from usblkit.formats.logwriter import LoggedFix, LogSettings, UsvTrack, write_log
from usblkit.usbl import UsblArray

__all__ = ["CORRUPT_FRACTION", "MissionFixes", "mission_features", "mission_fixes", "mission_log"]

#: Spawn key of the log's random stream under the run's seed (distinct from the mission's).
LOG_SPAWN_KEY = (0x1057,)
#: Fraction of a simulated mission log's lines corrupted (half the writer's default).
CORRUPT_FRACTION = 0.005


@dataclass(frozen=True, eq=False)
class MissionFixes:
    """The USBL fixes of a mission (one per successful slot), in time order.

    Attributes
    ----------
    time : (n,) reply times [s]
    auv : (n,) AUV index
    usv_xy : (n, 2) USV position [m]; ``true_xy`` (n, 2) the AUV's true position [m]
    offset : (n, 2) measured (east, north) offset of the AUV from the USV [m]
    covariance : (n, 2, 2) the fix's covariance C [m²]
    depth : (n,) [m]; ``slant_range`` (n,) [m]
    """

    time: FloatArray
    auv: np.ndarray
    usv_xy: FloatArray
    true_xy: FloatArray
    offset: FloatArray
    covariance: FloatArray
    depth: FloatArray
    slant_range: FloatArray

    @property
    def accuracy(self) -> FloatArray:
        """sqrt(tr C / 2) per fix [m]."""
        return np.sqrt(0.5 * np.trace(self.covariance, axis1=-2, axis2=-1))


def _interp_rows(t: FloatArray, times: FloatArray, values: FloatArray) -> FloatArray:
    flat = values.reshape(values.shape[0], -1)
    out = np.stack([np.interp(t, times, flat[:, j]) for j in range(flat.shape[1])], axis=-1)
    return out.reshape(t.shape + values.shape[1:])


def mission_fixes(
    result: Any,
    *,
    array: UsblArray,
    range_noise: float | None,
    rng: np.random.Generator,
) -> MissionFixes:
    """The USBL box's fixes of a mission (module docstring).

    Parameters
    ----------
    result : usblkit.mission.MissionResult
    array : UsblArray
        f [Hz], d [m], c [m/s].
    range_noise : float or None
        σ of the slant range [m] (None: phases only, the depth known).
    rng : numpy.random.Generator
        Draws the fix errors.
    """
    from usblkit.mission import FIX, usbl_measurement_model

    ok = (np.asarray(result.slot_outcome) == FIX) & np.isfinite(result.slot_reply)
    t = np.asarray(result.slot_reply, dtype=float)[ok]
    k = np.asarray(result.slot_auv)[ok].astype(int)
    times = np.asarray(result.times, dtype=float)
    pos = _interp_rows(t, times, np.asarray(result.true_position, dtype=float))  # (n, m, 3)
    auv = pos[np.arange(t.size), k]
    pose = np.asarray(result.usv_pose, dtype=float).copy()
    pose[:, 2] = np.unwrap(pose[:, 2])
    usv = _interp_rows(t, times, pose)
    _, H, R = usbl_measurement_model(
        auv[:, :2], usv_xy=usv[:, :2], heading=usv[:, 2], depth=auv[:, 2],
        array=array, phase_noise=np.asarray(result.slot_sigma)[ok], range_noise=range_noise,
    )  # fmt: skip
    HtRinv = np.swapaxes(np.linalg.solve(R, H), -1, -2)  # Hᵀ R⁻¹
    C0 = np.linalg.inv(HtRinv @ H)
    C: FloatArray = np.asarray(0.5 * (C0 + np.swapaxes(C0, -1, -2)), dtype=float)
    err = np.einsum("nij,nj->ni", np.linalg.cholesky(C), rng.standard_normal((t.size, 2)))
    offset = auv[:, :2] - usv[:, :2] + err
    S = np.sqrt(np.sum((auv[:, :2] - usv[:, :2]) ** 2, axis=-1) + auv[:, 2] ** 2)
    return MissionFixes(t, k, usv[:, :2], auv[:, :2], offset, C, auv[:, 2], S)


def mission_log(
    result: Any,
    fixes: MissionFixes,
    *,
    settings: LogSettings,
    origin: geodesy.GeodeticOrigin,
    usv_speed: float,
    rng: np.random.Generator,
) -> list[str]:
    """The log lines of a mission (``nmea``: ``$PSIMSSB``, ``evologics``: ``USBLLONG``).

    The transponder addresses are 1, 2, ... (``B01``, ``B02``, ...) in the AUV order;
    ``settings`` gives the format, start time, line faults (a mission log:
    :data:`CORRUPT_FRACTION`) and sound speed [m/s]; ``usv_speed`` [m/s] is written in RMC.
    """
    times = np.asarray(result.times, dtype=float)
    pose = np.asarray(result.usv_pose, dtype=float)
    llh = geodesy.geodetic_from_local(pose[:, :2], origin=origin)
    gamma = geodesy.enu_convergence(llh[:, 0], llh[:, 1], origin=origin)
    true_heading = np.mod(geodesy.heading_from_yaw(pose[:, 2]) + gamma, 2.0 * math.pi)
    # the box reports its offsets against true north at the USV: the frame's axes turned by -γ
    gamma_fix = np.interp(fixes.time, times, gamma)
    offset_true = geodesy.true_to_frame(fixes.offset, -gamma_fix)
    logged = [
        LoggedFix(float(t), int(k) + 1, float(o[0]), float(o[1]), float(d), float(a), float(s))
        for t, k, o, d, a, s in zip(
            fixes.time, fixes.auv, offset_true, fixes.depth, fixes.accuracy, fixes.slant_range,
            strict=True,
        )
    ]  # fmt: skip
    usv = UsvTrack(times, llh[:, :2], true_heading, usv_speed)
    return write_log(settings=settings, usv=usv, fixes=logged, rng=rng)


def _every(n: int, most: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, most)).astype(int)) if n else np.zeros(0, int)


def mission_features(
    result: Any,
    *,
    origin: geodesy.GeodeticOrigin,
    circle_radius: float,
    max_ellipses: int = 150,
) -> list[GeoFeature]:
    """GIS layers of a mission (module docstring); depths as heights below the surface."""
    from usblkit.mission import FIX

    r = result
    feats: list[GeoFeature] = [
        local_feature("USV track", "LineString", r.usv_pose[:, :2], origin=origin,
                      properties={"duration_s": float(r.times[-1] - r.times[0])}),
    ]  # fmt: skip
    for k, name in enumerate(r.names):
        depth = r.true_position[:, k, 2]
        base = {"auv": name, "depth_m": float(np.median(depth))}
        for label, xy in (
            ("true", r.true_position[:, k, :2]),
            ("estimated", r.estimate[:, k, :2]),
            ("dead reckoning", r.dr_position[:, k]),
        ):
            feats.append(
                local_feature(f"{name} {label}", "LineString", xy, origin=origin, depth=depth,
                              properties={**base, "track": label})
            )  # fmt: skip
        steps = np.flatnonzero(np.asarray(r.status[:, k]) == FIX)
        sel = steps[_every(steps.size, max_ellipses)]
        if sel.size:
            feats.append(
                local_feature(f"{name} fixes (EKF after the fix)", "MultiPoint",
                              r.estimate[sel, k, :2], origin=origin,
                              properties={**base, "count": int(steps.size)})
            )  # fmt: skip
            rings = ellipse_ring(r.estimate[sel, k, :2], r.covariance[sel, k, :2, :2], vertices=24)
            for n, ring in zip(sel, rings, strict=True):
                P = r.covariance[n, k, :2, :2]
                feats.append(
                    local_feature(f"{name} 2-sigma", "Polygon", ring, origin=origin,
                                  properties={**base, "time_s": float(r.times[n]), "n_sigma": 2.0,
                                              "sigma_east_m": math.sqrt(P[0, 0]),
                                              "sigma_north_m": math.sqrt(P[1, 1]),
                                              "cov_en_m2": float(P[0, 1])})
                )  # fmt: skip
        if circle_radius > 0:
            for when, i in (("start", 0), ("end", -1)):
                feats.append(
                    local_feature(f"{name} circle ({when})", "Polygon",
                                  circle_ring(r.task_point[i, k], circle_radius), origin=origin,
                                  properties={**base, "radius_m": float(circle_radius)})
                )  # fmt: skip
    return feats
