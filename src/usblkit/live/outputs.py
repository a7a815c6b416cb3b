"""What ``usblkit live`` shows: target sentences for a chart plotter, and a live GeoJSON file.

* :class:`PlotterOutput` sends, over UDP, per target and at most once per ``interval`` (and
  only when its track moved): ``$IITTM`` (number, distance and true bearing from the USV's
  GNSS position along the WGS-84 geodesic (PROJ's ``Geod.inv``), speed and true course from
  the filter's velocity, name, status, time) and ``$IITLL`` (latitude, longitude, name,
  time), the ARPA target sentences OpenCPN and most plotters display; or the fix re-emitted as
  ``$PSIMSSB`` (``C,N`` north/east from the USV, the filtered position, its σ as the expected
  accuracy) for a plotter that reads a HiPAP. A target's status is T (tracking), or L (lost)
  once its last fix is older than ``stale`` [s]. Target numbers follow the order in which the
  targets first appear (1, 2, ...).
* :func:`live_features` gives the GeoJSON features (per target: the filtered position, its 2σ
  ellipse, the last fixed-lag or filtered positions as a line; the USV; the guidance goal),
  which the command writes atomically (a temporary file renamed over the last one), so a GIS
  or a web map that re-reads the file never sees half of it.

The frame's (east, north) are turned into true bearings with the convergence at the point
(:func:`usblkit.geodesy.enu_convergence`).
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterable
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats import nmea
from usblkit.formats.features import GeoFeature, ellipse_ring, local_feature
from usblkit.live.engine import LiveTracker

__all__ = ["SENTENCES", "PlotterOutput", "live_features", "target_sentences"]

#: The sentence sets a plotter output may send.
SENTENCES = ("ttm", "tll", "psimssb")


def _geod() -> Any:
    import pyproj

    return pyproj.Geod(ellps="WGS84")


def target_sentences(
    tracker: LiveTracker, target: str, number: int, *, sentences: Iterable[str], stale: float,
    now: float,
) -> list[str]:  # fmt: skip
    """The sentences of one target's current filtered estimate (module docstring)."""
    tr = tracker.tracks[target]
    origin, usv = tracker.origin, tracker.usv
    if origin is None or usv is None or tracker.reader.base is None:
        return []
    lat, lon = geodesy.geodetic_from_local(tr.mean[None, :2], origin=origin)[0, :2]
    sod = tr.time % 86400.0
    status = "L" if now - tr.time > stale else "T"
    out = []
    wanted = set(sentences)
    if "ttm" in wanted:
        az, _, dist = _geod().inv(
            math.degrees(usv[2]), math.degrees(usv[1]), math.degrees(lon), math.degrees(lat)
        )
        gamma = float(geodesy.enu_convergence(lat, lon, origin=origin))
        ve, vn = float(tr.mean[2]), float(tr.mean[3])
        course = math.atan2(ve, vn) + gamma  # frame bearing -> true bearing
        out.append(
            nmea.ttm(
                "II",
                number,
                sod,
                distance=float(dist),
                bearing=math.radians(az),
                speed=math.hypot(ve, vn),
                course=course,
                name=target,
                status=status,
            )  # fmt: skip
        )
    if "tll" in wanted:
        out.append(
            nmea.tll("II", number, sod, latitude=lat, longitude=lon, name=target, status=status)
        )
    if "psimssb" in wanted:
        en = tracker.usv_east_north()
        if en is not None:
            ll = np.array([[usv[1], usv[2]]])
            gamma_usv = float(geodesy.enu_convergence(ll[:, 0], ll[:, 1], origin=origin)[0])
            d = tr.mean[:2] - en  # frame (east, north) from the USV -> true north at the USV
            c, s = math.cos(gamma_usv), math.sin(gamma_usv)
            east, north = c * d[0] + s * d[1], -s * d[0] + c * d[1]
            sigma = math.sqrt(0.5 * (tr.covariance[0, 0] + tr.covariance[1, 1]))
            depth = tr.depth if math.isfinite(tr.depth) else 0.0
            out.append(
                nmea.psimssb(sod, target, north=north, east=east, depth=depth, accuracy=sigma)
            )
    return out


