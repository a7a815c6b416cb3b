"""A planned route as a file: QGC ``.plan``, ``QGC WPL 110``, GeoJSON or KML, by suffix."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import geodesy, planning
from usblkit.formats import geojson, kml, mavlink
from usblkit.formats.layers import route_features
from usblkit.formats.waypoints import route_waypoints

__all__ = ["ROUTE_FORMATS", "route_format", "route_text"]

#: File suffix -> route export format.
ROUTE_FORMATS = {
    ".plan": "qgc-plan",
    ".waypoints": "qgc-wpl",
    ".txt": "qgc-wpl",
    ".geojson": "geojson",
    ".kml": "kml",
}


def route_format(path: str | Path) -> str:
    """The export format of a file name, from its suffix (:data:`ROUTE_FORMATS`)."""
    suffix = Path(path).suffix.lower()
    if suffix not in ROUTE_FORMATS:
        allowed = ", ".join(ROUTE_FORMATS)
        raise ValueError(f"--export file suffix must be one of {allowed}; got {str(path)!r}")
    return ROUTE_FORMATS[suffix]


def route_text(
    route: planning.Route,
    fmt: str,
    *,
    origin: geodesy.GeodeticOrigin,
    speed: float,
    chord_tolerance: float,
    sample_step: float,
    depths: Sequence[float],
    names: Sequence[str],
    metadata: Mapping[str, Any] | None = None,
) -> str:
    """The text of ``route`` in ``fmt`` (a value of :data:`ROUTE_FORMATS`).

    Parameters
    ----------
    route : Route
    fmt : str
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
    wp = route_waypoints(route.legs, chord_tolerance=chord_tolerance)
    if fmt in ("qgc-plan", "qgc-wpl"):
        enu = np.column_stack([wp.xy, np.zeros(len(wp))])
        latlon = geodesy.geodetic_from_enu(enu, origin=origin)[:, :2]
        if fmt == "qgc-plan":
            return mavlink.qgc_plan(latlon, speed=speed, metadata=metadata)
        return mavlink.qgc_wpl(latlon, speed=speed)
    feats = route_features(
        route.sample(sample_step),
        origin=origin,
        start=route.start,
        goal=route.goal,
        centres=route.centres,
        radii=route.radii,
        depths=depths,
        names=names,
        turning_radius=route.turning_radius,
        waypoints=wp,
    )
    if fmt == "geojson":
        return geojson.dumps(feats, metadata=metadata)
    if fmt == "kml":
        return kml.dumps(feats, name="USV route", metadata=metadata)
    allowed = sorted(set(ROUTE_FORMATS.values()))
    raise ValueError(f"route format must be one of {allowed}; got {fmt!r}")
