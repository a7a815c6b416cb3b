"""Calibration as crews run it: the vendors' patterns, the plan's noise and lever arm, quality by
heading cluster, the site warnings and the records' heading conventions.

Oracles: an independent forward model written here (straight rays in isovelocity water, the
rotations from scipy's ``Rotation``, Jacobians by central differences) and its Fisher
information J = Σ Hᵀ R⁻¹ H with the attitude and GNSS noise propagated, against the library's
to 1e-5; an independent simulator (this forward model and its own noise draws) whose runs,
solved by :func:`usblkit.calibration.calibrate`, meet that bound (NEES within 4 standard
errors); the exact rotation of a fix by a yaw misalignment, |offset| = 2 p sin(δ/2); the
compass conversion heading = 90° - gyro heading.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from usblkit.calibration import (
    PATTERNS,
    CalibrationNoise,
    CalibrationRecords,
    CalibrationState,
    CalibrationTruth,
    RunSetup,
    Unknowns,
    VesselMotion,
    calibrate,
    calibration_quality,
    fisher_information,
    format_records_csv,
    parse_records_csv,
    pattern_bound,
    pattern_track,
    simulate_run,
    site_warnings,
)
from usblkit.calibration.quality import SECTORS, compass_heading
from usblkit.ocean import SoundSpeedProfile

C = 1500.0
WATER = SoundSpeedProfile.isovelocity(C, max_depth=2000.0)
NOISE = CalibrationNoise(
    phase=0.01, travel_time=2e-5, roll_pitch=math.radians(0.03), heading=math.radians(0.1),
    gnss_horizontal=0.05, gnss_vertical=0.1,
)  # fmt: skip
LEVER = (1.5, -0.4, -3.0)
TRUTH = CalibrationState((3.0, -2.0, 150.0), tuple(np.radians([0.5, -0.3, 2.0])), 1.0)  # type: ignore[arg-type]
SETUP = RunSetup(frequency=10e3, spacing=0.04, profile=WATER, lever_arm=LEVER, noise=NOISE,
                 transponder_depth=150.0)  # fmt: skip
F = np.array([1.0, 1.0, -1.0])


# -------------------------------------------------------------- an independent forward model
def _rot(roll, pitch, yaw) -> np.ndarray:
    """Body (forward, port, up) -> level (east, north, up): intrinsic Z-Y-X, yaw, -pitch, roll."""
    return Rotation.from_euler(
        "ZYX", np.stack(np.broadcast_arrays(yaw, -pitch, roll), -1)
    ).as_matrix()


def h_model(theta: np.ndarray, antenna: np.ndarray, attitude: np.ndarray) -> np.ndarray:
    """(Δφ_x, Δφ_y, T) per ping (N, 3) in isovelocity water: straight rays, K = 2πfd/(s c)."""
    tx, mis, s, dl = theta[0:3], theta[3:6], theta[6], theta[7:10]
    R_wb = _rot(attitude[:, 0], attitude[:, 1], attitude[:, 2])
    R_wa = R_wb @ _rot(*mis)
    array = antenna + F * (R_wb @ (np.asarray(LEVER) + dl))
    d = tx - array
    r = np.linalg.norm(d, axis=-1)
    n_a = np.einsum("nji,nj->ni", R_wa, F * d / r[:, None])  # R_waᵀ (level ENU direction)
    K = 2 * math.pi * SETUP.frequency * SETUP.spacing / (s * C)
    return np.column_stack([K * n_a[:, 0], K * n_a[:, 1], r / (s * C)])


def _fd(fn, x0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Central differences of fn(x) (N, 3) in the last axis of x0: (N, 3, len(steps))."""
    cols = []
    for k, hk in enumerate(steps):
        e = np.zeros_like(x0)
        e[..., k] = hk
        cols.append((fn(x0 + e) - fn(x0 - e)) / (2 * hk))
    return np.stack(cols, axis=-1)


