"""The explorer's logic: scenario state -> the package's model calls -> data for the plots.

Plain Python (NumPy and the package's models only; no Bokeh), so every number the browser app
shows is computed here and tested without a browser (``tests/test_explorer_state.py``). The
Bokeh layout in :mod:`usblkit.explorer.app` only turns widget events into the edits below and
the frozen views returned here into data sources.

The state is a :class:`usblkit.scenario.Scenario`: every edit rebuilds it through the scenario
loader (:func:`usblkit.scenario.build` / :meth:`Scenario.with_overrides`), so a bad value raises
the same :class:`~usblkit.scenario.ScenarioError` as the CLI, and :func:`error_line` words it as
the CLI prints it. Values typed into the page are parsed by :func:`parse_field` against the
scenario key's own rule (:func:`usblkit.scenario.field_rule`), so a refusal states the allowed
range. The planner's refusals (:class:`usblkit.planning.PlanningError`) are worded for the page
by :func:`plan_message`: AUVs numbered from 1, the page's controls named. The saved TOML is
the validated content (edge units), read back by the same loader.

Vehicles are named by a key: ``"start"`` and ``"goal"`` for the USV poses, the AUV's index
(0-based, shown from 1) for an AUV.
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import acoustics, analysis, fisher, montecarlo, planning
from usblkit._types import FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.scenario import Scenario, ScenarioError, build, field_rule, load_scenario, loads
from usblkit.usbl import MeasurementNoise

__all__ = [
    "CONTROL_MODE",
    "CONTROL_TURNING",
    "Cancelled",
    "CirclesView",
    "FieldRefused",
    "FormationView",
    "LinkView",
    "MAP_EXTENTS",
    "MonteCarloView",
    "PlanView",
    "RangeFlag",
    "UsvMap",
    "VehicleKey",
    "auv_label",
    "circle_arcs",
    "circles_view",
    "crowding",
    "detection_range",
    "edit",
    "error_line",
    "fmt_length",
    "formation_view",
    "link_view",
    "load_state",
    "map_extent",
    "monte_carlo",
    "move_vehicle",
    "move_vehicles",
    "parse_field",
    "plan_frame",
    "plan_in_process",
    "plan_message",
    "plan_view",
    "range_flags",
    "range_message",
    "route_export_text",
    "scenario_toml",
    "set_formation",
    "set_origin",
    "set_pose_heading",
    "set_vehicle",
    "snap_apart",
    "usv_map",
    "vehicle_keys",
    "vehicle_label",
    "vehicle_latlon",
    "vehicle_xy",
]

#: A vehicle of the plan view: ``"start"`` / ``"goal"`` (USV poses) or an AUV index (0-based).
VehicleKey = int | str

#: The labels of the page's controls that :func:`plan_message` names (the app uses them).
CONTROL_MODE = "planner mode"
CONTROL_TURNING = "USV turning radius r_s [m]"


def error_line(exc: BaseException) -> str:
    """The one line the CLI prints for a model or scenario error (``usblkit: error: ...``)."""
    return "usblkit: error: " + " ".join(str(exc).split())


def _elapsed_ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _phase_noise(sc: Scenario) -> float | fisher.SnrPhaseNoise:
    """sigma of the scenario: the constant [usbl].phase_noise_rad or the link-budget model."""
    if sc.usbl.sigma_model != "snr":
        return sc.usbl.phase_noise
    return fisher.SnrPhaseNoise(link=sc.link_budget(), n_samples=sc.usbl.snr_samples)


# -- text -----------------------------------------------------------------------------------------
def fmt_length(value: float | None, digits: int = 4) -> str:
    """A distance in m below 1 km, else in km, with ``digits`` significant figures."""
    if value is None or not math.isfinite(value):
        return "n/a"
    if abs(value) >= 1000.0:
        return f"{value / 1e3:.{digits}g} km"
    return f"{value:.{digits}g} m"


def _fmt_xy(x: float, y: float) -> str:
    return f"({fmt_length(x)}, {fmt_length(y)})"


# -- vehicles -------------------------------------------------------------------------------------
def auv_label(sc: Scenario, k: int) -> str:
    """The AUV's name, or "AUV k+1" (AUVs are numbered from 1 on the page, as in the CLI)."""
    return sc.auvs[k].name or f"AUV {k + 1}"


def vehicle_label(sc: Scenario, key: VehicleKey) -> str:
    """ "USV start", "USV goal" or the AUV's label."""
    if isinstance(key, str):
        return f"USV {key}"
    return auv_label(sc, key)


def vehicle_keys(sc: Scenario) -> list[VehicleKey]:
    """The USV poses the scenario has, then every AUV."""
    keys: list[VehicleKey] = [k for k in ("start", "goal") if getattr(sc.usv, k) is not None]
    return keys + list(range(len(sc.auvs)))


