"""The GIS layers of a planned route: start, goal, route line, waypoints, AUV circles.

Each builder returns :class:`~usblkit.formats.features.GeoFeature` lists for the GeoJSON and
KML writers; all inputs are in the local frame (SI) with the frame's origin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats.features import GeoFeature, circle_ring, ellipse_ring, local_feature
from usblkit.formats.waypoints import Waypoints

if TYPE_CHECKING:
    from usblkit.planning import Route

__all__ = ["route_features", "track_features"]


def route_features(
    route: Route,
    *,
    origin: geodesy.GeodeticOrigin,
    sample_step: float,
    depths: Sequence[float],
    names: Sequence[str],
    waypoints: Waypoints | None = None,
) -> list[GeoFeature]:
    """Features of a route.

    Parameters
    ----------
    route : usblkit.planning.Route
        The planned route: its start and goal poses [m, m, rad], AUV circles (centres [m] on
        the surface, radii r_k [m]) and turning radius r_s [m].
    origin : GeodeticOrigin
    sample_step : float
        Spacing of the route line's samples [m].
    depths : sequence of float
        AUV depths [m]; ``names`` their names.
    waypoints : Waypoints, optional
        The autopilot waypoints, as a MultiPoint layer.
    """
    route_poses = route.sample(sample_step)
    start, goal, centres, radii = route.start, route.goal, route.centres, route.radii
    turning_radius = route.turning_radius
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


def track_features(
    tracks: Sequence[Any],
    *,
    origin: geodesy.GeodeticOrigin,
    usv_east_north: FloatArray | None = None,
    max_ellipses: int = 200,
) -> list[GeoFeature]:
    """Features of post-processed tracks (:class:`usblkit.tracking.Track`).

    Per target: the raw fixes (MultiPoint), the filtered and the smoothed track (LineStrings)
    and the smoother's 2σ ellipses (Polygons, at up to ``max_ellipses`` fixes); and the USV's
    GNSS track. Tracks are drawn on the surface; their depths are properties.
    """
    feats: list[GeoFeature] = []
    if usv_east_north is not None and len(usv_east_north) >= 2:
        feats.append(local_feature("USV track (GNSS)", "LineString", usv_east_north, origin=origin))
    for tr in tracks:
        depth = float(np.nanmedian(tr.depth)) if np.isfinite(tr.depth).any() else None
        common = {"target": tr.target, "median_depth_m": depth}
        feats.append(
            local_feature(
                f"{tr.target} fixes",
                "MultiPoint",
                tr.fixes,
                origin=origin,
                properties={**common, "count": len(tr.time),
                            "median_sigma_m": float(np.median(tr.sigma))},
            )
        )  # fmt: skip
        if len(tr.time) >= 2:
            for label, est in (("filtered", tr.filtered), ("smoothed", tr.smoothed)):
                feats.append(
                    local_feature(
                        f"{tr.target} {label}",
                        "LineString",
                        est[:, :2],
                        origin=origin,
                        properties={**common, "estimate": label},
                    )
                )
        idx = np.unique(np.linspace(0, len(tr.time) - 1, max_ellipses).astype(int))
        rings = ellipse_ring(tr.smoothed[idx, :2], tr.smoothed_covariance[idx, :2, :2], vertices=24)
        for i, ring in zip(idx, rings, strict=True):
            feats.append(
                local_feature(
                    f"{tr.target} 2-sigma",
                    "Polygon",
                    ring,
                    origin=origin,
                    properties={**common, "time_s": float(tr.time[i]), "n_sigma": 2.0,
                                "estimate": "smoothed"},
                )
            )  # fmt: skip
    return feats
