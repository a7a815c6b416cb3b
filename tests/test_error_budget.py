"""Tests of usblkit.error_budget, the ``error-budget`` command and the beyond-the-paper stage.

Oracles: the root sum of squares equals sqrt(trace J⁻¹) of the at-sea Fisher information;
hand-derived closed forms in isovelocity water (phase term (S σ/K) sqrt(2 + cot² e) and its
horizontal part (S σ/K) sqrt 2, heading term σ_ψ p, timing term σ_S cos e, the second-order
term of z = S sqrt(1 - a² - b²)); the share of fixes without a solution from the noncentral
χ² law of (a, b) and the RMS of the others by numerical integration (scipy); the exact
non-linear fix with a perturbed truth for the linearised sound-speed term; a simulation of
missions (one bias draw per mission, noise per fix) for the mean of N fixes; the Monte Carlo
numbers the issue measured at low elevation, with tolerances from the standard error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate, stats

from usblkit import fisher, ocean, usbl
from usblkit.error_budget import KINDS, SOURCES, STATUS, LinearityCheck, error_budget
from usblkit.profiles import load_profile
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04}
SEA_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)  # its nominal c is not used at sea
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
ISO = ocean.SoundSpeedProfile.isovelocity(1500.0)
MUNK = ocean.SoundSpeedProfile.munk(max_depth=3000.0, spacing=20.0)
NOISE = usbl.MeasurementNoise(
    phase=0.01, timing=1e-4, roll_pitch=1e-3, heading=2e-3, misalignment=1.5e-3, sound_speed=1.0
)
PHASE = usbl.MeasurementNoise(phase=0.01)
S = np.array([100.0, 700.0, 2500.0])
E = np.radians([10.0, 40.0, 85.0])


def test_isovelocity_closed_forms() -> None:
    b = error_budget(slant_range=S, elevation=E, profile=ISO, noise=NOISE, array=SEA_ARRAY)
    Eg, Sg = np.meshgrid(E, S, indexing="ij")
    k = SOURCES.index
    lin, hor = b.linear_sigma, b.linear_horizontal_sigma
    assert_allclose(lin[k("phase noise")], Sg * 0.01 / K * np.sqrt(2 + 1 / np.tan(Eg) ** 2),
                    rtol=1e-9)  # fmt: skip
    assert_allclose(hor[k("phase noise")], Sg * 0.01 / K * math.sqrt(2.0), rtol=1e-9)
    assert_allclose(lin[k("heading")], 2e-3 * Sg * np.cos(Eg), rtol=1e-9)
    assert_allclose(hor[k("heading")], 2e-3 * Sg * np.cos(Eg), rtol=1e-9)  # all horizontal
    assert_allclose(lin[k("timing noise")], 1500.0 * 0.5e-4, rtol=1e-9)
    assert_allclose(hor[k("timing noise")], 1500.0 * 0.5e-4 * np.cos(Eg), rtol=1e-9)
    assert_allclose(b.bias[k("refraction ignored")], 0.0, atol=1e-8)
    assert_allclose(b.percent_sigma, 100 * b.sigma / S, rtol=1e-15)
    lin_pts = b.point_linear
    assert_allclose(b.drms[lin_pts], np.sqrt(np.sum(hor[:-1] ** 2, axis=0))[lin_pts], rtol=1e-12)
    assert_allclose(b.twice_drms, 2 * b.drms, rtol=0)
    assert b.kinds == tuple(KINDS[s] for s in SOURCES)
    assert [s for s in SOURCES if KINDS[s] == "bias"] == ["misalignment residual",
                                                          "sound-speed error"]  # fmt: skip


def test_total_is_the_at_sea_bound_and_bias_is_the_straight_ray_fix() -> None:
    b = error_budget(
        slant_range=S, elevation=E, profile=MUNK, noise=NOISE, array_depth=5.0, array=SEA_ARRAY
    )
    rss = np.sqrt(np.sum(b.linear_sigma[:-1] ** 2, axis=0))
    for i, e in enumerate(E):
        for j, s in enumerate(S):
            auv = [[s * math.cos(e), 0.0, 5.0 + s * math.sin(e)]]
            J = fisher.sea_per_auv_fisher_information(
                [0, 0, 5.0], auv, profile=MUNK, noise=NOISE, array=SEA_ARRAY
            )
            assert_allclose(rss[i, j], math.sqrt(np.trace(np.linalg.inv(J[0]))), rtol=1e-8)
            m = usbl.sea_measurements([0, 0, 5.0], auv, profile=MUNK, array=SEA_ARRAY)
            fix = usbl.position_from_phases_and_time_at_sea(
                m.phase_differences, m.travel_time, antenna_xyz=[0, 0, 5.0], profile=MUNK,
                straight_rays=True, array=SEA_ARRAY,
            )  # fmt: skip
            assert_allclose(b.bias[-1, i, j], np.linalg.norm(fix - auv), rtol=1e-9)
            assert_allclose(b.horizontal_bias[-1, i, j], abs(fix[0, 0] - auv[0][0]), rtol=1e-9)
    lin = b.point_linear
    assert_allclose(b.total_sigma[lin], rss[lin], rtol=1e-15)
    assert not lin[0, 2]  # 10° at 2.5 km: the first order fails (below)


def test_sound_speed_term_matches_the_nonlinear_fix() -> None:
    """Truth in a profile 0.1 m/s faster, processor in the nominal one: |error| / 0.1."""
    s, e = 1500.0, math.radians(35.0)
    auv = [[s * math.cos(e), 0.0, 5.0 + s * math.sin(e)]]
    dc = 0.1
    m = usbl.sea_measurements([0, 0, 5.0], auv, profile=MUNK.shifted(dc), array=SEA_ARRAY)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=[0, 0, 5.0], profile=MUNK, array=SEA_ARRAY
    )
    b = error_budget(
        slant_range=[s], elevation=[e], profile=MUNK, noise=usbl.MeasurementNoise(sound_speed=1.0),
        array_depth=5.0, array=SEA_ARRAY,
    )  # fmt: skip
    k = SOURCES.index("sound-speed error")
    assert b.linear[k, 0, 0]
    assert_allclose(np.linalg.norm(fix - auv) / dc, b.sigma[k, 0, 0], rtol=1e-3)


@pytest.mark.parametrize("elevation_deg", [40.0, 60.0])
def test_second_order_term_is_the_closed_form(elevation_deg: float) -> None:
    """Isovelocity, phases only: z = S sqrt(1 - a² - b²) is the only curved component, with
    Hessian -S s² diag(1/c³, 1/c) in the whitened phases (s = σ/K, c = sin e); the second-order
    term of a Gaussian is sqrt(¼[(tr A)² + 2 tr A²]) (the third-order secant part is ~1e-4 of
    it here)."""
    e, Sr = math.radians(elevation_deg), 1000.0
    b = error_budget(slant_range=[Sr], elevation=[e], profile=ISO, noise=PHASE, array=SEA_ARRAY)
    s, c = 0.01 / K, math.sin(e)
    A = -Sr * s * s * np.array([1 / c**3, 1 / c])
    second = math.sqrt(0.25 * (A.sum() ** 2 + 2 * np.sum(A**2)))
    lin = Sr * s * math.sqrt(2 + 1 / math.tan(e) ** 2)
    assert_allclose(b.nonlinearity[0, 0, 0], second / lin, rtol=1e-2)
    assert b.status[0, 0] == STATUS.index("linear")


def _isovelocity_survivors(elevation: float, Sr: float, sigma: float) -> tuple[float, float]:
    """Share without a fix and RMS error of the others, phases only, isovelocity: (a, b) ~
    N((cos e, 0), s² I); no fix where a² + b² >= 1 (noncentral χ², 2 degrees of freedom);
    the fix is S (a, b, sqrt(1 - a² - b²)) (integrated with scipy)."""
    s = sigma / K
    a0 = math.cos(elevation)
    fail = float(stats.ncx2.sf(1.0 / s**2, df=2, nc=a0**2 / s**2))
    x0 = np.array([a0, 0.0, math.sin(elevation)])

    def f(bb: float, aa: float) -> float:
        w = math.exp(-0.5 * (((aa - a0) / s) ** 2 + (bb / s) ** 2)) / (2 * math.pi * s * s)
        x = np.array([aa, bb, math.sqrt(max(1.0 - aa * aa - bb * bb, 0.0))])
        return w * Sr * Sr * float(np.sum((x - x0) ** 2))

    lo = a0 - 9 * s

    def half(aa: float) -> float:
        return min(math.sqrt(max(1.0 - aa * aa, 0.0)), 9 * s)

    mse, _ = integrate.dblquad(f, lo, 1.0, lambda aa: -half(aa), half, epsabs=1e-10,
                               epsrel=1e-8)  # fmt: skip
    return fail, math.sqrt(mse / (1.0 - fail))


def test_low_elevation_monte_carlo_meets_the_closed_form() -> None:
    """2° at 1 km in isovelocity water: the first order is useless (the direction cosine is
    0.1 σ from 1), the Monte Carlo's share without a fix and RMS of the rest match the exact
    law within 4 standard errors."""
    e, Sr = math.radians(2.0), 1000.0
    n = 8000
    b = error_budget(slant_range=[Sr], elevation=[e], profile=ISO, noise=PHASE, array=SEA_ARRAY,
                     check=LinearityCheck(samples=n, seed=3))  # fmt: skip
    fail, rms = _isovelocity_survivors(e, Sr, 0.01)
    assert 0.4 < fail < 0.5
    mc = b.monte_carlo
    assert b.status[0, 0] == STATUS.index("monte-carlo")
    assert not b.linear[0, 0, 0]
    se_fail = math.sqrt(fail * (1 - fail) / n)
    assert abs(mc.no_solution[0, 0, 0] - fail) < 4 * se_fail
    assert abs(mc.rms[0, 0, 0] - rms) < 4 * mc.rms_std_error[0, 0, 0]
    assert b.sigma[0, 0, 0] == mc.rms[0, 0, 0]  # the value is the Monte Carlo's
    assert b.total_sigma[0, 0] == mc.rms[-1, 0, 0]
    assert b.linear_sigma[0, 0, 0] > 2 * rms  # what the first order claims
    assert np.all(np.isnan(b.averaged([1.0, 10.0])["sigma_m"]))  # not modelled there


def test_the_issue_low_elevation_cases_in_munk() -> None:
    """Array at 5 m in the Munk profile, σ = 0.01 rad: at 5° and 2 km the first order says 517
    m while 49 % of the fixes have no solution and the others are 148 m RMS; at 10°, 99.5 m
    vs 79.9 m with 14 % impossible (the issue's measurements, rounded as printed: the tolerance
    is 4 standard errors of this Monte Carlo plus the rounding); at 30° and 1 km the first
    order holds: 13.9 m 3-D, 8.9 m horizontal."""
    munk = load_profile("munk")
    n = 6000
    b = error_budget(slant_range=[2000.0], elevation=np.radians([5.0, 10.0]), profile=munk,
                     noise=PHASE, array=SEA_ARRAY, array_depth=5.0,
                     check=LinearityCheck(samples=n, seed=1))  # fmt: skip
    mc = b.monte_carlo
    assert_allclose(b.linear_sigma[0, :, 0], [516.8, 99.5], atol=0.05)
    for i, (share, rms) in enumerate([(0.49, 148.0), (0.14, 79.9)]):
        assert b.status[i, 0] == STATUS.index("monte-carlo")
        p = mc.no_solution[0, i, 0]
        assert abs(p - share) < 4 * math.sqrt(p * (1 - p) / n) + 0.005, p
        assert abs(mc.rms[0, i, 0] - rms) < 4 * mc.rms_std_error[0, i, 0] + 0.5, mc.rms[0, i, 0]
    b30 = error_budget(slant_range=[1000.0], elevation=[math.radians(30.0)], profile=munk,
                       noise=PHASE, array=SEA_ARRAY, array_depth=5.0)  # fmt: skip
    assert b30.status[0, 0] == STATUS.index("linear")
    assert_allclose(b30.sigma[0, 0, 0], 13.9, atol=0.05)
    assert_allclose(b30.horizontal_sigma[0, 0, 0], 8.9, atol=0.05)
    assert np.isnan(b30.monte_carlo.rms[0, 0, 0])  # no Monte Carlo where it holds


@pytest.mark.parametrize(
    ("profile", "array_depth", "elevation_deg", "samples"),
    [(ISO, 0.0, [12.0, 20.0, 30.0, 50.0, 80.0], 4000),
     pytest.param(MUNK, 5.0, [14.0, 18.0, 22.0, 40.0], 3000, marks=pytest.mark.slow)],
    ids=["isovelocity", "munk"],
)  # fmt: skip
def test_where_the_check_says_linear_a_monte_carlo_agrees(
    profile: ocean.SoundSpeedProfile, array_depth: float, elevation_deg: list, samples: int
) -> None:
    """A Monte Carlo forced at every point (tolerance ~0) against the default check: where the
    check says the first order holds, the RMS is the linear σ within 4 standard errors and no
    fix fails; the points it flags are the low ones."""
    kw = {
        "slant_range": [300.0, 2000.0],
        "elevation": np.radians(elevation_deg),
        "profile": profile,
        "noise": NOISE,
        "array": SEA_ARRAY,
        "array_depth": array_depth,
    }
    default = error_budget(**kw)  # type: ignore[arg-type]
    forced = error_budget(**kw, check=LinearityCheck(tolerance=1e-12, samples=samples))  # type: ignore[arg-type]
    mc = forced.monte_carlo
    assert np.all(forced.status == STATUS.index("monte-carlo"))
    # (a source exactly linear, timing in isovelocity water, is not drawn even when forced)
    ok = default.linear[:-1] & np.isfinite(mc.rms[:-1])
    assert np.count_nonzero(ok) > 10
    assert not np.all(default.point_linear)
    ratio = mc.rms[:-1] / default.linear_sigma[:-1]
    z = (ratio - 1.0) / (mc.rms_std_error[:-1] / default.linear_sigma[:-1])
    assert np.all(np.abs(z[ok]) < 4.0), z[ok]
    assert np.all(mc.no_solution[:-1][ok] == 0.0)
    # the total too, where every source holds
    pts = default.point_linear
    zt = (mc.rms[-1] - default.total_sigma) / mc.rms_std_error[-1]
    assert np.all(np.abs(zt[pts]) < 4.0), zt[pts]
    assert not default.point_linear[0].any()  # the lowest elevation fails everywhere


def test_mean_of_n_fixes_in_simulated_missions() -> None:
    """Missions of N fixes at one point: one misalignment and sound-speed draw per mission
    (a calibration, a cast), phase, timing and attitude noise per fix; the RMS error of the
    mission's mean fix is sqrt(σ_noise²/N + σ_bias²) within 4 standard errors."""
    e, Sr, N, n_missions = math.radians(45.0), 800.0, 25, 4000
    b = error_budget(slant_range=[Sr], elevation=[e], profile=ISO, noise=NOISE, array=SEA_ARRAY)
    want = b.averaged(N)["sigma_m"][0, 0]
    assert_allclose(b.averaged(1.0)["sigma_m"][0, 0], b.total_sigma[0, 0], rtol=1e-12)
    assert_allclose(b.averaged(1e12)["sigma_m"][0, 0], b.bias_sigma[0, 0], rtol=1e-6)
    rng = np.random.default_rng(11)
    auv = np.array([Sr * math.cos(e), 0.0, Sr * math.sin(e)])
    shape = (n_missions, N)
    mis = NOISE.misalignment * rng.standard_normal((n_missions, 1, 3))
    dc = NOISE.sound_speed * rng.standard_normal((n_missions, 1))
    att = rng.standard_normal((*shape, 3)) * [NOISE.roll_pitch, NOISE.roll_pitch, NOISE.heading]
    R_wb = usbl.rotation_matrix(roll=att[..., 0], pitch=att[..., 1], yaw=att[..., 2])
    R_ba = usbl.rotation_matrix(roll=mis[..., 0], pitch=mis[..., 1], yaw=mis[..., 2])
    pose = usbl.ArrayPose(position=np.zeros((*shape, 3)), rotation=R_wb @ R_ba)
    m = usbl.measurements_from_pose(
        pose, np.broadcast_to(auv, (*shape, 1, 3)), array=SEA_ARRAY, profile=ISO,
        speed_offset=np.broadcast_to(dc, shape),
    )  # fmt: skip
    dphi = m.phase_differences + NOISE.phase * rng.standard_normal((*shape, 1, 2))
    T = m.travel_time + 0.5 * NOISE.timing * rng.standard_normal((*shape, 1))
    fix = usbl.position_from_phases_and_time_at_sea(
        dphi, T, antenna_xyz=np.zeros((*shape, 3)), array=SEA_ARRAY, profile=ISO
    )[..., 0, :]
    mean_err = np.mean(fix - auv, axis=1)  # (missions, 3)
    q = np.sum(mean_err**2, axis=-1)
    rms = math.sqrt(q.mean())
    se = q.std(ddof=1) / math.sqrt(n_missions) / (2 * rms)
    assert abs(rms - want) < 4 * se, (rms, want, se)
    assert b.bias_sigma[0, 0] > b.noise_sigma[0, 0] / math.sqrt(N)  # the floor dominates