def vehicle_xy(sc: Scenario, key: VehicleKey) -> tuple[float, float]:
    """East, north [m] of a vehicle."""
    if isinstance(key, str):
        pose = getattr(sc.usv, key, None)
        if key not in ("start", "goal") or pose is None:
            raise ValueError(f"the scenario has no [usv.{key}] pose")
        return pose.x, pose.y
    return sc.auvs[key].x, sc.auvs[key].y


def vehicle_latlon(sc: Scenario, xy: FloatArray) -> FloatArray:
    """(latitude, longitude) [deg] of local positions (k, 2) [m] east, north of [origin].

    The inverse of the loader's ``lat_deg, lon_deg`` -> ``x_m, y_m`` (east and north of the point
    at the origin's height): the tangent-plane height of that point is found and the point
    converted back with it, so that the degrees read back as the same metres.
    """
    from usblkit.geodesy import enu_from_geodetic, geodetic_from_enu

    origin = sc.geodetic_origin
    if origin is None:
        raise ValueError("latitude and longitude need the scenario's [origin]")
    en = np.asarray(xy, dtype=float).reshape(-1, 2)
    enu = np.column_stack([en, np.zeros(len(en))])
    for _ in range(2):  # the up of the point at the origin's height (converges at once)
        geo = geodetic_from_enu(enu, origin=origin)
        enu[:, 2] = enu_from_geodetic(geo[:, 0], geo[:, 1], origin.height, origin=origin)[:, 2]
    geo = geodetic_from_enu(enu, origin=origin)
    return np.degrees(geo[:, :2])


def _table_of(data: dict[str, Any], key: VehicleKey) -> dict[str, Any]:
    if isinstance(key, str):
        table = data["usv"].get(key)
        if table is None:
            raise ValueError(f"the scenario has no [usv.{key}] pose")
        return dict(table)
    return dict(data["auv"][key])


def _put_table(data: dict[str, Any], key: VehicleKey, table: dict[str, Any]) -> None:
    if isinstance(key, str):
        data["usv"][key] = table
    else:
        data["auv"][key] = table


def _set_xy(table: dict[str, Any], x: float, y: float) -> None:
    """Local metres replace either position form (``lat_deg, lon_deg`` included)."""
    table.pop("lat_deg", None)
    table.pop("lon_deg", None)
    table["x_m"], table["y_m"] = float(x), float(y)


# -- edits: each returns a new, re-validated scenario --------------------------------------------
def _rebuild(sc: Scenario, data: dict[str, Any]) -> Scenario:
    """The page's edits skip the whole-file checks, as overrides do (the page flags AUVs
    beyond the link range itself; saving runs every check)."""
    return build(data, source=sc.source, whole_file_checks=False)


def edit(sc: Scenario, overrides: Mapping[str, Any], *, remove: Iterable[str] = ()) -> Scenario:
    """``{"section.key": value}`` in edge units (``sonar.frequency_khz``), re-validated.

    ``remove`` names optional keys to drop (``formation.azimuth_step_deg``: the optimum).
    """
    data = sc.to_dict()
    for dotted in remove:
        section_name, _, key_name = dotted.partition(".")
        data.get(section_name, {}).pop(key_name, None)
    if remove:
        sc = _rebuild(sc, data)
    return sc.with_overrides(overrides) if overrides else sc


def move_vehicles(
    sc: Scenario,
    *,
    auv_xy: FloatArray | None = None,
    start_xy: tuple[float, float] | None = None,
    goal_xy: tuple[float, float] | None = None,
) -> Scenario:
    """The scenario with AUV surface positions (k, 2) [m] and/or USV start/goal (x, y) [m]."""
    data = sc.to_dict()
    if auv_xy is not None:
        xy = np.asarray(auv_xy, dtype=float).reshape(-1, 2)
        if xy.shape[0] != len(data["auv"]):
            raise ValueError(f"expected {len(data['auv'])} AUV positions; got {xy.shape[0]}")
        for table, (x, y) in zip(data["auv"], xy, strict=True):
            _set_xy(table, x, y)
    for name, xy0 in (("start", start_xy), ("goal", goal_xy)):
        if xy0 is not None:
            pose = data["usv"].setdefault(name, {"heading_deg": 0.0})
            _set_xy(pose, xy0[0], xy0[1])
    return _rebuild(sc, data)


def move_vehicle(sc: Scenario, key: VehicleKey, xy: tuple[float, float]) -> Scenario:
    """The scenario with one vehicle (USV start/goal or AUV) at ``xy`` (east, north) [m]."""
    return set_vehicle(sc, key, east_m=xy[0], north_m=xy[1])


