"""Tests of the at-sea measurement model of usblkit.usbl (attitude, installation, refraction).

Oracles: scipy's Rotation (intrinsic ZYX Euler angles) for the rotation convention, the
paper's model as the special case (zero attitude and misalignment, no lever arm, isovelocity),
central finite differences of the forward model for every Jacobian block, and the forward ->
inverse round trip of the fix.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from usblkit import fisher, ocean, usbl
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04}
SEA_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)  # its nominal c is not used at sea
MUNK = ocean.SoundSpeedProfile.munk(max_depth=2000.0, spacing=25.0)
ISO = ocean.SoundSpeedProfile.isovelocity(1500.0)
INST = usbl.Installation(misalignment=(0.01, -0.02, 0.03), lever_arm=(1.5, -0.7, -3.0))
ATT = {"roll": 0.05, "pitch": -0.03, "heading": 0.7}
ATTITUDE = usbl.Attitude(**ATT)
ANT = np.array([10.0, -20.0, -2.0])
AUVS = np.array([[800.0, 400.0, 800.0], [-300.0, 1200.0, 650.0], [40.0, -30.0, 300.0]])


def test_rotation_convention() -> None:
    rng = np.random.default_rng(5)
    r, p, y = rng.uniform(-0.5, 0.5, (3, 20))
    R = usbl.rotation_matrix(roll=r, pitch=p, yaw=y)
    # intrinsic z-y'-x'' (yaw, then pitch about the new y, then roll); pitch about FLU y is -p
    ref = Rotation.from_euler("ZYX", np.stack([y, -p, r], axis=-1)).as_matrix()
    assert_allclose(R, ref, atol=1e-15)
    assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-15)
    half = math.pi / 2
    # roll +90 deg: the port axis points up (starboard down)
    assert_allclose(usbl.rotation_matrix(roll=half, pitch=0, yaw=0)[:, 1], [0, 0, 1], atol=1e-15)
    # pitch +90 deg: the bow points up
    assert_allclose(usbl.rotation_matrix(roll=0, pitch=half, yaw=0)[:, 0], [0, 0, 1], atol=1e-15)
    # heading +90 deg (CCW from east): the bow points north
    assert_allclose(usbl.rotation_matrix(roll=0, pitch=0, yaw=half)[:, 0], [0, 1, 0], atol=1e-15)


def test_nominal_array_depth_is_minus_the_up_lever_arm() -> None:
    # level vessel, antenna at the surface: the array sits -up below it whatever the
    # misalignment and the horizontal lever arm (depth positive down)
    assert INST.nominal_array_depth == 3.0
    assert usbl.Installation().nominal_array_depth == 0.0
    assert usbl.Installation(lever_arm=(0.0, 0.0, 0.5)).nominal_array_depth == -0.5


def test_installation_validation() -> None:
    with pytest.raises(ValueError, match="misalignment must have 3 components"):
        usbl.Installation(misalignment=(0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="misalignment must be in"):
        usbl.Installation(misalignment=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="lever_arm must be finite"):
        usbl.Installation(lever_arm=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="pitch must be finite"):
        usbl.Attitude(roll=0.1, pitch=[0.0, math.inf])
    att = usbl.Attitude(roll=[0.01, 0.02], heading=0.5)  # broadcast per ping
    pose = usbl.array_pose(np.zeros(3), attitude=att)
    ref = usbl.rotation_matrix(roll=[0.01, 0.02], pitch=0.0, yaw=0.5)
    np.testing.assert_array_equal(pose.rotation, ref)
    with pytest.raises(ValueError, match="array must be a UsblArray"):
        usbl.sea_measurements(ANT, AUVS, profile=MUNK, installation=INST, array={})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="below the array"):
        usbl.sea_measurements(ANT, [[0.0, 0.0, -5.0]], profile=MUNK, array=SEA_ARRAY)
    with pytest.raises(ValueError, match="shadow zone"):
        usbl.sea_measurements(
            [0.0, 0.0, 0.0], [[9000.0, 0.0, 100.0]], profile=MUNK, array=SEA_ARRAY
        )


#: The paper's case of the at-sea model: zero attitude, no installation error, isovelocity water.
PAPER_CASE = {"attitude": usbl.Attitude(0.0, 0.0, 0.0), "installation": usbl.Installation()}
PAPER_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)


def test_paper_model_is_the_special_case() -> None:
    """The paper's Eqs. (10)-(15), (25)-(26) are the at-sea model at zero attitude, with no
    installation error, in isovelocity water (c = the array's sound speed).

    Tolerances: the at-sea phases go through the eigenray (launch angle theta_0 from
    arctan2, then cos/sin of it and of the azimuth) where the paper divides u/S: a few ulps
    per operation, ~1e-15 relative, and up to ~1e-13 where a direction cosine is small
    (steep rays, the AUV 40 m off the vertical at 300 m); the Jacobian adds the eigenray's
    derivative terms (1e-12). The fix shares the inversion of the phases
    (usbl._array_direction) with the paper's, so with straight rays it is the paper's bit for bit.
    """
    usv = np.array([3.0, -4.0])
    ant = np.array([3.0, -4.0, 0.0])
    sea = usbl.sea_measurements(ant, AUVS, profile=ISO, **PAPER_CASE, array=SEA_ARRAY)
    paper = usbl.phase_differences(usv, AUVS, array=PAPER_ARRAY)
    assert_allclose(sea.phase_differences, paper, rtol=1e-13, atol=1e-15)
    S = usbl.slant_range(usv, AUVS)
    assert_allclose(2 * sea.travel_time, usbl.round_trip_time(S, sound_speed=1500.0), rtol=1e-13)
    assert_allclose(sea.wavenumber_spacing, PAPER_ARRAY.wavenumber_spacing, rtol=0)
    # with a heading: the noise-free phases and round trip of simulate_measurements
    sim = usbl.simulate_measurements(
        usv, AUVS, noise=usbl.MeasurementNoise(), rng=np.random.default_rng(0),
        array=PAPER_ARRAY, heading=0.7, turnaround_delay=0.01,
    )  # fmt: skip
    sea_h = usbl.sea_measurements(
        ant,
        AUVS,
        profile=ISO,
        **{**PAPER_CASE, "attitude": usbl.Attitude(heading=0.7)},
        array=SEA_ARRAY,
    )
    assert_allclose(sea_h.phase_differences, sim.phase_differences, rtol=1e-13, atol=1e-15)
    assert_allclose(2 * sea_h.travel_time + 0.01, sim.round_trip_time, rtol=1e-13)
    # the Jacobian w.r.t. the AUV's horizontal position is minus the paper's (w.r.t. the USV)
    jac = usbl.sea_jacobian(ant, AUVS, profile=ISO, **PAPER_CASE, array=SEA_ARRAY)
    H = fisher.measurement_jacobian(usv, AUVS, array=PAPER_ARRAY)
    assert_allclose(jac.auv_position[..., :2, :2], -H, rtol=1e-12, atol=1e-18)
    # the fix: straight rays give the paper's Eqs. (10)-(12) exactly, the traced ray to 1e-9
    T = sea.travel_time
    rel = usbl.position_from_phases_and_range(paper, 1500.0 * T, array=PAPER_ARRAY)
    straight = usbl.position_from_phases_and_time_at_sea(
        paper, T, antenna_xyz=ant, profile=ISO, straight_rays=True, **PAPER_CASE, array=SEA_ARRAY
    )
    np.testing.assert_array_equal(straight, ant + rel)
    traced = usbl.position_from_phases_and_time_at_sea(
        paper, T, antenna_xyz=ant, profile=ISO, **PAPER_CASE, array=SEA_ARRAY
    )
    assert_allclose(traced, ant + rel, rtol=1e-9, atol=1e-9)
    assert_allclose(ant + rel, AUVS, rtol=1e-12)


def _forward(**kw: object) -> np.ndarray:
    args = {"profile": MUNK, "installation": INST, "array": SEA_ARRAY, **ATT, **kw}
    ant = args.pop("antenna_xyz", ANT)
    auv = args.pop("auv_xyz", AUVS)
    att = usbl.Attitude(*(args.pop(k) for k in ("roll", "pitch", "heading")))  # type: ignore[arg-type]
    m = usbl.sea_measurements(ant, auv, attitude=att, **args)  # type: ignore[arg-type]
    return np.concatenate([m.phase_differences, m.travel_time[..., None]], axis=-1)


def test_sea_jacobian_by_finite_differences() -> None:
    jac = usbl.sea_jacobian(
        ANT, AUVS, profile=MUNK, installation=INST, array=SEA_ARRAY, attitude=ATTITUDE
    )
    h = 1e-4
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (_forward(auv_xyz=AUVS + e) - _forward(auv_xyz=AUVS - e)) / (2 * h)
        assert_allclose(jac.auv_position[..., j], fd, rtol=1e-6, atol=1e-12)
        fd = (_forward(antenna_xyz=ANT + e) - _forward(antenna_xyz=ANT - e)) / (2 * h)
        assert_allclose(jac.antenna_position[..., j], fd, rtol=1e-6, atol=1e-12)
    ha = 1e-5
    for j, name in enumerate(("roll", "pitch", "heading")):
        fd = (_forward(**{name: ATT[name] + ha}) - _forward(**{name: ATT[name] - ha})) / (2 * ha)
        assert_allclose(jac.attitude[..., j], fd, rtol=1e-6, atol=1e-11)
    for j in range(3):
        mis_p, mis_m = list(INST.misalignment), list(INST.misalignment)
        mis_p[j] += ha
        mis_m[j] -= ha
        ip = usbl.Installation(misalignment=tuple(mis_p), lever_arm=INST.lever_arm)  # type: ignore[arg-type]
        im = usbl.Installation(misalignment=tuple(mis_m), lever_arm=INST.lever_arm)  # type: ignore[arg-type]
        fd = (_forward(installation=ip) - _forward(installation=im)) / (2 * ha)
        assert_allclose(jac.misalignment[..., j], fd, rtol=1e-6, atol=1e-11)
    for j in range(3):
        lp, lm = list(INST.lever_arm), list(INST.lever_arm)
        lp[j] += h
        lm[j] -= h
        ip = usbl.Installation(misalignment=INST.misalignment, lever_arm=tuple(lp))  # type: ignore[arg-type]
        im = usbl.Installation(misalignment=INST.misalignment, lever_arm=tuple(lm))  # type: ignore[arg-type]
        fd = (_forward(installation=ip) - _forward(installation=im)) / (2 * h)
        assert_allclose(jac.lever_arm[..., j], fd, rtol=1e-6, atol=1e-12)
    hc = 1e-3
    fd = (_forward(profile=MUNK.shifted(hc)) - _forward(profile=MUNK.shifted(-hc))) / (2 * hc)
    assert_allclose(jac.speed_offset[..., 0], fd, rtol=1e-6, atol=1e-12)


def test_sea_jacobian_directly_below() -> None:
    """p = 0: the tangential term cos(theta)/p takes its limit -theta_p."""
    ant = np.array([0.0, 0.0, 0.0])
    below = np.array([[0.0, 0.0, 700.0]])
    jac = usbl.sea_jacobian(ant, below, profile=MUNK, array=SEA_ARRAY)
    h = 1e-4
    for j in range(2):
        e = np.zeros(3)
        e[j] = h
        fd = (
            _forward(
                antenna_xyz=ant, auv_xyz=below + e, installation=None, roll=0, pitch=0, heading=0
            )
            - _forward(
                antenna_xyz=ant, auv_xyz=below - e, installation=None, roll=0, pitch=0, heading=0
            )
        ) / (2 * h)
        assert_allclose(jac.auv_position[..., j], fd, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("profile", [MUNK, ISO], ids=["munk", "iso"])
def test_fix_round_trip(profile: ocean.SoundSpeedProfile) -> None:
    m = usbl.sea_measurements(
        ANT, AUVS, profile=profile, installation=INST, array=SEA_ARRAY, attitude=ATTITUDE
    )
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=ANT, profile=profile,
        installation=INST, array=SEA_ARRAY, attitude=ATTITUDE,
    )  # fmt: skip
    assert_allclose(fix, AUVS, atol=1e-6, rtol=0)
    straight = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=ANT, profile=profile,
        installation=INST, straight_rays=True, array=SEA_ARRAY, attitude=ATTITUDE,
    )  # fmt: skip
    if profile is ISO:
        assert_allclose(straight, AUVS, atol=1e-6, rtol=0)
    else:  # refraction ignored: metres off at these ranges
        assert np.max(np.linalg.norm(straight - AUVS, axis=-1)) > 1.0


@pytest.mark.parametrize("pitch", [0.0, 0.02, -0.02])
@pytest.mark.parametrize("straight", [False, True])
def test_phases_without_a_direction_give_no_fix_on_a_tilted_array(pitch, straight) -> None:
    """(dphi_x² + dphi_y²)/K² > 1 is no direction: no fix whatever the attitude (a bow-down
    array used to turn the clipped vector (a, b, 0) below the horizon and return a fix)."""
    K = SEA_ARRAY.wavenumber_spacing_at(1500.0)
    dphi = np.array([[[1.05 * K, 0.0], [0.6 * K, 0.0]]])
    fix = usbl.position_from_phases_and_time_at_sea(
        dphi, np.array([[0.5, 0.5]]), antenna_xyz=[0.0, 0.0, 0.0], array=SEA_ARRAY,
        profile=ISO, attitude=usbl.Attitude(pitch=pitch), straight_rays=straight,
    )  # fmt: skip
    assert np.all(np.isnan(fix[0, 0]))
    assert np.all(np.isfinite(fix[0, 1]))  # a = 0.6: 53° below the array plane


def test_speed_offset_per_ping_equals_shifted_profiles() -> None:
    offs = np.array([-2.0, 0.0, 3.0])
    m = usbl.sea_measurements(ANT, AUVS, profile=MUNK, installation=INST, speed_offset=offs,
                              array=SEA_ARRAY, attitude=ATTITUDE)  # fmt: skip
    jac = usbl.sea_jacobian(ANT, AUVS, profile=MUNK, installation=INST, speed_offset=offs,
                            array=SEA_ARRAY, attitude=ATTITUDE)  # fmt: skip
    for k, o in enumerate(offs):
        ref = _forward(profile=MUNK.shifted(o))
        assert_allclose(m.phase_differences[k], ref[..., :2], rtol=1e-12)
        assert_allclose(m.travel_time[k], ref[..., 2], rtol=1e-12)
        rj = usbl.sea_jacobian(
            ANT,
            AUVS,
            profile=MUNK.shifted(o),
            installation=INST,
            array=SEA_ARRAY,
            attitude=ATTITUDE,
        )
        assert_allclose(jac.speed_offset[k], rj.speed_offset, rtol=1e-9)
        assert_allclose(jac.auv_position[k], rj.auv_position, rtol=1e-9)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=ANT, profile=MUNK, installation=INST,
        speed_offset=offs, array=SEA_ARRAY, attitude=ATTITUDE,
    )  # fmt: skip
    assert_allclose(fix, np.broadcast_to(AUVS, fix.shape), atol=1e-6)


def test_jacobian_value_is_the_measurement() -> None:
    jac = usbl.sea_jacobian(
        ANT, AUVS, profile=MUNK, installation=INST, array=SEA_ARRAY, attitude=ATTITUDE
    )
    assert_allclose(jac.value, _forward(), rtol=1e-14)
