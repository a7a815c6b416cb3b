"""Link budget (Eqs 1-9): hand-evaluated references, root-finder oracle, properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from usblkit import acoustics as ac
from usblkit.acoustics import _w_of_exp

PAPER = {
    "source_level": 500.0,
    "target_strength": 3.0,
    "n_transducers": 5,
    "detection_threshold": 10.0,
    "frequency": 10e3,
    "wind_speed": 0.2,
    "shipping": 0.5,
}


# ---- Eq. (3): Thorp, evaluated by hand from the printed formula (f in kHz) -----------------
@pytest.mark.parametrize(
    ("f_hz", "expected"),
    [
        (1e3, 0.003 + 2.75e-4 * 1 + 44 * 1 / (4100 + 1) + 0.11 * 1 / (1 + 1)),  # 0.0690041
        (10e3, 0.003 + 2.75e-4 * 100 + 44 * 100 / 4200 + 0.11 * 100 / 101),  # 1.187030
        (100e3, 0.003 + 2.75 + 44e4 / 14100 + 0.11e4 / 10001),
    ],
)
def test_thorp_hand_values(f_hz: float, expected: float) -> None:
    assert_allclose(ac.thorp_absorption(f_hz), expected, rtol=1e-14)


def test_thorp_spec_value() -> None:
    assert_allclose(ac.thorp_absorption(10e3), 1.187030, atol=5e-7)
    assert_allclose(ac.thorp_absorption(1e3), 0.0690041, atol=5e-8)


# ---- Eqs. (4)-(8): Stojanovic noise at the paper settings ------------------------------------
def test_noise_components_hand_values() -> None:
    c = ac.noise_components(10e3, wind_speed=0.2, shipping=0.5)
    assert_allclose(c["turbulence"], 17 - 30 * 1.0, rtol=1e-14)
    assert_allclose(c["shipping"], 40 + 0 + 26 * 1.0 - 60 * math.log10(10.03), rtol=1e-14)
    assert_allclose(
        c["waves"], 50 + 7.5 * math.sqrt(0.2) + 20 * 1.0 - 40 * math.log10(10.4), rtol=1e-14
    )
    assert_allclose(c["thermal"], -15 + 20 * 1.0, rtol=1e-14)
    # numbers written out: -13, 5.92194, 32.67277, 5
    assert_allclose(
        [c["turbulence"], c["shipping"], c["waves"], c["thermal"]],
        [-13.0, 5.921944, 32.672768, 5.0],
        atol=1e-6,
    )


def test_noise_level_paper_value() -> None:
    nl = ac.noise_spectrum_level(10e3, wind_speed=0.2, shipping=0.5)
    # Eq. (8) from the linear PSDs of Eqs. (4)-(7), summed by hand
    lin = (
        10 ** (1.7 - 3 * 1.0)
        + 10 ** (2 * 0.5 + 3 + 2.6 * 1.0 - 6 * math.log10(10.03))
        + 10 ** (5 + 0.75 * math.sqrt(0.2) + 2 * 1.0 - 4 * math.log10(10.4))
        + 10 ** (2 * 1.0 - 1.5)
    )
    assert_allclose(nl, 10 * math.log10(lin), rtol=1e-13)
    assert_allclose(nl, 32.689453, atol=5e-7)


def test_noise_shipping_and_wind_monotone() -> None:
    f = np.geomspace(100, 1e5, 50)
    lo = ac.noise_spectrum_level(f, wind_speed=0.0, shipping=0.0)
    hi = ac.noise_spectrum_level(f, wind_speed=10.0, shipping=1.0)
    assert np.all(hi > lo)


# ---- Eq. (2) corrected, Eq. (1) ---------------------------------------------------------------
def test_transmission_loss_hand_value() -> None:
    # 20 log10(1000) + alpha(10 kHz) * 1 km
    assert_allclose(ac.transmission_loss(1000.0, frequency=10e3), 60.0 + 1.1870299387, rtol=1e-10)
    assert_allclose(
        ac.transmission_loss(1000.0, frequency=10e3, spreading=1.5), 45.0 + 1.1870299387
    )


def test_echo_margin_hand_value() -> None:
    tl = 20 * math.log10(2000.0) + 1.1870299387081567 * 2.0
    expected = 500 + 3 + 10 * math.log10(5) - 32.68945272596227 - 10 - 2 * tl
    assert_allclose(ac.echo_margin(2000.0, link=ac.LinkBudget(**PAPER)), expected, rtol=1e-12)
    # a bandwidth of B Hz raises the in-band noise by 10 log10 B
    assert_allclose(
        ac.echo_margin(2000.0, link=ac.LinkBudget(**PAPER, bandwidth=1000.0)),
        expected - 30.0,
        rtol=1e-12,
    )


def test_directivity_index() -> None:
    assert_allclose(ac.directivity_index(5), 6.98970004336, rtol=1e-11)


# ---- Eq. (9) corrected: closed form vs a bracketing root finder -------------------------------
def _brentq_range(**kw: float) -> float:
    def em(l: float) -> float:
        return float(ac.echo_margin(l, link=ac.LinkBudget(**kw)))

    lo, hi = 1e-9, 1.0
    while em(hi) > 0:
        hi *= 2.0
    return brentq(em, lo, hi, xtol=1e-12, rtol=1e-14, maxiter=500)


def test_detection_range_paper_values() -> None:
    rc = ac.detection_range(link=ac.LinkBudget(**PAPER))
    assert_allclose(rc, _brentq_range(**PAPER), rtol=1e-12)
    assert_allclose(rc, 111777.339, rtol=1e-8)
    realistic = {**PAPER, "source_level": 190.0}
    assert_allclose(ac.detection_range(link=ac.LinkBudget(**realistic)), 4578.77325, rtol=1e-8)


@settings(max_examples=60, deadline=None)
@given(
    sl=st.floats(120.0, 300.0),
    f_khz=st.floats(0.5, 80.0),
    k=st.sampled_from([1.0, 1.5, 2.0, 3.0]),
    b=st.floats(1.0, 1e4),
)
def test_detection_range_matches_root_finder(sl: float, f_khz: float, k: float, b: float) -> None:
    kw = {**PAPER, "source_level": sl, "frequency": f_khz * 1e3, "bandwidth": b}
    rc = float(ac.detection_range(link=ac.LinkBudget(**kw, spreading=k)))
    ref = _brentq_range(**kw, spreading=k)
    assert_allclose(rc, ref, rtol=1e-9)
    assert abs(float(ac.echo_margin(rc, link=ac.LinkBudget(**kw, spreading=k)))) < 1e-7


@settings(max_examples=50, deadline=None)
@given(
    l1=st.floats(1e-3, 1e6),
    factor=st.floats(1.0001, 100.0),
    f_khz=st.floats(0.1, 200.0),
    k=st.floats(0.5, 3.0),
)
def test_transmission_loss_increases_with_range(
    l1: float, factor: float, f_khz: float, k: float
) -> None:
    t1 = ac.transmission_loss(l1, frequency=f_khz * 1e3, spreading=k)
    t2 = ac.transmission_loss(l1 * factor, frequency=f_khz * 1e3, spreading=k)
    assert t2 > t1


def test_detection_range_vectorized() -> None:
    f = np.linspace(1e3, 50e3, 7)
    sl = np.array([[180.0], [200.0], [500.0]])
    rc = ac.detection_range(link=ac.LinkBudget(**{**PAPER, "frequency": f, "source_level": sl}))
    assert rc.shape == (3, 7)
    for i in range(3):
        for j in range(7):
            ref = _brentq_range(**{**PAPER, "frequency": f[j], "source_level": sl[i, 0]})
            assert_allclose(rc[i, j], ref, rtol=1e-9)
    # more source level: longer range (no monotony in f: the noise falls as absorption grows)
    assert np.all(np.diff(rc, axis=0) > 0)


def test_lambert_w_of_exp_large_argument() -> None:
    x = np.array([1.0, 100.0, 599.0, 601.0, 800.0, 1e4, 1e8])
    w = _w_of_exp(x)
    assert_allclose(w + np.log(w), x, rtol=1e-14)


# ---- phase noise from SNR: against a simulation of the two-element phase estimate ------------
def test_phase_noise_from_snr_hand_value() -> None:
    assert_allclose(ac.phase_noise_from_snr(20.0, n_samples=100), math.sqrt(2 / (100 * 100)))


def test_phase_noise_from_snr_matches_simulated_ml_phase() -> None:
    # Real samples x[n] = A cos(w n + phi) + noise, per-sample SNR = A^2 / (2 s^2); each element's
    # phase by correlation with the known tone (the ML estimate for w = 2 pi k / N), then the
    # difference of two elements with independent noise (Kay, Fundamentals I, Example 3.14).
    rng = np.random.default_rng(20261213)
    n_trials, n_samples, snr_db = 40_000, 64, 10.0
    amplitude, omega = 1.0, 2 * math.pi * 5 / 64
    s = amplitude / math.sqrt(2 * 10 ** (snr_db / 10))
    t = np.arange(n_samples)
    ref = np.exp(-1j * omega * t)

    def phase(true_phase: float) -> np.ndarray:
        x = amplitude * np.cos(omega * t + true_phase)
        x = x + s * rng.standard_normal((n_trials, n_samples))
        return np.angle(x @ ref)

    dphi = phase(0.7) - phase(0.0)
    std = np.std(dphi)
    sigma = float(ac.phase_noise_from_snr(snr_db, n_samples=n_samples))
    # relative standard error of a sample std from n draws is 1/sqrt(2n)
    assert abs(std / sigma - 1) < 4 / math.sqrt(2 * n_trials)
    assert_allclose(np.mean(dphi), 0.7, atol=4 * sigma / math.sqrt(n_trials))


# ---- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: ac.thorp_absorption(-1.0), r"frequency must be in \(0, inf\) Hz; got -1"),
        (lambda: ac.thorp_absorption(float("nan")), "frequency must be finite"),
        (lambda: ac.noise_spectrum_level(1e4, wind_speed=-1, shipping=0.5), "wind_speed"),
        (lambda: ac.noise_spectrum_level(1e4, wind_speed=1, shipping=1.5), r"shipping .*\[0, 1\]"),
        (lambda: ac.transmission_loss(0.0, frequency=1e4), "distance"),
        (lambda: ac.transmission_loss(10.0, frequency=1e4, spreading=0.0), "spreading"),
        (
            lambda: ac.echo_margin(10.0, link=ac.LinkBudget(**{**PAPER, "n_transducers": 0})),
            "n_transducers",
        ),
        (lambda: ac.detection_range(link=ac.LinkBudget(**PAPER, bandwidth=0.0)), "bandwidth"),
        (lambda: ac.phase_noise_from_snr(10.0, n_samples=0), "n_samples"),
    ],
)
def test_bad_input_names_the_argument(call, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=match):
        call()
