"""`usblkit plan` on the paper's §4.1 example, through Typer's CliRunner."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import planning

START = np.array([20.0, 0.0, math.radians(60.0)])
GOAL = np.array([45.0, 20.0, math.radians(60.0)])
CIRCLES = np.array([[25.0, 10.0, 3.0], [25.0, 23.0, 4.0], [36.0, 40.0, 3.0]])


def test_plan_json_matches_library(run_cli, tmp_path: Path) -> None:
    res = run_cli(["plan", "--format", "json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    ref = planning.plan_route(START, GOAL, CIRCLES, turning_radius=3.0)
    assert_allclose(data["length_m"], ref.length, rtol=1e-12)
    assert data["order"] == list(ref.order)
    assert len(data["contacts"]) == 3
    assert data["r_m_m"] == 0.0
    # every circle touched (clearance ~ 0), none entered (avoid mode)
    assert np.all(np.abs(data["min_clearance_m"]) < 1e-6 * 4.0)
    poses = np.loadtxt(io.StringIO((tmp_path / "route.csv").read_text()), delimiter=",", skiprows=1)
    assert_allclose(poses[0], START, atol=1e-9)
    assert_allclose(poses[-1, :2], GOAL[:2], atol=1e-9)
    step = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert step.max() <= 0.1 + 1e-9
    assert_allclose(step.sum(), data["length_m"], rtol=1e-3)
    d = np.hypot(poses[:, None, 0] - CIRCLES[:, 0], poses[:, None, 1] - CIRCLES[:, 1])
    assert np.all(d >= CIRCLES[:, 2] - 1e-6)
    assert (tmp_path / "route.png").stat().st_size > 20_000


def test_plan_table_and_touch_mode(run_cli) -> None:
    res = run_cli(["plan", "--mode", "touch"])
    assert res.exit_code == 0, res.output
    assert "touch mode" in res.stdout
    assert "AUV 1" in res.stdout


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["plan", "--mode", "fly"], "'fly' is not one of"),
        (["plan", "--angle-samples", "2"], "angle_samples = 2"),
        (["plan", "--r-m-policy", "det_fraction"], "lies inside circle 0"),
    ],
)
def test_plan_bad_input(run_cli, tmp_path: Path, args: list[str], match: str) -> None:
    res = run_cli([*args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert match in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_plan_needs_poses(run_cli, tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text("[[auv]]\nx_m = 1\ny_m = 1\ndepth_m = 10\n")
    res = run_cli(["plan", "--scenario", str(f)])
    assert res.exit_code == 2
    assert "[usv.start]" in res.stderr