def set_vehicle(
    sc: Scenario,
    key: VehicleKey,
    *,
    east_m: float | None = None,
    north_m: float | None = None,
    latitude_deg: float | None = None,
    longitude_deg: float | None = None,
    depth_m: float | None = None,
    heading_deg: float | None = None,
) -> Scenario:
    """One vehicle's position (east/north [m], or latitude/longitude [deg] with an [origin]),
    AUV depth [m] or USV heading [deg, CCW from +x]; the others are kept. Re-validated."""
    data = sc.to_dict()
    table = _table_of(data, key)
    if east_m is not None or north_m is not None:
        x0, y0 = vehicle_xy(sc, key)
        _set_xy(table, x0 if east_m is None else east_m, y0 if north_m is None else north_m)
    if latitude_deg is not None or longitude_deg is not None:
        if sc.geodetic_origin is None:
            raise ValueError("latitude and longitude need the scenario's [origin]")
        lat0, lon0 = vehicle_latlon(sc, np.array([vehicle_xy(sc, key)]))[0]
        table.pop("x_m", None)
        table.pop("y_m", None)
        table["lat_deg"] = float(lat0 if latitude_deg is None else latitude_deg)
        table["lon_deg"] = float(lon0 if longitude_deg is None else longitude_deg)
    if depth_m is not None:
        if isinstance(key, str):
            raise ValueError(f"{vehicle_label(sc, key)} is at the surface: it has no depth")
        table["depth_m"] = float(depth_m)
    if heading_deg is not None:
        if not isinstance(key, str):
            raise ValueError(f"{vehicle_label(sc, key)} has no heading in the scenario")
        table.pop("course_deg", None)
        table["heading_deg"] = float(heading_deg)
    _put_table(data, key, table)
    return _rebuild(sc, data)


def set_pose_heading(sc: Scenario, name: str, heading_deg: float) -> Scenario:
    """The scenario with the USV ``"start"`` or ``"goal"`` heading [deg, CCW from +x]."""
    return set_vehicle(sc, name, heading_deg=heading_deg)


def set_formation(
    sc: Scenario,
    *,
    m: int,
    azimuth_step_deg: float | None,
    depth_m: float,
    horizontal_distance_m: float,
) -> Scenario:
    """The [formation] panel: m, bearing step (None: optimal) [deg], depth [m], distance [m]."""
    data = sc.to_dict()
    f = data["formation"]
    f.update(m=m, depth_m=depth_m, horizontal_distance_m=horizontal_distance_m)
    f.pop("azimuth_step_deg", None)
    if azimuth_step_deg is not None:
        f["azimuth_step_deg"] = azimuth_step_deg
    return build(data, source=sc.source)


def set_origin(sc: Scenario, latitude_deg: float | None, longitude_deg: float | None) -> Scenario:
    """The local frame's [origin] (WGS-84 degrees); both None removes it (if nothing needs it)."""
    data = sc.to_dict()
    origin = data.setdefault("origin", {})
    for k, v in (("latitude_deg", latitude_deg), ("longitude_deg", longitude_deg)):
        if v is None:
            origin.pop(k, None)
        else:
            origin[k] = float(v)
    return _rebuild(sc, data)


class FieldRefused(ValueError):
    """A value typed into the page that its field does not accept (the message says why)."""


def parse_field(
    text: str | None, *, label: str, section: str, key: str, optional: bool = False
) -> Any:
    """The number typed for ``[section].key`` (its rule: :func:`usblkit.scenario.field_rule`).

    Returns an int or float in the key's edge units, None for an empty optional field; raises
    :class:`FieldRefused` naming ``label``, the text and the allowed range ("AUV 2 depth [m]:
    'abc' refused: expected a number in [0, 12000] m").
    """
    rule = field_rule(section, key)
    raw = "" if text is None else str(text).strip()
    if not raw:
        if optional:
            return None
        raise FieldRefused(f"{label}: a value is needed: expected {rule.describe()}")
    try:
        value: Any = int(raw) if rule.kind == "int" else float(raw)
    except ValueError:
        raise FieldRefused(f"{label}: {raw!r} refused: expected {rule.describe()}") from None
    try:
        return rule.check(label, value)
    except ScenarioError:
        raise FieldRefused(f"{label}: {raw} refused: expected {rule.describe()}") from None


def crowding(
    sc: Scenario, key: VehicleKey, xy: tuple[float, float], gap: float
) -> tuple[str, float] | None:
    """The nearest other vehicle closer than ``gap`` [m] to ``xy``: (its label, distance [m])."""
    others = [k for k in vehicle_keys(sc) if k != key]
    if not others:
        return None
    pts = np.array([vehicle_xy(sc, k) for k in others], dtype=float)
    d = np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1])
    i = int(np.argmin(d))
    return (vehicle_label(sc, others[i]), float(d[i])) if d[i] < gap else None


def snap_apart(
    sc: Scenario, key: VehicleKey, xy: tuple[float, float], gap: float
) -> tuple[float, float]:
    """``xy`` if no other vehicle is within ``gap`` [m] of it; else the nearest point to it that
    keeps every other vehicle at least ``gap`` away (searched on rings of 72 points around the
    vehicles it lands on: a drop onto a vehicle puts the dropped one just beside it)."""
    others = [k for k in vehicle_keys(sc) if k != key]
    if not others or gap <= 0.0:
        return xy
    pts = np.array([vehicle_xy(sc, k) for k in others], dtype=float)
    p = np.asarray(xy, dtype=float)

    def clear(q: FloatArray) -> Any:  # (n, 2) -> (n,) bool
        d = np.hypot(q[:, None, 0] - pts[None, :, 0], q[:, None, 1] - pts[None, :, 1])
        return np.all(d >= gap * (1.0 - 1e-9), axis=1)

    if clear(p[None, :])[0]:
        return xy
    angles = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    for scale in (1.02, 1.5, 2.5, 4.0, 8.0):
        cand = (pts[:, None, :] + scale * gap * ring[None, :, :]).reshape(-1, 2)
        ok = cand[clear(cand)]
        if ok.size:
            best = ok[np.argmin(np.hypot(ok[:, 0] - p[0], ok[:, 1] - p[1]))]
            return float(best[0]), float(best[1])
    raise ValueError(f"no free place within {fmt_length(8 * gap)} of the drop point")


