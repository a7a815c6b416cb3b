"""The field commands through Typer's CliRunner: `plan --export`, `plan -f geojson`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from _format_checks import check_rfc7946, geojson_errors, kml_schema_errors
from usblkit import geodesy, planning
from usblkit.cli import app
from usblkit.formats.waypoints import route_waypoints

runner = CliRunner()
ORIGIN_ARGS = ["--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"]
ORIGIN = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)


@pytest.mark.parametrize("suffix", [".plan", ".waypoints", ".geojson", ".kml"])
def test_plan_export_by_suffix(tmp_path: Path, suffix: str) -> None:
    target = tmp_path / f"mission{suffix}"
    res = runner.invoke(app, ["plan", "--export", str(target), *ORIGIN_ARGS])
    assert res.exit_code == 0, res.output
    text = target.read_text()
    if suffix == ".plan":
        plan = json.loads(text)
        assert plan["fileType"] == "Plan"
        nav = [it for it in plan["mission"]["items"] if it["command"] == 16]
        route = planning.paper_example().plan()
        wp = route_waypoints(route.legs, chord_tolerance=1.0)
        assert len(nav) <= len(wp) - 1  # minus the merged duplicates (1e-7° rounding)
        assert all(item["params"][1] == 1.0 for item in nav)  # acceptance radius = ε
        assert plan["usblkit"]["command"] == "plan"
        assert plan["usblkit"]["scenario_name"] == "paper"
    elif suffix == ".waypoints":
        assert text.startswith("QGC WPL 110\n")
    elif suffix == ".geojson":
        check_rfc7946(json.loads(text))
        geojson_errors(text)
    else:
        assert kml_schema_errors(text) == ""


def test_plan_geojson_to_stdout_and_chord_tolerance(tmp_path: Path) -> None:
    res = runner.invoke(app, ["plan", "-f", "geojson", "--chord-tolerance-m", "0.05", *ORIGIN_ARGS])
    assert res.exit_code == 0, res.output
    fc = json.loads(res.stdout)
    wp = next(f for f in fc["features"] if f["properties"]["name"] == "autopilot waypoints")
    assert wp["properties"]["chord_tolerance_m"] == 0.05
    pts = np.array(wp["geometry"]["coordinates"])
    xy = geodesy.enu_from_geodetic(np.radians(pts[:, 1]), np.radians(pts[:, 0]), 0.0, origin=ORIGIN)
    route = planning.paper_example().plan()
    ref = route_waypoints(route.legs, chord_tolerance=0.05)
    np.testing.assert_allclose(xy[:, :2], ref.xy, atol=1e-4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--export", "x.shp", *ORIGIN_ARGS], "--export file suffix must be one of"),
        (["--export", "x.plan"], "needs the local frame's origin"),
        (["--export", "x.plan", "--origin-latitude-deg", "91", "--origin-longitude-deg", "0"],
         "--origin-latitude-deg"),
        (["--export", "x.plan", "--origin-latitude-deg", "10"], "must be given together"),
    ],
)  # fmt: skip
def test_plan_export_errors_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    res = runner.invoke(app, ["plan", *args])
    assert res.exit_code == 2
    assert message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_simulate_geojson_layers_from_a_latlon_scenario(run_cli) -> None:
    res = run_cli(["simulate", "-s", EXAMPLES / "field_marseille.toml", "--duration-s", "120",
                   "-f", "geojson"])  # fmt: skip
    assert res.exit_code == 0, res.output
    fc = json.loads(res.stdout)
    check_rfc7946(fc)
    geojson_errors(res.stdout)
    assert fc["usblkit"]["command"] == "simulate"
    names = [f["properties"]["name"] for f in fc["features"]]
    for n in ("USV track", "AUV 1 true", "AUV 1 estimated", "AUV 1 dead reckoning",
              "AUV 1 circle (start)", "AUV 3 circle (end)", "AUV 2 2-sigma"):  # fmt: skip
        assert n in names, n
    true = next(f for f in fc["features"] if f["properties"]["name"] == "AUV 1 true")
    coords = np.array(true["geometry"]["coordinates"])
    assert coords.shape[1] == 3
    np.testing.assert_allclose(coords[:, 2], -800.0, atol=1e-3)  # height = -depth
    assert np.all(np.abs(coords[:, 0] - 5.4) < 0.01)  # lon first
    assert np.all(np.abs(coords[:, 1] - 43.1) < 0.01)
    ell = next(f for f in fc["features"] if f["properties"]["name"] == "AUV 2 2-sigma")
    ring = ell["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1]
    assert ell["properties"]["sigma_east_m"] > 0


def test_simulate_log_needs_out_and_origin(run_cli, tmp_path: Path) -> None:
    res = run_cli(["simulate", "--duration-s", "60", "--log-format", "nmea"])
    assert res.exit_code == 2
    assert "needs the local frame's origin" in res.stderr
    res = run_cli(["simulate", "-s", EXAMPLES / "field_marseille.toml", "--duration-s", "60",
                   "--log-format", "nmea"])  # fmt: skip
    assert res.exit_code == 2
    assert "give --out" in res.stderr


@pytest.mark.parametrize(
    ("name", "fmt", "targets"),
    [("field_survey.nmea", "nmea", ["B01", "B02", "B03"]),
     ("field_survey_evologics.log", "evologics", ["1", "2", "3"])],
)  # fmt: skip
def test_shipped_example_logs_track(run_cli, tmp_path: Path, name, fmt, targets) -> None:
    res = run_cli(["track", EXAMPLES / name, "--format", fmt, "--print", "json",
                   "--out", tmp_path / "t"])  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert [t["target"] for t in data["targets"]] == targets
    assert data["origin"]["latitude_deg"] == pytest.approx(43.1)
    assert any(k.startswith("skipped:") for k in data["counts"])