class PlotterOutput:
    """Target sentences over UDP to a chart plotter (module docstring).

    Parameters
    ----------
    host, port : str, int
        Where the datagrams go.
    sentences : iterable of str
        Of :data:`SENTENCES`.
    interval : float
        Least time between two updates of a target [s] (wall clock).
    stale : float
        Age of the last fix [s] after which a target is reported lost.
    """

    def __init__(
        self, host: str, port: int, *, sentences: Iterable[str] = ("ttm", "tll"),
        interval: float = 1.0, stale: float = 60.0,
    ) -> None:  # fmt: skip
        self.address = (host, port)
        self.sentences = tuple(sentences)
        self.interval, self.stale = interval, stale
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.numbers: dict[str, int] = {}
        self.sent_at: dict[str, float] = {}
        self.dirty: set[str] = set()
        self.sent = 0

    def moved(self, targets: Iterable[str]) -> None:
        """Mark targets whose track moved."""
        self.dirty.update(targets)

    def publish(self, tracker: LiveTracker, wall: float) -> None:
        """Send the moved targets whose interval has passed."""
        now = tracker.data_time()
        for target in sorted(self.dirty):
            if wall - self.sent_at.get(target, -math.inf) < self.interval:
                continue
            number = self.numbers.setdefault(target, len(self.numbers) + 1)
            lines = target_sentences(
                tracker, target, number, sentences=self.sentences, stale=self.stale, now=now
            )
            if not lines:
                continue
            payload = ("\r\n".join(lines) + "\r\n").encode("ascii")
            try:
                self.sock.sendto(payload, self.address)
            except OSError:
                continue  # nobody listening (ICMP refused): try again at the next update
            self.sent += len(lines)
            self.sent_at[target] = wall
            self.dirty.discard(target)

    def close(self) -> None:
        self.sock.close()


def live_features(
    tracker: LiveTracker, *, goal: FloatArray | None = None, n_sigma: float = 2.0
) -> list[GeoFeature]:
    """The live map (module docstring); local (east, north) [m] of ``goal``."""
    origin = tracker.origin
    if origin is None:
        return []
    feats: list[GeoFeature] = []
    usv = tracker.usv_east_north()
    if usv is not None:
        feats.append(local_feature("USV", "Point", usv, origin=origin, properties={"role": "usv"}))
    for target in sorted(tracker.tracks):
        tr = tracker.tracks[target]
        props = {"target": target, "time_s": tr.time, "fixes": tr.fixes, "depth_m": tr.depth,
                 "sigma_east_m": math.sqrt(tr.covariance[0, 0]),
                 "sigma_north_m": math.sqrt(tr.covariance[1, 1])}  # fmt: skip
        feats.append(
            local_feature(f"{target}", "Point", tr.mean[:2], origin=origin, properties=props)
        )
        ring = ellipse_ring(tr.mean[:2], tr.covariance[:2, :2], n_sigma=n_sigma, vertices=36)
        feats.append(
            local_feature(f"{target} {n_sigma:g}-sigma", "Polygon", ring, origin=origin,
                          properties={"target": target, "n_sigma": n_sigma})
        )  # fmt: skip
        hist = tracker.history.get(target)
        if hist is not None and len(hist) >= 2:
            xy = np.array([(e, n) for _, e, n in hist])
            feats.append(
                local_feature(f"{target} track", "LineString", xy, origin=origin,
                              properties={"target": target, "estimate": "filtered"})
            )  # fmt: skip
    if goal is not None:
        feats.append(
            local_feature("guidance goal", "Point", np.asarray(goal)[:2], origin=origin,
                          properties={"role": "goal"})
        )  # fmt: skip
    return feats