def independent_fisher(rec: CalibrationRecords, theta: np.ndarray, mask: np.ndarray) -> np.ndarray:
    steps = np.array([1e-4, 1e-4, 1e-4, 1e-7, 1e-7, 1e-7, 1e-8, 1e-4, 1e-4, 1e-4])
    H = _fd(lambda t: h_model(t, rec.antenna, rec.attitude), theta, steps)[..., mask]
    G_att = _fd(lambda a: h_model(theta, rec.antenna, a), rec.attitude, np.full(3, 1e-7))
    G_ant = _fd(lambda a: h_model(theta, a, rec.attitude), rec.antenna, np.full(3, 1e-4))
    n = NOISE
    var_att = np.array([n.roll_pitch, n.roll_pitch, n.heading]) ** 2
    var_ant = np.array([n.gnss_horizontal, n.gnss_horizontal, n.gnss_vertical]) ** 2
    R = np.einsum("nik,k,njk->nij", G_att, var_att, G_att)
    R += np.einsum("nik,k,njk->nij", G_ant, var_ant, G_ant)
    R += np.diag([n.phase**2, n.phase**2, n.travel_time**2])
    return np.einsum("nip,nij,njq->pq", H, np.linalg.inv(R), H)


def _records(pattern: str, *, radius: float = 100.0) -> CalibrationRecords:
    track = pattern_track(pattern, radius=radius, turning_radius=20.0, center=TRUTH.transponder[:2])
    return simulate_run(track, truth=CalibrationTruth(TRUTH), setup=SETUP, motion=VesselMotion())


def test_the_model_here_is_the_library_model() -> None:
    rec = _records("cloverleaf")
    from usblkit.calibration import predict

    assert_allclose(h_model(TRUTH.vector(), rec.antenna, rec.attitude), predict(rec, TRUTH),
                    rtol=1e-12, atol=1e-15)  # fmt: skip


@pytest.mark.parametrize(
    ("pattern", "unknowns"),
    [("cloverleaf", Unknowns(depth=True, sound_speed=True)),
     ("box-and-cross", Unknowns(depth=True, sound_speed=True, lever_arm=True)),
     ("spin", Unknowns())],
)  # fmt: skip
def test_plan_information_equals_an_independent_fisher(pattern: str, unknowns: Unknowns) -> None:
    """The bound of a plan with attitude, heading and GNSS noise and a nominal lever arm."""
    rec = _records(pattern)
    J = fisher_information(rec, TRUTH, unknowns)
    Jr = independent_fisher(rec, TRUTH.vector(), unknowns.mask)
    d = 1.0 / np.sqrt(np.diag(Jr))
    assert_allclose(J * d[:, None] * d[None, :], Jr * d[:, None] * d[None, :], rtol=0, atol=1e-5)
    b = pattern_bound(pattern, radius=100.0, truth=TRUTH, setup=SETUP, unknowns=unknowns,
                      turning_radius=20.0)  # fmt: skip
    assert b.n_pings == rec.n_pings
    if b.observability.full_rank:
        assert_allclose(b.crlb, np.linalg.inv(J), rtol=1e-9)


def test_runs_of_an_independent_simulator_meet_its_bound() -> None:
    """Cloverleaf, depth and scale solved: 16 runs simulated here (noise on the phases, the
    time, the reported attitude and the antenna), each solved by ``calibrate``; the NEES
    against the independent bound has mean p (SE sqrt(2p/n))."""
    base = _records("cloverleaf")
    unk = Unknowns(depth=True, sound_speed=True)
    crlb = np.linalg.inv(independent_fisher(base, TRUTH.vector(), unk.mask))
    rng = np.random.default_rng(29)
    y0 = h_model(TRUTH.vector(), base.antenna, base.attitude)
    n_runs, nees = 16, []
    for _ in range(n_runs):  # one nonlinear least squares per simulated run
        y = y0 + rng.standard_normal(y0.shape) * [NOISE.phase, NOISE.phase, NOISE.travel_time]
        att = base.attitude + rng.standard_normal(base.attitude.shape) * [
            NOISE.roll_pitch, NOISE.roll_pitch, NOISE.heading]  # fmt: skip
        ant = base.antenna + rng.standard_normal(base.antenna.shape) * [
            NOISE.gnss_horizontal, NOISE.gnss_horizontal, NOISE.gnss_vertical]  # fmt: skip
        rec = CalibrationRecords(
            time=base.time, antenna=ant, attitude=att, phase_differences=y[:, :2],
            travel_time=y[:, 2], setup=SETUP,
        )  # fmt: skip
        e = calibrate(rec, unk).estimate - TRUTH.vector()[unk.mask]
        nees.append(float(e @ np.linalg.solve(crlb, e)))
    p = int(unk.mask.sum())
    assert abs(np.mean(nees) - p) < 4 * math.sqrt(2 * p / n_runs), nees


