"""Tests of whole missions (usblkit.mission.simulate) against independent properties.

- zero noise -> truth; out of range -> no fixes; TDMA timing; the USV is a Dubins car;
  planner fall-backs; σ from the link budget; determinism;
- NEES within its chi-square interval over independent runs, EKF vs PCRLB;
- [mission] validation and the CLI.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.stats import chi2
from typer.testing import CliRunner

from usblkit import acoustics, mission, usbl
from usblkit.cli import app
from usblkit.scenario import ScenarioError, loads, preset_text

FOURTH_AUV = """
[[auv]]
name = "AUV 4"
x_m = 10.0
y_m = 30.0
depth_m = 800.0
min_spacing_m = 3.0
"""


def _scenario(preset="paper-realistic-sl", extra="", **overrides):
    sc = loads(preset_text(preset) + FOURTH_AUV + extra)
    return sc.with_overrides(overrides) if overrides else sc


def _noisy(**kw):
    """A scenario with every noise source on (the consistency tests)."""
    base = {
        "usbl.sigma_model": "snr",
        "usbl.gps_noise_m": 1.0,
        "usbl.heading_noise_deg": 0.5,
        "usbl.depth_noise_m": 0.5,
        "usbl.timing_noise_s": 1e-4,
        "mission.replan_distance_m": 1e5,  # one plan per run (speed)
    }
    base.update(kw)
    return _scenario(**base)


def test_zero_noise_estimates_equal_truth():
    sc = _scenario(**{"mission.fading_db": 0.0, "mission.replan_distance_m": 1e5})
    quiet = dataclasses.replace(
        sc.mission,
        dr_random_walk=0.0,
        dvl_bias=0.0,
        dvl_bias_walk=0.0,
        initial_position_sigma=0.0,
    )
    sc = dataclasses.replace(sc, mission=quiet)
    sc = dataclasses.replace(sc, usbl=dataclasses.replace(sc.usbl, phase_noise=0.0))
    r = mission.simulate_scenario(sc, duration=300.0, seed=3)
    assert r.summary()["fixes"] > 100
    assert_allclose(r.estimate[..., :2], r.true_position[..., :2], atol=1e-9)
    assert_allclose(r.estimate[..., 2:], 0.0, atol=1e-12)


def test_fixes_converge_to_truth_without_measurement_noise():
    # 5 m initial error, no dead-reckoning noise, phase noise 1e-12 rad: Gauss-Newton steps
    sc = _scenario(
        **{
            "mission.fading_db": 0.0,
            "mission.replan_distance_m": 1e5,
            "mission.initial_position_sigma_m": 5.0,
        }
    )
    quiet = dataclasses.replace(sc.mission, dr_random_walk=0.0, dvl_bias=0.0, dvl_bias_walk=0.0)
    sc = dataclasses.replace(sc, mission=quiet)
    sc = dataclasses.replace(sc, usbl=dataclasses.replace(sc.usbl, phase_noise=1e-12))
    r = mission.simulate_scenario(sc, duration=200.0, seed=4)
    err = np.hypot(*np.moveaxis(r.position_error, -1, 0))
    assert np.all(np.hypot(*(r.dr_position[0] - r.true_position[0, :, :2]).T) > 0.1)  # off
    # the iterated update removes the second-order linearisation error ~|e0|^2/(2S) ~ 1e-2 m
    # that one EKF step would leave behind with a collapsed covariance
    assert np.all(err[-50:] < 1e-6)


def test_out_of_range_auvs_get_no_fixes():
    deep = """
