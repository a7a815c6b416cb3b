"""The GIS layers of a planned route: start, goal, route line, waypoints, AUV circles.

Each builder returns :class:`~usblkit.formats.features.GeoFeature` lists for the GeoJSON and
KML writers; all inputs are in the local frame (SI) with the frame's origin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats.features import GeoFeature, circle_ring, local_feature
from usblkit.formats.waypoints import Waypoints

__all__ = ["route_features"]


def route_features(
    route_poses: FloatArray,
    *,
    origin: geodesy.GeodeticOrigin,
    start: FloatArray,
    goal: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    depths: Sequence[float],
    names: Sequence[str],
    turning_radius: float,
    waypoints: Waypoints | None = None,
) -> list[GeoFeature]:
    """Features of a route.

    Parameters
    ----------
    route_poses : ndarray, (N, 3)
        The route sampled densely (x [m], y [m], yaw [rad]).
    origin : GeodeticOrigin
    start, goal : ndarray, (3,)
        USV poses [m, m, rad].
    centres : ndarray, (k, 2)
        AUV positions on the surface [m]; ``radii`` (k,) their circles r_k [m].
    depths : sequence of float
        AUV depths [m]; ``names`` their names.
    turning_radius : float
        r_s [m].
    waypoints : Waypoints, optional
        The autopilot waypoints, as a MultiPoint layer.
    """
    length = float(np.sum(np.hypot(*np.diff(route_poses[:, :2], axis=0).T)))
    feats = [
        local_feature(
            "USV route",
            "LineString",
            route_poses[:, :2],
            origin=origin,
            properties={"length_m": length, "turning_radius_m": float(turning_radius)},
        )
    ]
    for label, pose in (("USV start", start), ("USV goal", goal)):
        point = local_feature(label, "Point", pose[:2], origin=origin)
        grid = float(geodesy.heading_from_yaw(pose[2]))  # from the frame's north
        lat, lon = point.coordinates[0, :2]
        true = (grid + float(geodesy.enu_convergence(lat, lon, origin=origin))) % (2 * math.pi)
        props = {
            "x_m": float(pose[0]),
            "y_m": float(pose[1]),
            "heading_frame_deg": math.degrees(grid),
            "heading_true_deg": math.degrees(true),
        }
        feats.append(GeoFeature(label, "Point", point.coordinates, props))
    for k, (c, r) in enumerate(zip(centres, radii, strict=True)):
        name = names[k] if k < len(names) and names[k] else f"AUV {k + 1}"
        props = {"x_m": float(c[0]), "y_m": float(c[1]), "depth_m": float(depths[k])}
        feats.append(local_feature(name, "Point", c, origin=origin, properties=props))
        feats.append(
            local_feature(
                f"{name} circle",
                "Polygon",
                circle_ring(c, float(r)),
                origin=origin,
                properties={"radius_m": float(r)},
            )
        )
    if waypoints is not None:
        feats.append(
            local_feature(
                "autopilot waypoints",
                "MultiPoint",
                waypoints.xy,
                origin=origin,
                properties={
                    "count": len(waypoints),
                    "chord_tolerance_m": waypoints.chord_tolerance,
                },
            )
        )
    return feats