# -- views: frozen data for the plots -------------------------------------------------------------
_RC_CACHE: dict[LinkBudget, float] = {}


def detection_range(sc: Scenario) -> float:
    """r_c [m] of the scenario's link (Eq. 9), cached per link budget (a root search, ~7 ms)."""
    link = sc.link_budget()
    try:
        rc = _RC_CACHE.get(link)
    except TypeError:  # a link with array fields is not hashable: no cache
        return float(link.detection_range())
    if rc is None:
        if len(_RC_CACHE) > 256:
            _RC_CACHE.clear()
        rc = _RC_CACHE[link] = float(link.detection_range())
    return rc


def circle_arcs(
    centre: tuple[float, float],
    radius: float,
    box: tuple[float, float, float, float],
    *,
    flatness: float = 1e-4,
) -> tuple[FloatArray, FloatArray]:
    """The part of a circle inside a box, as polyline arcs separated by NaN (x, y) [m].

    ``box`` is (x0, x1, y0, y1) [m]. The circle crosses the box's edges at the angles where
    (x - cx)² + (y - cy)² = r² meets x = x0, x1 or y = y0, y1; of the arcs between consecutive
    crossings, those whose middle lies in the box are sampled, with steps Δθ small enough
    that each chord departs from the circle by its sagitta r (1 - cos(Δθ/2)) ≈ r Δθ²/8 ≤
    ``flatness`` × the box's size. Drawing r_c this way costs the browser the visible part
    only: a canvas arc of r_c = 100 km at a 70 m wide view is ~10⁶ px long and took ~150 ms
    per repaint. Empty arrays when no part of the circle is in the box.
    """
    cx, cy = float(centre[0]), float(centre[1])
    r = float(radius)
    x0, x1, y0, y1 = (float(v) for v in box)
    empty = np.empty(0), np.empty(0)
    if not (math.isfinite(r) and r > 0.0 and x1 > x0 and y1 > y0):
        return empty
    d = np.array([x0 - cx, x1 - cx, y0 - cy, y1 - cy])  # offsets of the four edge lines
    h = np.sqrt(np.maximum(r * r - d * d, 0.0))
    hit = np.abs(d) <= r
    along = np.concatenate([h, -h])  # the other coordinate's offset at each crossing
    across = np.concatenate([d, d])
    vertical = np.tile([True, True, False, False], 2)
    px = np.where(vertical, across, along) + cx
    py = np.where(vertical, along, across) + cy
    on_edge = np.tile(hit, 2) & (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
    angles = np.unique(np.mod(np.arctan2(py[on_edge] - cy, px[on_edge] - cx), 2.0 * np.pi))
    if angles.size == 0:  # no crossing: the circle is wholly inside or wholly outside
        if not (x0 <= cx + r <= x1 and y0 <= cy <= y1):
            return empty
        angles = np.array([0.0])
    ends = np.append(angles[1:], angles[0] + 2.0 * np.pi)
    mid = 0.5 * (angles + ends)
    mx, my = cx + r * np.cos(mid), cy + r * np.sin(mid)
    keep = (mx >= x0) & (mx <= x1) & (my >= y0) & (my <= y1)
    step = math.sqrt(8.0 * flatness * max(x1 - x0, y1 - y0) / r)
    xs: list[FloatArray] = []
    ys: list[FloatArray] = []
    for a, b in zip(angles[keep], ends[keep], strict=True):  # at most eight arcs
        t = np.linspace(a, b, max(2, math.ceil((b - a) / step) + 1))
        xs += [cx + r * np.cos(t), np.array([np.nan])]
        ys += [cy + r * np.sin(t), np.array([np.nan])]
    if not xs:
        return empty
    return np.concatenate(xs[:-1]), np.concatenate(ys[:-1])


@dataclass(frozen=True)
class CirclesView:
    """The AUV circles of the current inputs: centres (k, 2) [m], r_k = max(r̂_k, r_m, r_s) [m]."""

    centres: FloatArray
    radii: FloatArray
    r_m: float


def circles_view(sc: Scenario) -> CirclesView:
    """The circles the planner uses (:func:`usblkit.planning.circle_radii`), without planning:
    drawn even when no route exists, so that the page never shows other circles than the
    message names."""
    circ = sc.circles()
    r_m = analysis.scenario_r_m(sc) if sc.auvs else 0.0
    radii = planning.circle_radii(circ[:, 2], r_m=r_m, turning_radius=sc.usv.turning_radius)
    return CirclesView(circ[:, :2].copy(), np.asarray(radii, dtype=float), float(r_m))


@dataclass(frozen=True)
class RangeFlag:
    """An AUV beyond the link range from the USV start: slant range [m] > r_c [m]."""

    auv: int
    slant_range: float
    detection_range: float


def range_flags(sc: Scenario) -> tuple[RangeFlag, ...]:
    """AUVs whose slant range from the USV start, sqrt(d² + z²), exceeds r_c (Eq. 9): no fix
    of them is possible from there (the echo margin is negative)."""
    if sc.usv.start is None or not sc.auvs:
        return ()
    rc = detection_range(sc)
    s = sc.usv.start
    auv = np.array([[a.x, a.y, a.depth] for a in sc.auvs], dtype=float)
    slant = np.sqrt((auv[:, 0] - s.x) ** 2 + (auv[:, 1] - s.y) ** 2 + auv[:, 2] ** 2)
    return tuple(RangeFlag(int(k), float(slant[k]), rc) for k in np.flatnonzero(slant > rc))


def range_message(sc: Scenario, flags: Sequence[RangeFlag]) -> str:
    """One warning line for the AUVs beyond the link range ("" when none)."""
    if not flags:
        return ""
    parts = [f"{auv_label(sc, f.auv)} ({fmt_length(f.slant_range)})" for f in flags]
    verb = "is" if len(flags) == 1 else "are"
    return (
        f"{', '.join(parts)} {verb} beyond the link range r_c = "
        f"{fmt_length(flags[0].detection_range)} from the USV start (slant range): no fix "
        "from there (marked ✕ on the plan and the map)"
    )


@dataclass(frozen=True)
class PlanView:
    """The planned route (§3.4): polyline [m], length [m], circles r_k [m], r_c [m], timing [ms]."""

    route_x: FloatArray
    route_y: FloatArray
    length: float
    order: tuple[int, ...]
    centres: FloatArray  #: (k, 2) [m]
    radii: FloatArray  #: r_k = max(r̂_k, r_m, r_s) [m]
    r_m: float
    start: FloatArray  #: (x, y, heading) [m, m, rad]
    goal: FloatArray
    detection_range: float  #: r_c [m], Eq. (9)
    elapsed_ms: float
    route: planning.Route | None = None  #: the planner's route (for the exports)


#: Points of the drawn route at most (the route is sampled at [planner].sample_step_m, coarser
#: for long routes: the drawing needs no more, the page stays fast).
DRAWN_POINTS = 4000


def plan_view(sc: Scenario) -> PlanView:
    """Plan the scenario's route (:func:`usblkit.analysis.plan_scenario`) and sample it."""
    t0 = time.perf_counter()
    route, r_m = analysis.plan_scenario(sc)
    poses = route.sample(max(sc.planner.sample_step, route.length / DRAWN_POINTS))
    return PlanView(
        route_x=poses[:, 0],
        route_y=poses[:, 1],
        length=float(route.length),
        order=tuple(route.order),
        centres=np.asarray(route.centres, dtype=float),
        radii=np.asarray(route.radii, dtype=float),
        r_m=float(r_m),
        start=np.asarray(route.start, dtype=float),
        goal=np.asarray(route.goal, dtype=float),
        detection_range=detection_range(sc),
        elapsed_ms=_elapsed_ms(t0),
        route=route,
    )


def plan_message(sc: Scenario, exc: BaseException) -> str:
    """The page's line for a planning failure: the AUV by its label (numbered from 1), the
    page's own controls (:data:`CONTROL_MODE`, :data:`CONTROL_TURNING`), lengths in m or km.

    Other errors are worded as the CLI prints them (:func:`error_line`).
    """
    if not isinstance(exc, planning.PlanningError):
        return error_line(exc)
    touch = f"or set the {CONTROL_MODE} to 'touch'"
    circles = circles_view(sc)
    if exc.circle is not None and 0 <= exc.circle < len(sc.auvs):
        k = exc.circle
        name = auv_label(sc, k)
        circle = (
            f"the circle of {name} (r = {fmt_length(circles.radii[k])} around "
            f"{_fmt_xy(*circles.centres[k])})"
        )
    else:
        name = circle = ""
    pose = f"the USV {exc.pose}" if exc.pose else ""
    if exc.kind == "inside" and exc.pose:
        x, y = vehicle_xy(sc, exc.pose)
        text = f"{pose} {_fmt_xy(x, y)} lies inside {circle}: move it out of the circle, {touch}"
    elif exc.kind == "enclosed":
        text = f"{circle} lies entirely inside other circles: move {name} apart, {touch}"
    elif exc.kind == "blocked-end" and exc.pose:
        how = "leave" if exc.pose == "start" else "reach"
        text = (
            f"no route can {how} {pose} without entering a circle: it is too close to a "
            f"circle for its heading; move it away, turn its heading, {touch}"
        )
    else:
        text = (
            "no route touches every circle without entering one: move the AUVs apart, "
            f"lower the {CONTROL_TURNING}, {touch}"
        )
    return "usblkit: error: " + text


def _plan_child(sc: Scenario, conn: Any) -> None:
    try:
        conn.send((True, plan_view(sc)))
    except ValueError as exc:
        conn.send((False, str(exc)))
    finally:
        conn.close()


def plan_in_process(sc: Scenario, cancel: threading.Event, *, poll: float = 0.02) -> PlanView:
    """:func:`plan_view` in a child process, terminated as soon as ``cancel`` is set.

    For the heavy plans (m >= 6): the planner has no progress callback, so a thread could only
    be abandoned; a process can be stopped. The child comes from a ``forkserver`` (a clean
    process without the server's threads). Raises :class:`Cancelled`, or ``ValueError`` with
    the planner's message.
    """
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["usblkit.explorer.state"])  # children start with it imported
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_plan_child, args=(sc, send), daemon=True)
    proc.start()
    send.close()
    try:
        while not recv.poll(poll):
            if cancel.is_set():
                proc.terminate()
                raise Cancelled("planning cancelled")
            if not proc.is_alive() and not recv.poll(0):
                raise RuntimeError(f"the planning process died (exit code {proc.exitcode})")
        try:
            ok, value = recv.recv()
        except EOFError:
            raise RuntimeError(f"the planning process died (exit code {proc.exitcode})") from None
    finally:
        proc.join(timeout=5.0)
        recv.close()
    if not ok:
        raise ValueError(value)
    result: PlanView = value
    return result


