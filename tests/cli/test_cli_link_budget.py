"""CLI: link-budget and scenario commands through Typer's CliRunner."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import pytest
from click.testing import Result
from numpy.testing import assert_allclose

from usblkit import __version__, acoustics


def _json(run_cli: Callable[..., Result], args: list[str]) -> dict:  # type: ignore[type-arg]
    result = run_cli(args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_link_budget_json_matches_library(paper_scenario, run_cli) -> None:
    data = _json(run_cli, ["link-budget", "--format", "json"])
    kw = asdict(paper_scenario.link_budget())
    assert_allclose(
        data["detection_range_m"],
        acoustics.detection_range(link=acoustics.LinkBudget(**kw)),
        rtol=1e-12,
    )
    assert_allclose(data["noise_level_db"], 32.689453, atol=5e-7)
    assert_allclose(data["absorption_db_per_km"], 1.187030, atol=5e-7)
    assert_allclose(data["directivity_index_db"], 6.989700, atol=5e-7)
    assert_allclose(
        data["transmission_loss_at_detection_range_db"], data["max_transmission_loss_db"]
    )
    prov = data["provenance"]
    assert prov["version"] == __version__
    assert prov["scenario"]["sonar"]["source_level_db"] == 500


def test_link_budget_flags_override_scenario(run_cli) -> None:
    data = _json(
        run_cli,
        [
            "link-budget",
            "--source-level-db",
            "190",
            "--frequency-khz",
            "15",
            "--bandwidth-hz",
            "100",
            "--spreading",
            "1.5",
            "--wind-speed-m-s",
            "5",
            "--shipping",
            "0.2",
            "--format",
            "json",
        ],
    )
    kw = {
        "source_level": 190.0,
        "target_strength": 3.0,
        "n_transducers": 5,
        "detection_threshold": 10.0,
        "frequency": 15e3,
        "wind_speed": 5.0,
        "shipping": 0.2,
        "bandwidth": 100.0,
        "spreading": 1.5,
    }
    assert_allclose(
        data["detection_range_m"],
        acoustics.detection_range(link=acoustics.LinkBudget(**kw)),
        rtol=1e-12,
    )


def test_link_budget_table_output(run_cli) -> None:
    result = run_cli(["link-budget", "--scenario", "paper-realistic-sl"])
    assert result.exit_code == 0
    assert "detection range r_c" in result.stdout
    assert "4578.8 m" in result.stdout


def test_link_budget_plot_and_out(run_cli, tmp_path: Path) -> None:
    plot = tmp_path / "lb.png"
    result = run_cli(["link-budget", "--plot", str(plot), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert plot.stat().st_size > 10_000
    assert (tmp_path / "o" / "link_budget.svg").exists()
    saved = json.loads((tmp_path / "o" / "link_budget.json").read_text())
    assert saved["detection_range_m"] > 0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["link-budget", "--frequency-khz", "-1"], "frequency_khz = -1.0"),
        (["link-budget", "--shipping", "nan"], "shipping = nan"),
        (["link-budget", "--frequency-khz", "abc"], "Invalid value for '--frequency-khz'"),
        (["link-budget", "--scenario", "nope"], "unknown scenario 'nope'"),
        (["link-budget", "--bogus"], "No such option"),
        (["scenario", "show", "nope"], "unknown scenario"),
    ],
)
def test_bad_input_one_line_exit_2_no_output(
    run_cli, tmp_path: Path, args: list[str], match: str
) -> None:
    plot = tmp_path / "never.png"
    result = run_cli(
        [*args, "--plot", str(plot)]
        if args[0] == "link-budget" and "--bogus" not in args
        else args,
    )
    assert result.exit_code == 2
    assert match in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.output
    assert not plot.exists()


def test_malformed_scenario_file(run_cli, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[sonar\nfrequency_khz = 10\n")
    result = run_cli(["link-budget", "--scenario", str(bad), "--plot", str(tmp_path / "x.png")])
    assert result.exit_code == 2
    assert "not valid TOML" in result.stderr
    assert not (tmp_path / "x.png").exists()


def test_scenario_commands(paper_scenario, run_cli, tmp_path: Path) -> None:
    listed = _json(run_cli, ["scenario", "list", "--format", "json"])
    assert {d["name"] for d in listed} >= {"paper", "paper-realistic-sl"}
    shown = run_cli(["scenario", "show", "paper"])
    assert shown.exit_code == 0
    assert "source_level_db = 500.0" in shown.stdout
    assert "physically absurd" in shown.stdout
    good = tmp_path / "good.toml"
    good.write_text(paper_scenario.source and "[sonar]\nsource_level_db = 190\n")
    ok = run_cli(["scenario", "validate", str(good)])
    assert ok.exit_code == 0
    assert "valid" in ok.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[usbl]\nspacing_m = 1.0\n")
    res = run_cli(["scenario", "validate", str(bad)])
    assert res.exit_code == 2
    assert "spacing_m = 1.0" in res.stderr
