"""Autopilot missions: the QGroundControl ``.plan`` file and the ``QGC WPL 110`` waypoint list.

Both carry MAVLink mission items (``MAV_CMD`` commands with seven parameters); ArduPilot Rover
(boat mode), PX4 and QGroundControl/Mission Planner load them.

* **QGC WPL 110** (the plain-text format of mavlink.io/en/file_formats): a header line
  ``QGC WPL 110`` and one line per item, 12 tab-separated fields
  ``INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LATITUDE LONGITUDE ALTITUDE AUTOCONTINUE``. Item 0
  is the home position (ArduPilot's convention, ``MAV_FRAME_GLOBAL`` = 0, ``CURRENT`` = 1).
* **.plan** (QGroundControl's JSON, docs.qgroundcontrol.com "Plan File Format"):
  ``fileType: "Plan"``, ``version: 1``, a ``mission`` object (``version: 2``, ``firmwareType``,
  ``vehicleType``, ``cruiseSpeed``, ``hoverSpeed``, ``plannedHomePosition: [lat, lon, alt]``,
  ``items`` of ``SimpleItem`` with ``command``, ``frame``, ``params`` (7), ``doJumpId``,
  ``autoContinue``), and empty ``geoFence`` and ``rallyPoints`` (``version: 2``).

The mission is the home item, one ``MAV_CMD_DO_CHANGE_SPEED`` (178: ground speed = the USV
speed) and one ``MAV_CMD_NAV_WAYPOINT`` (16) per waypoint after the start, in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3) at altitude 0 (a surface vehicle). ``NAV_WAYPOINT``'s
parameters: hold 0 s (the USV does not stop), acceptance radius (param 2) = the chord tolerance ε
of the waypoints (without it ArduPilot Rover uses its ``WP_RADIUS``, 2 m by default, larger than
a fine ε: the vehicle would turn for the next chord up to 2 m early and leave the route by more
than ε), pass radius 0 (pass through the waypoint), yaw 0 (ignored by Rover), latitude and
longitude in degrees, altitude [m].

MAVLink carries latitude and longitude as integers of 1e-7° (``degE7``, 1.1 cm): consecutive
waypoints that round to the same degE7 point (arcs shorter than that) are merged into one
(:func:`merge_rounded`), so an autopilot never gets a zero-length leg.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from usblkit._types import ArrayLike
from usblkit._validation import as_float_array, check_last_axis, check_positive

__all__ = [
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_TYPE_SURFACE_BOAT",
    "merge_rounded",
    "mission_items",
    "qgc_plan",
    "qgc_wpl",
]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_MISSION = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SURFACE_BOAT = 11
_SPEED_TYPE_GROUND = 1.0


def _latlon_deg(latlon: ArrayLike) -> np.ndarray:
    """(N, 2) radians -> degrees, range-checked."""
    p = check_last_axis("waypoints", as_float_array("waypoints", latlon), 2).reshape(-1, 2)
    if p.shape[0] < 2:
        raise ValueError(f"a mission needs >= 2 waypoints (start and goal); got {p.shape[0]}")
    if np.any(np.abs(p[:, 0]) > 0.5 * math.pi) or np.any(np.abs(p[:, 1]) > math.pi):
        raise ValueError("waypoints must be (latitude, longitude) in radians within range")
    return merge_rounded(np.degrees(p))


def merge_rounded(latlon_deg: np.ndarray) -> np.ndarray:
    """Drop each waypoint [deg] that rounds to the same 1e-7° point as the one before it."""
    r = np.round(np.asarray(latlon_deg, dtype=float) * 1e7)
    keep = np.ones(r.shape[0], dtype=bool)
    keep[1:] = np.any(r[1:] != r[:-1], axis=-1)
    return np.asarray(latlon_deg)[keep]


def _items(
    latlon_deg: np.ndarray, speed: float, acceptance_radius: float = 0.0
) -> list[tuple[int, int, list[float]]]:
    """(command, frame, 7 params) of the mission after home."""
    items = [
        (
            MAV_CMD_DO_CHANGE_SPEED,
            MAV_FRAME_MISSION,
            [_SPEED_TYPE_GROUND, speed, -1.0, 0.0, 0.0, 0.0, 0.0],
        )
    ]
    for lat, lon in latlon_deg[1:]:
        items.append(
            (
                MAV_CMD_NAV_WAYPOINT,
                MAV_FRAME_GLOBAL_RELATIVE_ALT,
                [0.0, float(acceptance_radius), 0.0, 0.0, float(lat), float(lon), 0.0],
            )
        )
    return items


def qgc_wpl(latlon: ArrayLike, *, speed: float, acceptance_radius: float = 0.0) -> str:
    """``QGC WPL 110`` text of a waypoint mission.

    Parameters
    ----------
    latlon : array_like, shape (N, 2)
        Waypoints (latitude, longitude) [rad], the first the start (home).
    speed : float
        Ground speed [m/s] for ``MAV_CMD_DO_CHANGE_SPEED``, > 0.
    acceptance_radius : float
        ``NAV_WAYPOINT`` param 2 [m] (module docstring; 0: the autopilot's default).

    Returns
    -------
    str
        The file's text (tab-separated, newline-terminated).
    """
    v = float(check_positive("speed", speed, unit="m/s"))
    deg = _latlon_deg(latlon)

    def fmt(x: float) -> str:
        return f"{x:.10f}".rstrip("0").rstrip(".") if x != int(x) else f"{int(x)}"

    home = deg[0]
    lines = ["QGC WPL 110"]
    lines.append(
        "\t".join(
            ["0", "1", str(MAV_FRAME_GLOBAL), str(MAV_CMD_NAV_WAYPOINT)]
            + [fmt(x) for x in (0.0, 0.0, 0.0, 0.0, home[0], home[1], 0.0)]
            + ["1"]
        )
    )
    for i, (cmd, frame, params) in enumerate(_items(deg, v, acceptance_radius), start=1):
        lines.append(
            "\t".join([str(i), "0", str(frame), str(cmd)] + [fmt(p) for p in params] + ["1"])
        )
    return "\n".join(lines) + "\n"


def qgc_plan(
    latlon: ArrayLike,
    *,
    speed: float,
    acceptance_radius: float = 0.0,
    metadata: Mapping[str, Any] | None = None,
) -> str:
    """QGroundControl ``.plan`` JSON text of a waypoint mission (module docstring).

    Parameters
    ----------
    latlon : array_like, shape (N, 2)
        Waypoints (latitude, longitude) [rad], the first the planned home position.
    speed : float
        Cruise speed [m/s], > 0.
    acceptance_radius : float
        ``NAV_WAYPOINT`` param 2 [m] (module docstring; 0: the autopilot's default).
    metadata : mapping, optional
        Provenance, kept under the key ``usblkit`` (QGroundControl ignores unknown keys).
    """
    v = float(check_positive("speed", speed, unit="m/s"))
    deg = _latlon_deg(latlon)
    items = [
        {
            "autoContinue": True,
            "command": cmd,
            "doJumpId": i,
            "frame": frame,
            "params": params,
            "type": "SimpleItem",
        }
        for i, (cmd, frame, params) in enumerate(_items(deg, v, acceptance_radius), start=1)
    ]
    plan: dict[str, Any] = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": v,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "hoverSpeed": v,
            "items": items,
            "plannedHomePosition": [float(deg[0, 0]), float(deg[0, 1]), 0.0],
            "vehicleType": MAV_TYPE_SURFACE_BOAT,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    if metadata:
        plan["usblkit"] = dict(metadata)
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


def mission_items(
    latlon: ArrayLike, *, speed: float, acceptance_radius: float = 0.0
) -> list[tuple[int, int, list[float]]]:
    """The items of a waypoint mission as an autopilot is sent them (MISSION_ITEM_INT):
    ``(command, frame, 7 params)``, item 0 the home position (``MAV_FRAME_GLOBAL``), then the
    items of :func:`qgc_wpl` (latitude and longitude in degrees in params 5 and 6)."""
    v = float(check_positive("speed", speed, unit="m/s"))
    deg = _latlon_deg(latlon)
    home = (MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, [0.0, 0.0, 0.0, 0.0, *map(float, deg[0]), 0.0])
    return [home, *_items(deg, v, acceptance_radius)]
