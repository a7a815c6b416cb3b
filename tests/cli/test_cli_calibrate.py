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
