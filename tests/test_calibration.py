"""Calibration: exact Jacobian, scale identity, patterns, rank, records, Monte Carlo vs CRLB."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit.calibration import (
    CalibrationNoise,
    CalibrationRecords,
    CalibrationState,
    CalibrationTruth,
    RunSetup,
    Unknowns,
    UnobservableError,
    VesselMotion,
    calibrate,
    format_records_csv,
    jacobian,
    observability,
    parse_records_csv,
    pattern_bound,
    pattern_track,
    predict,
    run_calibration_trials,
    simulate_run,
)
from usblkit.ocean import SoundSpeedProfile
from usblkit.profiles import load_profile

MIS = tuple(np.radians([0.5, -0.3, 2.0]))  # the issue's installation


@pytest.fixture(scope="module")
def baltic() -> SoundSpeedProfile:
    return load_profile("baltic-ctd")


def _setup(profile: SoundSpeedProfile, depth: float | None = 90.0) -> RunSetup:
    return RunSetup(
        frequency=10000.0, spacing=0.04, profile=profile, lever_arm=(0.4, 0.1, -3.0),
        transponder_depth=depth,
    )  # fmt: skip


def _truth(**kw: object) -> CalibrationState:
    base: dict[str, object] = {"transponder": (5.0, -3.0, 90.0), "misalignment": MIS}
    return CalibrationState(**(base | kw))  # type: ignore[arg-type]


def _circle_records(baltic, rng, *, ship_time=None, state=None, motion=None):
    track = pattern_track("circle", radius=100.0, turning_radius=15.0, center=(5.0, -3.0))
    st = state or _truth()
    return simulate_run(
        track, truth=CalibrationTruth(st), setup=_setup(baltic), ship_time=ship_time, rng=rng,
        motion=motion,
    )  # fmt: skip


def test_jacobian_matches_central_differences(baltic):
    rec = _circle_records(baltic, None, ship_time=120.0)
    st = _truth(sound_speed_scale=1.002, lever_arm_correction=(0.1, -0.05, 0.2))
    H = jacobian(rec, st)
    th = st.vector()
    steps = np.array([1e-4, 1e-4, 1e-4, 1e-7, 1e-7, 1e-7, 1e-8, 1e-4, 1e-4, 1e-4])
    for k in range(10):
        e = np.zeros(10)
        e[k] = steps[k]
        hp = predict(rec, CalibrationState.from_vector(th + e))
        hm = predict(rec, CalibrationState.from_vector(th - e))
        fd = (hp - hm) / (2 * steps[k])
        assert_allclose(H[..., k], fd, rtol=0, atol=1e-6 * np.max(np.abs(fd)))


def test_sound_speed_scale_equals_a_ray_trace_in_the_scaled_profile(baltic):
    # independent: the scaled water traced by the ocean module, not the closed-form 1/s
    rec = _circle_records(baltic, None, ship_time=60.0)
    s = 1.0031
    scaled = SoundSpeedProfile(depth=baltic.depth, speed=s * baltic.speed)
    rec2 = CalibrationRecords(
        time=rec.time, antenna=rec.antenna, attitude=rec.attitude,
        phase_differences=rec.phase_differences, travel_time=rec.travel_time,
        setup=_setup(scaled),
    )  # fmt: skip
    assert_allclose(predict(rec, _truth(sound_speed_scale=s)), predict(rec2, _truth()), rtol=1e-12)


def test_noise_free_circle_recovers_the_truth_exactly(baltic):
    st = _truth(sound_speed_scale=1.001)
    rec = _circle_records(baltic, None, state=st, ship_time=300.0)
    res = calibrate(rec, Unknowns(depth=True, sound_speed=True))
    assert_allclose(res.estimate, st.vector()[res.unknowns.mask], rtol=0, atol=1e-7)


def test_recovers_the_issue_misalignment_within_3_sigma(baltic):
    rec = _circle_records(baltic, np.random.default_rng(16))
    res = calibrate(rec, Unknowns(depth=True, sound_speed=True))
    z = (res.estimate - _truth().vector()[res.unknowns.mask]) / res.sigma
    assert np.all(np.abs(z) < 3.0), dict(zip(res.names, z, strict=True))
    assert_allclose(res.sigma, res.crlb_sigma, rtol=0.1)  # chi² ≈ 1: the noise is right
    assert abs(res.chi2_reduced - 1.0) < 4 * math.sqrt(2 / (3 * res.n_pings))


def test_circle_one_direction_without_waves_cannot_separate_pitch_and_yaw(baltic):
    still = VesselMotion(roll_amplitude=0.0, pitch_amplitude=0.0)
    b = pattern_bound(
        "circle-one-way", radius=100.0, truth=_truth(), setup=_setup(baltic),
        unknowns=Unknowns(), motion=still, turning_radius=15.0,
    )  # fmt: skip
    assert b.observability.rank == 4
    # the unseen rotation is about the line of sight to the transponder: pitch and yaw, and a
    # little roll, since the array sits 0.4 m forward of the antenna (the transponder is not
    # exactly abeam of it): an exact null vector (eigenvalue at rounding), roll weight ~1e-2
    assert b.observability.eigenvalues[0] < 1e-12
    v = dict(zip(b.names, b.observability.null_vectors[:, 0], strict=True))
    assert 1e-3 < abs(v["roll"]) < 0.05
    assert b.observability.unobservable == (("roll", "pitch", "yaw"),)
    assert b.bounds.combinations == ("roll × pitch × yaw",)
    # east and north keep their bound (the estimable part of the problem)
    assert np.all(np.isfinite(b.sigma[:2]))
    assert np.all(np.isinf(b.sigma[2:]))
    # both directions separate them (the transponder is on the other side of the array)
    both = pattern_bound(
        "circle-both-ways", radius=100.0, truth=_truth(), setup=_setup(baltic),
        unknowns=Unknowns(), motion=still, turning_radius=15.0,
    )  # fmt: skip
    assert both.observability.full_rank


def _munk_one_way_circle() -> tuple[object, object, object]:
    """The report's one-way circle (transponder at 1000 m in the Munk profile, R = 1000 m,
    depth and sound-speed scale solved), on a 50 m profile table and a ping every 40 s."""
    from usblkit.calibration import fisher_information
    from usblkit.calibration.model import measurement_covariance, whitening

    munk = SoundSpeedProfile.munk(max_depth=1100.0, spacing=50.0)
    setup = RunSetup(frequency=10e3, spacing=0.04, profile=munk, lever_arm=(0.0, 0.0, -3.0),
                     noise=CalibrationNoise(), transponder_depth=1000.0)  # fmt: skip
    truth = CalibrationState((0.0, 0.0, 1000.0))
    unknowns = Unknowns(depth=True, sound_speed=True)
    track = pattern_track("circle-one-way", radius=1000.0)
    rec = simulate_run(track, truth=CalibrationTruth(truth), setup=setup,
                       motion=VesselMotion(ping_interval=40.0))  # fmt: skip
    H = jacobian(rec, truth)[..., unknowns.mask]
    WH = (whitening(measurement_covariance(rec, truth)) @ H).reshape(-1, H.shape[-1])
    return fisher_information(rec, truth, unknowns), WH, unknowns


def test_observable_bounds_match_an_independent_null_space() -> None:
    """The one-way circle's rank, unseen combination and bounds against the SVD of the
    whitened Jacobian (not the eigenvectors of J) and against reduced problems (inverses)."""
    from scipy.linalg import null_space

    from usblkit.calibration import observable_bounds

    J, WH, unknowns = _munk_one_way_circle()
    names = unknowns.names
    b = observable_bounds(J, names)
    # the independent null space: singular vectors of the column-scaled whitened Jacobian
    # (J = WHᵀ WH), its singular values cut at sqrt(rtol) of the largest
    d = np.linalg.norm(WH, axis=0)
    N = null_space(WH / d, rcond=math.sqrt(b.observability.rtol))
    assert N.shape[1] == len(names) - b.observability.rank == 1
    P_svd, P_eig = N @ N.T, b.observability.null_vectors @ b.observability.null_vectors.T
    assert_allclose(P_svd, P_eig, atol=1e-6)
    inside = [n for n, w in zip(names, np.sqrt(np.diag(P_svd)), strict=True) if w > 1e-4]
    assert inside == ["depth", "roll", "sound_speed_scale"]
    assert b.observability.unobservable == (tuple(inside),)
    assert b.combinations == ("depth × roll × sound-speed scale",)  # never "all"
    # an estimable parameter's bound is the same whichever member of the combination is known
    for known in inside:
        keep = [i for i, n in enumerate(names) if n != known]
        reduced = np.sqrt(np.diag(np.linalg.inv(J[np.ix_(keep, keep)])))
        for i, r in zip(keep, reduced, strict=True):
            if names[i] not in inside:
                assert_allclose(b.sigma[i], r, rtol=1e-6)
    assert [math.isinf(s) for s in b.sigma] == [n in inside for n in names]


def test_unseen_combinations_do_not_depend_on_the_null_space_basis() -> None:
    """Two null directions over disjoint parameters are two combinations, however the
    eigen-solver picks the basis of the (degenerate) null space."""
    rng = np.random.default_rng(1)
    n1 = np.array([1.0, 1.0, 0.0, 0.0, 0.0]) / math.sqrt(2)
    n2 = np.array([0.0, 0.0, 1.0, -2.0, 0.0]) / math.sqrt(5)
    for angle in (0.0, 0.7, 2.1):  # any orthonormal basis of span(n1, n2)
        a = math.cos(angle) * n1 + math.sin(angle) * n2
        b_ = -math.sin(angle) * n1 + math.cos(angle) * n2
        Q, _ = np.linalg.qr(np.column_stack([a, b_, rng.standard_normal((5, 3))]))
        J = Q[:, 2:] @ np.diag([1.0, 2.0, 3.0]) @ Q[:, 2:].T
        obs = observability(J, ("a", "b", "c", "d", "e"))
        assert obs.rank == 3
        assert obs.unobservable == (("a", "b"), ("c", "d"))


def test_former_pattern_names_are_aliases() -> None:
    from usblkit.calibration import PATTERN_ALIASES, PATTERNS, pattern_name

    for old, new in PATTERN_ALIASES.items():
        assert new in PATTERNS
        assert old not in PATTERNS
        assert pattern_name(old) == new
        a = pattern_track(old, radius=200.0, turning_radius=20.0)
        b = pattern_track(new, radius=200.0, turning_radius=20.0)
        assert a == b
        assert a.name == new
    with pytest.raises(ValueError, match="calibration pattern must be one of 'circle-both-ways'"):
        pattern_name("circle-cw")


def test_straight_line_error_names_rank_and_parameters():
    # isovelocity, level vessel, array over the track, one pass over the transponder: a roll
    # misalignment tilts the bearing across the track exactly as an across-track transponder
    # offset does (dn_y = roll z/S = e/S to first order), at zero misalignment
    water = SoundSpeedProfile.isovelocity(1500.0)
    st = CalibrationState((0.0, 0.0, 90.0))
    track = pattern_track("line", radius=150.0, turning_radius=15.0)
    still = VesselMotion(roll_amplitude=0.0, pitch_amplitude=0.0)
    setup = RunSetup(frequency=10000.0, spacing=0.04, profile=water, lever_arm=(0.0, 0.0, -3.0),
                     transponder_depth=90.0)  # fmt: skip
    rec = simulate_run(track, truth=CalibrationTruth(st), setup=setup, motion=still)
    with pytest.raises(UnobservableError, match=r"rank 4 of 5 .*north \+ roll"):
        calibrate(rec, start=st)


def test_observability_of_a_known_singular_matrix():
    J = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    obs = observability(J, ("a", "b", "c"))
    assert obs.rank == 2
    assert obs.unobservable == (("a", "b"),)
    assert not math.isfinite(obs.condition) or obs.condition > 1e10


def test_fisher_is_symmetric_positive_definite_on_a_box(baltic):
    b = pattern_bound(
        "box", radius=100.0, truth=_truth(), setup=_setup(baltic),
        unknowns=Unknowns(depth=True, sound_speed=True), turning_radius=15.0,
    )  # fmt: skip
    assert b.observability.full_rank
    assert_allclose(b.crlb, b.crlb.T, rtol=1e-10, atol=0)
    assert np.all(np.linalg.eigvalsh(b.crlb) > 0)


@pytest.mark.parametrize("pattern", ["circle", "box", "cross", "star"])
def test_patterns_are_closed_and_centred(pattern):
    tr = pattern_track(pattern, radius=200.0, turning_radius=20.0, center=(10.0, -5.0))
    start = tr.poses_at(0.0)[0]
    end = tr.poses_at(tr.length * (1 - 1e-12))[0]
    assert_allclose(end[:2], start[:2], atol=1e-6)
    poses = tr.poses_at(np.linspace(0, tr.length, 2000))
    r = np.hypot(poses[:, 0] - 10.0, poses[:, 1] + 5.0)
    assert np.max(r) <= 200.0 * math.sqrt(2) + 4 * 20.0  # the box corner plus the turns
    # Dubins pieces join: no jump larger than the sampling step
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert np.max(steps) <= tr.length / 1999 * (1 + 1e-6)


def test_circle_track_radius_and_length():
    tr = pattern_track("circle", radius=300.0, turning_radius=20.0)
    assert tr.length > 4 * math.pi * 300.0
    p = tr.paths[0].pose_at(np.linspace(0, tr.paths[0].length, 50))
    assert_allclose(np.hypot(p[:, 0], p[:, 1]), 300.0, rtol=1e-12)


def test_records_csv_round_trip(baltic):
    rec = _circle_records(baltic, np.random.default_rng(2), ship_time=60.0)
    back = parse_records_csv(format_records_csv(rec, profile_spec="baltic-ctd"))
    for name in ("time", "antenna", "attitude", "phase_differences", "travel_time"):
        assert_allclose(getattr(back, name), getattr(rec, name), rtol=0, atol=0)
    assert back.setup.lever_arm == rec.setup.lever_arm
    assert back.setup.noise == rec.setup.noise
    assert back.setup.transponder_depth == 90.0


def test_records_csv_direction_cosines_and_iso_time(baltic):
    rec = _circle_records(baltic, None, ship_time=40.0)
    text = format_records_csv(rec, profile_spec="baltic-ctd")
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    rows = [ln.split(",") for ln in lines if not ln.startswith("#")]
    from usblkit.calibration.records import _nominal_wavenumber

    K = _nominal_wavenumber(rec.setup, rec.antenna, rec.attitude)
    out = ["time,antenna_east_m,antenna_north_m,antenna_depth_m,roll_deg,pitch_deg,heading_deg,"
           "dcos_x,dcos_y,travel_time_s"]  # fmt: skip
    for n, r in enumerate(rows[1:]):
        t = f"2026-12-16T06:00:{float(r[0]):06.3f}+00:00"
        ang = [repr(math.degrees(float(v))) for v in r[4:7]]
        dc = [repr(float(float(v) / K[n])) for v in r[7:9]]
        out.append(",".join([t, *r[1:4], *ang, *dc, r[9]]))
    back = parse_records_csv("\n".join(head + out))
    assert_allclose(back.time, rec.time, atol=1e-6)
    assert_allclose(back.attitude, rec.attitude, rtol=1e-14)
    assert_allclose(back.phase_differences, rec.phase_differences, rtol=1e-13)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("phase_x_rad", "phase_x"), "missing column 'phase_x_rad'"),
        (lambda t: t.replace("\n2.0,", "\nnan,", 1), "column 'time_s', data row 2"),
        (lambda t: "\n".join(t.splitlines()[:20]), "need at least 10 pings"),
        (lambda t: t.replace("# frequency_hz", "# freq"), "frequency_hz"),
    ],
)
def test_bad_records_name_the_problem(baltic, edit, message):
    rec = _circle_records(baltic, None, ship_time=60.0)
    with pytest.raises(ValueError, match=message):
        parse_records_csv(edit(format_records_csv(rec, profile_spec="baltic-ctd")))


def test_noise_validation():
    with pytest.raises(ValueError, match="noise.phase must be in"):
        CalibrationNoise(phase=0.0)


def _check_mc(trials) -> None:
    n, p = trials.errors.shape
    # bias ≈ 0 within 4 SE per parameter (SE of mean/σ: 1/sqrt(n))
    assert np.all(np.abs(trials.bias_over_sigma) < 4 / math.sqrt(n)), trials.bias_over_sigma
    # variance / CRLB = 1 ± 4 SE (SE of a sample variance ratio: sqrt(2/(n-1)))
    assert np.all(np.abs(trials.variance_ratio - 1) < 4 * trials.variance_ratio_se), (
        trials.variance_ratio
    )
    # pooled, with the correlations: the NEES has mean p, SE sqrt(2p/n)
    assert abs(trials.nees.mean() - p) < 4 * math.sqrt(2 * p / n), trials.nees.mean()


def _trials(baltic, n: int, ping_interval: float, seed: int):
    track = pattern_track("circle", radius=100.0, turning_radius=15.0, center=(5.0, -3.0))
    return run_calibration_trials(
        track,
        truth=_truth(),
        setup=_setup(baltic),
        unknowns=Unknowns(depth=True, sound_speed=True),
        n_trials=n,
        rng=np.random.default_rng(seed),
        motion=VesselMotion(ping_interval=ping_interval),
    )


def test_monte_carlo_matches_crlb_on_a_circle_fast(baltic):
    _check_mc(_trials(baltic, 14, ping_interval=4.0, seed=7))


@pytest.mark.slow
def test_monte_carlo_matches_crlb_on_a_circle(baltic):
    _check_mc(_trials(baltic, 300, ping_interval=2.0, seed=8))


def test_noise_free_box_recovers_a_lever_arm_correction(baltic):
    st = _truth(sound_speed_scale=0.999, lever_arm_correction=(0.1, -0.05, 0.2))
    track = pattern_track("box", radius=100.0, turning_radius=15.0, center=(5.0, -3.0))
    rec = simulate_run(track, truth=CalibrationTruth(st), setup=_setup(baltic))
    res = calibrate(rec, Unknowns(depth=True, sound_speed=True, lever_arm=True))
    assert_allclose(res.estimate, st.vector(), rtol=0, atol=1e-6)


def test_robust_loss_resists_outlier_pings(baltic):
    rec = _circle_records(baltic, np.random.default_rng(4))
    bad = np.zeros(rec.n_pings, dtype=bool)
    bad[::20] = True  # 5 % of the pings with a 0.3 rad phase glitch (a multipath arrival)
    dphi = rec.phase_differences.copy()
    dphi[bad, 0] += 0.3
    glitched = CalibrationRecords(
        time=rec.time, antenna=rec.antenna, attitude=rec.attitude, phase_differences=dphi,
        travel_time=rec.travel_time, setup=rec.setup,
    )  # fmt: skip
    truth = _truth().vector()[Unknowns().mask]
    plain = calibrate(glitched)
    robust = calibrate(glitched, loss="soft_l1", f_scale=2.0)
    z_plain = np.abs(plain.estimate - truth) / plain.crlb_sigma
    z_robust = np.abs(robust.estimate - truth) / robust.crlb_sigma
    assert np.max(z_plain) > 5.0  # the glitches bias least squares
    assert np.max(z_robust) < 4.0


def test_cli_pattern_choices_are_the_library_patterns() -> None:
    from usblkit.calibration import PATTERN_ALIASES, PATTERNS
    from usblkit.cli import calibrate_cmd

    assert tuple(p.value for p in calibrate_cmd.Pattern) == tuple(PATTERNS)
    assert calibrate_cmd.PATTERN_ALIASES == PATTERN_ALIASES