@dataclass(frozen=True)
class UsvMap:
    """lg det J_m [lg(1/m⁴)] and ε_p [m] over USV positions x, y [m] for the scenario's AUVs.

    ``lg_det[i, j]``, ``point_error[i, j]`` and ``out_of_range[i, j]`` are at ``y[i]``, ``x[j]``
    (image rows); ``out_of_range`` is True where some AUV is beyond r_c (slant range).
    """

    x: FloatArray
    y: FloatArray
    lg_det: FloatArray
    point_error: FloatArray
    out_of_range: Any  #: (n, n) bool
    usv_xy: FloatArray  #: the USV (start pose) [m]
    usv_lg_det: float
    usv_point_error: float
    elapsed_ms: float


#: The map's extents: around the plan, ±[formation].map_max_distance_m, ±r_c around the start.
MAP_EXTENTS = ("plan", "formation", "link")


def plan_frame(
    sc: Scenario, route_xy: FloatArray | None = None, *, margin: float = 0.12
) -> tuple[float, float, float]:
    """A square view (centre x, y, half-width [m]) holding every vehicle, circle and the route.

    ``margin`` is added on each side as a fraction of the width; at least 4 r_s wide.
    """
    c = circles_view(sc)
    lo, hi = [np.full(2, np.inf), np.full(2, -np.inf)]
    if len(c.radii):
        lo = np.minimum(lo, (c.centres - c.radii[:, None]).min(axis=0))
        hi = np.maximum(hi, (c.centres + c.radii[:, None]).max(axis=0))
    r_s = sc.usv.turning_radius
    for pose in (sc.usv.start, sc.usv.goal):
        if pose is not None:
            lo = np.minimum(lo, [pose.x - 1.5 * r_s, pose.y - 1.5 * r_s])
            hi = np.maximum(hi, [pose.x + 1.5 * r_s, pose.y + 1.5 * r_s])
    if route_xy is not None and len(route_xy):
        lo = np.minimum(lo, np.min(route_xy, axis=0))
        hi = np.maximum(hi, np.max(route_xy, axis=0))
    if not np.all(np.isfinite(lo)):
        return 0.0, 0.0, 10.0 * r_s
    half = 0.5 * float(np.max(hi - lo)) * (1.0 + 2.0 * margin)
    cx, cy = (lo + hi) / 2.0
    return float(cx), float(cy), max(half, 2.0 * r_s)


