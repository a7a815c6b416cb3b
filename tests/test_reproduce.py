"""The main job: `usblkit reproduce --quick` writes every file, consistent with the library."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
from dataclasses import asdict
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from usblkit import acoustics, analysis, formation, montecarlo, usbl
from usblkit.cli import app
from usblkit.cli._common import prepare_output
from usblkit.report import fmt
from usblkit.reproduce import stages

sys.path.insert(0, str(Path(__file__).parent))

runner = CliRunner()


@pytest.fixture(scope="module")
def report_dir(reproduce_quick: Path) -> Path:
    """The session's one ``reproduce --quick`` (tests/conftest.py), with the scenario's seed."""
    return reproduce_quick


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
    assert not list(report_dir.parent.glob(".usblkit-staging-*")), "staging folder left behind"


def test_results_agree_with_library(paper_scenario, report_dir: Path) -> None:
    results = json.loads((report_dir / "results.json").read_text())
    kw = asdict(paper_scenario.link_budget())
    lb = results["link_budget"]
    assert_allclose(
        lb["detection_range_m"],
        acoustics.detection_range(link=acoustics.LinkBudget(**kw)),
        rtol=1e-12,
    )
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
    seed = sc.montecarlo.seed  # no --seed: the scenario's own
    assert mc["seed"] == results["seed"] == seed
    assert_allclose(mc["m2"]["ratio"], _fig7_m2_ratio(sc, mc, seed), rtol=1e-12)
    assert mc["max_abs_ratio_deviation_in_std_errors"] < 4.0
    prov = json.loads((report_dir / "provenance.json").read_text())
    assert prov["seed"] == seed
    assert prov["scenario"]["sonar"]["source_level_db"] == 500.0


def _fig7_m2_ratio(sc, mc: dict, seed: int) -> np.ndarray:
    """The m = 2 Monte Carlo ratio of Fig. 7 recomputed by the library with ``seed``."""
    ref = montecarlo.run_trials(
        montecarlo.TrialGeometry.ring(mc["m2"]["horizontal_distance_m"], 800.0, n_auv=2),
        array=sc.array(),
        noise=usbl.MeasurementNoise(phase=sc.usbl.phase_noise),
        estimator="shared-offset",
        design=montecarlo.TrialDesign(n_samples=mc["samples"], seed=seed),
    )
    return np.asarray(ref.ratio)


def test_seed_option_reaches_the_monte_carlo(
    paper_scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # --seed with the Fig. 7 Monte Carlo stage only: every stage reads the same Context.seed
    fig7 = next(s for s in stages() if s[0] == "fig7")
    monkeypatch.setattr("usblkit.reproduce.all_stages", lambda: [fig7])
    out = tmp_path / "out"
    result = runner.invoke(app, ["reproduce", "--quick", "--out", str(out), "--seed", "7"])
    assert result.exit_code == 0, result.stderr
    results = json.loads((out / "results.json").read_text())
    mc = results["montecarlo"]
    assert mc["seed"] == results["seed"] == 7
    assert json.loads((out / "provenance.json").read_text())["seed"] == 7
    ratio = _fig7_m2_ratio(paper_scenario, mc, 7)
    assert_allclose(mc["m2"]["ratio"], ratio, rtol=1e-12)
    assert paper_scenario.montecarlo.seed != 7
    other = _fig7_m2_ratio(paper_scenario, mc, paper_scenario.montecarlo.seed)
    assert np.max(np.abs(ratio - other)) > 1e-6  # the seed changes the draws


def test_html_references_only_existing_files(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text()
    refs = re.findall(r'(?:href|src)="([^"#][^"]*)"', page)
    local = [r for r in refs if not r.startswith("data:")]
    assert local, "the report links its SVG files"
    for ref in local:
        assert (report_dir / ref).is_file(), ref
    md = (report_dir / "report.md").read_text()
    for ref in re.findall(r"\]\(([^)#][^)]*)\)", md):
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
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, reproduce_quick: Path
) -> None:
    # Ctrl-C inside a stage of the library's chain (the second one), over a finished report
    out = tmp_path / "o"
    shutil.copytree(reproduce_quick, out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def broken(_ctx: object) -> None:
        raise KeyboardInterrupt

    first = next(s for s in stages() if s[0] == "fig3")  # a cheap stage that writes a figure
    monkeypatch.setattr("usblkit.cli.reproduce.stages", lambda: [first, ("boom", "boom", broken)])
    monkeypatch.setattr("usblkit.reproduce.stages", lambda: [first, ("boom", "boom", broken)])
    result = runner.invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert result.exit_code == 130
    assert result.stderr.count("\n") == 1
    assert "interrupted" in result.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def _processes_with(marker: str) -> list[int]:
    """PIDs of the processes whose environment holds ``marker`` (the run and its children)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and marker.encode() in (proc / "environ").read_bytes():
                found.append(int(proc.name))
        except OSError:  # gone, or not ours
            continue
    return found


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs Linux /proc")
def test_real_ctrl_c_while_the_guidance_missions_sail(tmp_path: Path) -> None:
    # the default run starts its guidance missions in a pool of spawned processes before the
    # first stage (beyond.prepare_guidance); a SIGINT while they sail and the paper's figures
    # are drawn ends the run with one line and exit 130, no output, and no worker left running
    out = tmp_path / "out"
    marker = f"usblkit-test-{uuid.uuid4().hex}"
    script = Path(sys.executable).with_name("usblkit")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "usblkit"]
    env = dict(os.environ, USBLKIT_TEST_MARKER=marker, USBLKIT_PROGRESS_INTERVAL_S="0.2")
    proc = subprocess.Popen(
        [*cmd, "reproduce", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
    )  # fmt: skip
    assert proc.stderr is not None
    first = proc.stderr.readline()  # the first progress line: the stages (and the pool) run
    assert first.startswith("usblkit: reproduce: "), first
    workers = [p for p in _processes_with(marker) if p != proc.pid]
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # pragma: no cover
        proc.kill()
        raise
    lines = [ln for ln in err.splitlines() if not ln.startswith("usblkit: reproduce: ")]
    if proc.returncode == 0:  # pragma: no cover
        pytest.skip("the run finished before the signal")
    assert proc.returncode == 130, err
    assert lines == ["usblkit: interrupted; the previous output is unchanged"], err
    assert workers, "no worker process was running when the signal was sent"
    assert _processes_with(marker) == [], "a worker outlived the run"
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_scenario_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "never"
    result = runner.invoke(app, ["reproduce", "--quick", "--scenario", "nope", "--out", str(out)])
    assert result.exit_code == 2
    assert "unknown scenario" in result.stderr
    assert not out.exists()


def test_html_renders_in_headless_chromium(report_dir: Path, tmp_path: Path) -> None:
    """The whole page, rendered: a window taller than the page, so the screenshot holds all."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian chromium is not installed (tools/ensure-chromium installs it as root)")
    shot = tmp_path / "shot.png"
    height = 24_000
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
                f"--window-size=1200,{height}",
                (report_dir / "report.html").as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=180,
        )
    img = mpimg.imread(shot)[..., :3]
    assert img.shape[:2] == (height, 1200)
    inked = np.flatnonzero((img < 0.9).any(axis=(1, 2)))
    # the page ends inside the window (the screenshot is the whole page) and is long: every
    # figure is embedded and drawn
    assert 6000 < inked.max() < height - 100, inked.max()
    colour_rows = np.mean(np.std(img, axis=2) > 0.02, axis=1) > 0.05  # figures, table shading
    assert np.sum(colour_rows) > 1000
    # nothing wider than the window: the right margin stays blank
    assert float(np.mean(img[:, -40:] < 0.9)) < 0.01


def test_maths_is_rendered_not_raw(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text()
    assert page.count("<math") > 50
    # a LaTeX command the converter does not know would be left as text inside the MathML
    assert not re.search(r">\\[A-Za-z]", page), re.search(r">\\[A-Za-z]+", page)
    visible = re.sub(r"<math.*?</math>", " ", page, flags=re.S)
    visible = re.sub(r"<details>.*?</details>", " ", visible, flags=re.S)
    visible = re.sub(r"<[^>]+>", " ", visible)
    visible = re.sub(r'src="data:[^"]+"', " ", visible)
    for raw in ("J_m", "r_c", "e^{", "\\lg", "\\det", "$"):
        assert raw not in visible, raw
    assert "<details><summary>Provenance" in page


def test_report_layout(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text()
    verdicts = page[
        page.index('id="verdicts"') : page.index("</table>", page.index('id="verdicts"'))
    ]
    for key in ("link-budget", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9"):
        assert f'href="#{key}"' in verdicts
    for word in ("confirmed", "refuted", "corrected"):
        assert f'class="v-{word}"' in verdicts
    assert page.index('id="verdicts"') < page.index('id="section-0"')
    assert "</math> = 0.01 rad" in page
    for fig in ("Figs. 1, 2 and 4",):
        assert fig in page
    assert "<code>" not in page  # no key/value dumps of results.json names
    assert "horizontal_distance_m" not in page.split("<details>")[0]


def test_figures_contain_expected_artists(paper_scenario) -> None:
    from matplotlib.patches import Rectangle

    from usblkit.figures.link_budget import plot_link_budget
    from usblkit.figures.theta import plot_theta_lines

    sc = paper_scenario
    fig = plot_link_budget(sc.link_budget(), overlays=({"source_level": 190.0},), region=3000.0)
    em_ax, nl_ax = fig.axes
    assert len(em_ax.get_lines()) >= 5  # two EM curves, their r_c markers, the zero line
    assert len(nl_ax.get_lines()) == 6  # four components, the total, the operating point
    assert any(isinstance(c, Rectangle) for c in em_ax.patches)  # the 3 km region
    kw = {"array": sc.array(), "phase_noise": 0.01}
    sweep = analysis.theta_sweep(
        "m3",
        theta=np.radians(np.linspace(0, 180, 13)),
        horizontal_distance=[400.0, 800.0, 1600.0, 3000.0],
        depth=800.0,
        **kw,
    )
    fig = plot_theta_lines(sweep, title="t")
    assert [ax.name for ax in fig.axes] == ["rectilinear"] * 3  # no 3-D panels
    ax_d, ax_r, ax_f = fig.axes
    assert len([ln for ln in ax_d.get_lines() if ln.get_label().startswith("$p$")]) == 4
    rel = [ln.get_ydata() for ln in ax_r.get_lines() if ln.get_label().startswith("$p$")]
    assert len(rel) == 4
    assert_allclose([float(np.max(r)) for r in rel], 0.0, atol=1e-12)  # 0 = best theta
    # Fig. 9's family is flat in theta: one panel says so
    flat = analysis.theta_sweep("m4", theta=np.radians(np.linspace(0, 180, 13)),
                                horizontal_distance=[400.0, 3000.0], depth=800.0, **kw)  # fmt: skip
    fig9 = plot_theta_lines(flat, title="t")
    assert len(fig9.axes) == 1
    assert any(t.get_text().startswith("flat:") for t in fig9.axes[0].texts)


# ------------------------------------------------------------------------------------------
# Every numeric sentence of the report, recomputed from results.json
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def claims(report_dir: Path) -> tuple[dict, str]:
    results = json.loads((report_dir / "results.json").read_text())
    text = (report_dir / "report.md").read_text()
    return results, text


def _km(metres: float) -> str:
    return f"{fmt(metres / 1000.0)} km" if metres >= 1000.0 else f"{fmt(metres)} m"


def _bw(hz: float) -> str:
    return f"{fmt(hz / 1000.0)} kHz" if hz >= 1000.0 else f"{fmt(hz)} Hz"


def test_claims_fig7_bound_vs_measured_and_max_z(claims: tuple[dict, str]) -> None:
    results, text = claims
    mc = results["montecarlo"]
    ms = sorted(int(k[1:]) for k in mc if re.fullmatch(r"m\d", k))
    z_all = []
    for m in ms:
        d = mc[f"m{m}"]
        z = np.abs((np.asarray(d["ratio"]) - 1.0) / np.asarray(d["ratio_std_error"]))
        z_all += [(float(v), m, p) for v, p in zip(z, d["horizontal_distance_m"], strict=True)]
    worst, m_w, p_w = max(z_all)
    inside = sum(v <= 2.0 for v, _, _ in z_all)
    assert f"within 2 standard errors of 1 for {inside} of {len(z_all)} points" in text
    assert (
        f"the largest deviation is {fmt(worst, 4)} standard errors ($m$ = {m_w}, "
        f"$p$ = {fmt(p_w)} m)" in text
    )
    for m in (ms[0], ms[-1]):
        d = mc[f"m{m}"]
        for i in (0, -1):
            # each number is labelled: the bound next to the Monte Carlo value
            assert (
                f"bound {fmt(d['bound_point_error_m'][i])} m, measured "
                f"{fmt(d['point_error_m'][i])} m ($m$ = {m})" in text
            )
    # the one table: p rows, bound / measured / ratio ± SE per m
    for i, p in enumerate(mc[f"m{ms[0]}"]["horizontal_distance_m"]):
        row = [fmt(p)]
        for m in ms:
            d = mc[f"m{m}"]
            row += [
                f"{d['bound_point_error_m'][i]:#.4g}",
                f"{d['point_error_m'][i]:#.4g}",
                f"{d['ratio'][i]:.3f} ± {d['ratio_std_error'][i]:.3f}",
            ]
        assert "| " + " | ".join(row) + " |" in text


def test_claims_link_budget(paper_scenario, claims: tuple[dict, str]) -> None:
    results, text = claims
    lb = results["link_budget"]
    kw = asdict(paper_scenario.link_budget())
    table = lb["detection_range_by_bandwidth"]
    region = lb["region_m"]
    for sl, row in zip(table["source_level_db"], table["detection_range_m"], strict=True):
        for b, r in zip(table["bandwidth_hz"], row, strict=True):
            ref = acoustics.detection_range(
                link=acoustics.LinkBudget(**{**kw, "source_level": sl, "bandwidth": b})
            )
            assert_allclose(r, ref, rtol=1e-12)
            assert f"{_km(r)} at $B$ = {_bw(b)}" in text  # r_c always with its bandwidth
    real = dict(zip(table["source_level_db"], table["detection_range_m"], strict=True))[190.0]
    short = [_bw(b) for b, r in zip(table["bandwidth_hz"], real, strict=True) if r < region]
    assert short == ["1 kHz", "4 kHz"]  # the brief's 1.28 km and 0.95 km are below 3 km
    assert f"does not span the {_km(region)} region for $B$ = {' and '.join(short)}" in text
    excess = kw["source_level"] - 190.0
    assert f"{fmt(excess)} dB above a realistic source" in text
    assert (
        f"$10^{{{fmt(excess / 10)}}}$ in intensity ($10^{{{fmt(excess / 20)}}}$ in pressure)"
        in text
    )
    assert "10³¹" not in text
    assert "10¹⁵" not in text  # the powers are written in LaTeX, as asserted above
    # every r_c in the text names its bandwidth within the same clause
    for m in re.finditer(r"\$r_c\$ = (.*?)(?:;|\. |\n)", text):
        assert "$B$" in m.group(1), m.group(0)


def test_claims_sigma_scaling(claims: tuple[dict, str]) -> None:
    results, text = claims
    s = results["sigma_scaling"]
    # J ∝ 1/σ²: lengths ∝ σ, lg det J (2 × 2) shifts by −4 lg(10 σ / σ) = −4
    assert_allclose(s["point_error_bound_ratio_for_10x_sigma"], 10.0, rtol=1e-9)
    assert_allclose(s["lg_det_shift_for_10x_sigma"], -4.0, atol=1e-9)
    assert f"$\\sigma$ = {fmt(s['phase_noise_rad'])} rad" in text
    assert f"the bound is {fmt(s['point_error_bound_ratio_for_10x_sigma'])} times larger" in text
    assert f"changes by {fmt(s['lg_det_shift_for_10x_sigma'])}" in text
    assert text.index("Assumption: phase noise σ") < text.index("## The paper's figures")


def test_claims_formations_and_maps(claims: tuple[dict, str]) -> None:
    results, text = claims
    fo = results["formations"]
    F = [fo[f"m{m}"]["spread_F"] for m in (2, 3, 4)]
    assert_allclose(F, [1.0, 2.25, 4.0], rtol=1e-12)
    assert f"$F$ = {fmt(F)} = $m^2/4$" in text
    for step in (45.0, 90.0):
        assert_allclose(formation.spread(np.radians(step * np.arange(4.0))), 4.0, rtol=1e-12)
    assert "45° and 90° spacing both give $F$ = 4 and 4" in text
    f5 = results["fig5"]
    assert f"differ by up to {fmt(f5['max_abs_diff_a_b'], 3)} in" in text
    assert (
        f"(d) − (c) is zero everywhere (largest difference {fmt(f5['max_abs_diff_c_d'], 2)})"
        in text
    )
    assert f5["max_abs_diff_c_d"] < 1e-12
    # "formation matters more as p/z grows" (confirmed) is its own verdict row, apart from the
    # refuted m = 4 claim; |lg det (b) - lg det (a)| depends on p/z only, 0 at p = 0
    g = f5["abs_diff_a_b_at_depth"]
    assert g["abs_diff"][0] < 1e-12 < g["abs_diff"][1] < g["abs_diff"][2]
    assert g["p_over_z"] == [0.0, 1.0, 3.0]
    rows = [r for r in text.splitlines() if r.endswith("(#fig5) |")]
    assert [r.split(" | ")[1] for r in rows] == ["confirmed", "refuted"]
    # no grid artefact is quoted: the lg det values are at named points, labelled derived
    assert "largest $\\lg\\det J_m$ on the grid" not in text
    assert "| bound |" not in "\n".join(r for r in text.splitlines() if "lg\\det" in r)


def test_claims_route(claims: tuple[dict, str]) -> None:
    results, text = claims
    r = results["route"]
    tol = 1e-9 * max(max(r["radii_m"]), r["turning_radius_m"])
    shown = [0.0 if abs(c) <= tol else c for c in r["min_clearance_m"]]
    assert shown == r["min_clearance_shown_m"] == [0.0, 0.0, 0.0]
    order = " → ".join(f"AUV {k + 1}" for k in r["order"])
    assert f"Route of {fmt(r['length_m'], 5)} m visiting {order}; every circle touched" in text
    assert "| visiting order | AUV 1 → AUV 2 → AUV 3 |" in text  # one-based
    assert "| smallest clearance per circle (0 = touched) | 0, 0, 0 | m |" in text


def test_claims_theta(paper_scenario, claims: tuple[dict, str]) -> None:
    results, text = claims
    sc = paper_scenario
    kw = {"array": sc.array(), "phase_noise": sc.usbl.phase_noise}
    for fig, family in (("fig8", "m3"), ("fig9", "m4")):
        n = results[fig]
        sweep = analysis.theta_sweep(
            family,
            theta=np.radians(np.linspace(0.0, 180.0, 121)),
            horizontal_distance=n["lines_horizontal_distance_m"],
            depth=n["depth_m"],
            **kw,
        )
        assert_allclose(
            n["lines_lg_det_range_over_theta"], np.ptp(sweep.lg_det, axis=0), atol=1e-12
        )
        spreads = ", ".join(fmt(v, 3) for v in n["lines_lg_det_range_over_theta"])
        assert spreads in text
    assert max(results["fig9"]["lines_lg_det_range_over_theta"]) < 1e-12
    assert "Degenerate: $F$ = 4 for every θ" in text
    row = next(r for r in text.splitlines() if r.endswith("(#fig9) |"))
    assert " | degenerate | degenerate: flat in θ ($F$ = 4 for every θ) | " in row


def test_claims_headlines_and_remaining_numbers(claims: tuple[dict, str]) -> None:
    results, text = claims
    lb = results["link_budget"]
    t = lb["detection_range_by_bandwidth"]
    real = dict(zip(t["source_level_db"], t["detection_range_m"], strict=True))[190.0]
    assert (
        f"$r_c$ = {_km(lb['detection_range_m'])} at the printed SL, $B$ = "
        f"{_bw(lb['bandwidth_hz'])}; {_km(real[1])} at SL = 190 dB, "
        f"$B$ = {_bw(t['bandwidth_hz'][1])}" in text
    )
    f5 = results["fig5"]
    assert f"($F$ = {fmt(f5['spread_F'][0])} vs {fmt(f5['spread_F'][1])})" in text
    f8, f9 = results["fig8"], results["fig9"]
    b0, b1 = f8["best_theta_deg_at_p3000"]
    assert_allclose([b0, b1], [60.0, 120.0], atol=1e-9)  # the theta grid holds 60 and 120
    assert f"(grid best {b0:.0f}°/{b1:.0f}°)" in text
    assert f"$F$ peaks at {fmt(f8['spread_F_max'])} for θ = 60° and 120°" in text
    assert (
        f"grows from {fmt(f8['lg_det_range_over_theta_at_p_eq_z'], 3)} at $p = z$ to "
        f"{fmt(f8['lg_det_range_over_theta_at_p3000'], 3)} at $p$ = 3000 m" in text
    )
    assert f8["lg_det_range_over_theta_at_p3000"] > f8["lg_det_range_over_theta_at_p_eq_z"]
    assert f9["spread_F_min"] == f9["spread_F_max"] == 4.0
    route = results["route"]
    for policy, value in route["r_m_under_each_policy_m"].items():
        assert f"| $r_m$ under the {policy} policy | {fmt(value)} | m |" in text
    fo = results["formations"]
    for m in (1, 2, 3, 4):
        assert f"| $m$ = {m}: bound" in text
        assert f"| {fmt(fo[f'm{m}']['point_error_bound_m'])} | m | bound |" in text


# ------------------------------------------------------------------------------------------
# Every number of report.html, traced to results.json (tests/_report_numbers.py)
# ------------------------------------------------------------------------------------------


def test_every_number_in_the_report_is_in_results_json(report_dir: Path) -> None:
    from _report_numbers import _numbers, report_sentences, subtree, untraced

    results = json.loads((report_dir / "results.json").read_text())
    sentences = report_sentences((report_dir / "report.html").read_text())
    keys = {k for k, _ in sentences}
    # every figure and the σ note name their part of results.json
    assert {"link_budget", "formations", "fig5", "route", "montecarlo", "fig8", "fig9",
            "sigma_scaling", "rays.munk", "rays.baltic", "error_budget.munk",
            "error_budget.baltic", "calibration_patterns", "guidance.survey"} <= keys  # fmt: skip
    checked, missing = 0, []
    for key, text in sentences:
        values = list(_numbers(subtree(results, key))) if key else []
        bad = untraced(text, values)
        checked += len(re.findall(r"\d", text))
        missing += [f"[{key or 'no key'}] {b} in: {text[:160]}" for b in bad]
    assert not missing, "\n".join(missing)
    assert checked > 1500  # the walk reads the whole page (2100 digits in --quick)


def test_the_number_walk_catches_an_untraced_number(report_dir: Path) -> None:
    from _report_numbers import report_sentences, untraced

    page = (report_dir / "report.html").read_text()
    typed = page.replace(
        "Ignoring refraction (straight rays at", "Ignoring refraction (1548.5 m/s, at"
    )
    assert typed != page
    key, text = next((k, t) for k, t in report_sentences(typed) if "1548.5 m/s, at" in t)
    assert key == "error_budget.munk"
    assert "1548.5" in untraced(text, [1547.9825, 800.0])  # c at 5 m, not at the surface
    assert untraced("Fig. 5(c), Eqs. 27-32, 2-D, 1σ", []) == []


def test_claims_at_sea(claims: tuple[dict, str]) -> None:
    results, text = claims
    from usblkit.beyond import AT_SEA

    munk = results["error_budget"]["munk"]
    # one array depth for the whole Munk section: the refraction sentence's too
    assert munk["array_depth_m"] == AT_SEA["munk"]["array_depth_m"] == 5.0
    assert results["rays"]["munk"]["array_depth_m"] == 5.0
    b = munk["refraction_bias_at_auv_depth"]
    a = results["rays"]["munk"]["auvs"]
    assert_allclose(b["bias_3d_m"], a["straight_fix_offset_m"], rtol=1e-9)  # two routes
    i1, i3 = b["horizontal_distance_m"].index(1000.0), b["horizontal_distance_m"].index(3000.0)
    assert (
        f"by {fmt(b['bias_3d_m'][i1], 3)} m at 1 km horizontal distance and "
        f"{fmt(b['bias_3d_m'][i3], 3)} m at 3 km" in text
    )
    c_a = munk["sound_speed"]["array_speed_m_s"]
    from usblkit.ocean import SoundSpeedProfile

    assert_allclose(c_a, SoundSpeedProfile.munk().speed_at(5.0), rtol=1e-12)
    assert f"c(array) = {fmt(c_a, 6)} m/s, the speed at the array's 5 m" in text
    # the quoted values are at the reference point itself (on the grid), named exactly
    for name in ("munk", "baltic"):
        n = results["error_budget"][name]
        S, e = AT_SEA[name]["reference"]
        assert (n["reference_slant_range_m"], n["reference_elevation_deg"]) == (S, e)
        assert f"at $S$ = {fmt(S)} m, elevation {fmt(e)}°" in text
        ratio = n["refraction ignored [m]"] / n[n["largest_other_source"] + " [m]"]
        assert_allclose(n["refraction_over_largest_other"], ratio, rtol=1e-12)
        assert f"{fmt(ratio, 2)} times the largest random term other than the phase noise" in text
    # the grid points without a fix are counted (the Baltic panel (b) reaches below the cast)
    assert results["error_budget"]["baltic"]["points by status"]["out-of-cast"] > 0
    assert "gaps are shadow zones" not in text


def test_claims_calibration(claims: tuple[dict, str]) -> None:
    results, text = claims
    cal = results["calibration_patterns"]
    assert list(cal["crlb_sigma"])[:6] == [
        "circle-both-ways", "circle-one-way", "box-both-ways", "cross", "star", "line-one-way",
    ]  # fmt: skip
    from usblkit.calibration import PATTERNS

    assert list(cal["crlb_sigma"]) == list(PATTERNS)  # every registered pattern
    assert cal["rank"]["circle-one-way"] == cal["n_unknowns"] - 1 == 6
    assert cal["unobservable"]["circle-one-way"] == ["depth × roll × sound-speed scale"]
    one = cal["crlb_sigma"]["circle-one-way"]
    assert [k for k, v in one.items() if v is None] == ["depth [m]", "roll [deg]",
                                                         "sound_speed_scale [ppm]"]  # fmt: skip
    assert all(v is not None for v in cal["crlb_sigma"]["circle-both-ways"].values())
    row = next(r for r in text.splitlines() if r.startswith("| circle-one-way |"))
    assert row.count("unobservable (depth × roll × sound-speed scale)") == 3
    assert "| unobservable | unobservable |" not in text  # never all
    # the caption's settings are the run's (results), not typed
    from usblkit.calibration import CalibrationNoise

    assert cal["noise"]["travel_time_us"] == pytest.approx(CalibrationNoise().travel_time * 1e6)
    assert f"travel time {fmt(cal['noise']['travel_time_us'])} µs" in text
    headline = next(r for r in text.splitlines() if r.endswith("(#calibration-patterns) |"))
    assert "depth × roll × sound-speed scale unobservable" in headline


def test_claims_guidance(claims: tuple[dict, str]) -> None:
    results, text = claims
    g = results["guidance"]["survey"]
    n = g["n_missions"]
    for key, (r, se) in g["rms_error_over_pcrlb"].items():
        s = g["stats"][key]
        # RMS error and PCRLB: the same statistic (RMS over time and AUVs)
        assert_allclose(
            r, math.sqrt(s["error_rms_m"][0] ** 2 / s["pcrlb_rms_m"][0] ** 2), rtol=0.5
        )  # the mean of ratios is not the ratio of means: a sanity bound
        assert se >= 0
    # the bound is called beaten only beyond Student's t_{0.975, n-1} (tables: 12.706, 3.182
    # and 2.093 for 1, 3 and 19 degrees of freedom), and the few missions are said
    t = {1: 12.706, 3: 3.182, 19: 2.093}[n - 1]
    assert g["bound_threshold_se"] == pytest.approx(t, abs=1e-3)
    beaten = sorted(k for k, (r, se) in g["rms_error_over_pcrlb"].items() if r + t * se < 1.0)
    sentence = next(x for x in text.split("\n") if "times the PCRLB" in x)
    if beaten:
        assert f"one-sided) for {', '.join(beaten)}" in sentence or all(
            k in sentence for k in beaten
        ), sentence
    else:
        assert "none is below the bound by more than t =" in sentence, sentence
    assert "weak evidence either way" in sentence  # n < 60 missions
    # a gain only at >= 2 SE; otherwise "no significant difference"
    for name, p in g["power"].items():
        q = p["error_mean_m"]
        resolved = abs(q["mean_difference"]) >= 2.0 * q["se_difference"]
        assert (q["verdict"] != "not resolved") == resolved, name
    for row in (r for r in text.splitlines() if r.startswith("| ") and "/" in r.split(" | ")[0]):
        if "gain:" in row:
            d, se = (float(v) for v in re.search(r"gain: ([-+.\d]+) ± ([.\d]+)", row).groups())
            assert abs(d) >= 2 * se, row
    assert "not resolved" not in text
    assert "the paper's repeated tours" not in text
    assert "the paper's USV passes each AUV once" in text
    assert f"{n} missions" in text or f"{n} paired missions" in text


def test_reproduce_writes_exactly_the_files_it_announces(reproduce_quick: Path) -> None:
    # every stage declares its figures (reproduce.stage_figures), so that reproduce --out
    # refuses a user's file of one of those names before the first stage, not after the run
    from usblkit.reproduce import output_files
    from usblkit.scenario import load_scenario

    written = {p.name for p in reproduce_quick.iterdir() if not p.name.startswith(".")}
    assert written == set(output_files(load_scenario("paper"), quick=True))
