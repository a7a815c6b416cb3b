"""Tests of usblkit.montecarlo: Monte Carlo estimators against their Cramér-Rao bounds.

Oracles: usblkit.usbl's inverses and scipy.optimize.least_squares applied to the documented
random streams (sample by sample, outside the engine); the Fisher information of
usblkit.fisher; hand-derived closed forms (exact variance of the range estimator, second-order
bias and variance of the known-depth estimator); and the sample standard error itself,
checked against replications. Tolerances are 4 standard errors of the quantity compared.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.optimize import least_squares

from _montecarlo_helpers import call_trials
from usblkit import fisher, usbl
from usblkit.formation import optimal_azimuths, ring
from usblkit.montecarlo import (
    SeaSetup,
    TrialGeometry,
    TrialResult,
    bound_covariance,
    ring_geometry,
    run_trials,
)
from usblkit.usbl import UsblArray

SIGMA = 0.01  # rad, SPEC default
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
SIG_C = SIGMA / K  # phase noise in direction-cosine units


@pytest.fixture
def trials(paper_array: UsblArray):
    """run_trials on the paper's array, phase_noise = SIGMA unless given."""

    def run(*args, **kw) -> TrialResult:
        return call_trials(paper_array, *args, **kw)

    return run


def stream(seed: int, n_blocks: int, j: int) -> np.random.Generator:
    """The documented random stream of block j."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed).spawn(n_blocks)[j]))


def sample_stats(err: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and ddof=1 covariance of errors (n, 2)."""
    return err.mean(axis=0), np.cov(err.T, ddof=1)


# ------------------------------------------------------------------------------------------
# The engine against per-sample oracles on the documented random streams


def test_known_depth_matches_usbl_inverse_on_the_documented_stream(paper_array: UsblArray, trials):
    p, z, m, n, seed = np.array([0.0, 700.0, 2500.0]), 800.0, 3, 400, 11
    res = trials(p, z, n_auv=m, n_samples=n, seed=seed, estimator="known-depth")
    xyz = ring(azimuths=optimal_azimuths(m), horizontal_distance=p[:, None], depth=z)
    # one block holds all three points (3 * 400 <= 16384): draws (2, m, P, n)
    w = stream(seed, 1, 0).standard_normal((2, m, 3, n))
    dphi = usbl.phase_differences(np.zeros((3, 2)), xyz, array=paper_array)  # (P, m, 2)
    noisy = dphi[None] + SIGMA * np.moveaxis(w, (0, 1, 2, 3), (3, 2, 1, 0))  # (n, P, m, 2)
    est = usbl.position_from_phases_and_depth(noisy, xyz[None, ..., 2], array=paper_array)
    err = est - xyz[None, ..., :2]
    for i in range(3):
        for k in range(m):
            mean, cov = sample_stats(err[:, i, k])
            assert_allclose(res.bias[i, k], mean, rtol=1e-9, atol=1e-9)
            assert_allclose(res.covariance[i, k], cov, rtol=1e-9, atol=1e-9)
            d2 = ((err[:, i, k] - mean) ** 2).sum(-1)
            assert_allclose(res.fourth_central_moment[i, k], np.mean(d2**2), rtol=1e-9)
    assert_array_equal(res.n_valid, n)


def test_range_matches_usbl_inverse_with_timing_noise(paper_array: UsblArray, trials):
    p, z, n, seed, sigma_t = np.array([300.0, 1900.0]), 600.0, 500, 3, 2e-4
    res = trials(p, z, n_auv=2, n_samples=n, seed=seed, estimator="range", timing_noise=sigma_t)
    xyz = ring(azimuths=optimal_azimuths(2), horizontal_distance=p[:, None], depth=z)
    rng = stream(seed, 1, 0)
    w = rng.standard_normal((2, 2, 2, n))
    wS = rng.standard_normal((2, 2, n))  # drawn after the phases (AUV, point, sample)
    dphi = usbl.phase_differences(np.zeros((2, 2)), xyz, array=paper_array)
    noisy = dphi[None] + SIGMA * np.moveaxis(w, (0, 1, 2, 3), (3, 2, 1, 0))
    S = usbl.slant_range(np.zeros((2, 2)), xyz)[None] + 1500.0 * sigma_t / 2 * wS.T
    est = usbl.position_from_phases_and_range(noisy, S, array=paper_array)[..., :2]
    err = est - xyz[None, ..., :2]
    for i in range(2):
        for k in range(2):
            mean, cov = sample_stats(err[:, i, k])
            assert_allclose(res.bias[i, k], mean, rtol=1e-9, atol=1e-9)
            assert_allclose(res.covariance[i, k], cov, rtol=1e-9, atol=1e-9)