def map_extent(sc: Scenario, extent: str = "plan") -> tuple[float, float, float]:
    """Centre x, y and half-width [m] of the bound map (:data:`MAP_EXTENTS`).

    ``"plan"``: the plan view's area (:func:`plan_frame`), so a drag changes what the map shows;
    ``"formation"``: ±[formation].map_max_distance_m around the AUVs' mean; ``"link"``: ±r_c
    around the USV start (where a fix is possible at all).
    """
    if extent == "plan":
        return plan_frame(sc, margin=0.25)
    if not sc.auvs:
        raise ValueError("the scenario has no [[auv]] entries to map the bound of")
    mean = np.mean([[a.x, a.y] for a in sc.auvs], axis=0)
    if extent == "formation":
        return float(mean[0]), float(mean[1]), sc.formation.map_max_distance
    if extent == "link":
        s = sc.usv.start
        cx, cy = (s.x, s.y) if s is not None else (float(mean[0]), float(mean[1]))
        return cx, cy, min(detection_range(sc), 1e6)
    raise ValueError(f"map extent must be one of {MAP_EXTENTS}; got {extent!r}")


def usv_map(
    sc: Scenario,
    *,
    n_points: int = 121,
    half_width: float | None = None,
    centre: tuple[float, float] | None = None,
) -> UsvMap:
    """J_m (Eqs. 21-27) of the scenario's AUVs (x, y, depth) for a grid of USV positions.

    The grid is centred on ``centre`` (default: the AUVs' mean position), ``half_width`` [m]
    either side (default ``[formation].map_max_distance_m``); one vectorized
    :func:`usblkit.fisher.fisher_information` call over all grid points.
    """
    t0 = time.perf_counter()
    if not sc.auvs:
        raise ValueError("the scenario has no [[auv]] entries to map the bound of")
    auv = np.array([[a.x, a.y, a.depth] for a in sc.auvs], dtype=float)
    if np.any(auv[:, 2] <= 0.0):
        raise ValueError("the map needs every AUV below the surface (depth_m > 0)")
    w = sc.formation.map_max_distance if half_width is None else float(half_width)
    cx, cy = auv[:, :2].mean(axis=0) if centre is None else centre
    x = cx + np.linspace(-w, w, int(n_points))
    y = cy + np.linspace(-w, w, int(n_points))
    X, Y = np.meshgrid(x, y)
    sigma = _phase_noise(sc)
    array = sc.array()

    def info(usv_xy: FloatArray) -> FloatArray:
        return fisher.fisher_information(
            usv_xy,
            auv,
            array=array,
            phase_noise=sigma,
        )

    J = info(np.stack([X, Y], axis=-1))
    usv = np.array([sc.usv.start.x, sc.usv.start.y]) if sc.usv.start else np.array([cx, cy])
    J0 = info(usv)
    slant2 = (X[..., None] - auv[:, 0]) ** 2 + (Y[..., None] - auv[:, 1]) ** 2 + auv[:, 2] ** 2
    return UsvMap(
        x=x,
        y=y,
        lg_det=fisher.log10_det(J),
        point_error=fisher.point_error_bound(J),
        out_of_range=np.any(slant2 > detection_range(sc) ** 2, axis=-1),
        usv_xy=usv,
        usv_lg_det=float(fisher.log10_det(J0)),
        usv_point_error=float(fisher.point_error_bound(J0)),
        elapsed_ms=_elapsed_ms(t0),
    )


