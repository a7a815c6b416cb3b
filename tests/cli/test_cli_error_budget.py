"""CLI: ``usblkit error-budget`` through Typer's CliRunner (closed forms for the numbers, an
independent CSV reader for the table, one-line errors and no partial output)."""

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


def test_cli_error_budget_paper_and_munk(tmp_path: Path) -> None:
    res = runner.invoke(app, ["error-budget", "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["profile"].startswith("isovelocity 1500")
    assert data["provenance"]["command"] == "error-budget"
    at = data["at_reference_point"]
    s, e = 1000.0, math.radians(30.0)
    assert_allclose(
        at["phase noise"]["sigma_m"], s * 0.01 / K * math.sqrt(2 + 1 / math.tan(e) ** 2), rtol=2e-2
    )  # nearest grid point: S = 1000 exactly, e = 30 deg exactly
    out = tmp_path / "eb"
    res = runner.invoke(
        app,
        [
            "error-budget",
            "--sound-speed-profile",
            "munk",
            "--array-depth-m",
            "5",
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
    at = data["at_reference_point"]["heading"]["sigma_m"]
    assert_allclose(at, math.radians(0.5) * 1000.0 * math.cos(math.radians(30.0)), rtol=1e-6)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--heading-noise-deg", "-1"],
            "[usbl].heading_noise_deg = -1.0 is invalid: expected a number in [0, 180] deg",
        ),
        (["--array-depth-m", "-3"], "array_depth must be in [0, 12000] m; got -3"),
        (["--sound-speed-profile", "nowhere"], "not a named profile"),
        (["--elevation-deg", "95"], "--elevation-deg must be in (0, 90] deg; got 95"),
        (["--plot", "x.txt"], "must end in .png"),
    ],
)
def test_cli_error_budget_bad_input(args: list[str], message: str, tmp_path: Path) -> None:
    res = runner.invoke(app, ["error-budget", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert message in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()
