"""`usblkit montecarlo` through Typer's CliRunner."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from usblkit import montecarlo
from usblkit.usbl import MeasurementNoise


def test_montecarlo_json_matches_library_and_is_seeded(
    run_cli, paper_array_sigma: Mapping[str, float], tmp_path: Path
) -> None:
    args = [
        "montecarlo",
        "--m",
        "2",
        "--m",
        "3",
        "--depth-m",
        "800",
        "--horizontal-distance-m",
        "0",
        "--horizontal-distance-m",
        "1500",
        "--samples",
        "400",
        "--seed",
        "11",
        "--format",
        "json",
    ]
    res = run_cli([*args, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["estimator"] == "shared-offset"
    assert data["seed"] == 11
    pts = data["points"]
    assert [(p["m"], p["horizontal_distance_m"]) for p in pts] == [
        (2, 0.0),
        (2, 1500.0),
        (3, 0.0),
        (3, 1500.0),
    ]
    ref = montecarlo.run_trials(
        montecarlo.TrialGeometry.ring([0.0, 1500.0], 800.0, n_auv=3),
        array=paper_array_sigma["array"],
        noise=MeasurementNoise(phase=paper_array_sigma["phase_noise"]),
        estimator="shared-offset",
        design=montecarlo.TrialDesign(n_samples=400, seed=11),
    )
    assert_allclose([p["point_error_sq_m2"] for p in pts[2:]], ref.point_error_sq, rtol=1e-12)
    assert_allclose([p["bound_m2"] for p in pts[2:]], ref.bound, rtol=1e-12)
    for p in pts:  # efficient: ratio 1 within 4 of its standard errors
        assert abs(p["ratio"] - 1) < 4 * p["ratio_std_error"]
    again = json.loads(run_cli(args).stdout)
    assert [p["ratio"] for p in again["points"]] == [p["ratio"] for p in pts]
    rows = list(csv.DictReader(io.StringIO((tmp_path / "montecarlo.csv").read_text())))
    assert len(rows) == 4
    assert (tmp_path / "montecarlo.png").stat().st_size > 20_000


def test_montecarlo_table_range_estimator(run_cli) -> None:
    res = run_cli(
        [
            "montecarlo",
            "--estimator",
            "range",
            "--m",
            "1",
            "--samples",
            "200",
            "--horizontal-distance-m",
            "1000",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "range" in res.stdout
    assert "1000" in res.stdout


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--estimator", "magic"], "'magic' is not one of"),
        (["--depth-m", "-5"], "depth_m = -5"),
        (["--horizontal-distance-m", "nan"], "horizontal_distances_m[0] = nan"),
        (["--samples", "1"], "samples = 1"),
        (["--m", "0"], "m_values[0] = 0"),
    ],
)
def test_montecarlo_bad_input(run_cli, tmp_path: Path, args: list[str], match: str) -> None:
    res = run_cli(["montecarlo", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert match in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