@dataclass(frozen=True)
class FormationView:
    """The [formation] ring (§3.3) and the optimum of the same m, p, z."""

    current: analysis.FormationSummary
    optimum: analysis.FormationSummary


def formation_view(sc: Scenario) -> FormationView:
    """F, det J_m and ε_p of the [formation] ring and of the optimal ring (SPEC §4)."""
    f = sc.formation
    phi = analysis.azimuths_from_step(f.m, f.azimuth_step)

    def summary(azimuths: FloatArray | None) -> analysis.FormationSummary:
        return analysis.formation_summary(
            f.m, horizontal_distance=f.horizontal_distance, depth=f.depth, array=sc.array(),
            phase_noise=sc.usbl.phase_noise, azimuths=azimuths,
        )  # fmt: skip

    return FormationView(current=summary(phi), optimum=summary(None))


@dataclass(frozen=True)
class LinkView:
    """Link budget (Eqs. 1-9) and sigma_phi from the SNR at the [formation] slant range."""

    summary: Mapping[str, Any]  #: :func:`usblkit.analysis.link_budget_summary`
    slant_range: float  #: S = sqrt(p² + z²) of the [formation] panel [m]
    snr_db: float  #: echo SNR at S (DT = 0) [dB]
    phase_noise: float | None  #: sigma_phi from the SNR [rad]; None outside the model's range
    phase_noise_note: str  #: sigma_phi as text: its value, or its bound and why


#: The SNR range of :func:`usblkit.acoustics.phase_noise_from_snr` [dB].
SNR_MODEL_RANGE_DB = (-300.0, 300.0)


def link_view(sc: Scenario) -> LinkView:
    """r_c, NL and sigma_phi = sqrt(2 / (N 10^(SNR/10))) at the formation's slant range.

    Beyond the σ model's SNR range (the paper's SL = 500 dB gives ~356 dB at 1 km) σ_φ is not
    an error: it is below its value at the range's end, and the note says so.
    """
    S = math.hypot(sc.formation.horizontal_distance, sc.formation.depth)
    snr = float(sc.link_budget().signal_to_noise_ratio(max(S, 1e-9)))
    n = sc.usbl.snr_samples
    lo, hi = SNR_MODEL_RANGE_DB
    sigma: float | None = None
    if snr > hi:
        bound = float(acoustics.phase_noise_from_snr(hi, n_samples=n))
        note = f"< {bound:.2g} rad (SNR {snr:.1f} dB is above the σ model's {hi:g} dB)"
    elif snr < lo:
        note = f"no phase measurement (SNR {snr:.1f} dB is below the σ model's {lo:g} dB)"
    else:
        sigma = float(acoustics.phase_noise_from_snr(snr, n_samples=n))
        note = f"{sigma:.4g} rad"
    return LinkView(analysis.link_budget_summary(sc), S, snr, sigma, note)


