"""CLI: ``usblkit error-budget`` through Typer's CliRunner (closed forms for the numbers, an
independent CSV reader for the table, one-line errors and no partial output, a profile that
does not reach the geometry refused or its points labelled)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from usblkit.cli import app

K = 2 * math.pi * 10e3 * 0.04 / 1500.0
runner = CliRunner()


def test_cli_error_budget_paper() -> None:
    res = runner.invoke(app, ["error-budget", "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["profile"].startswith("isovelocity 1500")
    assert data["provenance"]["command"] == "error-budget"
    at = data["at_reference_point"]
    s, e = 1000.0, math.radians(30.0)
    phase = at["sources"]["phase noise"]
    assert_allclose(
        phase["sigma_m"], s * 0.01 / K * math.sqrt(2 + 1 / math.tan(e) ** 2), rtol=2e-2
    )  # nearest grid point: S = 1000 exactly, e = 30 deg exactly
    assert_allclose(phase["horizontal_sigma_m"], s * 0.01 / K * math.sqrt(2), rtol=1e-9)
    assert at["status"] == "linear"
    assert phase["value_from"] == "first order"
    assert phase["kind"] == "noise"
    assert at["sources"]["sound-speed error"]["kind"] == "bias"
    assert_allclose(at["totals"]["twice_drms_m"], 2 * at["totals"]["drms_m"], rtol=1e-15)
    assert data["budget"]["status"][0][0] == "monte-carlo"  # 5° below the horizontal


@pytest.mark.slow  # the Munk budget: every probe and draw through the first-arrival search (~15 s)
def test_cli_error_budget_munk_writes_its_files(tmp_path: Path) -> None:
    out = tmp_path / "eb"
    res = runner.invoke(
        app,
        [
            "error-budget",
            "--sound-speed-profile",
            "munk",
            "--array-depth-m",
            "5",
            "--mc-samples",
            "100",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "refraction ignored" in res.stdout
    for name in ("error_budget.csv", "error_budget.json", "error_budget.png", "error_budget.svg"):
        assert (out / name).stat().st_size > 100
    with (out / "error_budget.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    refr = [r for r in rows if r["source"] == "refraction ignored" and r["elevation_deg"] == "30.0"]
    assert len(refr) == 30
    assert float(refr[-1]["bias_m"]) > 50.0  # 3 km slant range in Munk: tens of metres+
    assert_allclose(
        float(refr[-1]["bias_percent_of_slant_range"]),
        100 * float(refr[-1]["bias_m"]) / float(refr[-1]["slant_range_m"]),
        rtol=1e-12,
    )


def test_cli_error_budget_reads_the_scenarios_at_sea_keys(tmp_path: Path) -> None:
    toml = tmp_path / "sea.toml"
    toml.write_text(
        'name = "sea"\n[environment]\nsound_speed_profile = "isovelocity-1500"\n'
        "[usbl]\nheading_noise_deg = 0.5\nlever_arm_up_m = -4.0\n"
    )
    res = runner.invoke(app, ["error-budget", "--scenario", str(toml), "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["array_depth_m"] == pytest.approx(4.0)
    assert data["noise"]["heading_deg"] == pytest.approx(0.5)
    # heading term = sigma_psi * p, p = S cos(e) (the array's own depth does not matter)
    at = data["at_reference_point"]["sources"]["heading"]["sigma_m"]
    assert_allclose(at, math.radians(0.5) * 1000.0 * math.cos(math.radians(30.0)), rtol=1e-6)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--heading-noise-deg", "-1"],
            "[usbl].heading_noise_deg = -1.0 is invalid: expected a number in [0, 180] deg",
        ),
        (
            ["--array-depth-m", "-3"],
            "Invalid value for '--array-depth-m': must be in [0, 12000] m; got -3",
        ),
        (["--sound-speed-profile", "nowhere"], "not a named profile"),
        (
            ["--elevation-deg", "95"],
            "Invalid value for '--elevation-deg': must be in (0, 90] deg; got 95",
        ),
        (["--plot", "x.txt"], "must end in .png"),
        (
            ["--mc-samples", "10"],
            "Invalid value for '--mc-samples': must be in [100, 20000] draws; got 10",
        ),
        (
            ["--linearity-tolerance", "0"],
            "Invalid value for '--linearity-tolerance': must be in (0, 1]; got 0",
        ),
    ],
)
def test_cli_error_budget_bad_input(args: list[str], message: str, tmp_path: Path) -> None:
    res = runner.invoke(app, ["error-budget", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert message in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()


def test_cli_error_budget_table_reports_drms_and_the_monte_carlo(tmp_path: Path) -> None:
    res = runner.invoke(app, ["error-budget", "--elevation-deg", "5", "--slant-range-m", "2000",
                              "--mc-samples", "300"])  # fmt: skip
    assert res.exit_code == 0, res.output
    for word in ("DRMS", "2DRMS", "no fix", "Monte Carlo of 300 draws", "bias total"):
        assert word in res.stdout, res.stdout
    res = runner.invoke(app, ["error-budget", "--format", "json"])
    assert "Mean of N fixes" not in res.stdout
    res = runner.invoke(app, ["error-budget"])
    assert "Mean of N fixes (3-D)" in res.stdout
    assert "do not average down" in res.stdout


def _short_cast(tmp_path: Path) -> Path:
    path = tmp_path / "cast.csv"
    path.write_text("depth_m,speed_m_s\n0,1500\n50,1495\n100,1490\n")
    return path


def test_cli_error_budget_refuses_a_profile_that_misses_the_reference(tmp_path: Path) -> None:
    """A profile ending at 100 m: the default reference point (1 km, 30°) needs 505 m."""
    out = tmp_path / "o"
    res = runner.invoke(app, ["error-budget", "--sound-speed-profile", str(_short_cast(tmp_path)),
                              "--array-depth-m", "5", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1, res.stderr
    assert "puts the AUV at 505 m" in res.stderr, res.stderr
    assert "(0-100 m)" in res.stderr, res.stderr
    assert "nan" not in res.stdout + res.stderr
    assert not out.exists()


def test_cli_error_budget_labels_the_points_below_a_short_cast(tmp_path: Path) -> None:
    res = runner.invoke(app, ["error-budget", "--sound-speed-profile", str(_short_cast(tmp_path)),
                              "--array-depth-m", "5", "--slant-range-m", "300", "--elevation-deg",
                              "10", "--max-slant-range-m", "600", "--mc-samples", "100",
                              "--format", "json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    status = [s for row in data["budget"]["status"] for s in row]
    assert "out-of-cast" in status
    assert "linear" in status
    b = data["budget"]
    i = b["elevation_deg"].index(90.0)
    assert b["status"][i][-1] == "out-of-cast"
    assert b["total_sigma_m"][i][-1] is None
    assert data["at_reference_point"]["status"] in ("linear", "monte-carlo")
    assert data["at_reference_point"]["totals"]["sigma_m"] > 0


def test_cli_error_budget_refuses_a_monte_carlo_above_the_time_limit(tmp_path: Path) -> None:
    """Munk (500 layers), 20,000 draws: the check runs, then the Monte Carlo it would need
    (about 4e6 fixes) is refused before any draw, naming --mc-samples and --force."""
    out = tmp_path / "o"
    res = runner.invoke(app, ["error-budget", "--sound-speed-profile", "munk", "--array-depth-m",
                              "5", "--mc-samples", "20000", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1, res.stderr
    assert "--mc-samples: about" in res.stderr, res.stderr
    assert "lower --mc-samples or add --force" in res.stderr
    assert not out.exists()