def test_shadow_and_below_the_profile_are_labelled() -> None:
    shallow = ocean.SoundSpeedProfile(depth=[0.0, 100.0], speed=[1500.0, 1480.0], name="cast")
    b = error_budget(
        slant_range=[50.0, 3000.0], elevation=np.radians([1.0, 60.0]), profile=shallow,
        noise=NOISE, array=SEA_ARRAY,
    )  # fmt: skip
    names = b.status_names()
    assert names[0, 1] == "shadow"  # 1 deg at 3 km: no direct ray reaches the AUV
    assert names[1, 1] == "out-of-cast"  # 60 deg at 3 km: 2.6 km deep, below the table
    assert set(names[:, 0]) <= {"linear", "monte-carlo"}
    assert np.all(np.isnan(b.sigma[:, :, 1]))
    assert np.all(np.isnan(b.total_sigma[:, 1]))
    assert np.all(np.isfinite(b.sigma[:, :, 0]))
    d = b.to_dict()
    assert d["status"] == names.tolist()
    assert d["profile_depth_m"] == [0.0, 100.0]
    assert set(d["status_legend"]) == set(STATUS)
    assert d["sources"]["phase noise"]["linearisation_holds"][1][1] is None
    with pytest.raises(ValueError, match=r"elevation must be in \(0, 1.5708\] rad"):
        error_budget(slant_range=[1.0], elevation=[0.0], profile=ISO, noise=NOISE, array=SEA_ARRAY)