class Cancelled(Exception):
    """A Monte Carlo run stopped by its cancel event."""


@dataclass(frozen=True)
class MonteCarloView:
    """ε̂_p [m] with its standard error next to the bound sqrt(tr J⁻¹) [m] over p [m]."""

    horizontal_distance: FloatArray
    point_error: FloatArray
    point_error_std_error: FloatArray
    bound: FloatArray
    n_failed: int
    m: int
    depth: float
    estimator: str
    samples: int
    elapsed_ms: float


def monte_carlo(
    sc: Scenario,
    *,
    progress: Callable[[int, int], None] | None = None,
    cancel: threading.Event | None = None,
    chunk_size: int = 65_536,
) -> MonteCarloView:
    """:func:`usblkit.montecarlo.run_trials` for the [formation] ring (m, bearings, depth).

    Over [montecarlo].horizontal_distances_m with its samples, estimator and seed. ``progress``
    gets (done, total) samples after each chunk; setting ``cancel`` stops the run at the next
    chunk with :class:`Cancelled` (``chunk_size`` does not change the result).
    """
    t0 = time.perf_counter()
    f, mc = sc.formation, sc.montecarlo

    def relay(done: int, total: int) -> None:
        if cancel is not None and cancel.is_set():
            raise Cancelled("Monte Carlo cancelled")
        if progress is not None:
            progress(done, total)

    res = montecarlo.run_trials(
        montecarlo.TrialGeometry.ring(
            np.asarray(mc.horizontal_distances, dtype=float),
            f.depth,
            azimuths=analysis.azimuths_from_step(f.m, f.azimuth_step),
        ),
        array=sc.array(),
        noise=MeasurementNoise(phase=sc.usbl.phase_noise),
        estimator=mc.estimator,
        design=montecarlo.TrialDesign(n_samples=mc.samples, seed=mc.seed, chunk_size=chunk_size),
        progress=relay,
    )
    return MonteCarloView(
        horizontal_distance=np.asarray(res.horizontal_distance, dtype=float),
        point_error=np.asarray(res.point_error, dtype=float),
        point_error_std_error=np.asarray(res.point_error_std_error, dtype=float),
        bound=np.asarray(res.bound_point_error, dtype=float),
        n_failed=int(np.sum(res.n_failed)),
        m=f.m,
        depth=f.depth,
        estimator=mc.estimator,
        samples=mc.samples,
        elapsed_ms=_elapsed_ms(t0),
    )


# -- save, export and load ---------------------------------------------------------------------
def scenario_toml(sc: Scenario) -> str:
    """The validated scenario content (edge units) as TOML text (tomli-w).

    Read back by the loader with every check of a file (the AUVs within the link range of
    their circles included) before it is returned, so the page never writes a file that
    ``usblkit scenario validate`` refuses: ``ValueError`` with the loader's message instead.
    """
    import tomli_w  # the [explore] extra

    head = "# Saved by `usblkit explore`; check with `usblkit scenario validate FILE`.\n"
    text = head + tomli_w.dumps(sc.to_dict())
    loads(text, source=sc.source)
    return text


#: Chord tolerance of the exported waypoints [m] (the CLI's ``--chord-tolerance-m`` default).
EXPORT_CHORD_TOLERANCE_M = 1.0


def route_export_text(sc: Scenario, plan: PlanView, fmt: str) -> str:
    """The planned route as a file of ``fmt`` (a name of :data:`usblkit.vocab.EXPORT_FORMATS`),
    written by the same writer as ``usblkit plan --export`` (:func:`usblkit.formats.exports.
    route_text`), in the frame of the scenario's [origin]."""
    from usblkit.formats.exports import RouteExport, route_text
    from usblkit.report import provenance

    if plan.route is None:
        raise ValueError("no route to export: plan it first")
    origin = sc.geodetic_origin
    if origin is None:
        raise ValueError(
            "a route export needs the local frame's origin: give the origin latitude and "
            "longitude [deg] (the files panel)"
        )
    export = RouteExport(
        route=plan.route,
        origin=origin,
        speed=sc.usv.speed,
        chord_tolerance=EXPORT_CHORD_TOLERANCE_M,
        sample_step=sc.planner.sample_step,
        depths=[a.depth for a in sc.auvs],
        names=[auv_label(sc, k) for k in range(len(sc.auvs))],
        metadata=provenance(sc, seed=None, command="explore"),
    )
    return route_text(export, fmt)


def load_state(name_or_path: str | Path | None = None, *, text: str | None = None) -> Scenario:
    """A preset name or TOML file (:func:`usblkit.scenario.load_scenario`), or TOML ``text``."""
    if text is not None:
        return loads(text, source="<uploaded>")
    return load_scenario("paper" if name_or_path is None else name_or_path)