def test_the_new_patterns_pass_over_the_transponder_and_spin_on_the_spot() -> None:
    tr = pattern_track("cloverleaf", radius=100.0, turning_radius=20.0)
    t = tr.duration(speed=1.0, yaw_rate=1.0)
    poses = tr.poses_at_time(np.linspace(0.0, t, 20001)[:-1], speed=1.0, yaw_rate=1.0)
    over = np.hypot(poses[:, 0], poses[:, 1]) < 0.1  # a sampling step
    headings = np.round(compass_heading(poses[over, 2]) / 90.0).astype(int) % 4
    assert set(headings) == {0, 1, 2, 3}  # N, E, S, W all pass over the top
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert np.max(steps) <= t / 20000 * (1 + 1e-6)  # continuous
    spin = pattern_track("spin", radius=80.0, turning_radius=20.0, center=(5.0, 1.0))
    rate = math.radians(2.0)
    assert spin.length == 0.0
    assert_allclose(spin.duration(speed=2.0, yaw_rate=rate), 4 * math.pi / rate)
    p = spin.poses_at_time(np.linspace(0.0, 4 * math.pi / rate, 721), speed=2.0, yaw_rate=rate)
    assert_allclose(p[:, :2], np.broadcast_to([85.0, 1.0], (721, 2)), atol=1e-12)
    assert_allclose(np.ptp(p[:, 2]), 2 * math.pi, rtol=1e-9)  # a full turn, and back
    assert_allclose(p[-1, 2], p[0, 2], atol=1e-9)
    with pytest.raises(ValueError, match="turns on the spot"):
        spin.poses_at([0.0])
    assert {"cloverleaf", "box-and-cross", "spin"} <= set(PATTERNS)
    with pytest.raises(ValueError, match="calibration pattern must be one of 'circle-both-ways'"):
        pattern_track("spiral", radius=10.0, turning_radius=5.0)


def test_heading_clusters_see_a_yaw_error_rotate_the_fixes() -> None:
    """Level vessel, isovelocity, a 2° yaw misalignment only, a lever arm straight down: with
    the nominal installation every fix is the transponder rotated about the array by the yaw
    error, |offset| = 2 p sin(δ/2) (p the horizontal range); with the truth there is none."""
    still = VesselMotion(roll_amplitude=0.0, pitch_amplitude=0.0)
    setup = RunSetup(frequency=10e3, spacing=0.04, profile=WATER, lever_arm=(0.0, 0.0, -3.0),
                     noise=NOISE, transponder_depth=150.0)  # fmt: skip
    delta = math.radians(2.0)
    truth = CalibrationState((0.0, 0.0, 150.0), (0.0, 0.0, delta))
    track = pattern_track("cloverleaf", radius=60.0, turning_radius=20.0)
    rec = simulate_run(track, truth=CalibrationTruth(truth), setup=setup, motion=still)
    res = calibrate(rec, start=CalibrationState((0.2, -0.1, 150.0)))
    assert_allclose(res.state.misalignment, truth.misalignment, atol=1e-9)
    q = calibration_quality(rec, res)
    p = np.hypot(rec.antenna[:, 0], rec.antenna[:, 1])
    offset = np.hypot(q.fixes_before[:, 0], q.fixes_before[:, 1])
    assert_allclose(offset, 2 * p * math.sin(delta / 2), rtol=1e-6, atol=1e-6)
    assert_allclose(q.fixes_before[:, 2], 0.0, atol=1e-6)
    assert_allclose(q.fixes_after, 0.0, atol=1e-6)
    assert [c.name for c in q.clusters] == list(SECTORS)  # the loops visit every sector
    assert sum(c.n_pings for c in q.clusters) == rec.n_pings
    for c in q.clusters:
        assert c.horizontal_offset_after < 1e-6 < c.horizontal_offset_before
    on = q.sector == SECTORS.index("N")
    assert np.all(np.abs(compass_heading(rec.attitude[on, 2]) - 180.0) >= 157.5)


