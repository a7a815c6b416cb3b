"""Tests of usblkit.usbl: hand-evaluated numbers, the exact element geometry, round trips of
the inverses and the statistics of the simulated measurements (tolerances of 4 standard
errors, seeded generators)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from usblkit import usbl
from usblkit.usbl import UsblArray

K = 2 * math.pi * 10e3 * 0.04 / 1500.0


def test_array_constants_and_ambiguity_check(paper_array: UsblArray) -> None:
    arr = usbl.UsblArray(10e3, 0.04, 1500.0)
    assert_allclose(arr.wavenumber_spacing, 1.6755160819, rtol=1e-10)
    assert_allclose(arr.wavelength, 0.15, rtol=1e-15)
    pos = arr.element_positions
    assert pos.shape == (5, 3)
    assert_allclose(np.linalg.norm(pos[1] - pos[2]), 0.04, rtol=1e-15)  # |XaXb| = d
    assert_allclose(np.linalg.norm(pos[3] - pos[4]), 0.04, rtol=1e-15)  # |YaYb| = d
    assert_allclose(pos[1:3, 1:], 0.0)
    assert_allclose(pos[3:5, [0, 2]], 0.0)
    with pytest.raises(ValueError, match=r"spacing must be in \(0, 0.075\) m"):
        usbl.UsblArray(10e3, 0.075, 1500.0)  # d = lambda/2 exactly
    with pytest.raises(ValueError, match="spacing must be in"):
        usbl.phase_differences(np.zeros(2), [[1.0, 0.0, 1.0]], array=UsblArray(10e3, 0.1, 1500.0))
    for bad in ({"frequency": 0.0}, {"spacing": -1.0}, {"sound_speed": float("nan")}):
        kw = {**dataclasses.asdict(paper_array), **bad}
        with pytest.raises(ValueError, match=next(iter(bad))):
            usbl.UsblArray(kw["frequency"], kw["spacing"], kw["sound_speed"])
    with pytest.raises(AttributeError):
        arr.spacing = 1.0  # type: ignore[misc]


def test_wavenumber_spacing_in_other_water(paper_array: UsblArray) -> None:
    """K = 2 pi f d / c for a true (or local) c, with the same d < lambda/2 check."""
    K0 = 2 * math.pi * 10e3 * 0.04 / 1500.0
    assert paper_array.wavenumber_spacing == K0  # the same expression, bit for bit
    assert paper_array.wavenumber_spacing_at(1500.0) == K0
    c = np.array([1450.0, 1500.0, 1550.0])
    assert_allclose(paper_array.wavenumber_spacing_at(c), K0 * 1500.0 / c, rtol=1e-15)
    with pytest.raises(ValueError, match=r"spacing must be in \(0, 0.0395\) m"):
        paper_array.wavenumber_spacing_at([1500.0, 790.0])  # d >= lambda/2 in the slow water
    with pytest.raises(ValueError, match="spacing must be in"):
        paper_array.wavenumber_spacing_at(-1.0)
    # a sound-speed error that makes the TRUE wavelength ambiguous is refused
    noise = usbl.MeasurementNoise(sound_speed_error=-750.0)
    with pytest.raises(ValueError, match="phase ambiguity"):
        usbl.MeasurementConstants.checked(noise=noise, array=paper_array)
    with pytest.raises(ValueError, match="array must be a UsblArray"):
        usbl.MeasurementConstants.checked(
            noise=usbl.MeasurementNoise(),
            array={"frequency": 10e3},  # type: ignore[arg-type]
        )


def test_slant_range_and_phases_hand_values(paper_array: UsblArray) -> None:
    usv = np.array([1.0, 2.0])
    auv = np.array([[4.0, 6.0, 12.0]])  # offsets 3, 4, 12 -> S = 13
    assert_allclose(usbl.slant_range(usv, auv), [13.0], rtol=1e-15)
    assert_allclose(
        usbl.phase_differences(usv, auv, array=paper_array), [[3 * K / 13, 4 * K / 13]], rtol=1e-15
    )
    # directly below: zero phase; on the horizon along x: +K
    below = usbl.phase_differences(usv, [[1.0, 2.0, 50.0]], array=paper_array)
    assert_allclose(below, 0.0, atol=0)
    horizon = usbl.phase_differences(np.zeros(2), [[100.0, 0.0, 0.0]], array=paper_array)
    assert_allclose(horizon, [[K, 0.0]], rtol=1e-15)


def test_phases_match_exact_element_geometry(paper_array: UsblArray) -> None:
    """Far-field model vs the exact path difference between the pair elements (O(d³/S²))."""
    rng = np.random.default_rng(11)
    arr = paper_array
    k = 2 * math.pi * arr.frequency / arr.sound_speed
    el = arr.element_positions
    for _ in range(50):
        P = np.array([rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(3, 30)])
        dist = np.linalg.norm(P - el, axis=1)
        exact = k * np.array([dist[2] - dist[1], dist[4] - dist[3]])  # phase lead of Xa, Ya
        model = usbl.phase_differences(np.zeros(2), P[None], array=paper_array)[0]
        # |P - s e| expanded in s: the pair difference is d mu - d³ mu (1 - mu²)/(8 S²) + O(d⁵/S⁴)
        S = np.linalg.norm(P)
        mu = P[:2] / S
        third_order = k * arr.spacing**3 * mu * (1 - mu**2) / (8 * S**2)
        fifth_order = k * arr.spacing**5 / S**4  # bound of the next term (and of rounding)
        assert_allclose(model - exact, third_order, rtol=0, atol=fifth_order)
        assert np.all(np.abs(model - exact) <= k * arr.spacing**3 / (20 * S**2))


def test_broadcasting_shapes(paper_array: UsblArray) -> None:
    usv = np.zeros((5, 1, 2))
    auv = np.ones((7, 4, 3))
    assert usbl.phase_differences(usv, auv, array=paper_array).shape == (5, 7, 4, 2)
    assert usbl.slant_range(usv, auv).shape == (5, 7, 4)
    assert usbl.phase_differences(np.zeros(2), np.ones((4, 3)), array=paper_array).shape == (4, 2)


def test_round_trip_time_and_range() -> None:
    assert_allclose(usbl.round_trip_time(1500.0, sound_speed=1500.0), 2.0, rtol=1e-15)
    assert_allclose(
        usbl.round_trip_time(750.0, sound_speed=1500.0, turnaround_delay=0.3), 1.3, rtol=1e-15
    )
    t = usbl.round_trip_time(np.array([10.0, 3000.0]), sound_speed=1490.0, turnaround_delay=0.1)
    assert_allclose(
        usbl.range_from_round_trip(t, sound_speed=1490.0, turnaround_delay=0.1),
        [10.0, 3000.0],
        rtol=1e-13,
    )
    with pytest.raises(ValueError, match="round_trip_time"):
        usbl.range_from_round_trip(0.05, sound_speed=1500.0, turnaround_delay=0.1)
    with pytest.raises(ValueError, match="turnaround_delay"):
        usbl.round_trip_time(1.0, sound_speed=1500.0, turnaround_delay=-0.1)
    with pytest.raises(ValueError, match="slant_range"):
        usbl.round_trip_time(-1.0, sound_speed=1500.0)


coords = st.floats(-3000.0, 3000.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(coords, coords, st.floats(1.0, 1000.0), coords, coords)
def test_inverses_round_trip(paper_array: UsblArray, x, y, z, ux, uy) -> None:
    usv = np.array([ux, uy])
    auv = np.array([[ux + x, uy + y, z]])
    dphi = usbl.phase_differences(usv, auv, array=paper_array)
    S = usbl.slant_range(usv, auv)
    rel = usbl.position_from_phases_and_range(dphi, S, array=paper_array)
    # 1e-9 m, except where the problem itself is ill-conditioned near the horizon:
    # z = S sqrt(1 - r²) turns a rounding of r² (~eps) into eps S²/z, and the depth
    # inverse x = z a / sqrt(1 - r²) into eps S³/z²
    eps, S0 = np.finfo(float).eps, float(S[0])
    assert_allclose(rel[0, :2], [x, y], rtol=0, atol=1e-9)
    assert_allclose(rel[0, 2], z, rtol=0, atol=max(1e-9, 4 * eps * S0**2 / z))
    xy = usbl.position_from_phases_and_depth(dphi, auv[:, 2], array=paper_array)
    assert_allclose(xy, [[x, y]], rtol=0, atol=max(1e-9, 4 * eps * S0**3 / z**2))


def test_inverse_invalid_direction_policies(paper_array: UsblArray) -> None:
    dphi = np.array([[0.9 * K, 0.5 * K], [0.1 * K, 0.0]])  # first: a² + b² = 1.06 > 1
    with pytest.raises(ValueError, match="sqrt"):
        usbl.position_from_phases_and_range(dphi, [100.0, 100.0], array=paper_array)
    nan = usbl.position_from_phases_and_range(
        dphi, [100.0, 100.0], invalid="nan", array=paper_array
    )
    assert np.isnan(nan[0, 2])
    assert_allclose(nan[0, :2], [90.0, 50.0])
    clip = usbl.position_from_phases_and_range(
        dphi, [100.0, 100.0], invalid="clip", array=paper_array
    )
    assert_allclose(clip[0], [90.0, 50.0, 0.0])
    assert_allclose(clip[1], [10.0, 0.0, 100 * math.sqrt(0.99)])
    with pytest.raises(ValueError, match="sqrt"):
        usbl.position_from_phases_and_depth(dphi, [100.0, 100.0], array=paper_array)
    xy = usbl.position_from_phases_and_depth(dphi, [100.0, 100.0], invalid="nan", array=paper_array)
    assert np.all(np.isnan(xy[0]))
    assert_allclose(xy[1], [100 * 0.1 / math.sqrt(0.99), 0.0])
    with pytest.raises(ValueError, match="invalid must be one of"):
        usbl.position_from_phases_and_depth(dphi, [100.0, 100.0], invalid="clip", array=paper_array)
    with pytest.raises(ValueError, match="invalid must be one of"):
        usbl.position_from_phases_and_range(dphi, [100.0, 100.0], invalid="zero", array=paper_array)
    with pytest.raises(ValueError, match="dphi must have shape"):
        usbl.position_from_phases_and_range(np.zeros(3), 1.0, array=paper_array)
    with pytest.raises(ValueError, match="depth"):
        usbl.position_from_phases_and_depth(np.zeros(2), -1.0, array=paper_array)


def test_geometry_validation() -> None:
    with pytest.raises(ValueError, match="slant range 0"):
        usbl.slant_range(np.zeros(2), [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="depth"):
        usbl.slant_range(np.zeros(2), [[0.0, 0.0, -1.0]])
    with pytest.raises(ValueError, match=r"auv_xyz must have shape \(\.\.\., m, 3\)"):
        usbl.slant_range(np.zeros(2), [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="usv_xy must have shape"):
        usbl.slant_range(np.zeros(3), [[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="finite"):
        usbl.slant_range(np.array([np.nan, 0.0]), [[0.0, 0.0, 1.0]])


# ----------------------------------------------------------------------------- simulation

USV = np.array([[10.0, -20.0], [0.0, 0.0]])
AUV = np.array([[300.0, 400.0, 800.0], [-500.0, 100.0, 700.0], [0.0, 1500.0, 400.0]])


@pytest.fixture
def simulate(paper_array: UsblArray):
    """simulate(noise, n, seed=0, **kw): n draws of the USV/AUV geometry above."""

    def run(noise: usbl.MeasurementNoise, n: int, seed: int = 0, **kw) -> usbl.Measurements:
        return usbl.simulate_measurements(
            USV, AUV, noise=noise, rng=np.random.default_rng(seed), size=n, array=paper_array, **kw
        )

    return run


def test_noise_free_simulation_is_the_model(paper_array: UsblArray, simulate) -> None:
    m = simulate(usbl.MeasurementNoise(), 3)
    assert m.phase_differences.shape == (3, 2, 3, 2)
    assert m.round_trip_time.shape == m.slant_range.shape == m.depth.shape == (3, 2, 3)
    assert m.usv_position.shape == (3, 2, 2)
    assert m.usv_heading.shape == (3, 2)
    assert_allclose(
        m.phase_differences,
        np.broadcast_to(usbl.phase_differences(USV, AUV, array=paper_array), (3, 2, 3, 2)),
        rtol=1e-15,
    )
    assert_allclose(m.slant_range[0], usbl.slant_range(USV, AUV), rtol=1e-14)
    assert_allclose(m.depth[1], np.broadcast_to(AUV[:, 2], (2, 3)))
    assert_allclose(m.usv_position[2], USV)
    assert_allclose(m.usv_heading, 0.0)
    one = usbl.simulate_measurements(
        USV, AUV, noise=usbl.MeasurementNoise(), rng=np.random.default_rng(0), array=paper_array
    )
    assert one.phase_differences.shape == (2, 3, 2)


def sample_std_ok(samples: np.ndarray, sigma: float, n: int) -> None:
    """Sample std within 4 standard errors (relative SE of a std ≈ 1/sqrt(2n))."""
    std = samples.std(axis=0, ddof=1)
    assert_allclose(std, sigma, rtol=4 / math.sqrt(2 * n))


@pytest.mark.parametrize("source", ["phase", "timing", "depth", "gps", "heading"])
def test_each_noise_source_on_its_own(simulate, source: str) -> None:
    n = 4000
    levels = {"phase": 0.01, "timing": 1e-4, "depth": 0.5, "gps": 2.0, "heading": 0.02}
    noise = usbl.MeasurementNoise(**{source: levels[source]})
    m = simulate(noise, n, seed=list(levels).index(source) + 100)
    ref = simulate(usbl.MeasurementNoise(), 1)
    fields = {
        "phase": "phase_differences",
        "timing": "round_trip_time",
        "depth": "depth",
        "gps": "usv_position",
        "heading": "usv_heading",
    }
    for src, name in fields.items():
        got, exact = getattr(m, name), getattr(ref, name)[0]
        if src == source:
            sample_std_ok(got - exact, levels[source], n)
            assert_allclose((got - exact).mean(axis=0), 0.0, atol=4 * levels[source] / math.sqrt(n))
        else:
            assert_allclose(got, np.broadcast_to(exact, got.shape), rtol=1e-15)
    if source == "timing":  # range sigma = c sigma_t / 2
        sample_std_ok(m.slant_range - ref.slant_range[0], 1500.0 * 1e-4 / 2, n)


def test_seeded_reproducibility(simulate) -> None:
    noise = usbl.MeasurementNoise(phase=0.01, timing=1e-4)
    a, b = simulate(noise, 10, seed=5), simulate(noise, 10, seed=5)
    assert_allclose(a.phase_differences, b.phase_differences, rtol=0)
    c = simulate(noise, 10, seed=6)
    assert not np.allclose(a.phase_differences, c.phase_differences)


def test_heading_rotates_the_measured_bearing(paper_array: UsblArray, simulate) -> None:
    true = usbl.phase_differences(USV, AUV, array=paper_array)
    # a true heading, reported exactly: world-frame phases are the model's
    m = usbl.simulate_measurements(
        USV,
        AUV,
        noise=usbl.MeasurementNoise(),
        heading=0.7,
        rng=np.random.default_rng(0),
        array=paper_array,
    )
    assert not np.allclose(m.phase_differences, true)
    assert_allclose(m.world_phase_differences(), true, rtol=1e-12, atol=1e-15)
    # heading noise: the world bearing is rotated by exactly the heading error
    n = 2000
    m = simulate(usbl.MeasurementNoise(heading=0.05), n, seed=3)
    err = m.usv_heading  # true heading 0
    ang_true = np.arctan2(true[..., 1], true[..., 0])
    w = m.world_phase_differences()
    ang = np.arctan2(w[..., 1], w[..., 0])
    assert_allclose(
        np.angle(np.exp(1j * (ang - ang_true))),
        np.broadcast_to(err[..., None], ang.shape),
        atol=1e-12,
    )
    assert_allclose(
        np.linalg.norm(w, axis=-1),
        np.broadcast_to(np.linalg.norm(true, axis=-1), (n, 2, 3)),
        rtol=1e-12,
    )


def test_sound_speed_error_scales_phases_and_range(paper_array: UsblArray, simulate) -> None:
    dc = 15.0
    m = simulate(usbl.MeasurementNoise(sound_speed_error=dc), 1)
    ratio = 1500.0 / (1500.0 + dc)
    assert_allclose(
        m.phase_differences[0],
        ratio * usbl.phase_differences(USV, AUV, array=paper_array),
        rtol=1e-14,
    )
    assert_allclose(m.slant_range[0], ratio * usbl.slant_range(USV, AUV), rtol=1e-14)
    assert_allclose(m.round_trip_time[0], 2 * usbl.slant_range(USV, AUV) / 1515.0, rtol=1e-14)
    with pytest.raises(ValueError, match="sound_speed_error"):
        simulate(usbl.MeasurementNoise(sound_speed_error=-1500.0), 1)


def test_turnaround_delay_in_simulation(simulate) -> None:
    m = simulate(usbl.MeasurementNoise(), 1, turnaround_delay=0.25)
    assert_allclose(m.round_trip_time[0], 2 * usbl.slant_range(USV, AUV) / 1500.0 + 0.25)
    assert_allclose(m.slant_range[0], usbl.slant_range(USV, AUV), rtol=1e-13)


def test_simulation_validation(paper_array: UsblArray, simulate) -> None:
    with pytest.raises(ValueError, match="noise.phase"):
        usbl.MeasurementNoise(phase=-0.1)
    with pytest.raises(ValueError, match="noise.gps"):
        usbl.MeasurementNoise(gps=float("inf"))
    with pytest.raises(ValueError, match="noise must be a MeasurementNoise"):
        usbl.simulate_measurements(
            USV,
            AUV,
            noise=0.1,
            rng=np.random.default_rng(0),  # type: ignore[arg-type]
            array=paper_array,
        )
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        usbl.simulate_measurements(
            USV,
            AUV,
            noise=usbl.MeasurementNoise(),
            rng=0,  # type: ignore[arg-type]
            array=paper_array,
        )
    with pytest.raises(ValueError, match="size"):
        simulate(usbl.MeasurementNoise(), -1)


def test_rotate_xy() -> None:
    assert_allclose(usbl.rotate_xy([1.0, 0.0], math.pi / 2), [0.0, 1.0], atol=1e-16)
    with pytest.raises(ValueError, match="xy must have shape"):
        usbl.rotate_xy([1.0, 0.0, 0.0], 0.1)


def test_measure_one_is_bitwise_simulate_measurements(paper_array):
    # the mission's per-fix path skips the checks but must draw and compute the same numbers
    noise = usbl.MeasurementNoise(
        phase=0.01, timing=2e-4, depth=0.2, gps=0.5, heading=0.002, sound_speed_error=3.0
    )
    consts = usbl.MeasurementConstants.checked(
        noise=noise, turnaround_delay=0.01, array=paper_array
    )
    usv, auv, psi = np.array([3.0, -7.0]), np.array([120.0, 45.0, 800.0]), 0.7
    for sigma in (0.01, 0.0, 0.03):
        ref = usbl.simulate_measurements(
            usv,
            auv[None, :],
            noise=dataclasses.replace(noise, phase=sigma),
            rng=np.random.default_rng(5),
            heading=psi,
            turnaround_delay=0.01,
            array=paper_array,
        )
        got = usbl.measure_one(consts, usv, auv, psi, sigma, np.random.default_rng(5))
        for field in dataclasses.fields(ref):
            np.testing.assert_array_equal(
                getattr(got, field.name), getattr(ref, field.name), strict=True
            )
    with pytest.raises(ValueError, match="sound_speed_error"):
        usbl.MeasurementConstants.checked(
            noise=usbl.MeasurementNoise(sound_speed_error=-2000.0), array=paper_array
        )
