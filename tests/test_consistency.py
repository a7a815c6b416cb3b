"""Effective sample size of correlated NEES series (usblkit.consistency).

References are closed forms: ρ(k) = φ^k and τ = (1 + φ)/(1 − φ) for an AR(1) process; the
square of a unit-variance AR(1) process has ρ(k) = φ^{2k} (Isserlis), so the sum of two
independent squares is a χ²(2) series with τ = (1 + φ²)/(1 − φ²).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import lfilter
from scipy.stats import chi2

from usblkit.consistency import (
    ar1_integrated_time,
    autocorrelation,
    integrated_autocorrelation_time,
    nees_interval,
)


def _ar1(rng: np.random.Generator, phi: float, shape: tuple[int, int]) -> np.ndarray:
    """Stationary unit-variance AR(1) series along the last axis."""
    w = rng.standard_normal(shape) * np.sqrt(1.0 - phi * phi)
    x0 = rng.standard_normal(shape[:-1])
    # x_t = phi x_{t-1} + w_t started from the stationary law: zi = phi * x0
    return lfilter([1.0], [1.0, -phi], w, axis=-1, zi=(phi * x0)[..., None])[0]


def test_autocorrelation_matches_direct_sum() -> None:
    x = np.random.default_rng(1).standard_normal(50)
    rho = autocorrelation(x)
    xc = x - x.mean()
    direct = np.array([np.sum(xc[: 50 - k] * xc[k:]) for k in range(50)]) / np.sum(xc * xc)
    assert_allclose(rho, direct, atol=1e-12)


def test_white_noise_has_tau_one() -> None:
    x = np.random.default_rng(2).standard_normal((8, 20_000))
    tau = integrated_autocorrelation_time(x)
    # relative SE of tau-hat ~ sqrt(2 (2M + 1) / N) with M ~ 5
    se = np.sqrt(2 * 11 / 20_000) / np.sqrt(8)
    assert abs(float(tau.mean()) - 1.0) < 4 * se


@pytest.mark.parametrize("phi", [0.5, 0.9])
def test_ar1_tau_matches_closed_form(phi: float) -> None:
    rng = np.random.default_rng(3)
    r, n = 16, 50_000
    tau = integrated_autocorrelation_time(_ar1(rng, phi, (r, n)))
    exact = ar1_integrated_time(phi)
    m = 5 * exact  # Sokal's window
    se = exact * np.sqrt(2 * (2 * m + 1) / n) / np.sqrt(r)
    assert abs(float(tau.mean()) - exact) < 4 * se


def test_effective_interval_covers_a_consistent_filter() -> None:
    # a chi2(2) "NEES" series with tau = (1 + phi^2) / (1 - phi^2) = 10.5 for phi^2 = 0.826
    phi = np.sqrt(0.826)
    rng = np.random.default_rng(4)
    n_rep, n = 800, 20_000
    inside = inside_independent = 0
    for chunk in range(0, n_rep, 100):
        x, y = _ar1(rng, phi, (2, 100, n))
        nees = x * x + y * y
        for series in nees:
            iv = nees_interval(series, dof=2)
            inside += iv.consistent
            lo, hi = chi2.ppf([0.025, 0.975], 2 * n) / n
            inside_independent += lo <= iv.mean <= hi
        del chunk
    coverage = inside / n_rep
    se = np.sqrt(0.95 * 0.05 / n_rep)
    assert abs(coverage - 0.95) < 4 * se, coverage
    # the independent-samples interval is ~sqrt(tau) = 3.2 times too narrow
    assert inside_independent / n_rep < 0.6


def test_nees_interval_of_independent_chi2_is_the_classic_one() -> None:
    nees = np.random.default_rng(5).chisquare(2, size=(40_000, 2))
    iv = nees_interval(nees, dof=2)
    assert iv.samples == 80_000
    assert_allclose(iv.effective_samples, 80_000, rtol=0.1)
    lo, hi = chi2.ppf([0.025, 0.975], 2 * iv.effective_samples) / iv.effective_samples
    assert_allclose([iv.lower, iv.upper], [lo, hi], rtol=1e-12)


def test_nees_interval_drops_non_finite_and_checks_input() -> None:
    nees = np.random.default_rng(6).chisquare(2, size=(1000, 2))
    nees[:10, 0] = np.nan
    assert nees_interval(nees, dof=2).samples == 1990
    with pytest.raises(ValueError, match="confidence"):
        nees_interval(nees, dof=2, confidence=1.5)
    with pytest.raises(ValueError, match="dof"):
        nees_interval(nees, dof=0)
    with pytest.raises(ValueError, match="at least one series"):
        nees_interval(np.full((5, 2), np.nan), dof=2)
    with pytest.raises(ValueError, match="coefficient"):
        ar1_integrated_time(1.0)