def test_with_noise_the_whitened_residuals_are_unit_in_every_cluster() -> None:
    track = pattern_track("circle", radius=100.0, turning_radius=20.0, center=TRUTH.transponder[:2])
    rec = simulate_run(
        track, truth=CalibrationTruth(TRUTH), setup=SETUP, rng=np.random.default_rng(3)
    )
    res = calibrate(rec, Unknowns(depth=True))
    q = calibration_quality(rec, res)
    for c in q.clusters:
        se = 1.0 / math.sqrt(2 * c.n_pings)  # of an RMS of n unit normals
        assert np.all(np.abs(np.array(c.rms_whitened) - 1.0) < 4 * se + 0.05), c
        assert np.all(np.abs(c.mean_whitened) < 4 / math.sqrt(c.n_pings)), c
    r = q.residuals
    assert r.share_beyond_3 < 0.01
    assert np.all(np.array(r.rms_after) < np.array(r.rms_before))
    d = q.to_dict()
    assert len(d["heading_clusters"]) == len(q.clusters)
    assert d["residuals"]["fix_drms_m"] == r.drms


def test_site_warnings() -> None:
    assert site_warnings(farthest=40.0, depth=100.0) == ()
    (far,) = site_warnings(farthest=60.0, depth=100.0)
    assert "farther than half the water depth (50 m of 100 m)" in far
    both = site_warnings(farthest=30.0, depth=45.0)
    assert len(both) == 2
    assert "shallower than 50 m" in both[1]
    assert pattern_bound("circle", radius=100.0, truth=TRUTH, setup=SETUP,
                         unknowns=Unknowns()).farthest > 99.0  # fmt: skip


def _with_heading(text: str, column: str, convert) -> str:
    lines = text.splitlines()
    k = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    head = lines[k].split(",")
    j = head.index("heading_rad")
    head[j] = column
    out = lines[:k] + [",".join(head)]
    for ln in lines[k + 1 :]:
        v = ln.split(",")
        v[j] = repr(convert(float(v[j])))
        out.append(",".join(v))
    return "\n".join(out)


@pytest.mark.parametrize("column", ["gyro_heading_deg", "course_deg"])
def test_records_take_a_compass_heading(column: str) -> None:
    rec = simulate_run(pattern_track("box", radius=100.0, turning_radius=20.0),
                       truth=CalibrationTruth(TRUTH), setup=SETUP, ship_time=120.0)  # fmt: skip
    text = format_records_csv(rec, profile_spec="isovelocity-1500")
    compass = _with_heading(text, column, lambda h: (90.0 - math.degrees(h)) % 360.0)
    back = parse_records_csv(compass, profile=WATER)
    assert_allclose(np.cos(back.attitude[:, 2] - rec.attitude[:, 2]), 1.0, rtol=0, atol=1e-12)
    ccw = parse_records_csv(_with_heading(text, "heading_deg", math.degrees), profile=WATER)
    assert_allclose(ccw.attitude[:, 2], rec.attitude[:, 2], rtol=1e-14)
    both = compass.replace(column, f"{column},heading_deg", 1)
    both = "\n".join(ln if ln.startswith("#") or column in ln else ln + ",0" for ln in
                     both.splitlines())  # fmt: skip
    with pytest.raises(ValueError, match=rf"columns 'heading_deg' and '{column}' both give"):
        parse_records_csv(both, profile=WATER)
    with pytest.raises(ValueError, match="missing a heading column, one of 'heading_rad'"):
        parse_records_csv(compass.replace(column, "bearing"), profile=WATER)
