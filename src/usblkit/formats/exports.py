"""A planned route as a file: QGC ``.plan``, ``QGC WPL 110``, GeoJSON or KML, by suffix.

The formats are the registry :data:`usblkit.vocab.EXPORT_FORMATS` (name, file suffixes and the
writer, a function of :class:`RouteExport` returning the file's text); :func:`route_format`
and :func:`route_text` dispatch on it.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import geodesy, planning
from usblkit.formats import geojson, kml, mavlink
from usblkit.formats.layers import route_features
from usblkit.formats.waypoints import Waypoints, route_waypoints
from usblkit.registry import load
from usblkit.vocab import EXPORT_FORMATS, export_suffixes

__all__ = [
    "RouteExport",
    "geojson_text",
    "kml_text",
    "qgc_plan_text",
    "qgc_wpl_text",
    "route_format",
    "route_text",
]


def route_format(path: str | Path) -> str:
    """The export format of a file name, from its suffix (:data:`usblkit.vocab.EXPORT_FORMATS`)."""
    suffix = Path(path).suffix.lower()
    formats = export_suffixes()
    if suffix not in formats:
        allowed = ", ".join(formats)
        raise ValueError(f"--export file suffix must be one of {allowed}; got {str(path)!r}")
    return formats[suffix]


@dataclass(frozen=True, eq=False)
class RouteExport:
    """A route and what its files need (the argument of every export writer).

    Attributes
    ----------
    route : Route
    origin : GeodeticOrigin
        The local frame's origin.
    speed : float
        USV speed [m/s] (mission cruise speed).
    chord_tolerance : float
        Cross-track tolerance of the waypoints [m].
    sample_step : float
        Spacing of the route line in the GIS layers [m].
    depths, names : sequences
        Per AUV (circle) depth [m] and name.
    metadata : mapping, optional
        Provenance.
    """

    route: planning.Route
    origin: geodesy.GeodeticOrigin
    speed: float
    chord_tolerance: float
    sample_step: float
    depths: Sequence[float]
    names: Sequence[str]
    metadata: Mapping[str, Any] | None = None

    def waypoints(self) -> Waypoints:
        """The route's chord waypoints within :attr:`chord_tolerance`."""
        return route_waypoints(self.route.legs, chord_tolerance=self.chord_tolerance)

    def latlon(self) -> np.ndarray:
        """The waypoints' (latitude, longitude) [rad]."""
        wp = self.waypoints()
        latlon: np.ndarray = geodesy.geodetic_from_local(wp.xy, origin=self.origin)[:, :2]
        return latlon

    def features(self) -> list[Any]:
        """The route's GIS layers (:func:`usblkit.formats.layers.route_features`)."""
        return route_features(
            self.route,
            origin=self.origin,
            sample_step=self.sample_step,
            depths=self.depths,
            names=self.names,
            waypoints=self.waypoints(),
        )


def portable_metadata(metadata: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """Provenance without the user's absolute paths: every absolute path in ``argv`` and
    ``scenario_source`` becomes relative to the working folder when it is inside it, else its
    file name."""
    if metadata is None:
        return None
    cwd = Path.cwd()

    def rel(v: Any) -> Any:
        if not isinstance(v, str) or not os.path.isabs(v):
            return v
        p = Path(v)
        try:
            return str(p.relative_to(cwd))
        except ValueError:
            return p.name

    out = dict(metadata)
    if isinstance(out.get("argv"), list):
        out["argv"] = [rel(a) for a in out["argv"]]
    if "scenario_source" in out:
        out["scenario_source"] = rel(out["scenario_source"])
    return out


def qgc_plan_text(x: RouteExport) -> str:
    """A QGroundControl ``.plan`` mission of the waypoints (acceptance radius = the chord
    tolerance, :mod:`usblkit.formats.mavlink`)."""
    return mavlink.qgc_plan(
        x.latlon(), speed=x.speed, acceptance_radius=x.chord_tolerance,
        metadata=portable_metadata(x.metadata),
    )  # fmt: skip


def qgc_wpl_text(x: RouteExport) -> str:
    """A ``QGC WPL 110`` waypoint list (acceptance radius = the chord tolerance)."""
    return mavlink.qgc_wpl(x.latlon(), speed=x.speed, acceptance_radius=x.chord_tolerance)


def geojson_text(x: RouteExport) -> str:
    """The route's GIS layers as GeoJSON (RFC 7946)."""
    return geojson.dumps(x.features(), metadata=portable_metadata(x.metadata))


#: UTC of the mission's start in the timed KML when the provenance has no creation time.
_KML_START = 946684800.0  # 2000-01-01T00:00:00Z


def _timed(x: RouteExport, feats: list[Any]) -> list[Any]:
    """The route line and the waypoints with the times the USV reaches them at ``speed``
    from the start (the provenance's creation time, else 2000-01-01)."""
    start = _KML_START
    created = (x.metadata or {}).get("created_utc")
    if isinstance(created, str):
        start = _dt.datetime.fromisoformat(created).timestamp()
    wp = x.waypoints().xy
    t_wp = start + np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(wp, axis=0).T))]) / x.speed
    out = []
    for f in feats:
        if f.name == "USV route":
            c = np.asarray(f.coordinates)
            en = geodesy.local_from_geodetic(c[:, 0], c[:, 1], origin=x.origin)
            s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(en, axis=0).T))])
            f = dataclasses.replace(f, times=start + s / x.speed)
        elif f.kind == "MultiPoint" and len(f.coordinates) == len(t_wp):
            f = dataclasses.replace(f, times=t_wp)
        out.append(f)
    return out


def kml_text(x: RouteExport) -> str:
    """The route's GIS layers as KML 2.2, timed (the route's ``TimeSpan`` and one ``TimeStamp``
    per waypoint at the USV speed: Google Earth replays the mission)."""
    return kml.dumps(
        _timed(x, x.features()), name="USV route", metadata=portable_metadata(x.metadata)
    )


def route_text(export: RouteExport, fmt: str) -> str:
    """The text of the route in ``fmt`` (a name of :data:`usblkit.vocab.EXPORT_FORMATS`)."""
    writer = load(EXPORT_FORMATS.get(fmt).writer)
    text: str = writer(export)
    return text
