"""Route waypoints (chord tolerance), GeoJSON, KML, QGC .plan and WPL writers, each file parsed
back with an independent reader (json + RFC 7946 checks, xml.etree, a WPL grammar)."""

from __future__ import annotations

import datetime as dt
import json
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from _format_checks import check_rfc7946, geojson_errors, kml_schema_errors
from usblkit import dubins, geodesy, planning
from usblkit.formats import geojson, kml, mavlink
from usblkit.formats.features import ellipse_ring, local_feature
from usblkit.formats.layers import route_features
from usblkit.formats.waypoints import chord_count, max_chord_angle, route_waypoints

ORIGIN = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)


@pytest.fixture(scope="module")
def route() -> planning.Route:
    return planning.paper_example().plan()


def distance_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance of each point (M, 2) to the polyline through ``vertices`` (S + 1, 2)."""
    a, b = vertices[:-1], vertices[1:]
    ab = b - a
    t = np.einsum("msk,sk->ms", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("sk,sk->s", ab, ab), 1e-300
    )
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - closest, axis=-1), axis=1)


def circumradius(p: np.ndarray) -> np.ndarray:
    """Radius of the circle through consecutive triples of (N, 2) points (inf if collinear)."""
    a, b, c = p[:-2], p[1:-1], p[2:]
    ab, bc, ca = (np.linalg.norm(u - v, axis=1) for u, v in ((a, b), (b, c), (c, a)))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore"):
        return ab * bc * ca / (2.0 * cross)


# ------------------------------------------------------------------------------ chord count
def test_chord_angle_from_the_sagitta():
    # rho = 50 m, 1 m: 2 arccos(0.98) = 0.40067 rad; a half turn needs ceil(pi / 0.40067) = 8
    assert_allclose(max_chord_angle(50.0, 1.0), 2 * math.acos(0.98), rtol=1e-15)
    assert chord_count(math.pi, turning_radius=50.0, chord_tolerance=1.0) == 8
    # the paper's rho = 3 m with 1 m: the sagitta allows 1.68 rad, the quarter-turn cap wins
    assert max_chord_angle(3.0, 1.0) == pytest.approx(math.pi / 2)
    assert chord_count(math.pi, turning_radius=3.0, chord_tolerance=1.0) == 2
    assert chord_count(0.0, turning_radius=3.0, chord_tolerance=1.0) == 1


@settings(max_examples=200, deadline=None)
@given(
    theta=st.floats(1e-3, 2 * math.pi),
    rho=st.floats(0.5, 500.0),
    eps=st.floats(1e-3, 10.0),
)
def test_chord_count_is_the_smallest_within_tolerance(theta, rho, eps):
    n = chord_count(theta, turning_radius=rho, chord_tolerance=eps)
    sagitta = rho * (1 - math.cos(theta / (2 * n)))
    assert sagitta <= eps * (1 + 1e-9)
    assert theta / n <= math.pi / 2 * (1 + 1e-9)
    if n > 1:  # one chord fewer breaks the tolerance or the quarter-turn cap
        fewer = theta / (n - 1)
        assert rho * (1 - math.cos(fewer / 2)) > eps * (1 - 1e-9) or fewer > math.pi / 2


# ------------------------------------------------------------------------------ waypoints
@pytest.mark.parametrize("tol", [0.01, 0.1, 1.0, 5.0])
def test_waypoint_polyline_within_tolerance_of_the_route(route, tol):
    wp = route_waypoints(route.legs, chord_tolerance=tol)
    dense = route.sample(0.005)[:, :2]
    dev = distance_to_polyline(dense, wp.xy)
    assert dev.max() <= tol * (1 + 1e-6)
    # the bound is reached on some arc (the chords are no shorter than needed) for small tol
    if tol <= 0.1:
        assert dev.max() > 0.5 * tol
    # every waypoint lies on the route (the vehicle passes through them)
    assert distance_to_polyline(wp.xy, dense).max() < 1e-3
    # start, contacts and goal are waypoints
    assert_allclose(wp.xy[0], route.start[:2], atol=1e-12)
    assert_allclose(wp.xy[-1], route.goal[:2], atol=1e-9)
    ends = wp.xy[wp.leg_end]
    assert_allclose(ends[:-1], route.contacts[:, :2], atol=1e-9)


@pytest.mark.parametrize("tol", [0.01, 1.0, 50.0])
def test_waypoints_never_sharper_than_the_turning_radius(route, tol):
    wp = route_waypoints(route.legs, chord_tolerance=tol)
    xy = wp.xy[np.r_[True, np.linalg.norm(np.diff(wp.xy, axis=0), axis=1) > 1e-9]]
    assert np.all(circumradius(xy) >= route.turning_radius * (1 - 1e-7))
    d = np.diff(xy, axis=0)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0])))))
    assert np.all(turn <= math.pi / 2 + 1e-9)


def test_pure_arc_chords():
    """A 3/4 turn on rho = 10 m with 0.1 m: chords subtend 2 arccos(0.99) = 0.2838 rad."""
    leg = dubins.DubinsPath("LSL", (15.0 * math.pi, 0.0, 0.0), 10.0, (0.0, 0.0, 0.0))
    wp = route_waypoints([leg], chord_tolerance=0.1)
    n = math.ceil(0.75 * 2 * math.pi / (2 * math.acos(0.99)))
    assert len(wp) == n + 1
    assert_allclose(np.hypot(wp.xy[:, 0], wp.xy[:, 1] - 10.0), 10.0, atol=1e-9)


def test_bad_tolerance():
    with pytest.raises(ValueError, match="chord_tolerance must be in \\(0, inf\\) m; got -1"):
        max_chord_angle(3.0, -1.0)


# ------------------------------------------------------------------------------ writers
def _latlon(wp):
    llh = geodesy.geodetic_from_enu(np.column_stack([wp.xy, np.zeros(len(wp))]), origin=ORIGIN)
    return llh[:, :2]


WPL_LINE = re.compile(
    r"^(\d+)\t([01])\t(\d+)\t(\d+)" + r"\t(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)" * 7 + r"\t([01])$"
)


def parse_wpl(text: str) -> list[tuple]:
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = []
    for i, line in enumerate(lines[1:]):
        m = WPL_LINE.match(line)
        assert m, f"line {i + 2} breaks the WPL grammar: {line!r}"
        g = m.groups()
        rows.append((int(g[0]), int(g[1]), int(g[2]), int(g[3]), *map(float, g[4:11]), int(g[11])))
    assert [r[0] for r in rows] == list(range(len(rows)))
    assert sum(r[1] for r in rows) == 1
    assert rows[0][1] == 1
    return rows


def enu_of(lat_deg, lon_deg):
    e = geodesy.enu_from_geodetic(np.radians(lat_deg), np.radians(lon_deg), 0.0, origin=ORIGIN)
    return e[..., :2]


def test_wpl_round_trip_and_tolerance(route):
    wp = route_waypoints(route.legs, chord_tolerance=0.5)
    rows = parse_wpl(mavlink.qgc_wpl(_latlon(wp), speed=2.0))
    assert rows[0][2:4] == (0, 16)  # home: MAV_FRAME_GLOBAL, NAV_WAYPOINT
    assert rows[1][3] == 178
    assert rows[1][5] == 2.0
    nav = [r for r in rows[2:]]
    assert all(r[2] == 3 and r[3] == 16 and r[10] == 0.0 for r in nav)
    lat = np.array([rows[0][8]] + [r[8] for r in nav])
    lon = np.array([rows[0][9]] + [r[9] for r in nav])
    xy = enu_of(lat, lon)
    # consecutive waypoints that round to the same 1e-7° point are merged (a joint of two legs)
    r = np.round(np.degrees(_latlon(wp)) * 1e7)
    kept = np.concatenate([[True], np.any(r[1:] != r[:-1], axis=-1)])
    assert_allclose(xy, wp.xy[kept], atol=1e-4)  # 10 decimals of a degree
    assert all(r[5] == 0.0 for r in nav)  # acceptance radius not given: the autopilot's
    dense = route.sample(0.01)[:, :2]
    assert distance_to_polyline(dense, xy).max() <= 0.5 + 1e-3


def test_qgc_plan_round_trip(route):
    wp = route_waypoints(route.legs, chord_tolerance=1.0)
    plan = json.loads(mavlink.qgc_plan(_latlon(wp), speed=2.0, metadata={"seed": 0}))
    assert plan["fileType"] == "Plan"
    assert plan["version"] == 1
    assert plan["groundStation"] == "QGroundControl"
    assert plan["geoFence"]["version"] == 2
    assert plan["rallyPoints"]["version"] == 2
    m = plan["mission"]
    assert m["version"] == 2
    assert m["firmwareType"] == 3
    assert m["vehicleType"] == 11
    assert m["cruiseSpeed"] == 2.0
    items = m["items"]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    for it in items:
        assert it["type"] == "SimpleItem"
        assert it["autoContinue"] is True
        assert len(it["params"]) == 7
        assert all(isinstance(p, int | float) for p in it["params"])
    assert items[0]["command"] == 178
    nav = items[1:]
    assert all(it["command"] == 16 and it["frame"] == 3 for it in nav)
    lat = np.array([m["plannedHomePosition"][0]] + [it["params"][4] for it in nav])
    lon = np.array([m["plannedHomePosition"][1]] + [it["params"][5] for it in nav])
    # MAVLink carries lat/lon as int32 degE7: round as the autopilot does
    lat, lon = np.round(lat * 1e7) / 1e7, np.round(lon * 1e7) / 1e7
    xy = enu_of(lat, lon)
    assert distance_to_polyline(route.sample(0.01)[:, :2], xy).max() <= 1.0 + 0.02


def _features(route):
    wp = route_waypoints(route.legs, chord_tolerance=1.0)
    return route_features(
        route,
        origin=ORIGIN,
        sample_step=0.1,
        depths=[800.0] * 3,
        names=["AUV 1", "AUV 2", "AUV 3"],
        waypoints=wp,
    )


def test_geojson_route_layers(route):
    fc = json.loads(geojson.dumps(_features(route), metadata={"scenario": "paper", "seed": 0}))
    check_rfc7946(fc)
    assert fc["usblkit"] == {"scenario": "paper", "seed": 0}
    by_name = {f["properties"]["name"]: f for f in fc["features"]}
    line = np.array(by_name["USV route"]["geometry"]["coordinates"])
    xy = enu_of(line[:, 1], line[:, 0])
    assert_allclose(xy, route.sample(0.1)[:, :2], atol=1e-4)
    assert by_name["USV route"]["properties"]["length_m"] == pytest.approx(route.length, rel=1e-4)
    circle = np.array(by_name["AUV 2 circle"]["geometry"]["coordinates"][0])
    r = np.hypot(*(enu_of(circle[:, 1], circle[:, 0]) - route.centres[1]).T)
    assert_allclose(r, route.radii[1], atol=1e-4)
    start = by_name["USV start"]["properties"]
    assert start["heading_frame_deg"] == pytest.approx(30.0)  # 60 deg CCW from east
    assert start["heading_true_deg"] == pytest.approx(30.0, abs=1e-3)  # 20 m from the origin


def test_ellipse_ring_is_the_mahalanobis_contour():
    P = np.array([[4.0, 1.5], [1.5, 1.0]])
    ring = ellipse_ring([10.0, -3.0], P, n_sigma=2.0)
    d = ring - [10.0, -3.0]
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(P), d)
    assert_allclose(m2, 4.0, rtol=1e-12)
    assert 0.5 * np.sum(d[:-1, 0] * d[1:, 1] - d[1:, 0] * d[:-1, 1]) > 0  # CCW
    # area of the k-sigma ellipse: pi k^2 sqrt(det P), polygon slightly inside
    area = 0.5 * np.sum(d[:-1, 0] * d[1:, 1] - d[1:, 0] * d[:-1, 1])
    assert area == pytest.approx(math.pi * 4 * math.sqrt(np.linalg.det(P)), rel=1e-2)


def test_geojson_depth_as_height():
    f = local_feature("AUV", "LineString", [[0, 0], [10, 0]], origin=ORIGIN, depth=[800, 805])
    fc = json.loads(geojson.dumps([f]))
    check_rfc7946(fc)
    assert_allclose(
        np.array(fc["features"][0]["geometry"]["coordinates"])[:, 2], [-800, -805], atol=0.01
    )


def test_kml_parses_with_etree(route):
    text = kml.dumps(_features(route), name="paper", metadata={"seed": 0})
    root = ET.fromstring(text.encode("utf-8"))
    ns = {"k": kml.KML_NAMESPACE}
    assert root.tag == f"{{{kml.KML_NAMESPACE}}}kml"
    marks = root.findall("k:Document/k:Placemark", ns)
    names = [m.findtext("k:name", namespaces=ns) for m in marks]
    assert "USV route" in names
    assert "AUV 3 circle" in names
    line = marks[names.index("USV route")].find("k:LineString/k:coordinates", ns)
    pts = np.array([[float(v) for v in t.split(",")] for t in line.text.split()])
    assert_allclose(enu_of(pts[:, 1], pts[:, 0]), route.sample(0.1)[:, :2], atol=1e-4)
    ring = marks[names.index("AUV 3 circle")].find(
        "k:Polygon/k:outerBoundaryIs/k:LinearRing/k:coordinates", ns
    )
    rp = [t for t in ring.text.split()]
    assert rp[0] == rp[-1]
    data = {
        d.get("name"): d.findtext("k:value", namespaces=ns)
        for d in marks[names.index("AUV 1")].findall("k:ExtendedData/k:Data", ns)
    }
    assert float(data["depth_m"]) == 800.0


def test_writers_refuse_empty_input():
    with pytest.raises(ValueError, match="at least one feature"):
        geojson.dumps([])
    with pytest.raises(ValueError, match=">= 2 waypoints"):
        mavlink.qgc_wpl([[0.7, 0.1]], speed=1.0)


# ------------------------------------------------------------------------------ schema validators
def test_kml_validates_against_the_ogc_schema(route):
    text = kml.dumps(_features(route), name="paper", description="d", metadata={"seed": 0})
    assert kml_schema_errors(text) == ""
    # the validator is not vacuous: the schema's child order broken -> rejected
    good_order = "<tessellate>1</tessellate><altitudeMode>clampToGround</altitudeMode>"
    bad_order = "<altitudeMode>clampToGround</altitudeMode><tessellate>1</tessellate>"
    bad = text.replace(good_order, bad_order, 1)
    assert bad != text
    assert "tessellate" in kml_schema_errors(bad)


def test_geojson_validates_with_python_geojson(route):
    geojson_errors(geojson.dumps(_features(route), metadata={"seed": 0}))


# ------------------------------------------------------------------ exports an autopilot can fly


def _export(route, chord_tolerance=0.5, metadata=None):
    from usblkit.formats.exports import RouteExport

    return RouteExport(route=route, origin=ORIGIN, speed=2.0, chord_tolerance=chord_tolerance,
                       sample_step=0.5, depths=[50.0] * len(route.radii),
                       names=[f"AUV {k + 1}" for k in range(len(route.radii))],
                       metadata=metadata)  # fmt: skip


def test_missions_carry_the_acceptance_radius_and_no_duplicate_points(route):
    from usblkit.formats.exports import qgc_plan_text, qgc_wpl_text

    x = _export(route, chord_tolerance=0.5)
    rows = parse_wpl(qgc_wpl_text(x))
    nav = [r for r in rows[2:] if r[3] == 16]
    assert all(r[4] == 0.0 and r[5] == 0.5 and r[6] == 0.0 for r in nav)  # hold, accept, pass
    pts = np.round(np.array([[r[8], r[9]] for r in [rows[0], *nav]]) * 1e7)
    assert np.all(np.any(pts[1:] != pts[:-1], axis=-1))  # no two consecutive equal in degE7
    plan = json.loads(qgc_plan_text(x))
    items = [it for it in plan["mission"]["items"] if it["command"] == 16]
    assert all(it["params"][1] == 0.5 for it in items)


def test_sub_centimetre_arcs_are_merged():
    deg = np.array([[43.1, 5.4], [43.1, 5.4 + 2e-9], [43.1, 5.4 + 4e-9], [43.1001, 5.4]])
    # 0.27 mm apart: the three first round to one degE7 point
    text = mavlink.qgc_wpl(np.radians(deg), speed=1.0)
    rows = parse_wpl(text)
    assert [r[8] for r in rows if r[3] == 16] == pytest.approx([43.1, 43.1001])


def test_kml_replays_in_time_and_validates(route):
    import xml.etree.ElementTree as ET

    from usblkit.formats.exports import kml_text

    x = _export(route, metadata={"created_utc": "2026-01-01T06:00:00+00:00"})
    text = kml_text(x)
    assert kml_schema_errors(text) == ""
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.fromstring(text)
    whens = [dt.datetime.fromisoformat(w.text.replace("Z", "+00:00")).timestamp()
             for w in root.iterfind(".//k:TimeStamp/k:when", ns)]  # fmt: skip
    wp = x.waypoints().xy
    assert len(whens) == len(wp)
    arrive = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(wp, axis=0).T))]) / 2.0
    assert_allclose(np.array(whens) - whens[0], arrive, atol=1e-3)
    assert root.find(".//k:TimeSpan/k:begin", ns) is not None


def test_provenance_paths_are_relative(tmp_path, monkeypatch):
    from usblkit.formats.exports import portable_metadata

    monkeypatch.chdir(tmp_path)
    scen = str(tmp_path / "a" / "s.toml")
    argv = ["plan", "--scenario", scen, "--export", "/elsewhere/mission.plan"]
    meta = {"argv": argv, "scenario_source": scen}
    out = portable_metadata(meta)
    assert out["argv"] == ["plan", "--scenario", "a/s.toml", "--export", "mission.plan"]
    assert out["scenario_source"] == "a/s.toml"