[[auv]]
name = "deep"
x_m = 40.0
y_m = 10.0
depth_m = 2000.0
min_spacing_m = 3.0
"""
    sc = _scenario(
        extra=deep, **{"mission.communication_range_m": 1200.0, "mission.replan_distance_m": 1e5}
    )
    r = mission.simulate_scenario(sc, duration=240.0, seed=1)
    far = r.slot_range > 1200.0
    assert far.any()
    assert (~far).any()
    assert_array_equal(r.slot_outcome[far], mission.OUT_OF_RANGE)
    assert np.all(r.slot_outcome[~far] != mission.OUT_OF_RANGE)
    k = r.names.index("deep")
    assert np.all(r.slot_auv[far] == k)
    assert not np.any(r.status[:, k] == mission.FIX)
    # without fixes the EKF is the AUV's own dead reckoning
    assert_allclose(r.estimate[:, k, :2], r.dr_position[:, k], atol=1e-9)
    # nobody in range at all
    r0 = mission.simulate_scenario(
        _scenario(**{"mission.communication_range_m": 700.0, "mission.replan_distance_m": 1e5}),
        duration=120.0,
        seed=1,
    )
    assert r0.summary()["fixes"] == 0
    assert np.all(r0.status != mission.FIX)


def test_negative_echo_margin_misses():
    # SL chosen so that r_c is near the slant range: fading decides
    sc = _scenario(
        **{
            "sonar.source_level_db": 152.0,
            "mission.fading_db": 3.0,
            "mission.communication_range_m": 1e6,
            "mission.replan_distance_m": 1e5,
        }
    )
    r = mission.simulate_scenario(sc, duration=600.0, seed=2)
    neg = r.slot_outcome == mission.NEGATIVE_MARGIN
    assert neg.any()
    assert (r.slot_outcome == mission.FIX).any()
    assert np.all(r.slot_echo_margin[neg] < 0.0)
    assert np.all(r.slot_echo_margin[r.slot_outcome == mission.FIX] >= 0.0)
    # EM of a slot = the link budget at its range + the fading draw
    em = acoustics.echo_margin(r.slot_range, link=sc.link_budget())
    fade = r.slot_echo_margin - em
    assert abs(np.std(fade) - 3.0) < 4 * 3.0 / math.sqrt(2 * fade.size)


def test_tdma_slots_never_overlap():
    sc = _noisy(
        **{
            "usbl.turnaround_delay_s": 0.05,
            "mission.guard_time_s": 0.3,
            "sonar.source_level_db": 152.0,
        }
    )
    r = mission.simulate_scenario(sc, duration=900.0, seed=11)
    c, tau, guard = 1500.0, 0.05, 0.3
    assert r.slot_start[0] == 0.0
    # consecutive: each slot starts exactly when the previous one ended
    assert_allclose(r.slot_start[1:], r.slot_end[:-1], rtol=0, atol=1e-9)
    assert np.all(r.slot_end > r.slot_start)
    # round robin over the AUVs
    m = len(r.names)
    assert_array_equal(r.slot_auv, np.arange(r.slot_auv.size) % m)
    fix = r.slot_outcome == mission.FIX
    assert fix.any()
    assert (~fix).any()
    # a reply arrives 2S/c + tau after its interrogation, inside its own slot, guard after it
    assert_allclose(
        r.slot_reply[fix] - r.slot_start[fix], 2 * r.slot_range[fix] / c + tau, rtol=1e-12
    )
    assert_allclose(r.slot_end[fix] - r.slot_reply[fix], guard, atol=1e-9)
    assert np.all(np.isnan(r.slot_reply[~fix]))
    # replies (arrival .. arrival + guard) never overlap one another
    arr = np.sort(r.slot_reply[fix])
    assert np.all(np.diff(arr) >= guard - 1e-9)
    # a slot is processed at the first step at or after its start
    t = r.times[r.slot_step]
    assert np.all(t >= r.slot_start - 1e-9)
    assert np.all(t - r.slot_start < sc.mission.time_step + 1e-9)
    # per-step status agrees with the slot log
    for k in range(m):
        steps = r.slot_step[(r.slot_auv == k) & fix]
        assert np.all(r.status[steps, k] == mission.FIX)
    assert np.sum(r.status == mission.FIX) == len(
        set(zip(r.slot_step[fix], r.slot_auv[fix], strict=True))
    )


def test_usv_moves_as_a_dubins_car():
    sc = _scenario(**{"mission.replan_distance_m": 30.0})
    r = mission.simulate_scenario(sc, duration=900.0, seed=2)
    assert len(r.replan_kind) > 3
    v, rho, dt = sc.usv.speed, sc.usv.turning_radius, sc.mission.time_step
    step = np.hypot(*np.diff(r.usv_pose[:, :2], axis=0).T)
    # arclength v dt per step: on a turn the chord is shorter by (v dt / rho)^2 / 24 relative,
    # and the route is interpolated between samples 0.375 m apart, whose chords lie inside
    # the arc by at most the sagitta 0.375^2 / (8 rho) (twice: both ends)
    sagitta = 0.375**2 / (8 * rho)
    assert np.all(step <= v * dt + 1e-9)
    assert np.all(step >= v * dt * (1.0 - (v * dt / rho) ** 2 / 24) - 2 * sagitta)
    turn = np.abs(np.angle(np.exp(1j * np.diff(r.usv_pose[:, 2]))))
    assert np.all(turn <= v * dt / rho * (1.0 + 1e-3) + 1e-9)


def test_planner_fallbacks(monkeypatch):
    # the USV starts inside AUV 1's circle: avoid mode fails, the tour is planned in touch mode
    text = preset_text("paper-realistic-sl").replace(
        "x_m = 20.0\ny_m = 0.0\nheading_deg = 60.0", "x_m = 25.0\ny_m = 8.0\nheading_deg = 60.0", 1
    )
    r = mission.simulate_scenario(loads(text + FOURTH_AUV), duration=60.0, seed=1)
    assert r.replan_kind[0] == "tour-touch"

    # no route at all: the USV loiters on half turns of radius r_s and keeps trying
    def fail(*args, **kwargs):
        raise ValueError("no route")

    monkeypatch.setattr(mission.planning, "plan_route", fail)
    r = mission.simulate_scenario(_scenario(), duration=60.0, seed=1)
    assert set(r.replan_kind) == {"loiter"}
    assert len(r.replan_kind) >= 3  # a half turn (3 pi m at 2 m/s) then another try
    # still a Dubins car: speed v, turn rate <= v / r_s
    step = np.hypot(*np.diff(r.usv_pose[:, :2], axis=0).T)
    assert np.all(step <= 2.0 + 1e-9)
    turn = np.abs(np.angle(np.exp(1j * np.diff(r.usv_pose[:, 2]))))
    assert np.all(turn <= 2.0 / 3.0 * (1.0 + 1e-3))


def test_sigma_follows_the_link_budget():
    sc = _noisy()
    r = mission.simulate_scenario(sc, duration=120.0, seed=5)
    fix = r.slot_outcome == mission.FIX
    snr = r.slot_echo_margin[fix] + sc.sonar.detection_threshold
    assert_allclose(
        r.slot_sigma[fix],
        acoustics.phase_noise_from_snr(snr, n_samples=sc.usbl.snr_samples),
        rtol=1e-12,
    )


def test_determinism_with_a_seed():
    sc = _noisy()
    a = mission.simulate_scenario(sc, duration=200.0, seed=9)
    b = mission.simulate_scenario(sc, duration=200.0, seed=9)
    c = mission.simulate_scenario(sc, duration=200.0, seed=10)
    for f in ("estimate", "covariance", "pcrlb", "status", "slot_start", "dr_position"):
        assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(a.estimate, c.estimate)
    assert a.summary() == b.summary()


def _final_nees(runs, duration, seed0):
    nees2, nees4, err2, bound, sig = [], [], [], [], []
    sc = _noisy()
    for i in range(runs):
        r = mission.simulate_scenario(sc, duration=duration, seed=seed0 + i)
        nees2.append(r.nees()[-1])
        nees4.append(r.nees(full_state=True)[-1])
        err2.append(np.sum(r.position_error[-1] ** 2, axis=-1))
        bound.append(np.trace(r.pcrlb[-1, :, :2, :2], axis1=-2, axis2=-1))
        sig.append(np.trace(r.covariance[-1, :, :2, :2], axis1=-2, axis2=-1))
    return tuple(np.concatenate(v) for v in (nees2, nees4, err2, bound, sig))


def test_ekf_is_consistent_over_independent_runs():
    # NEES at the final step of independent runs: exactly chi2-distributed if consistent
    nees2, nees4, err2, bound, sig = _final_nees(runs=40, duration=240.0, seed0=100)
    n = nees2.size
    for values, dof in ((nees2, 2), (nees4, 4)):
        lo, hi = chi2.ppf([0.005, 0.995], n * dof) / n
        assert lo <= values.mean() <= hi, (values.mean(), lo, hi)
    # the EKF's covariance is the PCRLB to first order (linearised at the estimate)
    assert_allclose(sig, bound, rtol=0.02)
    # and the mean squared error meets the bound: |e|^2 / tr(B) has mean 1, SE ~ 1/sqrt(n)
    assert abs(np.mean(err2 / bound) - 1.0) < 4.0 / math.sqrt(n)


def test_consistent_with_several_fixes_per_step():
    # a shallow AUV (slot 2*50/1500 + 0.2 s) and 5 s steps: ~18 fixes of the same AUV per step.
    # Regression: fixes sharing a step must not share their GPS/heading/depth/timing errors.
    base = preset_text("paper-realistic-sl")
    text = (
        base.split("[[auv]]")[0]
        + "[[auv]]\nx_m = 100.0\ny_m = 50.0\ndepth_m = 50.0\nmin_spacing_m = 3.0\n\n"
        + base[base.index("[formation]") :]
    )
    sc = loads(text).with_overrides(
        {
            "mission.time_step_s": 5.0,
            "usbl.timing_noise_s": 1e-4,
            "usbl.gps_noise_m": 1.0,
            "usbl.heading_noise_deg": 0.5,
            "usbl.depth_noise_m": 0.5,
        }
    )
    values = []
    for seed in range(40):
        r = mission.simulate_scenario(sc, duration=100.0, seed=seed)
        assert np.max(np.bincount(r.slot_step)) > 10
        values.append(r.nees()[-1, 0])
    n = len(values)
    lo, hi = chi2.ppf([0.005, 0.995], 2 * n) / n
    assert lo <= np.mean(values) <= hi


@pytest.mark.slow
def test_ekf_is_consistent_over_long_runs():
    nees2, nees4, err2, bound, _ = _final_nees(runs=30, duration=3600.0, seed0=1000)
    n = nees2.size
    for values, dof in ((nees2, 2), (nees4, 4)):
        lo, hi = chi2.ppf([0.005, 0.995], n * dof) / n
        assert lo <= values.mean() <= hi
    assert abs(np.mean(err2 / bound) - 1.0) < 4.0 / math.sqrt(n)


@pytest.mark.slow
def test_two_hour_missions_with_replanning_are_consistent():
    # 2-hour missions with the default re-planning: the final-step NEES of independent runs.
    # (Samples of one run are correlated over the filter's memory, which the drift states make
    # long, so a time average of one run has no simple chi-square interval.)
    sc = _noisy(**{"mission.replan_distance_m": 100.0})
    nees, rms, dr_rms = [], [], []
    for seed in range(10):
        r = mission.simulate_scenario(sc, seed=500 + seed)
        nees.append(r.nees()[-1])
        s = r.summary()
        assert s["replans"] > 5
        rms.append(s["rms_error_m"])
        dr_rms.append(s["dead_reckoning_rms_error_m"])
    values = np.concatenate(nees)
    n = values.size
    lo, hi = chi2.ppf([0.005, 0.995], 2 * n) / n
    assert lo <= values.mean() <= hi
    assert max(rms) < 0.1 * min(dr_rms)


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("duration_s", -1.0, "[mission].duration_s = -1.0 is invalid"),
        ("time_step_s", 0.0, "(0, 3600]"),
        ("guard_time_s", 0.0, "guard_time_s"),
        ("fading_db", -2.0, "fading_db"),
        ("communication_range_m", -5.0, "communication_range_m"),
        ("plan_angle_samples", 2, "plan_angle_samples"),
        ("circle_radius_m", "big", "circle_radius_m"),
    ],
)
def test_mission_keys_are_validated(key, value, needle):
    with pytest.raises(ScenarioError) as info:
        _scenario(**{f"mission.{key}": value})
    assert needle in str(info.value)


def test_mission_section_rules():
    sc = _scenario()
    assert sc.mission.duration == 7200.0
    assert sc.mission.communication_range is None
    assert sc.mission.waypoints[1] == (1000.0, 0.0)
    with pytest.raises(ScenarioError, match="equal length"):
        _scenario(**{"mission.waypoints_east_m": [0.0, 1.0], "mission.waypoints_north_m": [0.0]})
    text = preset_text("paper").split("[mission]")[0] + "[mission]\nwind = 3\n"
    with pytest.raises(ScenarioError, match=r"\[mission\]: unknown key 'wind'"):
        loads(text)
    # defaults apply when the section is absent
    bare = loads(preset_text("paper").split("[mission]")[0])
    assert bare.mission.replan_distance == 100.0


def test_cli_simulate(tmp_path):
    out = tmp_path / "sim"
    result = CliRunner().invoke(
        app,
        [
            "simulate",
            "--scenario",
            "paper-realistic-sl",
            "--duration-s",
            "90",
            "--seed",
            "3",
            "--out",
            str(out),
            "--format",
            "json",
            "--frames",
            "6",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["summary"]["duration_s"] == 90.0
    assert data["provenance"]["seed"] == 3
    for name in (
        "mission_tracks.csv",
        "mission_slots.csv",
        "mission_usv.csv",
        "mission.png",
        "mission.gif",
        "mission.json",
    ):
        assert (out / name).is_file(), name
    head = (out / "mission_tracks.csv").read_text().splitlines()
    assert head[0].startswith("time_s,auv,")
    assert len(head) == 1 + 91 * 3
    assert (out / "mission.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_cli_simulate_table_and_errors(tmp_path):
    runner = CliRunner()
    ok = runner.invoke(app, ["simulate", "--duration-s", "30", "--format", "table"])
    assert ok.exit_code == 0, ok.output
    assert "RMS error" in ok.stdout
    bad = runner.invoke(app, ["simulate", "--duration-s", "-3"])
    assert bad.exit_code == 2
    assert "duration" in bad.stderr


def test_injected_guidance_and_config_types():
    # the loiter fall-back through an injected route planner (no monkeypatching)
    sc = _scenario()

    def fail(*args, **kwargs):
        raise ValueError("no route")

    m = sc.mission
    policy = mission.TourPlanner(
        turning_radius=sc.usv.turning_radius,
        usv_speed=sc.usv.speed,
        time_step=m.time_step,
        replan_distance=m.replan_distance,
        route_planner=fail,
    )
    r = mission.simulate_scenario(sc, duration=60.0, seed=1, guidance=policy)
    assert set(r.replan_kind) == {"loiter"}
    assert len(r.replan_kind) >= 3
    # a setup built by hand from the objects gives the same run as the scenario's own setup
    auto = mission.MissionSetup.from_scenario(sc, duration=40.0)
    auv = np.array([[a.x, a.y, a.depth] for a in sc.auvs])
    hand = mission.MissionSetup(
        config=m,
        fleet=mission.Fleet(auv, [a.min_spacing for a in sc.auvs], auto.fleet.names),
        usv=mission.Vessel(sc.usv.start.as_array(), sc.usv.turning_radius, sc.usv.speed),
        array=usbl.UsblArray(sc.sonar.frequency, sc.usbl.spacing, sc.environment.sound_speed),
        link=sc.link_budget(),
        noise=usbl.MeasurementNoise(phase=sc.usbl.phase_noise),
        duration=40.0,
    )
    a = mission.run_mission(auto, np.random.default_rng(3))
    b = mission.run_mission(hand, np.random.default_rng(3))
    assert_array_equal(a.estimate, b.estimate)
    assert_array_equal(a.slot_start, b.slot_start)
    with pytest.raises(ValueError, match="link must be a LinkBudget"):
        dataclasses.replace(hand, link=dataclasses.asdict(sc.link_budget()))
    with pytest.raises(ValueError, match="planner_mode"):
        mission.Vessel(sc.usv.start.as_array(), 3.0, 2.0, "bogus")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_spacing must have shape"):
        mission.Fleet(auv, [0.0])
    with pytest.raises(ValueError, match="rng"):
        mission.run_mission(hand, 3)  # type: ignore[arg-type]


def test_summary_nees_interval_uses_the_effective_sample_size():
    from usblkit.consistency import nees_interval

    r = mission.simulate_scenario(_noisy(**{"mission.duration_s": 600.0}), seed=3)
    s = r.summary()
    iv = nees_interval(r.nees(), dof=2)
    assert s["nees_chi2_95_interval_effective_samples"] == [iv.lower, iv.upper]
    assert s["nees_autocorrelation_time_steps"] == list(iv.autocorrelation_time)
    assert s["nees_effective_samples"] == iv.effective_samples
    assert s["nees_consistent_95"] == iv.consistent
    # correlated steps: far fewer effective samples than steps
    assert s["nees_effective_samples"] < 0.5 * s["nees_samples"]
    assert "nees_chi2_95_interval_independent" not in s


def test_mission_csvs_read_back_with_the_csv_module():
    # the CSVs are written column-wise; the oracle is the stdlib's reader and the result's
    # arrays (9 significant digits), a name with a comma and a quote, a NaN written empty
    import csv
    import dataclasses
    import io

    from usblkit.cli.simulate import slots_csv, tracks_csv, usv_csv

    r = mission.simulate_scenario(_scenario(), seed=1, duration=40.0)
    names = ('AUV "1", lead', *r.names[1:])
    estimate = r.estimate.copy()
    estimate[3, 1, 0] = np.nan
    r = dataclasses.replace(r, names=names, estimate=estimate)
    rows = list(csv.DictReader(io.StringIO(tracks_csv(r))))
    T, m = r.status.shape
    nees = r.nees()
    assert len(rows) == T * m
    for row, (n, k) in zip(rows, np.ndindex(T, m), strict=True):
        assert float(row["time_s"]) == pytest.approx(r.times[n], rel=1e-8, abs=1e-12)
        assert int(row["auv"]) == k
        assert row["name"] == names[k]
        expected = {
            "true_y_m": r.true_position[n, k, 1],
            "dr_x_m": r.dr_position[n, k, 0],
            "sigma_y_m": np.sqrt(r.covariance[n, k, 1, 1]),
            "cov_xy_m2": r.covariance[n, k, 0, 1],
            "nees": nees[n, k],
        }
        for col, v in expected.items():
            got = float(row[col]) if row[col] else math.nan  # empty: not finite
            assert got == pytest.approx(v, rel=1e-8, abs=1e-300, nan_ok=True), col
        assert row["status"] == mission.STATUS_NAMES[int(r.status[n, k])]
    assert rows[3 * m + 1]["est_x_m"] == ""
    slots = list(csv.DictReader(io.StringIO(slots_csv(r))))
    assert [s["name"] for s in slots] == [names[k] for k in r.slot_auv]
    assert [float(s["slant_range_m"]) for s in slots] == pytest.approx(r.slot_range, rel=1e-8)
    usv = list(csv.reader(io.StringIO(usv_csv(r))))
    assert usv[0] == ["time_s", "x_m", "y_m", "heading_rad"]
    assert [float(u[3]) for u in usv[1:]] == pytest.approx(r.usv_pose[:, 2], rel=1e-8, abs=1e-12)