def test_shared_offset_matches_scipy_least_squares_per_sample(paper_array: UsblArray, trials):
    p, z, m, n, seed = 1200.0, 800.0, 3, 40, 5
    res = trials(p, z, n_auv=m, n_samples=n, seed=seed, estimator="shared-offset", tol=1e-12)
    xyz = ring(azimuths=optimal_azimuths(m), horizontal_distance=p, depth=z)
    w = stream(seed, 1, 0).standard_normal((2, m, 1, n))[:, :, 0, :]  # (2, m, n)
    dphi = usbl.phase_differences(np.zeros(2), xyz, array=paper_array)  # (m, 2)
    err = np.empty((n, 2))
    for i in range(n):
        Z = dphi + SIGMA * w[:, :, i].T

        def resid(delta, Z=Z):
            moved = xyz + np.array([delta[0], delta[1], 0.0])
            return (usbl.phase_differences(np.zeros(2), moved, array=paper_array) - Z).ravel()

        def jac(delta):  # moving the formation by delta = moving the USV by -delta
            moved = xyz + np.array([delta[0], delta[1], 0.0])
            return -fisher.measurement_jacobian(np.zeros(2), moved, array=paper_array).reshape(
                -1, 2
            )

        fit = least_squares(resid, np.zeros(2), jac=jac, method="lm", xtol=1e-15, ftol=1e-15)
        err[i] = fit.x
    mean, cov = sample_stats(err)
    assert_allclose(res.bias[0, 0], mean, atol=1e-8)
    assert_allclose(res.covariance[0, 0], cov, rtol=1e-7)  # least_squares stops at ~1e-8


def test_shared_offset_default_tolerance_is_converged_enough(trials):
    p = np.linspace(0.0, 3000.0, 7)
    a = trials(p, 800.0, n_auv=3, n_samples=2000, seed=1, estimator="shared-offset")
    b = trials(p, 800.0, n_auv=3, n_samples=2000, seed=1, estimator="shared-offset", tol=1e-12)
    assert_allclose(a.point_error_sq, b.point_error_sq, rtol=1e-5)
    assert_allclose(a.bias, b.bias, atol=1e-5 * np.sqrt(b.bound.min()))


