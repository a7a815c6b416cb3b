"""Scenario positions in WGS-84: [origin] and lat_deg/lon_deg, validated and resolved."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import geodesy, planning
from usblkit.scenario import ScenarioError, load_scenario, loads

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "field_marseille.toml"

BASE = """
[origin]
latitude_deg = 43.1
longitude_deg = 5.4
[usv.start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0
"""


def auv(body: str) -> str:
    return BASE + "[[auv]]\ndepth_m = 100.0\n" + body


def test_example_is_the_paper_geometry_within_a_centimetre():
    sc = load_scenario(EXAMPLE)
    o = sc.geodetic_origin
    assert (math.degrees(o.latitude), math.degrees(o.longitude)) == pytest.approx((43.1, 5.4))
    assert_allclose([[a.x, a.y] for a in sc.auvs], [[25, 10], [25, 23], [36, 40]], atol=0.012)
    assert_allclose(sc.usv.goal.as_array()[:2], [45, 20], atol=0.012)
    assert sc.usv.start.position == (20.0, 0.0)  # given in local metres
    # the local metres are the ENU coordinates of the given lat/lon: back through the inverse
    data = sc.to_dict()
    for a, raw in zip(sc.auvs, data["auv"], strict=True):
        lat, lon, _ = geodesy.geodetic_from_enu([a.x, a.y, 0.0], origin=o)
        assert_allclose(np.degrees([lat, lon]), [raw["lat_deg"], raw["lon_deg"]], atol=1e-10)
    assert "x_m" not in data["auv"][0]  # provenance keeps the file's form
    route = planning.plan_route(
        sc.usv.start.as_array(), sc.usv.goal.as_array(), sc.circles(), turning_radius=3.0
    )
    assert route.length == pytest.approx(planning.paper_example().plan().length, abs=0.05)


def test_overrides_keep_the_geodetic_form():
    sc = load_scenario(EXAMPLE).with_overrides({"usv.speed_m_s": 1.5})
    assert sc.usv.speed == 1.5
    assert sc.auvs[0].x == pytest.approx(25.0, abs=0.012)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (auv("x_m = 1.0\ny_m = 2.0\nlat_deg = 43.1\nlon_deg = 5.4\n"),
         "[[auv]] #1 needs exactly one of x_m, y_m"),
        (auv("lat_deg = 43.1\n"), "[[auv]] #1.lon_deg is required with lat_deg, lon_deg"),
        (auv("lat_deg = 91.0\nlon_deg = 5.4\n"), "lat_deg"),
        (auv("lat_deg = 43.1\nlon_deg = 181.0\n"), "lon_deg"),
        (auv("x_m = 1.0\n"), "[[auv]] #1.y_m is required with x_m, y_m"),
        (auv("depth_m = 1.0\n").replace("[[auv]]\ndepth_m = 100.0\n", "[[auv]]\n"),
         "[[auv]] #1 needs exactly one of"),
        (BASE.replace("longitude_deg = 5.4\n", ""),
         "[origin].longitude_deg is required with [origin].latitude_deg"),
        (BASE.replace("latitude_deg = 43.1\n", "latitude_deg = -95.0\n"),
         "[origin].latitude_deg"),
        (auv("lat_deg = 43.1\nlon_deg = 5.4\n").replace("[origin]\nlatitude_deg = 43.1\n"
                                                        "longitude_deg = 5.4\n", ""),
         "[[auv]] #1.lat_deg needs the local frame's origin"),
        (BASE.replace("x_m = 0.0\ny_m = 0.0\n", "lat_deg = 43.1\nlon_deg = 5.4\nx_m = 0.0\n"),
         "[usv.start] needs exactly one of"),
    ],
)  # fmt: skip
def test_bad_geodetic_input_names_the_key(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        loads(text)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_range_message_names_value_and_range():
    with pytest.raises(ScenarioError, match=r"lat_deg.*91.*\[-90, 90\]"):
        loads(auv("lat_deg = 91.0\nlon_deg = 5.4\n"))


def test_cli_plan_from_latlon_scenario_loads_as_qgc_plan_and_geojson(run_cli, tmp_path):
    res = run_cli(["plan", "-s", EXAMPLE, "--export", tmp_path / "m.plan"])
    assert res.exit_code == 0, res.output
    plan = json.loads((tmp_path / "m.plan").read_text())
    home = plan["mission"]["plannedHomePosition"]
    o = geodesy.GeodeticOrigin.from_degrees(43.1, 5.4)
    e, n, _ = geodesy.enu_from_geodetic(math.radians(home[0]), math.radians(home[1]), 0.0, origin=o)
    assert_allclose([e, n], [20.0, 0.0], atol=1e-4)  # the start, given in local metres
    res = run_cli(["plan", "-s", EXAMPLE, "--format", "geojson"])
    assert res.exit_code == 0, res.output
    fc = json.loads(res.stdout)
    names = {f["properties"]["name"] for f in fc["features"]}
    assert {"USV route", "AUV 1", "AUV 1 circle", "autopilot waypoints"} <= names
    auv1 = next(f for f in fc["features"] if f["properties"]["name"] == "AUV 1")
    assert_allclose(auv1["geometry"]["coordinates"], [5.4003071, 43.10009], atol=1e-9)


def test_cli_bad_coordinates_one_line(run_cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(auv("lat_deg = 43.1\nlon_deg = 200.0\n"))
    res = run_cli(["scenario", "validate", bad])
    assert res.exit_code == 2
    assert "lon_deg" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