def test_a_grid_below_the_whole_profile_is_refused() -> None:
    cast = ocean.SoundSpeedProfile(depth=[0.0, 100.0], speed=[1500.0, 1490.0], name="short cast")
    with pytest.raises(ValueError, match=r"short cast covers 0-100 m, but every AUV of the grid "
                       r"is deeper \(178.648 m .* up to 3005 m\)"):  # fmt: skip
        error_budget(slant_range=np.linspace(1000.0, 3000.0, 3), elevation=np.radians([10, 90]),
                     profile=cast, noise=NOISE, array=SEA_ARRAY, array_depth=5.0)  # fmt: skip


@pytest.mark.parametrize(
    ("kw", "message"),
    [({"tolerance": 0.0}, r"check.tolerance must be in \(0, 1\]"),
     ({"probe": 0.5}, r"check.probe must be in \[1, 6\]"),
     ({"samples": 10}, r"check.samples must be an integer in \[100, 1000000\]"),
     ({"seed": -1}, r"check.seed must be an integer")],
)  # fmt: skip
def test_linearity_check_validation(kw: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LinearityCheck(**kw)


def test_the_monte_carlo_is_reproducible_and_reports_progress() -> None:
    calls: list[tuple[int, int]] = []
    kw = {
        "slant_range": [1000.0],
        "elevation": np.radians([3.0, 45.0]),
        "profile": ISO,
        "noise": NOISE,
        "array": SEA_ARRAY,
        "check": LinearityCheck(samples=300, seed=5),
    }
    a = error_budget(**kw, progress=lambda d, t: calls.append((d, t)))  # type: ignore[arg-type]
    b = error_budget(**kw)  # type: ignore[arg-type]
    assert_allclose(a.monte_carlo.rms, b.monte_carlo.rms, rtol=0, equal_nan=True)
    assert calls
    assert calls[-1][0] == calls[-1][1]
    assert all(d2 >= d1 for (d1, _), (d2, _) in zip(calls, calls[1:], strict=False))


def test_refraction_bias_vs_distance_and_depth() -> None:
    """Isovelocity: zero; Munk at 800 m: the numbers of docs/ocean.md; a (depth, distance) grid."""
    from usblkit.beyond import refraction_bias

    iso = refraction_bias(ISO, depth=800.0, horizontal_distance=[0.0, 1000.0, 3000.0],
                          array_depth=0.0, array=SEA_ARRAY)  # fmt: skip
    assert_allclose(iso["bias_3d_m"], 0.0, atol=1e-6)
    munk = ocean.SoundSpeedProfile.munk()
    b = refraction_bias(munk, depth=np.array([[300.0], [800.0]]),
                        horizontal_distance=[1000.0, 3000.0], array_depth=0.0,
                        array=SEA_ARRAY)  # fmt: skip
    assert np.shape(b["bias_3d_m"]) == (2, 2)
    assert_allclose(b["horizontal_bias_m"][1], [36.9, 104.6], atol=0.1)
    assert_allclose(b["vertical_bias_m"][1], [-9.0, -209.0], atol=0.1)
    assert b["bias_3d_m"][0][1] > b["bias_3d_m"][0][0]  # grows with distance at 300 m too


def test_a_monte_carlo_above_max_fixes_is_refused_before_any_draw() -> None:
    from usblkit.error_budget import MonteCarloTooLarge

    kw = {"slant_range": [1000.0], "elevation": np.radians([3.0, 45.0]), "profile": ISO,
          "noise": PHASE, "array": SEA_ARRAY}  # fmt: skip
    with pytest.raises(MonteCarloTooLarge, match=r"at the 1 grid points .* needs 1,000 fixes"):
        error_budget(**kw, check=LinearityCheck(samples=500, max_fixes=999))  # type: ignore[arg-type]
    b = error_budget(**kw, check=LinearityCheck(samples=500, max_fixes=1000))  # type: ignore[arg-type]
    assert b.status_names().tolist() == [["monte-carlo"], ["linear"]]


def test_shadow_means_no_arrival_of_the_profiles_choice() -> None:
    """Beyond the direct ray's shadow edge a surface duct still carries a turned ray (the
    first arrival, checked against an ODE oracle in test_ocean_arrivals.py): the point is in
    shadow only for ``arrival = "direct"``."""
    duct = ocean.SoundSpeedProfile(
        depth=[0.0, 55.0, 60.0, 100.0, 300.0, 1000.0],
        speed=[1541.34, 1542.24, 1538.0, 1533.0, 1510.0, 1482.0],
    )
    X, dz = 3305.0, 35.0  # array at 5 m, AUV at 40 m
    grid = {"slant_range": [math.hypot(X, dz)], "elevation": [math.atan2(dz, X)]}
    assert ocean.eigenray(duct, source_depth=5.0, receiver_depth=40.0,
                          horizontal_distance=X).status == ocean.RayStatus.SHADOW  # fmt: skip
    check = LinearityCheck(samples=100)
    first = error_budget(**grid, profile=duct, noise=NOISE, array=SEA_ARRAY, array_depth=5.0,
                         check=check)  # fmt: skip
    direct = error_budget(**grid, profile=duct.with_arrival("direct"), noise=NOISE,
                          array=SEA_ARRAY, array_depth=5.0, check=check)  # fmt: skip
    assert first.status_names()[0, 0] != "shadow"
    assert direct.status_names()[0, 0] == "shadow"
