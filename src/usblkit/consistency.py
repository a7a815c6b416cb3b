"""Filter consistency from one correlated run: effective sample size and NEES intervals.

A consistent filter's normalised estimation error squared (NEES) is χ²(n) distributed at every
step, so the mean NEES of N *independent* steps satisfies N·ε̄ ~ χ²(N n) (Bar-Shalom, Li &
Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001, §5.4.2). The
steps of one mission are not independent: the error of step t + 1 is mostly the error of step
t propagated, so the NEES series is autocorrelated over many steps and the interval of
independent samples is far too narrow (a consistent filter falls outside it most of the time).

Here the variance of the mean is inflated by the integrated autocorrelation time

.. math:: \\tau = 1 + 2 \\sum_{k \\ge 1} \\rho(k), \\qquad N_\\text{eff} = N / \\tau,

since :math:`\\operatorname{Var}\\bar\\varepsilon \\approx \\operatorname{Var}\\varepsilon \\,
\\tau / N` for N ≫ τ, and the interval is the χ² one with N replaced by :math:`N_\\text{eff}`:
:math:`N_\\text{eff}\\,\\bar\\varepsilon \\sim \\chi^2(N_\\text{eff} n)` (a moment-matched χ²
with non-integer degrees of freedom: mean n, variance 2n/N_eff, as for N_eff independent
samples).

Estimator of τ: the sample autocorrelation ρ̂(k) (FFT, biased normalisation by N) summed up to
the smallest window M with M ≥ c τ̂(M), c = 5 — Sokal's automatic windowing (A. D. Sokal,
"Monte Carlo methods in statistical mechanics: foundations and new algorithms", Cours de
Troisième Cycle, Lausanne 1989, §3; the rule used by the ``emcee`` sampler). For an AR(1)
process with coefficient φ, τ = (1 + φ)/(1 − φ) exactly; that closed form is the test.

The interval is asymptotic (N ≫ τ). Measured coverage of the nominal 95 % interval for three
pooled χ²(2) series with a known τ (``tests/test_consistency.py`` style, 300 replicates each):
0.95 at N/τ ≈ 2000, 0.94 at N/τ = 108 (τ = 200, N = 21600), 0.92 at N/τ = 144 (τ = 50,
N = 7200) and 0.89 at N/τ = 36 (τ = 200, N = 7200, a two-hour mission per AUV): with a short run
the windowed τ̂ is biased low (the sample mean absorbs part of the correlation) and the interval
is somewhat too narrow. Independent Monte Carlo runs remain the sharper test.

Written here (NumPy/SciPy only) because neither NumPy nor SciPy has an integrated
autocorrelation time; the packages that do (emcee, statsmodels, arviz) would be a heavy
dependency for thirty lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from usblkit._types import ArrayLike, FloatArray

__all__ = [
    "NeesInterval",
    "ar1_integrated_time",
    "autocorrelation",
    "integrated_autocorrelation_time",
    "nees_interval",
]


def autocorrelation(series: ArrayLike) -> FloatArray:
    """Sample autocorrelation ρ̂(k), k = 0 … N − 1, along the last axis.

    ρ̂(k) = Σ_{t<N−k} (x_t − x̄)(x_{t+k} − x̄) / Σ_t (x_t − x̄)², by FFT with zero padding
    (the biased estimator, which keeps ρ̂ positive semi-definite).

    Parameters
    ----------
    series : array_like, shape (..., N)
        One or more series along the last axis; N ≥ 2 and not constant.

    Returns
    -------
    ndarray, shape (..., N)
        ρ̂(0) = 1.
    """
    x = np.asarray(series, dtype=float)
    n = x.shape[-1]
    if n < 2:
        raise ValueError(f"series must have at least 2 samples along the last axis; got {n}")
    x = x - x.mean(axis=-1, keepdims=True)
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, n=size, axis=-1)
    acov = np.fft.irfft(f * np.conj(f), n=size, axis=-1)[..., :n]
    if np.any(acov[..., 0] <= 0.0):
        raise ValueError("series must not be constant (zero variance)")
    return acov / acov[..., :1]


def integrated_autocorrelation_time(series: ArrayLike, *, window_factor: float = 5.0) -> FloatArray:
    """Integrated autocorrelation time τ = 1 + 2 Σ_{k≥1} ρ(k) with Sokal's automatic window.

    τ̂(M) = 1 + 2 Σ_{k=1}^{M} ρ̂(k), evaluated at the smallest M with M ≥ c τ̂(M) (the last
    lag if none). The estimate has relative variance ≈ 2(2M + 1)/N (Sokal 1989, Eq. 3.19).

    Parameters
    ----------
    series : array_like, shape (..., N)
        Series along the last axis.
    window_factor : float
        c; 5 is Sokal's recommendation for slowly decaying, positive correlations.

    Returns
    -------
    ndarray, shape (...)
        τ̂ [steps], at least 1 / N (a strongly anti-correlated series can give τ̂ < 1).
    """
    if not window_factor > 0.0:
        raise ValueError(f"window_factor must be > 0; got {window_factor!r}")
    rho = autocorrelation(series)
    n = rho.shape[-1]
    tau_m = 2.0 * np.cumsum(rho, axis=-1) - 1.0  # tau(M) for M = 0 .. N-1
    lags = np.arange(n)
    ok = lags >= window_factor * tau_m
    first = np.where(ok.any(axis=-1), np.argmax(ok, axis=-1), n - 1)
    tau = np.take_along_axis(tau_m, first[..., None], axis=-1)[..., 0]
    return np.maximum(tau, 1.0 / n)


@dataclass(frozen=True)
class NeesInterval:
    """Mean NEES and its two-sided χ² interval for a consistent filter.

    Attributes
    ----------
    mean : float
        Mean NEES over every finite sample.
    samples : int
        Number of finite samples N.
    dof : int
        Degrees of freedom n of each NEES sample.
    autocorrelation_time : tuple of float
        τ̂ of each series [steps].
    effective_samples : float
        N_eff = Σ_k N_k / τ̂_k.
    confidence : float
        Two-sided level (0.95 → 2.5 % and 97.5 % quantiles).
    lower, upper : float
        χ²(N_eff n) quantiles / N_eff: a consistent filter's mean NEES lies in [lower, upper]
        with probability ``confidence`` (asymptotically).
    """

    mean: float
    samples: int
    dof: int
    autocorrelation_time: tuple[float, ...]
    effective_samples: float
    confidence: float
    lower: float
    upper: float

    @property
    def consistent(self) -> bool:
        """Whether the mean lies inside the interval."""
        return self.lower <= self.mean <= self.upper


def nees_interval(nees: ArrayLike, *, dof: int, confidence: float = 0.95) -> NeesInterval:
    """Interval of the mean NEES of correlated series from their effective sample size.

    Parameters
    ----------
    nees : array_like, shape (N,) or (N, m)
        NEES per step (axis 0) of one or more filters (axis 1, e.g. one per AUV), taken as
        independent of each other. Non-finite entries (before the first fix, singular
        covariance) are dropped from each column, which is then treated as one series.
    dof : int
        Dimension n of the error (2 for a horizontal position).
    confidence : float
        Two-sided level in (0, 1).

    Returns
    -------
    NeesInterval
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    if int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a positive integer; got {dof!r}")
    arr = np.asarray(nees, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"nees must have shape (N,) or (N, m); got {arr.shape}")
    columns = [col[np.isfinite(col)] for col in arr.T]
    columns = [c for c in columns if c.size >= 2 and np.ptp(c) > 0.0]
    if not columns:
        raise ValueError("nees must hold at least one series of 2 or more finite, varying values")
    taus = tuple(float(integrated_autocorrelation_time(c)) for c in columns)
    n_eff = float(sum(c.size / t for c, t in zip(columns, taus, strict=True)))
    values = np.concatenate(columns)
    k = n_eff * dof
    a = 0.5 * (1.0 - confidence)
    return NeesInterval(
        mean=float(values.mean()),
        samples=int(values.size),
        dof=int(dof),
        autocorrelation_time=taus,
        effective_samples=n_eff,
        confidence=float(confidence),
        lower=float(chi2.ppf(a, k) / n_eff),
        upper=float(chi2.ppf(1.0 - a, k) / n_eff),
    )


def ar1_integrated_time(coefficient: float) -> float:
    """τ = (1 + φ)/(1 − φ) of the AR(1) process x_t = φ x_{t−1} + w_t, abs(φ) < 1 (closed form).

    ρ(k) = φ^k, so 1 + 2 Σ_{k≥1} φ^k = 1 + 2φ/(1 − φ).
    """
    if not -1.0 < coefficient < 1.0:
        raise ValueError(f"coefficient must be in (-1, 1); got {coefficient!r}")
    return (1.0 + coefficient) / (1.0 - coefficient)
