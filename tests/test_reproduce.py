"""The main job: `usblkit reproduce --quick` writes every file, consistent with the library."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from usblkit import acoustics, analysis, montecarlo
from usblkit.cli import app
from usblkit.cli._common import prepare_output
from usblkit.reproduce import stages

runner = CliRunner()


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "out"
    result = runner.invoke(app, ["reproduce", "--quick", "--out", str(out), "--seed", "7"])
    assert result.exit_code == 0, result.output
    return out


def test_every_file_is_written(report_dir: Path) -> None:
    for name in ("results.json", "provenance.json", "report.md", "report.html"):
        assert (report_dir / name).stat().st_size > 100
    pngs = sorted(report_dir.glob("*.png"))
    assert len(pngs) >= len(stages())
    for png in pngs:
        assert png.with_suffix(".svg").exists()
        img = mpimg.imread(png)
        assert img.shape[0] > 200
        assert img.shape[1] > 200
        assert float(np.std(img[..., :3])) > 0.02, f"{png.name} looks blank"
    assert not list(report_dir.parent.glob(".out.tmp-*")), "temporary folder left behind"


def test_results_agree_with_library(paper_scenario, report_dir: Path) -> None:
    results = json.loads((report_dir / "results.json").read_text())
    kw = paper_scenario.link_budget_kwargs()
    lb = results["link_budget"]
    assert_allclose(lb["detection_range_m"], acoustics.detection_range(**kw), rtol=1e-12)
    assert_allclose(lb["noise_level_db"], 32.689453, atol=5e-7)
    assert_allclose(lb["absorption_db_per_km"], 1.187030, atol=5e-7)
    sc = paper_scenario
    route, _ = analysis.plan_scenario(sc)
    assert_allclose(results["route"]["length_m"], route.length, rtol=1e-12)
    assert results["route"]["order"] == list(route.order)
    assert results["route"]["r_m_under_each_policy_m"]["argmax"] == 0.0
    assert_allclose(results["route"]["r_m_under_each_policy_m"]["det_fraction"], 356.86, atol=0.01)
    for m in (2, 3, 4):
        assert_allclose(results["formations"][f"m{m}"]["spread_F"], m * m / 4, rtol=1e-12)
    assert_allclose(results["formations"]["m3_spread_at_90_deg"], 2.0, rtol=1e-12)
    assert results["fig5"]["max_abs_diff_c_d"] < 1e-12  # refuted m = 4 claim: identical maps
    assert results["fig5"]["max_abs_diff_a_b"] > 0.05
    assert results["fig9"]["lg_det_range_over_theta_at_p3000"] < 1e-12
    assert_allclose(results["fig8"]["best_theta_deg_at_p3000"], [60.0, 120.0], rtol=1e-12)
    mc = results["montecarlo"]
    assert mc["seed"] == 7
    ref = montecarlo.run_trials(
        mc["m2"]["horizontal_distance_m"],
        800.0,
        n_auv=2,
        estimator="shared-offset",
        n_samples=mc["samples"],
        seed=7,
        **sc.array_kwargs(),
        phase_noise=sc.usbl.phase_noise,
    )
    assert_allclose(mc["m2"]["ratio"], ref.ratio, rtol=1e-12)
    assert mc["max_abs_ratio_deviation_in_std_errors"] < 4.0
    prov = json.loads((report_dir / "provenance.json").read_text())
    assert prov["seed"] == 7
    assert prov["scenario"]["sonar"]["source_level_db"] == 500.0


def test_html_references_only_existing_files(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text()
    refs = re.findall(r'(?:href|src)="([^"#][^"]*)"', page)
    local = [r for r in refs if not r.startswith("data:")]
    assert local, "the report links its SVG files"
    for ref in local:
        assert (report_dir / ref).is_file(), ref
    md = (report_dir / "report.md").read_text()
    for ref in re.findall(r"\]\(([^)]+)\)", md):
        assert (report_dir / ref).is_file(), ref
    assert "Errata" in page
    assert "500 dB" in page


def test_output_target_replaces_its_own_files_or_keeps_them(tmp_path: Path) -> None:
    out = tmp_path / "o"
    target = prepare_output(out, command="t")
    assert target is not None
    with target.staging() as tmp:
        (tmp / "new.txt").write_text("first run")
        assert not out.exists()  # nothing appears until the block succeeds
    assert (out / "new.txt").read_text() == "first run"
    again = prepare_output(out, command="t")
    assert again is not None
    with again.staging() as tmp:
        (tmp / "new.txt").write_text("second run")
    assert (out / "new.txt").read_text() == "second run"

    def interrupted() -> None:
        with again.staging() as tmp:
            (tmp / "new.txt").write_text("half")
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        interrupted()
    assert (out / "new.txt").read_text() == "second run"
    assert sorted(p.name for p in out.iterdir()) == [".usblkit-manifest.json", "new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging folder left


def test_interrupted_reproduce_keeps_previous_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "o"
    first_run = runner.invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert first_run.exit_code == 0, first_run.stderr
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def broken(_ctx: object) -> None:
        raise KeyboardInterrupt

    first = stages()[0]
    monkeypatch.setattr("usblkit.cli.reproduce.stages", lambda: [first, ("boom", "boom", broken)])
    monkeypatch.setattr("usblkit.reproduce.stages", lambda: [first, ("boom", "boom", broken)])
    result = runner.invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert result.exit_code == 130
    assert result.stderr.count("\n") == 1
    assert "interrupted" in result.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_bad_scenario_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "never"
    result = runner.invoke(app, ["reproduce", "--quick", "--scenario", "nope", "--out", str(out)])
    assert result.exit_code == 2
    assert "unknown scenario" in result.stderr
    assert not out.exists()


def test_html_renders_in_headless_chromium(report_dir: Path) -> None:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian chromium is not installed (tools/ensure-chromium installs it as root)")
    shot = report_dir.parent / "shot.png"
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                f"--screenshot={shot}",
                "--window-size=1200,1600",
                (report_dir / "report.html").as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=120,
        )
    img = mpimg.imread(shot)[..., :3]
    assert img.shape[:2] == (1600, 1200)
    # a blank page is one colour; the report has text, tables and figures
    assert float(np.std(img)) > 0.05
    assert float(np.mean(img < 0.5)) > 0.01


def test_figures_contain_expected_artists(paper_scenario) -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.contour import ContourSet
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from usblkit.figures.link_budget import plot_link_budget
    from usblkit.figures.theta import plot_theta_sweeps

    sc = paper_scenario
    fig = plot_link_budget(sc.link_budget_kwargs())
    em_ax, nl_ax = fig.axes
    assert len(em_ax.get_lines()) >= 3  # EM curve, zero line, r_c marker
    assert len(nl_ax.get_lines()) == 6  # four components, the total, the operating point
    assert any(isinstance(c, PolyCollection) for c in em_ax.collections)
    kw = {**sc.array_kwargs(), "phase_noise": 0.01}
    theta = np.radians(np.linspace(0, 180, 7))
    sweeps = [
        analysis.theta_sweep(
            "m3", theta=theta, horizontal_distance=np.linspace(0, pmax, 5), depth=800.0, **kw
        )
        for pmax in (800.0, 3000.0)
    ]
    fig = plot_theta_sweeps(*sweeps, title="t")
    kinds = [ax.name for ax in fig.axes]
    assert kinds.count("3d") == 2
    surfaces = [c for ax in fig.axes if ax.name == "3d" for c in ax.collections]
    assert all(isinstance(c, Poly3DCollection) for c in surfaces)
    assert len(surfaces) == 2
    contours = [a for ax in fig.axes for a in ax.get_children() if isinstance(a, ContourSet)]
    assert len(contours) == 4  # filled + lines in each 2-D panel
