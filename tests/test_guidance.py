"""Tests of the guidance policies beyond the paper, each against an independent source.

- CachedLink vs LinkBudget.echo_margin; primitive_poses vs usblkit.dubins.DubinsPath.pose_at;
- FixPredictor vs usblkit.fisher.per_auv_fisher_information (Eq. 27) and Φ(EM/σ_f);
- StationKeeper.optimum vs a brute-force grid of det J; station converges to it (static);
- info never turns tighter than r_s; AdaptiveFormation keeps the spacing, the rate and the
  dead-reckoning noise; the closed loop with a belief-blind tour equals the pre-flown tour;
- mission sweeps: metrics by hand, paired_ratio, bit-identity on synchronous/threads/processes
  (and a loopback cluster: marked ``cluster``); the survey preset's r_c; the CLI.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.stats import norm
from typer.testing import CliRunner

from usblkit import dubins, fisher, mission, usbl
from usblkit.acoustics import LinkBudget
from usblkit.cli import app
from usblkit.mission import policies
from usblkit.mission.closed_loop import AdaptiveFormation
from usblkit.mission.config import MissionSetup
from usblkit.mission.policies import (
    CachedLink,
    FixPredictor,
    StationKeeper,
    dubins_primitives,
    primitive_poses,
)
from usblkit.mission.simulate import fix_predictor, guidance_for, run_mission
from usblkit.scenario import load_scenario
from usblkit.sweep.missions import (
    MissionSweep,
    mission_metrics,
    paired_ratio,
    run_mission_sweep,
)
from usblkit.usbl import UsblArray

LINK = LinkBudget(
    source_level=190.0,
    target_strength=14.0,
    n_transducers=5,
    detection_threshold=10.0,
    frequency=15e3,
    wind_speed=5.0,
    shipping=0.5,
    bandwidth=1000.0,
)
ARRAY = {"frequency": 15e3, "spacing": 0.04, "sound_speed": 1500.0}
ARR = usbl.UsblArray(**ARRAY)


def _predictor(r_c: float = 1e9, fading: float = 0.0, **noise: float) -> FixPredictor:
    return FixPredictor(
        link=CachedLink.of(LINK),
        noise=usbl.MeasurementNoise(phase=0.01, **noise),
        fix=mission.FixModel("constant", 100),
        range_noise=None,
        communication_range=r_c,
        fading=fading,
        array=ARR,
    )


def _survey(**overrides: Any):
    sc = load_scenario("survey")
    return sc.with_overrides(overrides) if overrides else sc


# ---------------------------------------------------------------------------------------------
# building blocks
# ---------------------------------------------------------------------------------------------
def test_cached_link_equals_the_link_budget():
    S = np.array([1.0, 10.0, 500.0, 1155.0, 5000.0])
    assert_allclose(CachedLink.of(LINK).echo_margin(S), LINK.echo_margin(S), rtol=0, atol=1e-11)
    assert CachedLink.of(LINK).detection_range() == pytest.approx(LINK.detection_range())


def test_primitive_poses_match_dubins_paths():
    pose = np.array([3.0, -2.0, 2.5])
    theta = np.linspace(-math.pi, math.pi, 9)
    s = np.array([0.0, 7.0, 30.0, 80.0, 120.0])
    got = primitive_poses(pose, theta, s, turning_radius=15.0)
    paths = dubins_primitives(pose, turning_radius=15.0, length=120.0, n_headings=9)
    ref = np.stack([np.asarray(p.pose_at(s)) for p in paths])
    assert_allclose(got[..., :2], ref[..., :2], atol=1e-9)
    dh = np.angle(np.exp(1j * (got[..., 2] - ref[..., 2])))
    assert_allclose(dh, 0.0, atol=1e-12)
    for p in paths:
        assert p.length == pytest.approx(120.0)
        assert p.turning_radius == 15.0


def test_fix_predictor_is_the_papers_fisher_information_times_the_fix_probability():
    usv = np.array([[0.0, 0.0], [300.0, -100.0]])
    auv = np.array([[200.0, 100.0, 700.0], [-50.0, 400.0, 900.0]])
    J = _predictor().information(usv[:, None], np.zeros((2, 1)), auv[None, :, :2], auv[:, 2])
    ref = fisher.per_auv_fisher_information(usv, auv, phase_noise=0.01, array=UsblArray(**ARRAY))
    assert_allclose(J, ref, rtol=1e-10)
    # fix probability: 1[S <= r_c] * Phi(EM / sigma_f)
    pred = _predictor(r_c=1000.0, fading=3.0)
    S = np.array([400.0, 999.0, 1001.0])
    expected = np.where(S <= 1000.0, norm.cdf(LINK.echo_margin(S) / 3.0), 0.0)
    assert_allclose(pred.fix_probability(S), expected, rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# station keeping
# ---------------------------------------------------------------------------------------------
SHAPE = np.array([[-200.0, -250.0], [200.0, -250.0], [-200.0, 250.0], [200.0, 250.0]])
DEPTH = np.array([500.0, 700.0, 850.0, 1000.0])


def _keeper(pred: FixPredictor) -> StationKeeper:
    return StationKeeper(pred, turning_radius=15.0, usv_speed=2.5, time_step=2.0)


def _expected_fim(usv: np.ndarray) -> np.ndarray:
    """Σ_k 1[EM(S_k) >= 0] J_k(usv) with J_k of Eq. (27) (fisher module; no fading)."""
    auv = np.column_stack([SHAPE, DEPTH])
    J = fisher.per_auv_fisher_information(usv, auv, phase_noise=0.01, array=UsblArray(**ARRAY))
    S = np.sqrt(np.sum((SHAPE - usv[..., None, :]) ** 2, axis=-1) + DEPTH**2)
    return np.sum(J * (LINK.echo_margin(S) >= 0.0)[..., None, None], axis=-3)


def test_station_optimum_beats_a_brute_force_grid_of_the_summed_fim():
    keeper = _keeper(_predictor())
    u = keeper.optimum(SHAPE, DEPTH)
    # independent: det of the summed Eq.-(27) information (links that close) on a 2 m grid
    g = np.arange(-300.0, 300.01, 2.0)
    X, Y = np.meshgrid(g, g, indexing="ij")
    grid = np.stack([X, Y], axis=-1).reshape(-1, 2)
    det = np.linalg.det(_expected_fim(grid))
    best = grid[int(np.argmax(det))]
    assert np.linalg.det(_expected_fim(u)) >= det.max() * (1.0 - 1e-9)
    assert np.hypot(*(u - best)) < 3.0


def _counting(keeper: StationKeeper, calls: list[int]) -> StationKeeper:
    """``keeper`` whose log_det counts its calls (a subclass: the dataclass is frozen)."""

    class Counting(StationKeeper):
        def log_det(self, offsets, shape, depth):  # type: ignore[no-untyped-def]
            calls.append(np.asarray(offsets).size // 2)
            return super().log_det(offsets, shape, depth)

    return Counting(**{f.name: getattr(keeper, f.name) for f in dataclasses.fields(keeper)})


def test_station_optimum_is_scipys_nelder_mead_with_5x_fewer_objective_calls():
    # oracle: the optimum as computed before (a scipy.optimize.minimize Nelder-Mead per start,
    # a scalar call per vertex move), on the test formation and the survey's adaptive shapes
    from oracles.station_optimum import scipy_optimum

    sc = _survey(**{"mission.guidance": "station"})
    survey = guidance_for(_setup(sc, 60.0))
    assert isinstance(survey, StationKeeper)
    task = np.array([[a.x, a.y] for a in sc.auvs])
    depth = np.array([a.depth for a in sc.auvs])
    rot = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    cases = [
        (_keeper(_predictor()), SHAPE, DEPTH),
        (_keeper(_predictor(r_c=1000.0, fading=3.0)), SHAPE, DEPTH),
        (survey, task - task.mean(axis=0), depth),
        (survey, (task - task.mean(axis=0)) @ rot.T * 0.8, depth),
    ]
    batched, scalar = {}, {}
    for n, (keeper, shape, dep) in enumerate(cases):
        calls: list[int] = []
        policies._OPTIMA.clear()
        u = _counting(keeper, calls).optimum(shape, dep)
        ref, nfev = scipy_optimum(keeper, shape, dep)
        assert np.max(np.abs(u - ref)) <= 1e-6
        batched[n], scalar[n] = len(calls) - 1, nfev  # the grid is one call in both
    # the survey's shapes (the missions' searches): >= 5x fewer calls; on the test formation
    # one search from a zero coordinate runs SciPy's 4000 iterations alone (two steps a call)
    assert scalar[2] + scalar[3] >= 5 * (batched[2] + batched[3])
    assert scalar[0] >= 4 * batched[0]


def test_nelder_mead_batch_takes_scipys_steps():
    # oracle: scipy.optimize.minimize(method="Nelder-Mead") one start at a time, on Rosenbrock
    # (shrinks and long valleys), a start with a zero coordinate (SciPy's 0.00025 simplex),
    # and a function that is +inf on part of the plane (ties between infinite vertices)
    from scipy import optimize

    def rosen(v):
        v = np.asarray(v, dtype=float)
        return 100.0 * (v[..., 1] - v[..., 0] ** 2) ** 2 + (1.0 - v[..., 0]) ** 2

    def walled(v):
        v = np.asarray(v, dtype=float)
        f = (v[..., 0] - 0.3) ** 2 + 2.0 * (v[..., 1] + 0.2) ** 2
        return np.where(v[..., 0] > 1.0, np.inf, f)

    rng = np.random.default_rng(5)
    starts = np.vstack([rng.uniform(-2.0, 2.0, (6, 2)), [[0.0, 1.5], [0.99, 0.0]]])
    for f in (rosen, walled):
        calls: list[int] = []

        def counted(v, f=f, calls=calls):  # type: ignore[no-untyped-def]
            calls.append(len(v))
            return f(v)

        x, fun = policies.nelder_mead_batch(counted, starts, xatol=1e-6, fatol=1e-12, max_iter=4000)
        nfev = 0
        for s, x0 in enumerate(starts):
            opts = {"xatol": 1e-6, "fatol": 1e-12, "maxiter": 4000}
            with np.errstate(invalid="ignore"):  # SciPy's inf - inf between walled vertices
                ref = optimize.minimize(lambda v, f=f: float(f(v)), x0, method="Nelder-Mead",
                                        options=opts)  # fmt: skip
            nfev += ref.nfev
            assert_array_equal(x[s], ref.x)
            assert fun[s] == ref.fun
        assert len(calls) < nfev / 3  # one call per step of them all (and per shrink)


def test_station_converges_to_the_fim_optimum_for_a_static_formation():
    sc = _survey(**{"mission.formation_speed_m_s": 0.0, "mission.guidance": "station"})
    r = mission.simulate_scenario(sc, duration=600.0, seed=1)
    setup = _setup(sc, 600.0)
    keeper = guidance_for(setup)
    assert isinstance(keeper, StationKeeper)
    task = r.task_point[0]
    target = task.mean(axis=0) + keeper.optimum(task - task.mean(axis=0), DEPTH)
    d = np.hypot(*(r.usv_pose[:, :2] - target).T)
    # start 100+ m away; after the approach the USV circles the point at its turning radius
    assert d[0] > 100.0
    late = d[r.times > 300.0]
    assert late.max() < 2.0 * 15.0 + 5.0  # the circle through the point, + one step


def _setup(sc: Any, duration: float) -> MissionSetup:
    return MissionSetup.from_scenario(sc, duration=duration)


# ---------------------------------------------------------------------------------------------
# information seeking and the closed loop
# ---------------------------------------------------------------------------------------------
def _max_turn_rate(poses: np.ndarray, step: float) -> float:
    dh = np.angle(np.exp(1j * np.diff(poses[:, 2])))
    return float(np.max(np.abs(dh)) / step)


def test_info_never_turns_tighter_than_the_turning_radius():
    sc = _survey(**{"mission.guidance": "info"})
    r = mission.simulate_scenario(sc, duration=400.0, seed=2)
    step = sc.usv.speed * sc.mission.time_step
    # heading change per metre <= 1 / r_s (a Dubins car), and the USV did turn. The track is
    # sampled every ds = 0.5 m and flown by chord length: a chord of an arc of angle a = ds/r_s
    # is shorter than the arc by sin(a/2)/(a/2), so the rate per chord metre is 1/r_s times
    # (a/2)/sin(a/2) = 1 + a²/24 (4.6e-5 here), the only allowance
    a = 0.5 / 15.0
    bound = (1.0 / 15.0) * (0.5 * a) / math.sin(0.5 * a) + 1e-12
    assert _max_turn_rate(r.usv_pose, step) <= bound
    assert _max_turn_rate(r.usv_pose, step) > 0.5 / 15.0
    assert len(r.replan_kind) > 10
    assert set(r.replan_kind) == {"info"}
    # chord of each step: a Dubins car at speed v moves v dt (<= along an arc)
    chord = np.hypot(*np.diff(r.usv_pose[:, :2], axis=0).T)
    assert np.all(chord <= step + 1e-9)
    assert np.all(chord >= 2.0 * 15.0 * math.sin(step / 30.0) - 1e-6)


@dataclasses.dataclass(frozen=True)
class _BlindTour:
    """The tour planner, run through the closed loop (it receives, and ignores, the belief)."""

    inner: Any
    reads_estimate: bool = True

    def start(self, formation):
        return self.inner.start(formation)

    def decide(self, epoch):
        assert epoch.belief is not None
        assert epoch.belief.P.shape[-2:] == (4, 4)
        return self.inner.decide(dataclasses.replace(epoch, belief=None))


def test_closed_loop_with_a_belief_blind_policy_equals_the_preflown_path():
    sc = _survey()
    setup = _setup(sc, 300.0)
    tour = guidance_for(setup)
    a = run_mission(setup, np.random.default_rng(5), guidance=tour)
    b = run_mission(setup, np.random.default_rng(5), guidance=_BlindTour(tour))
    assert_array_equal(a.usv_pose, b.usv_pose)
    assert_array_equal(a.slot_outcome, b.slot_outcome)
    # the step-wise link budget (CachedLink) equals the vectorized one to rounding
    assert_allclose(b.estimate, a.estimate, rtol=0, atol=1e-9)
    assert_allclose(b.slot_echo_margin, a.slot_echo_margin, rtol=0, atol=1e-9)


def test_adaptive_formation_keeps_spacing_rate_and_noise():
    sc = _survey(
        **{"mission.formation_policy": "adaptive", "mission.rearrangement_rate_deg_s": 1.0}
    )
    fixed = mission.simulate_scenario(
        sc.with_overrides({"mission.formation_policy": "fixed"}), duration=400.0, seed=4
    )
    r = mission.simulate_scenario(sc, duration=400.0, seed=4)
    tp = r.task_point
    pair = np.hypot(*np.moveaxis(tp[:, :, None] - tp[:, None], -1, 0))
    assert_allclose(pair, np.broadcast_to(pair[0], pair.shape), atol=1e-9)  # rigid spacing
    centre = tp.mean(axis=1)
    assert_allclose(centre, fixed.task_point.mean(axis=1), atol=1e-9)  # the centre runs its lines
    ang = np.unwrap(np.arctan2(*(tp[:, 0] - centre).T[::-1]))
    rate = np.abs(np.diff(ang)) / sc.mission.time_step
    assert rate.max() <= math.radians(1.0) * (1 + 1e-9)
    assert np.ptp(ang) > math.radians(5.0)  # it did rotate
    # dead reckoning: same noise draws, so the same error relative to the (rotated) truth
    assert_allclose(
        r.dr_position - r.true_position[..., :2],
        fixed.dr_position - fixed.true_position[..., :2],
        atol=1e-9,
    )


def test_adaptive_best_rotation_is_a_brute_force_argmax():
    pred = _predictor()
    ad = AdaptiveFormation(pred, rate=0.01, time_step=1.0, n_angles=72)
    usv, centre = np.array([600.0, 100.0]), np.array([0.0, 0.0])
    phi = ad.best_rotation(usv, centre, SHAPE, DEPTH)
    auv_det = []
    for a in np.linspace(-math.pi, math.pi, 72, endpoint=False):
        c, s = math.cos(a), math.sin(a)
        rot = SHAPE @ np.array([[c, s], [-s, c]])
        auv = np.column_stack([rot, DEPTH])
        auv_det.append(
            np.linalg.det(
                fisher.fisher_information(usv, auv, phase_noise=0.01, array=UsblArray(**ARRAY))
            )
        )
    assert phi == pytest.approx(
        np.linspace(-math.pi, math.pi, 72, endpoint=False)[np.argmax(auv_det)]
    )
    assert ad.turn(0.0, 1.0) == pytest.approx(0.01)
    assert ad.turn(0.0, -0.005) == pytest.approx(-0.005)
    assert ad.turn(0.3, math.nan) == 0.3


# ---------------------------------------------------------------------------------------------
# mission sweeps
# ---------------------------------------------------------------------------------------------
def test_metrics_by_hand():
    sc = _survey()
    r = mission.simulate_scenario(sc, duration=200.0, seed=0)
    m = mission_metrics(r)
    err = np.hypot(*(r.true_position[..., :2] - r.estimate[..., :2]).transpose(2, 0, 1))
    assert m["error_mean_m"] == pytest.approx(err.mean())
    k = 3
    fixes = np.sort(r.slot_reply[(r.slot_auv == k) & (r.slot_outcome == mission.FIX)])
    gaps = np.diff(np.concatenate([[0.0], fixes, [r.times[-1]]]))
    assert m["longest_gap_s_auv"][k] == pytest.approx(gaps.max())
    assert m["fix_rate"] == pytest.approx(np.mean(r.slot_outcome == mission.FIX))
    assert m["usv_distance_m"] == pytest.approx(sc.usv.speed * 200.0, rel=1e-3)


def test_paired_ratio_delta_method():
    b = np.array([1.0, 2.0, 3.0, 4.0])
    r, se = paired_ratio(0.5 * b, b)
    assert r == 0.5
    assert se == pytest.approx(0.0, abs=1e-15)
    rng = np.random.default_rng(0)
    x, y = rng.normal(2.0, 0.3, 50), rng.normal(4.0, 0.5, 50)
    r, se = paired_ratio(x, y)
    rb = x.mean() / y.mean()
    # delta method for independent x and y: SE² = (s_x² + r² s_y²) / (n ȳ²), plus the covariance
    C = np.cov(x, y)
    expected = math.sqrt((C[0, 0] - 2 * rb * C[0, 1] + rb**2 * C[1, 1]) / (50 * y.mean() ** 2))
    assert r == pytest.approx(rb)
    assert se == pytest.approx(expected)


@pytest.fixture(scope="module")
def small_sweep() -> MissionSweep:
    return MissionSweep(
        _survey(), n_missions=2, duration=40.0, formation_policies=("fixed", "adaptive")
    )


@pytest.fixture(scope="module")
def serial_result(small_sweep: MissionSweep):
    return run_mission_sweep(small_sweep, scheduler="synchronous")


def _same(a, b) -> None:
    assert set(a.columns) == set(b.columns)
    for k in a.columns:
        assert_array_equal(a.columns[k], b.columns[k], err_msg=k)


def test_mission_sweep_is_identical_on_threads_and_processes(small_sweep, serial_result):
    assert serial_result.columns["error_mean_m"].shape == (12,)
    # the same missions for every policy: identical dead reckoning -> identical first-step error
    e0 = serial_result.columns["error_time_m"][:, 0]
    assert_array_equal(e0[0::2], np.full(6, e0[0]))
    _same(run_mission_sweep(small_sweep, scheduler="threads", num_workers=2), serial_result)
    _same(run_mission_sweep(small_sweep, scheduler="processes", num_workers=2), serial_result)


@pytest.mark.cluster
def test_mission_sweep_on_a_loopback_cluster(small_sweep, serial_result):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        worker_dashboard_address=None,
    ) as cl:
        res = run_mission_sweep(small_sweep, scheduler=cl.scheduler_address)
    assert res.scheduler == cl.scheduler_address
    _same(res, serial_result)


# ---------------------------------------------------------------------------------------------
# the survey preset and the CLI
# ---------------------------------------------------------------------------------------------
def test_survey_preset_values():
    sc = _survey()
    assert sc.link_budget().detection_range() == pytest.approx(1155.0, abs=1.0)
    assert sc.sonar.bandwidth >= 1000.0
    assert sc.sonar.source_level == 190.0
    xy = np.array([[a.x, a.y] for a in sc.auvs])
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[np.triu_indices(4, 1)]
    assert 300.0 <= d.min()
    assert d.max() <= 800.0
    assert all(500.0 <= a.depth <= 1000.0 for a in sc.auvs)
    setup = _setup(sc, 100.0)
    assert fix_predictor(setup).communication_range == pytest.approx(1155.0, abs=1.0)


def test_cli_simulate_guidance_info_and_a_bad_name():
    runner = CliRunner()
    res = runner.invoke(
        app, ["simulate", "-s", "survey", "--guidance", "info", "--duration-s", "60", "-f", "json"]
    )
    assert res.exit_code == 0, res.output
    assert '"guidance": "info"' in res.stdout or "info" in res.stdout
    bad = runner.invoke(app, ["simulate", "-s", "survey", "--guidance", "greedy"])
    assert bad.exit_code == 2
    assert bad.stderr.strip() == (  # a choice of the CLI grammar
        "usblkit: error: Invalid value for '--guidance': 'greedy' is not one of 'tour', "
        "'station', 'info'. (see 'usblkit simulate --help')"
    )


def test_dubins_primitive_is_a_dubins_path():
    (p,) = dubins_primitives(np.zeros(3), turning_radius=10.0, length=50.0, n_headings=1)
    assert isinstance(p, dubins.DubinsPath)
    assert p.word == "RSR"
    assert p.segment_lengths == (10.0 * math.pi, 50.0 - 10.0 * math.pi, 0.0)


def test_one_mission_prints_means_without_a_standard_error(tmp_path: Path) -> None:
    # SE = s/sqrt(n) needs n >= 2: one mission must not print "± 0.000"
    from usblkit.cli import app

    args = ["compare-guidance", "-s", "paper", "--missions", "1", "--duration-s", "20",
            "--formation-policy", "fixed", "--scheduler", "synchronous"]  # fmt: skip
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "cg")])
    assert res.exit_code == 0, res.output
    assert "| tour/fixed |" in res.stdout
    assert "±" not in res.stdout
    assert "(one mission per policy: no standard errors)" in res.stdout


def test_usv_distance_is_the_arc_length_not_the_sum_of_chords() -> None:
    # independent: a circle of radius r run for a known angle, and a straight line, sampled at
    # the survey preset's 5 m steps on its 15 m turning circle (Δψ = 1/3 rad per step: the
    # chords alone fall 0.46 % short, which made a circling station keeper look 10 m shorter)
    from usblkit.sweep.missions import _track_distance

    r, step = 15.0, 5.0
    psi = np.arange(0.0, 40.0) * step / r  # 39 steps, just over two turns
    circle = np.column_stack([r * np.sin(psi), r * (1.0 - np.cos(psi)), psi])
    assert _track_distance(circle) == pytest.approx(39 * step, rel=1e-12)
    chords = np.sum(np.hypot(*np.diff(circle[:, :2], axis=0).T))
    assert chords == pytest.approx(39 * step * (1.0 - (step / r) ** 2 / 24.0), rel=1e-4)  # chords
    line = np.column_stack([np.arange(10.0) * 3.0, np.zeros(10), np.full(10, 0.0)])
    assert _track_distance(line) == pytest.approx(27.0, rel=1e-15)
    # a Dubins path (arc, straight, arc) sampled at 5 m: within 1e-3 of its exact length
    path = dubins.DubinsPath("LSR", (30.0, 100.0, 40.0), r, (0.0, 0.0, 0.3))
    poses = np.asarray(path.sample(step))
    assert _track_distance(poses) == pytest.approx(path.length, rel=1e-3)
