"""The explorer's logic without a browser: every number against the model it must come from."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from typer.testing import CliRunner

from usblkit import acoustics, analysis, fisher, formation, montecarlo, usbl
from usblkit.cli import app
from usblkit.explorer import state as st
from usblkit.scenario import ScenarioError, load_scenario

pytest.importorskip("tomli_w", reason="tomli-w (the [explore] extra) is not installed")


@pytest.fixture(scope="module")
def paper() -> st.Scenario:
    return load_scenario("paper")


def test_plan_view_is_the_planner_route(paper: st.Scenario) -> None:
    v = st.plan_view(paper)
    route, r_m = analysis.plan_scenario(paper)
    assert v.length == pytest.approx(route.length, rel=1e-12)
    assert v.r_m == r_m == 0.0
    np.testing.assert_allclose(v.radii, [3.0, 4.0, 3.0])  # max(r̂_k, r_m, r_s) with r_s = 3 m
    # the sampled polyline is the route: its length matches the reported one
    seg = np.hypot(np.diff(v.route_x), np.diff(v.route_y)).sum()
    assert seg == pytest.approx(v.length, rel=2e-3)
    assert v.detection_range == pytest.approx(acoustics.detection_range(link=paper.link_budget()))


def test_dragging_an_auv_changes_the_route(paper: st.Scenario) -> None:
    xy = paper.circles()[:, :2].copy()
    xy[2] += (4.0, 4.0)
    moved = st.move_vehicles(paper, auv_xy=xy)
    assert (moved.auvs[2].x, moved.auvs[2].y) == (40.0, 44.0)
    assert moved.auvs[0] == paper.auvs[0]
    assert st.plan_view(moved).length > st.plan_view(paper).length  # AUV 3 moved away from the goal


def test_map_is_the_fisher_information_of_the_auvs(paper: st.Scenario) -> None:
    m = st.usv_map(paper, n_points=11, half_width=1000.0)
    auv = np.array([[a.x, a.y, a.depth] for a in paper.auvs])
    i, j = 3, 7
    J = fisher.fisher_information(
        np.array([m.x[j], m.y[i]]), auv, array=paper.array(), phase_noise=0.01
    )
    assert m.lg_det[i, j] == pytest.approx(float(fisher.log10_det(J)), rel=1e-12)
    assert m.point_error[i, j] == pytest.approx(float(fisher.point_error_bound(J)), rel=1e-12)
    assert m.x[0] == pytest.approx(auv[:, 0].mean() - 1000.0)
    assert tuple(m.usv_xy) == (20.0, 0.0)


def test_formation_view_and_its_optimum(paper: st.Scenario) -> None:
    sc = st.set_formation(
        paper, m=3, azimuth_step_deg=30.0, depth_m=800.0, horizontal_distance_m=500.0
    )
    v = st.formation_view(sc)
    np.testing.assert_allclose(np.degrees(v.current.azimuths), [0.0, 30.0, 60.0])
    # F = m²/4 - |Σ e^{2iφ}|²/4 by hand for 0°, 30°, 60°: |1 + e^{i60°} + e^{i120°}|² = 4
    assert v.current.spread == pytest.approx(9 / 4 - 4 / 4)
    assert v.optimum.spread == pytest.approx(9 / 4)
    np.testing.assert_allclose(v.optimum.azimuths, formation.optimal_azimuths(3))
    assert v.optimum.point_error_bound < v.current.point_error_bound


def test_link_view_sigma_from_snr() -> None:
    sc = load_scenario("paper-realistic-sl")
    v = st.link_view(sc)
    S = math.hypot(sc.formation.horizontal_distance, sc.formation.depth)
    snr = float(acoustics.signal_to_noise_ratio(S, link=sc.link_budget()))
    assert v.snr_db == pytest.approx(snr)
    # σ = sqrt(2 / (N 10^(SNR/10))), evaluated by hand
    assert v.phase_noise == pytest.approx(math.sqrt(2.0 / (sc.usbl.snr_samples * 10 ** (snr / 10))))
    assert v.summary["detection_range_m"] == pytest.approx(
        acoustics.detection_range(link=sc.link_budget())
    )


def test_link_view_beyond_the_sigma_model_is_a_bound_not_an_error(paper: st.Scenario) -> None:
    v = st.link_view(paper)  # SL = 500 dB: SNR > 300 dB, outside the phase-noise model
    assert v.phase_noise is None
    assert v.snr_db > 300.0
    # below its value at the model's upper end, 300 dB: sqrt(2 / (100 * 1e30)) by hand
    bound = math.sqrt(2.0 / (100 * 1e30))
    assert v.phase_noise_note.startswith(f"< {bound:.2g} rad")
    assert "above the σ model's 300 dB" in v.phase_noise_note
    assert "must be in" not in v.phase_noise_note  # no internal error text


def test_bad_edits_raise_the_cli_message(paper: st.Scenario) -> None:
    with pytest.raises(ScenarioError) as exc:
        st.set_formation(
            paper, m=3, azimuth_step_deg=None, depth_m=-5.0, horizontal_distance_m=500.0
        )
    cli = CliRunner().invoke(app, ["formation", "--depth-m", "-5"])
    assert cli.exit_code == 2
    # the CLI names its flag first (`--depth-m: `); the explorer has no flags: the rest is equal
    assert st.error_line(exc.value) == cli.stderr.strip().replace("--depth-m: ", "", 1)
    with pytest.raises(ValueError, match="start .* lies inside circle 0"):
        st.plan_view(st.move_vehicles(paper, start_xy=(25.0, 11.0)))
    xy = paper.circles()[:, :2].copy()
    xy[0] = xy[1]  # AUV 1 (3 m) dragged onto AUV 2 (4 m): its circle lies inside the other
    with pytest.raises(ValueError, match="circle 0 .* lies entirely inside other circles"):
        st.plan_view(st.move_vehicles(paper, auv_xy=xy))
    with pytest.raises(ScenarioError, match="spacing_m"):
        st.edit(paper, {"sonar.frequency_khz": 25.0})  # d = 4 cm > λ/2 = 3 cm


def test_monte_carlo_is_run_trials_and_reports_progress(paper: st.Scenario) -> None:
    sc = st.edit(
        paper, {"montecarlo.samples": 200, "montecarlo.horizontal_distances_m": [0.0, 1000.0]}
    )
    seen: list[tuple[int, int]] = []
    v = st.monte_carlo(sc, progress=lambda d, t: seen.append((d, t)), chunk_size=16_384)
    ref = montecarlo.run_trials(
        montecarlo.TrialGeometry.ring([0.0, 1000.0], 800.0, azimuths=formation.optimal_azimuths(3)),
        array=sc.array(), noise=usbl.MeasurementNoise(phase=0.01),
        estimator="shared-offset", design=montecarlo.TrialDesign(n_samples=200, seed=0),
    )  # fmt: skip
    np.testing.assert_array_equal(v.point_error, ref.point_error)  # chunking never changes draws
    np.testing.assert_allclose(v.bound, ref.bound_point_error)
    assert seen[-1] == (400, 400)


def test_monte_carlo_cancel(paper: st.Scenario) -> None:
    stop = threading.Event()
    stop.set()
    with pytest.raises(st.Cancelled):
        st.monte_carlo(paper, cancel=stop, chunk_size=16_384)


def test_saved_toml_round_trips_and_validates(paper: st.Scenario, tmp_path) -> None:
    sc = st.set_pose_heading(st.move_vehicles(paper, goal_xy=(50.0, 25.0)), "goal", 30.0)
    text = st.scenario_toml(sc)
    path = tmp_path / "saved.toml"
    path.write_text(text)
    back = st.load_state(path)
    assert back.to_dict() == sc.to_dict()
    assert back.usv.goal is not None
    assert back.usv.goal.heading == pytest.approx(math.radians(30.0))
    result = CliRunner().invoke(app, ["scenario", "validate", str(path)])
    assert result.exit_code == 0
    assert "valid (3 AUVs" in result.stdout
    assert st.load_state(text=path.read_text()).to_dict() == sc.to_dict()


def test_a_scenario_the_loader_would_refuse_is_not_turned_into_text(paper: st.Scenario) -> None:
    # the page skips the whole-file checks while editing (AUVs may go beyond the link range);
    # saving runs them: an AUV deeper than the link reaches from its circle cannot be saved
    deep = st.edit(paper, {"sonar.source_level_db": 160.0})
    deep = st.set_vehicle(deep, 0, depth_m=11000.0)
    with pytest.raises(ScenarioError, match=r"\[\[auv\]\] #1.depth_m = 11000.0 is invalid"):
        st.scenario_toml(deep)


def test_the_cli_does_not_import_bokeh_until_explore_runs() -> None:
    import subprocess
    import sys

    code = (
        "import sys, usblkit.cli; "
        "print('bokeh' in sys.modules, 'usblkit.explorer.app' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_plan_in_process_is_plan_view_and_cancels(paper: st.Scenario) -> None:
    # in the default tier (~2 s): in the slow tier alone it let the heavy plans (m >= 6) break
    # unnoticed when the plan view began to carry its Route (whose read-only info could not be
    # pickled back from the child)
    import time

    v = st.plan_in_process(paper, threading.Event())  # first call starts the forkserver (~5 s)
    here = st.plan_view(paper)
    assert v.length == pytest.approx(here.length, rel=1e-12)
    assert v.route is not None  # the exports' route came back
    assert here.route is not None
    assert v.route.to_dict() == here.route.to_dict()
    with pytest.raises(ValueError, match="start .* lies inside circle 0"):
        st.plan_in_process(st.move_vehicles(paper, start_xy=(25.0, 11.0)), threading.Event())
    stop = threading.Event()
    threading.Timer(0.05, stop.set).start()
    t0 = time.perf_counter()
    with pytest.raises(st.Cancelled):
        st.plan_in_process(paper, stop)
    assert time.perf_counter() - t0 < 2.0  # terminated, not waited for


def test_latest_wins_runs_the_newest_request_and_cancels_the_running_one() -> None:
    pytest.importorskip("bokeh", reason="bokeh (the [explore] extra) is not installed")
    from usblkit.explorer.app import LatestWins

    started, release = threading.Event(), threading.Event()
    done: list[tuple[int, bool]] = []
    finished = threading.Event()

    def work(request: int, cancel: threading.Event) -> None:
        if request == 0:
            started.set()
            release.wait(5.0)
        done.append((request, cancel.is_set()))
        if request == 3:
            finished.set()

    w = LatestWins(work)
    w.submit(0)
    assert started.wait(5.0)
    assert not w.pending()
    for r in (1, 2, 3):  # queued while 0 runs: only the newest survives
        w.submit(r)
    assert w.pending()  # what lets the running request skip work the newer one redoes
    release.set()
    assert finished.wait(5.0)
    assert done == [(0, True), (3, False)]  # 0 was told to stop; 1 and 2 never ran


@pytest.mark.parametrize(
    ("centre", "radius", "box"),
    [
        ((20.0, 0.0), 111_777.0, (-100.0, 150.0, -120.0, 130.0)),  # r_c far beyond the view
        ((20.0, 0.0), 111_777.0, (111_700.0, 111_900.0, -80.0, 120.0)),  # panned to its edge
        ((0.0, 0.0), 50.0, (-30.0, 80.0, -20.0, 90.0)),  # through the box, several arcs
        ((0.0, 0.0), 5.0, (-30.0, 80.0, -20.0, 90.0)),  # wholly inside
        ((500.0, 500.0), 5.0, (-30.0, 80.0, -20.0, 90.0)),  # wholly outside
    ],
)
def test_circle_arcs_are_the_part_of_the_circle_in_the_box(
    centre: tuple[float, float], radius: float, box: tuple[float, float, float, float]
) -> None:
    x, y = st.circle_arcs(centre, radius, box)
    x0, x1, y0, y1 = box
    tol = 1e-9 * max(radius, abs(x1 - x0))
    ok = np.isfinite(x)
    # every drawn point lies on the circle and in the box; arcs are split by NaN
    np.testing.assert_allclose(np.hypot(x[ok] - centre[0], y[ok] - centre[1]), radius, rtol=1e-12)
    px, py = x[ok], y[ok]
    assert np.all((px >= x0 - tol) & (px <= x1 + tol) & (py >= y0 - tol) & (py <= y1 + tol))
    # brute force: the circle densely sampled; what falls in the box is covered by the arcs
    theta = np.linspace(0.0, 2.0 * np.pi, 1_000_001)
    bx, by = centre[0] + radius * np.cos(theta), centre[1] + radius * np.sin(theta)
    inside = (bx >= x0) & (bx <= x1) & (by >= y0) & (by <= y1)
    if not inside.any():
        assert not ok.any()
        return
    arcs = np.split(np.arange(x.size), np.flatnonzero(~ok))
    ang = np.mod(np.arctan2(by[inside] - centre[1], bx[inside] - centre[0]), 2.0 * np.pi)
    covered = np.zeros(ang.size, dtype=bool)
    for idx in arcs:
        idx = idx[ok[idx]]
        a = np.unwrap(np.arctan2(y[idx] - centre[1], x[idx] - centre[0]))
        lo, hi = min(a[0], a[-1]), max(a[0], a[-1])
        for shift in (-2.0 * np.pi, 0.0, 2.0 * np.pi):
            covered |= (ang + shift >= lo - 1e-9) & (ang + shift <= hi + 1e-9)
        # consecutive points close enough that the chords stay within 1e-3 of the box's size
        chord = np.hypot(np.diff(x[idx]), np.diff(y[idx]))
        sagitta = radius - np.sqrt(np.maximum(radius**2 - (chord / 2) ** 2, 0.0))
        assert np.all(sagitta <= 1e-3 * max(x1 - x0, y1 - y0))
    assert covered.all()
