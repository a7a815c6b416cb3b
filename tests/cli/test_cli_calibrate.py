"""CLI: ``usblkit calibrate`` on simulated records and ``--plan``, through CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit.calibration import (
    CalibrationState,
    CalibrationTruth,
    RunSetup,
    Unknowns,
    calibrate,
    format_records_csv,
    pattern_bound,
    pattern_track,
    read_records_csv,
    simulate_run,
    site_warnings,
)
from usblkit.calibration.records import CalibrationNoise
from usblkit.profiles import load_profile

TRUTH = CalibrationState((5.0, -3.0, 90.0), tuple(np.radians([0.5, -0.3, 2.0])))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def records_csv(tmp_path_factory) -> Path:
    setup = RunSetup(
        frequency=10000.0, spacing=0.04, profile=load_profile("baltic-ctd"),
        lever_arm=(0.0, 0.0, -3.0), transponder_depth=90.0,
    )  # fmt: skip
    track = pattern_track("circle", radius=100.0, turning_radius=15.0, center=(5.0, -3.0))
    rec = simulate_run(
        track, truth=CalibrationTruth(TRUTH), setup=setup, rng=np.random.default_rng(5)
    )
    path = tmp_path_factory.mktemp("cal") / "run.csv"
    path.write_text(format_records_csv(rec, profile_spec="baltic-ctd"), encoding="utf-8")
    return path


def test_calibrate_records_json_matches_the_library(run_cli, records_csv, tmp_path) -> None:
    out = tmp_path / "out"
    result = run_cli(["calibrate", records_csv, "--solve-depth", "--solve-sound-speed",
                      "--format", "json", "--out", out])  # fmt: skip
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    lib = calibrate(read_records_csv(records_csv), Unknowns(depth=True, sound_speed=True))
    for name, v, s, b in zip(lib.names, lib.estimate, lib.sigma, lib.crlb_sigma, strict=True):
        p = data["parameters"][name]
        assert_allclose([p["value"], p["sigma"], p["crlb_sigma"]], [v, s, b], rtol=1e-9)
    yaw = data["parameters"]["yaw"]
    assert abs(yaw["value_deg"] - 2.0) < 3 * yaw["sigma_deg"]
    assert data["provenance"]["command"] == "calibrate"
    assert json.loads((out / "calibration.json").read_text())["n_pings"] == lib.n_pings
    assert (out / "calibration_residuals.png").stat().st_size > 10_000


def test_calibrate_table_shows_estimate_sigma_and_crlb(run_cli, records_csv) -> None:
    result = run_cli(["calibrate", records_csv])
    assert result.exit_code == 0, result.output
    for word in ("yaw", "CRLB", "±"):
        assert word in result.stdout


def test_plan_matches_pattern_bound(run_cli, paper_scenario) -> None:
    args = ["calibrate", "--plan", "box-both-ways", "--radius-m", "120", "--depth-m", "80",
            "--sound-speed-profile", "baltic-ctd", "--format", "json"]  # fmt: skip
    result = run_cli(args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    setup = RunSetup(
        frequency=paper_scenario.sonar.frequency, spacing=paper_scenario.usbl.spacing,
        profile=load_profile("baltic-ctd"), lever_arm=(0.0, 0.0, -3.0),
        noise=CalibrationNoise(phase=paper_scenario.usbl.phase_noise), transponder_depth=80.0,
    )  # fmt: skip
    b = pattern_bound("box-both-ways", radius=120.0, truth=CalibrationState((0.0, 0.0, 80.0)),
                      setup=setup, unknowns=Unknowns())  # fmt: skip
    assert_allclose(list(data["crlb_sigma"].values()), b.sigma, rtol=1e-12)


def test_plan_names_what_a_pattern_cannot_observe_and_bounds_the_rest(run_cli) -> None:
    # one direction around the circle: the transponder always abeam on the same side, so the
    # elevation and the time cannot separate depth, sound-speed scale and roll; the others keep
    # their bound (the former name "circle-ccw" is still accepted)
    args = ["calibrate", "--plan", "circle-ccw", "--radius-m", "1000", "--depth-m", "1000",
            "--solve-depth", "--solve-sound-speed", "--ping-interval-s", "40"]  # fmt: skip
    result = run_cli([*args, "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["pattern"] == "circle-one-way"
    assert data["rank"] == 6
    assert data["unobservable"] == ["depth × roll × sound-speed scale"]
    sigma = data["crlb_sigma"]
    assert [k for k, v in sigma.items() if v is None] == ["depth", "roll", "sound_speed_scale"]
    assert all(v > 0 for k, v in sigma.items() if v is not None)
    table = run_cli(args)
    assert table.stdout.count("unobservable (in depth × roll ×") == 3  # the table wraps the rest


def test_plan_help_lists_the_patterns_by_their_names_only(run_cli) -> None:
    text = run_cli(["calibrate", "--help"]).stdout
    assert "circle-both-ways|circle-one-way|box-both-ways|cross|star|line-one-way" in text
    assert "circle-ccw" not in text


def _nan_in_row(text: str, row: int) -> str:
    lines = text.splitlines()
    k = [i for i, ln in enumerate(lines) if not ln.startswith("#")][row]
    lines[k] = ",".join([*lines[k].split(",")[:-1], "nan"])
    return "\n".join(lines)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.replace("travel_time_s", "tt"), "missing column 'travel_time_s'"),
        (lambda t: _nan_in_row(t, 3), "column 'travel_time_s', data row 3: 'nan' is not finite"),
        (lambda t: "\n".join(t.splitlines()[:18]), "need at least 10 pings"),
        (lambda t: t.replace("antenna_east_m", "antenna_east"), "missing column 'antenna_east_m'"),
        (
            lambda t: t.replace("# transponder_depth_m", "# note"),
            "transponder depth: not estimated",
        ),
    ],
)
def test_bad_records_one_line_exit_2(run_cli, records_csv, tmp_path, edit, needle) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text(edit(records_csv.read_text()), encoding="utf-8")
    out = tmp_path / "out"
    result = run_cli(["calibrate", bad, "--out", out])
    assert result.exit_code == 2, result.output
    assert result.stderr.count("\n") == 1
    assert needle in result.stderr, result.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    "args",
    [
        ["calibrate"],
        ["calibrate", "--plan", "spiral", "--radius-m", "100", "--depth-m", "50"],
        ["calibrate", "--plan", "circle", "--radius-m", "-1", "--depth-m", "50"],
        ["calibrate", "--plan", "circle", "--depth-m", "50"],
        ["calibrate", "missing.csv"],
    ],
)
def test_bad_arguments_one_line_exit_2(run_cli, args) -> None:
    result = run_cli(args)
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1, result.stderr


PLAN_FLAGS = ["--heading-noise-deg", "0.1", "--roll-pitch-noise-deg", "0.03",
              "--gnss-horizontal-noise-m", "0.05", "--gnss-vertical-noise-m", "0.1",
              "--travel-time-noise-s", "3e-5", "--lever-arm-m", "1.5,-0.4,-3"]  # fmt: skip


@pytest.mark.parametrize("pattern", ["cloverleaf", "box-and-cross", "spin"])
def test_plan_takes_the_noise_and_the_lever_arm(run_cli, paper_scenario, pattern) -> None:
    args = ["calibrate", "--plan", pattern, "--radius-m", "120", "--depth-m", "300",
            "--sound-speed-profile", "isovelocity-1500", *PLAN_FLAGS,
            "--format", "json"]  # fmt: skip
    result = run_cli(args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    noise = CalibrationNoise(
        phase=paper_scenario.usbl.phase_noise, travel_time=3e-5, roll_pitch=np.radians(0.03),
        heading=np.radians(0.1), gnss_horizontal=0.05, gnss_vertical=0.1,
    )  # fmt: skip
    setup = RunSetup(
        frequency=paper_scenario.sonar.frequency, spacing=paper_scenario.usbl.spacing,
        profile=load_profile("isovelocity-1500"), lever_arm=(1.5, -0.4, -3.0), noise=noise,
        transponder_depth=300.0,
    )  # fmt: skip
    b = pattern_bound(pattern, radius=120.0, truth=CalibrationState((0.0, 0.0, 300.0)),
                      setup=setup, unknowns=Unknowns())  # fmt: skip
    assert_allclose(list(data["crlb_sigma"].values()), b.sigma, rtol=1e-12)
    assert data["lever_arm_m"] == [1.5, -0.4, -3.0]
    assert data["noise"]["heading_deg"] == pytest.approx(0.1)
    # the box's corners reach 170 m of a 300 m depth: farther than half; the others do not
    assert data["warnings"] == list(site_warnings(farthest=b.farthest, depth=300.0))
    assert bool(data["warnings"]) == (pattern == "box-and-cross")
    # the same without the flags is a different bound: the flags are used
    plain = json.loads(run_cli(args[: args.index(PLAN_FLAGS[0])] + ["--format", "json"]).stdout)
    assert plain["crlb_sigma"] != data["crlb_sigma"]


def test_plan_warns_about_long_lines_and_shallow_water(run_cli) -> None:
    result = run_cli(["calibrate", "--plan", "circle", "--radius-m", "100", "--depth-m", "40",
                      "--sound-speed-profile", "isovelocity-1500", "--format", "json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert len(data["warnings"]) == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("usblkit: warning: the vessel goes 125.8 m from the transponder")
    assert "shallower than 50 m" in lines[1]


def test_records_report_quality_by_heading_cluster(run_cli, records_csv, tmp_path) -> None:
    out = tmp_path / "out"
    result = run_cli(["calibrate", records_csv, "--format", "json", "--out", out,
                      "--heading-noise-deg", "0.05"])  # fmt: skip
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    sectors = [c["sector"] for c in data["heading_clusters"]]
    assert sectors == ["N", "NE", "E", "SE", "S", "SW", "W", "NW"]  # a circle each way
    assert sum(c["n_pings"] for c in data["heading_clusters"]) == data["n_pings"]
    assert data["residuals"]["share_beyond_3"] < 0.02
    assert (out / "calibration_quality.png").stat().st_size > 10_000
    table = run_cli(["calibrate", records_csv])
    assert "Quality by heading cluster" in table.stdout
    assert "Whitened residuals" in table.stdout


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [("--lever-arm-m", "1,2", "--lever-arm-m must be three numbers forward,port,up [m]"),
     ("--lever-arm-m", "0,0,-99", "each in [-50, 50]"),
     ("--heading-noise-deg", "-1",
      "Invalid value for '--heading-noise-deg': must be in [0, 10] deg; got -1"),
     ("--phase-noise-rad", "0",
      "Invalid value for '--phase-noise-rad': must be in (0, 3.14159] rad; got 0"),
     ("--yaw-rate-deg-s", "0",
      "Invalid value for '--yaw-rate-deg-s': must be in (0, 10] deg/s; got 0")],
)  # fmt: skip
def test_plan_flags_one_line_exit_2(run_cli, tmp_path, flag, value, needle) -> None:
    out = tmp_path / "o"
    result = run_cli(["calibrate", "--plan", "spin", "--radius-m", "50", "--depth-m", "200",
                      flag, value, "--out", out])  # fmt: skip
    assert result.exit_code == 2, result.output
    assert result.stderr.count("\n") == 1, result.stderr
    assert needle in result.stderr, result.stderr
    assert not out.exists()