def test_shared_offset_with_one_auv_is_the_known_depth_estimator(trials):
    p = np.array([0.0, 900.0, 2400.0])
    a = trials(p, 800.0, n_samples=3000, seed=2, estimator="known-depth")
    b = trials(p, 800.0, n_samples=3000, seed=2, estimator="shared-offset", tol=1e-10)
    assert_allclose(b.covariance, a.covariance, rtol=1e-7)
    assert_allclose(b.bound_covariance, a.bound_covariance, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Bounds


def test_bounds_against_fisher_and_closed_forms(paper_array: UsblArray):
    xyz = ring_geometry([0.0, 500.0, 2000.0], 800.0, n_auv=3)
    kw = dict(array=paper_array, phase_noise=SIGMA)
    kd = bound_covariance(xyz, estimator="known-depth", **kw)
    # per-AUV trace (sigma S / K)² (1 + 1/sin⁴ gamma), SPEC §3 eigenvalues
    S = np.sqrt((xyz**2).sum(-1))
    s4 = (xyz[..., 2] / S) ** 4
    assert_allclose(np.trace(kd, axis1=-2, axis2=-1), (SIGMA * S / K) ** 2 * (1 + 1 / s4))
    so = bound_covariance(xyz, estimator="shared-offset", **kw)[:, 0]
    J_m = np.linalg.inv(kd).sum(axis=1)
    assert_allclose(so, np.linalg.inv(J_m), rtol=1e-10, atol=1e-12 * so.max())
    # range, sigma_t = 0: 2 (sigma S / K)², isotropic
    rg = bound_covariance(xyz, estimator="range", **kw)
    assert_allclose(np.trace(rg, axis1=-2, axis2=-1), 2 * (SIGMA * S / K) ** 2, rtol=1e-12)


def test_range_bound_is_the_horizontal_block_of_the_unknown_depth_crlb(
    paper_array: UsblArray,
):
    sigma_t = 1e-4
    xyz = ring_geometry([0.0, 400.0, 3000.0], 700.0, n_auv=2)
    rg = bound_covariance(
        xyz, estimator="range", array=paper_array, phase_noise=SIGMA, timing_noise=sigma_t
    )
    J3 = fisher.per_auv_fisher_information(
        np.zeros(2),
        xyz,
        array=paper_array,
        phase_noise=SIGMA,
        timing_noise=sigma_t,
        depth="unknown",
    )
    assert_allclose(rg, np.linalg.inv(J3)[..., :2, :2], rtol=1e-9, atol=1e-12 * rg.max())


# ------------------------------------------------------------------------------------------
# Efficiency: ratio = 1 within 4 standard errors


@pytest.mark.parametrize(
    ("estimator", "m"),
    [
        ("known-depth", 1),
        ("known-depth", 3),
        ("range", 1),
        ("range", 4),
        ("shared-offset", 2),
        ("shared-offset", 3),
        ("shared-offset", 4),
    ],
)
def test_ratio_is_one_within_four_standard_errors(trials, estimator, m):
    # p/z <= 1.25 for known-depth: its second-order excess (see below) stays < 0.1 SE
    p = np.array([0.0, 250.0, 800.0, 1000.0])
    z = np.array([800.0, 200.0, 800.0, 800.0]) if estimator == "known-depth" else 800.0
    res = trials(p, z, n_auv=m, n_samples=20_000, seed=7, estimator=estimator)
    assert np.all(res.n_failed == 0)
    assert np.all(np.abs(res.ratio - 1.0) < 4 * res.ratio_std_error)
    # the SE is of the order of SPEC's sqrt(2/n) rule (between sqrt(1/(nE)) and sqrt(2/n))
    E = res.bias.shape[1]
    assert np.all(res.ratio_std_error < 1.2 * math.sqrt(2 / 20_000))
    assert np.all(res.ratio_std_error > 0.8 * math.sqrt(1 / (20_000 * E)))


def test_shared_offset_meets_its_bound_for_a_poor_formation(paper_array: UsblArray, trials):
    # all AUVs on one bearing: the radial information is weak, J_m^-1 is much larger
    az = np.zeros(3)
    res = trials(1500.0, 800.0, azimuths=az, n_samples=20_000, seed=9, estimator="shared-offset")
    best = bound_covariance(
        ring_geometry(1500.0, 800.0, n_auv=3),
        estimator="shared-offset",
        array=paper_array,
        phase_noise=SIGMA,
    )
    assert res.bound[0] > 2 * np.trace(best[0, 0])
    assert abs(res.ratio[0] - 1.0) < 4 * res.ratio_std_error[0]


def test_range_beats_the_papers_bound_for_p_positive(paper_array: UsblArray, trials):
    p = np.array([0.0, 500.0, 1500.0, 3000.0])
    rg = trials(p, 800.0, n_auv=2, n_samples=20_000, seed=4, estimator="range")
    paper = bound_covariance(
        ring_geometry(p, 800.0, n_auv=2),
        estimator="known-depth",
        array=paper_array,
        phase_noise=SIGMA,
    )
    paper_trace = np.trace(paper, axis1=-2, axis2=-1).mean(axis=-1)
    assert_allclose(rg.bound[0], paper_trace[0], rtol=1e-12)  # equal directly below
    se = rg.ratio_std_error * rg.bound
    assert np.all(rg.point_error_sq[1:] < paper_trace[1:] - 4 * se[1:])
    assert np.all(np.abs(rg.ratio - 1.0) < 4 * rg.ratio_std_error)


def test_range_estimator_ignores_the_depth_so_misses_the_known_depth_plus_range_bound(
    paper_array: UsblArray, trials
):
    # SPEC §7 calls Eqs 10-11 "efficient for the phases + range bound 2(sigma S/K)²": true for
    # the model whose depth is unknown (above). With the depth known as well (SPEC §3
    # extension, J_k + cos²gamma u u^T/sigma_S²) the bound is lower, down to (sigma S/K)²
    # (tangential only) as sigma_S -> 0, and x = S_hat a does not reach it for p > 0.
    sigma_t = 1e-4
    p = np.array([500.0, 1500.0, 3000.0])
    rg = trials(p, 800.0, n_samples=20_000, seed=6, estimator="range", timing_noise=sigma_t)
    J = fisher.per_auv_fisher_information(
        np.zeros(2),
        ring_geometry(p, 800.0),
        array=paper_array,
        phase_noise=SIGMA,
        timing_noise=sigma_t,
    )
    known_both = np.trace(np.linalg.inv(J), axis1=-2, axis2=-1)[:, 0]
    se = rg.ratio_std_error * rg.bound
    assert np.all(rg.point_error_sq > known_both + 4 * se)
    S2 = p**2 + 800.0**2
    assert_allclose(known_both, S2 * SIG_C**2, rtol=0.02)  # ~ the tangential term alone


def test_range_variance_with_timing_noise_matches_the_exact_formula(trials):
    # x = S_hat a with independent S_hat ~ N(S, sS²), a ~ N(u/S, sc²):
    # var x = S² sc² + (u/S)² sS² + sS² sc² (exact), likewise y
    sigma_t = 2e-3  # sS = 1.5 m, large so the range term shows
    p, z = np.array([0.0, 1000.0, 3000.0]), 500.0
    res = trials(p, z, n_samples=20_000, seed=8, estimator="range", timing_noise=sigma_t)
    sS = 1500.0 * sigma_t / 2
    S2 = p**2 + z**2
    exact = 2 * S2 * SIG_C**2 + p**2 / S2 * sS**2 + 2 * sS**2 * SIG_C**2
    se = res.ratio_std_error * res.bound
    assert np.all(np.abs(res.point_error_sq - exact) < 4 * se)
    assert_allclose(res.bound, 2 * S2 * SIG_C**2 + p**2 / S2 * sS**2, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Finite-noise behaviour of the known-depth ML: second-order bias and variance


def _known_depth_second_order(p: float, z: float) -> tuple[float, float]:
    """Radial bias [m] and relative variance excess of (x, y) = z (a, b)/sqrt(1 - a² - b²).

    With c = cos(gamma) = p/S, f(c) = z c/sqrt(1 - c²) and the measured |(a, b)| =
    c + e_r + e_t²/(2c) + ... (e_r, e_t ~ N(0, sc²) radial and tangential), to O(sc²):
    bias = f' sc²/(2c) + f'' sc²/2, and var/var_1 - 1 = sc² [(3 + 16.5c²)/D² + 3/D + 1/(2c²)]
    with D = 1 - c² (f' = z/D^1.5, f'' = 3zc/D^2.5, f''' = 3z(1 + 4c²)/D^3.5).
    """
    S = math.hypot(p, z)
    c = p / S
    D = 1 - c * c
    f1, f2 = z / D**1.5, 3 * z * c / D**2.5
    bias = f1 * SIG_C**2 / (2 * c) + f2 * SIG_C**2 / 2
    excess = SIG_C**2 * ((3 + 16.5 * c * c) / D**2 + 3 / D + 1 / (2 * c * c))
    return bias, excess


def test_known_depth_bias_at_grazing_angle_matches_second_order(trials):
    p, z = 2000.0, 800.0
    res = trials(p, z, n_samples=20_000, seed=12, estimator="known-depth")
    bias, _ = _known_depth_second_order(p, z)  # 5.9 m, radial (+x for azimuth 0)
    se_x = math.sqrt(res.covariance[0, 0, 0, 0] / 20_000)
    se_y = math.sqrt(res.covariance[0, 0, 1, 1] / 20_000)
    assert abs(res.bias[0, 0, 0] - bias) < 4 * se_x + 0.05 * bias
    assert res.bias[0, 0, 0] > 4 * se_x  # a real bias at sigma = 0.01 rad
    assert abs(res.bias[0, 0, 1]) < 4 * se_y


def test_bias_vanishes_as_sigma_goes_to_zero(trials):
    p = np.array([0.0, 800.0, 2000.0])
    prev = None
    for sigma in (1e-2, 1e-3, 1e-4):
        for est in ("known-depth", "shared-offset"):
            res = trials(
                p, 800.0, n_auv=2, n_samples=5000, seed=1, estimator=est, phase_noise=sigma
            )
            if est == "known-depth":
                b = res.bias_norm
                # bias relative to the spread -> 0 (second order in sigma)
                exp_rel = _known_depth_second_order(2000.0, 800.0)[0] * (sigma / SIGMA) ** 2
                assert np.all(b <= 4 * np.sqrt(res.point_error_sq / 5000) + 2 * exp_rel)
                if prev is not None:
                    assert np.all(b < prev / 5)
                prev = b
            else:
                assert np.all(res.bias_norm < 4 * np.sqrt(res.point_error_sq / 5000))


# ------------------------------------------------------------------------------------------
# The standard error is calibrated


def test_ratio_standard_error_is_calibrated_by_replication(trials):
    # 400 identical points = 400 independent replications of an n = 500 run
    for est, p in (("known-depth", 1500.0), ("shared-offset", 1500.0), ("range", 0.0)):
        res = trials(np.full(400, p), 800.0, n_auv=2, n_samples=500, seed=3, estimator=est)
        spread = np.std(res.ratio, ddof=1)
        # relative SE of a std from 400 replications ~ 1/sqrt(800) = 3.5 %
        assert abs(spread / np.mean(res.ratio_std_error) - 1) < 4 * 0.036
        # the Gaussian closed form: Var(eps²) = 2 tr(C²)/n (C the bound covariance)
        C = res.bound_covariance
        var = 2 * np.einsum("...ij,...ji->...", C, C).sum(-1) / C.shape[1] ** 2 / 500
        assert_allclose(np.mean(res.ratio_std_error), np.sqrt(var[0]) / res.bound[0], rtol=0.05)


# ------------------------------------------------------------------------------------------
# Reproducibility


@pytest.mark.parametrize(("P", "n", "block"), [(50, 300, 1000), (7, 2500, 1000)])
@pytest.mark.parametrize("estimator", ["known-depth", "range", "shared-offset"])
def test_bitwise_identical_for_any_chunk_size_and_thread_count(trials, P, n, block, estimator):
    p = np.linspace(0.0, 3000.0, P)
    kw = dict(
        n_auv=3, n_samples=n, seed=42, estimator=estimator, block_size=block, timing_noise=1e-4
    )
    ref = trials(p, 800.0, chunk_size=1, **kw)
    calls = []
    for chunk, jobs in ((3000, 1), (3000, 2), (10**6, 2), (1, 3)):
        got = trials(
            p,
            800.0,
            chunk_size=chunk,
            n_jobs=jobs,
            progress=lambda d, t: calls.append((d, t)),
            **kw,
        )
        for f in dataclasses.fields(TrialResult):
            a, b = getattr(ref, f.name), getattr(got, f.name)
            if isinstance(a, np.ndarray):
                assert_array_equal(a, b, err_msg=f.name)
            else:
                assert a == b, f.name
    done = [d for d, _ in calls]
    assert all(t == P * n for _, t in calls)
    assert done[-1] == P * n


def test_seed_and_block_size_define_the_draws(trials):
    kw = dict(n_samples=1000, estimator="known-depth")
    a = trials([100.0, 900.0], 800.0, seed=1, **kw)
    b = trials([100.0, 900.0], 800.0, seed=2, **kw)
    c = trials([100.0, 900.0], 800.0, seed=1, block_size=500, **kw)
    assert not np.array_equal(a.covariance, b.covariance)
    assert not np.array_equal(a.covariance, c.covariance)


def test_progress_reports_every_chunk(trials):
    calls = []
    trials(
        np.zeros(10),
        800.0,
        n_samples=1000,
        block_size=1000,
        chunk_size=3000,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls == [(3000, 10000), (6000, 10000), (9000, 10000), (10000, 10000)]


# ------------------------------------------------------------------------------------------
# Results and failures


def test_result_records_and_frozen(trials):
    res = trials([0.0, 1000.0], 800.0, n_auv=2, n_samples=200, estimator="range")
    rec = res.to_records()
    assert len(rec) == 2
    keys = {
        "horizontal_distance_m",
        "point_error_sq_m2",
        "bound_m2",
        "ratio",
        "ratio_std_error",
        "bias_m",
    }
    assert keys <= set(rec[0])
    assert_allclose([r["horizontal_distance_m"] for r in rec], [0.0, 1000.0], atol=1e-9)
    assert rec[1]["ratio"] == res.ratio[1]
    json.dumps(rec, allow_nan=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.seed = 3  # type: ignore[misc]
    assert res.n_points == 2
    assert res.n_auv == 2
    assert_allclose(
        res.point_error_std_error, res.ratio_std_error * res.bound / (2 * res.point_error)
    )


def test_explicit_geometry_and_usv_position(trials):
    xyz = np.array([[[300.0, 0.0, 500.0], [0.0, -200.0, 700.0]]])
    a = trials(auv_xyz=xyz, n_samples=300, seed=5, estimator="shared-offset")
    shifted = xyz + np.array([1000.0, -50.0, 0.0])
    b = trials(
        auv_xyz=shifted, usv_xy=[1000.0, -50.0], n_samples=300, seed=5, estimator="shared-offset"
    )
    assert_allclose(b.covariance, a.covariance, rtol=1e-9)
    assert_allclose(a.horizontal_distance, [250.0])


def test_failures_are_counted_not_hidden(trials):
    # a near-horizontal direction with large noise: a² + b² >= 1 happens
    res = trials(3000.0, 100.0, n_samples=2000, seed=1, estimator="known-depth", phase_noise=0.05)
    assert 0 < res.n_failed[0] < 2000
    assert res.n_valid[0, 0] == 2000 - res.n_failed[0]
    assert np.isfinite(res.point_error_sq[0])
    # Gauss-Newton that is not allowed to converge reports it
    gn = trials(
        2000.0, 800.0, n_auv=3, n_samples=100, estimator="shared-offset", max_iter=1, tol=1e-15
    )
    assert gn.n_failed[0] == 100
    assert np.isnan(gn.ratio[0])
    assert gn.to_records()[0]["ratio"] is None
    json.dumps(gn.to_records(), allow_nan=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"estimator": "ml"},
            r"estimator must be one of 'known-depth', 'range', 'shared-offset', 'sea-ray-traced'",
        ),
        ({"n_samples": 1}, r"n_samples must be an integer in \[2, inf\); got 1"),
        ({"n_samples": 2.5}, r"n_samples must be an integer"),
        ({"phase_noise": 0.0}, r"noise.phase must be in \(0, inf\) rad; got 0"),
        ({"timing_noise": -1.0}, r"noise.timing must be in \[0, inf\) s; got -1"),
        ({"seed": -1}, r"seed must be an integer in \[0, inf\); got -1"),
        ({"chunk_size": 0}, r"chunk_size must be an integer in \[1, inf\)"),
        ({"n_jobs": 0}, r"n_jobs must be an integer in \[1, inf\)"),
        ({"block_size": 0}, r"block_size must be an integer in \[1, inf\)"),
        ({"max_iter": 0}, r"max_iter must be an integer in \[1, inf\)"),
        ({"tol": 0.0}, r"tol must be in \(0, inf\)"),
        ({"n_auv": 0}, r"n_auv must be an integer in \[1, inf\); got 0"),
        (
            {"azimuths": [0.0, 1.0], "n_auv": 3},
            r"n_auv must match the number of azimuths; got n_auv=3 with 2",
        ),
    ],
)
def test_bad_input_names_the_argument_and_range(paper_array: UsblArray, kwargs, match):
    with pytest.raises(ValueError, match=match):
        call_trials(paper_array, 500.0, 800.0, **kwargs)


def test_bad_geometry_and_array(trials):
    with pytest.raises(ValueError, match=r"depth must be in \(0, inf\) m; got 0"):
        trials(500.0, 0.0)
    with pytest.raises(ValueError, match=r"horizontal_distance must be in \[0, inf\) m; got -1"):
        trials(-1.0, 800.0)
    with pytest.raises(ValueError, match=r"auv_xyz depth \(z\) must be in \(0, inf\) m"):
        trials(auv_xyz=np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"pass horizontal_distance and depth"):
        trials()
    with pytest.raises(ValueError, match=r"spacing must be in \(0, 0.075\) m"):
        usbl.UsblArray(10e3, 0.08, 1500.0)  # checked before any run
    geo = TrialGeometry.ring(500.0, 800.0)
    array = usbl.UsblArray(10e3, 0.04, 1500.0)
    no_bias = (
        r"the Monte Carlo models no depth-sensor, GPS or sound-speed bias noise; got noise.gps"
    )
    with pytest.raises(ValueError, match=no_bias + " = 1"):
        run_trials(geo, array=array, noise=usbl.MeasurementNoise(phase=SIGMA, gps=1.0))
    with pytest.raises(ValueError, match=r"has no at-sea nuisances; got noise.heading"):
        run_trials(geo, array=array, noise=usbl.MeasurementNoise(phase=SIGMA, heading=0.01))
    with pytest.raises(ValueError, match=r"sea is for the 'sea-\*' models only"):
        run_trials(geo, array=array, noise=usbl.MeasurementNoise(phase=SIGMA), sea=SeaSetup())
    with pytest.raises(ValueError, match=r"auv_xyz excludes"):
        trials(500.0, 800.0, auv_xyz=np.ones((1, 3)))


# ------------------------------------------------------------------------------------------
# Slow tier: 10^6 samples


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["range", "shared-offset"])
def test_slow_efficiency_at_paper_depth(trials, estimator):
    p = np.array([0.0, 1000.0, 2000.0, 3000.0])
    for m in (1, 2, 3, 4):
        res = trials(p, 800.0, n_auv=m, n_samples=10**6, seed=100 + m, estimator=estimator)
        if estimator == "shared-offset" and m == 1:
            p_ok = p <= 1000.0  # m = 1 is the known-depth ML: see the second-order test
        else:
            p_ok = np.ones_like(p, dtype=bool)
        assert np.all(np.abs(res.ratio[p_ok] - 1.0) < 4 * res.ratio_std_error[p_ok])


@pytest.mark.slow
def test_slow_known_depth_variance_excess_matches_second_order(trials):
    p, z = 1600.0, 800.0
    res = trials(p, z, n_samples=10**6, seed=21, estimator="known-depth")
    _, excess = _known_depth_second_order(p, z)
    s4 = (z / math.hypot(p, z)) ** 4
    predicted = 1 + excess * (1 / s4) / (1 + 1 / s4)  # the radial share of the trace
    assert res.ratio[0] > 1 + 4 * res.ratio_std_error[0]  # not efficient at finite sigma
    assert abs(res.ratio[0] - predicted) < 4 * res.ratio_std_error[0]
