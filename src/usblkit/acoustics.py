"""Acoustic link budget of the USBL interrogation: Eqs. (1)-(9) of [1].

The paper's own empirical models (Thorp absorption, Stojanovic's ambient-noise spectra and the
active sonar equation) are closed forms with nothing to gain from a library; the one non-trivial
step, inverting the echo margin for the detection range, uses SciPy's Lambert W
(:func:`scipy.special.lambertw`) and is cross-checked in the tests against
:func:`scipy.optimize.brentq`.

Conventions: the API takes SI units (frequency in Hz, distance in m, wind speed in m/s); the
empirical formulas are written for f in kHz and the conversion happens inside
(``f_khz = frequency / 1000``). Levels are in dB re 1 uPa (spectral levels re 1 uPa^2/Hz).
All functions broadcast over array arguments.

References
----------
[1] The paper of :mod:`usblkit` (its reference is there).

[2] M. Stojanovic, "On the relationship between capacity and distance in an underwater acoustic
    communication channel", ACM SIGMOBILE MC2R 11(4), 2007. doi:10.1145/1347364.1347373

[3] W. H. Thorp, "Analytic description of the low-frequency attenuation coefficient",
    J. Acoust. Soc. Am. 42(1), 1967. doi:10.1121/1.1910566
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_positive, check_range

__all__ = [
    "LinkBudget",
    "NoiseComponents",
    "detection_range",
    "directivity_index",
    "echo_margin",
    "max_transmission_loss",
    "noise_components",
    "noise_spectrum_level",
    "phase_noise_from_snr",
    "signal_to_noise_ratio",
    "thorp_absorption",
    "transmission_loss",
]


#: The ranges of the sonar equation's inputs (keywords of ``check_range``): checked by the
#: functions of this module and by :class:`LinkBudget` alike.
_RANGES: dict[str, dict[str, Any]] = {
    "source_level": {"lo": -100.0, "hi": 1000.0, "unit": "dB"},
    "target_strength": {"lo": -200.0, "hi": 200.0, "unit": "dB"},
    "n_transducers": {"lo": 1.0},
    "detection_threshold": {"lo": -200.0, "hi": 200.0, "unit": "dB"},
    "frequency": {"lo": 0.0, "lo_open": True, "unit": "Hz"},
    "wind_speed": {"lo": 0.0, "unit": "m/s"},
    "shipping": {"lo": 0.0, "hi": 1.0},
    "bandwidth": {"lo": 0.0, "lo_open": True, "unit": "Hz"},
    "spreading": {"lo": 0.0, "hi": 4.0, "lo_open": True},
}


def _checked(name: str, value: ArrayLike) -> FloatArray:
    """``value`` of the input ``name`` as a float array, checked on its range (:data:`_RANGES`)."""
    return check_range(name, value, **_RANGES[name])


def _khz(frequency: ArrayLike) -> FloatArray:
    return _checked("frequency", frequency) / 1000.0


def thorp_absorption(frequency: ArrayLike) -> FloatArray:
    r"""Thorp's absorption coefficient, Eq. (3) of [1].

    .. math::
        \alpha(f) = 0.003 + 2.75\times10^{-4} f^2 + \frac{44 f^2}{4100 + f^2}
        + \frac{0.11 f^2}{1 + f^2}, \quad f \text{ in kHz}

    Parameters
    ----------
    frequency : array_like
        Acoustic frequency [Hz], > 0.

    Returns
    -------
    ndarray
        Absorption [dB/km]. ``thorp_absorption(10e3) = 1.187030`` dB/km.
    """
    f2 = _khz(frequency) ** 2
    return 0.003 + 2.75e-4 * f2 + 44.0 * f2 / (4100.0 + f2) + 0.11 * f2 / (1.0 + f2)


NoiseComponents = dict[str, FloatArray]
"""The four Stojanovic noise spectral levels [dB re 1 uPa^2/Hz], keyed ``turbulence``,
``shipping``, ``waves`` and ``thermal``."""


def noise_components(
    frequency: ArrayLike, *, wind_speed: ArrayLike, shipping: ArrayLike
) -> NoiseComponents:
    r"""Stojanovic's ambient-noise spectral levels, Eqs. (4)-(7) of [1] ([2], Eqs. 3-6).

    With f in kHz and log = log10,

    .. math::
        10\log N_t &= 17 - 30\log f \\
        10\log N_s &= 40 + 20(s - 0.5) + 26\log f - 60\log(f + 0.03) \\
        10\log N_w &= 50 + 7.5\sqrt{w} + 20\log f - 40\log(f + 0.4) \\
        10\log N_{th} &= -15 + 20\log f

    Parameters
    ----------
    frequency : array_like
        Frequency [Hz], > 0.
    wind_speed : array_like
        Wind speed w [m/s], >= 0.
    shipping : array_like
        Shipping activity s [-], in [0, 1].

    Returns
    -------
    NoiseComponents
        Levels [dB re 1 uPa^2/Hz], broadcast against each other.

    .. note:: Erratum (notation). Eqs. (4)-(7) print ``N = 10^(...)``, the linear PSD in
       uPa^2/Hz whose exponents are the levels above divided by 10; Eq. (5)'s ``2*zeta + 3``
       is ``(40 + 20(s - 0.5)) / 10``. Checked against [2] by hand-evaluated values.
    """
    f = _khz(frequency)
    w = _checked("wind_speed", wind_speed)
    s = _checked("shipping", shipping)
    lf = np.log10(f)
    turbulence = 17.0 - 30.0 * lf
    ships = 40.0 + 20.0 * (s - 0.5) + 26.0 * lf - 60.0 * np.log10(f + 0.03)
    waves = 50.0 + 7.5 * np.sqrt(w) + 20.0 * lf - 40.0 * np.log10(f + 0.4)
    thermal = -15.0 + 20.0 * lf
    shape = np.broadcast_shapes(f.shape, w.shape, s.shape)
    return {
        "turbulence": np.broadcast_to(turbulence, shape).astype(float),
        "shipping": np.broadcast_to(ships, shape).astype(float),
        "waves": np.broadcast_to(waves, shape).astype(float),
        "thermal": np.broadcast_to(thermal, shape).astype(float),
    }


def noise_spectrum_level(
    frequency: ArrayLike, *, wind_speed: ArrayLike, shipping: ArrayLike
) -> FloatArray:
    r"""Total ambient-noise spectral level NL, Eq. (8) of [1].

    .. math:: NL = 10\log_{10}(N_t + N_s + N_w + N_{th})

    Parameters
    ----------
    frequency : array_like
        Frequency [Hz], > 0.
    wind_speed : array_like
        Wind speed [m/s], >= 0.
    shipping : array_like
        Shipping activity [-], in [0, 1].

    Returns
    -------
    ndarray
        NL [dB re 1 uPa^2/Hz]. At 10 kHz, w = 0.2 m/s, s = 0.5: 32.689453 dB.
        The in-band level for a bandwidth B is ``NL + 10 log10(B)``.
    """
    c = noise_components(frequency, wind_speed=wind_speed, shipping=shipping)
    levels = np.stack([c["turbulence"], c["shipping"], c["waves"], c["thermal"]])
    # log-sum-exp in base 10 keeps precision for very different levels
    top = levels.max(axis=0)
    return top + 10.0 * np.log10(np.sum(10.0 ** ((levels - top) / 10.0), axis=0))


def transmission_loss(
    distance: ArrayLike, *, frequency: ArrayLike, spreading: float = 2.0
) -> FloatArray:
    r"""One-way transmission loss, Eq. (2) of [1] (corrected).

    .. math:: TL(l) = 10\,k\log_{10} l + \alpha(f)\,\frac{l}{1000}

    Parameters
    ----------
    distance : array_like
        Propagation distance l [m], > 0.
    frequency : array_like
        Frequency [Hz], > 0.
    spreading : float
        Spreading factor k [-], in (0, 4]: 2 spherical (default), 1 cylindrical, 1.5 practical.

    Returns
    -------
    ndarray
        TL [dB].

    .. note:: Erratum Eq. (2). The paper prints ``lg(l^2)`` = 2 log l for the spreading term,
       a factor 10 short of spherical spreading 20 log l (dB are ten times a log). Checked by
       dimensional analysis and against [2], Eq. (1).
    """
    l = check_positive("distance", distance, unit="m")
    k = float(_checked("spreading", spreading))
    return 10.0 * k * np.log10(l) + thorp_absorption(frequency) * l / 1000.0


def directivity_index(n_transducers: ArrayLike) -> FloatArray:
    r"""Directivity index of the array, DI = 10 log10(n_tr) [dB], Eq. (1) of [1]."""
    n = _checked("n_transducers", n_transducers)
    return 10.0 * np.log10(n)


def _link_terms(link: LinkBudget) -> FloatArray:
    """SL + TS + DI - NL_band - DT [dB]: everything of Eq. (1) but the 2 TL."""
    nl = noise_spectrum_level(link.frequency, wind_speed=link.wind_speed, shipping=link.shipping)
    return (
        link.source_level
        + link.target_strength
        + directivity_index(link.n_transducers)
        - (nl + 10.0 * np.log10(link.bandwidth))
        - link.detection_threshold
    )


def echo_margin(distance: ArrayLike, *, link: LinkBudget) -> FloatArray:
    r"""Echo margin of the active sonar equation, Eq. (1) of [1].

    .. math:: EM = SL + TS + DI - (NL + 10\log_{10} B) - DT - 2\,TL(l)

    Parameters
    ----------
    distance : array_like
        One-way range l [m], > 0.
    link : LinkBudget
        SL, TS, n_tr, DT, f, wind speed, shipping, bandwidth B and spreading k (its attributes,
        SI and dB); fields given as arrays broadcast against ``distance``.

    Returns
    -------
    ndarray
        EM [dB]; the link closes where EM >= 0.
    """
    tl = transmission_loss(distance, frequency=link.frequency, spreading=link.spreading)
    return _link_terms(link) - 2.0 * tl


def max_transmission_loss(*, link: LinkBudget) -> FloatArray:
    """TL_max = (SL + TS + DI - NL_band - DT) / 2 [dB]: the one-way loss at which EM = 0."""
    return 0.5 * _link_terms(link)


def _w_of_exp(x: FloatArray) -> FloatArray:
    """Principal Lambert W of exp(x), safe for large x (where exp overflows).

    Solves w + ln w = x: directly with :func:`scipy.special.lambertw` where exp(x) is
    representable, by Newton's method from w = x - ln x beyond.
    """
    from scipy.special import lambertw  # here, not at import: scipy.special costs ~0.2 s

    x = np.asarray(x, dtype=float)
    small = x < 600.0
    out = np.empty_like(x)
    out[small] = lambertw(np.exp(x[small])).real
    if np.any(~small):
        xb = x[~small]
        w = xb - np.log(xb)
        for _ in range(6):  # quadratic convergence from an O(ln x / x) start
            w = w - (w + np.log(w) - xb) / (1.0 + 1.0 / w)
        out[~small] = w
    return out


def detection_range(*, link: LinkBudget) -> FloatArray:
    r"""Effective detection range r_c of the USBL link, Eq. (9) of [1] (corrected).

    EM(l) decreases strictly in l, so the largest range with EM >= 0 is the unique root of
    ``TL(l) = TL_max``. With g = ln10 / (10 k) and a = alpha / 1000 [dB/m],

    .. math:: r_c = \frac{W\!\left(a g\, e^{g\,TL_{max}}\right)}{a g}

    (principal branch of Lambert's W).

    Parameters
    ----------
    link : LinkBudget
        The sonar equation's inputs, as in :func:`echo_margin`.

    Returns
    -------
    ndarray
        r_c [m]. Under the paper's settings (SL = 500 dB) 111.78 km; with SL = 190 dB, 4.579 km.

    .. note:: Erratum Eq. (9). ``argmax_l {EM(l, f) >= 0}`` maximises an indicator; what is meant
       is ``sup {l : EM(l) >= 0}``. The closed form is checked against ``brentq`` in the tests.
    """
    k = link.spreading
    tl_max = max_transmission_loss(link=link)
    a = thorp_absorption(link.frequency) / 1000.0
    g = math.log(10.0) / (10.0 * k)
    a, tl_max = np.broadcast_arrays(a, tl_max)
    # W(a g e^{gT}) = W(exp(ln(a g) + g T))
    x = np.log(a * g) + g * tl_max
    return _w_of_exp(x) / (a * g)


def signal_to_noise_ratio(distance: ArrayLike, *, link: LinkBudget) -> FloatArray:
    """Received SNR of the transponder echo [dB]: the echo margin with DT = 0, Eq. (1) of [1]."""
    return echo_margin(distance, link=replace(link, detection_threshold=0.0))


def phase_noise_from_snr(snr_db: ArrayLike, *, n_samples: ArrayLike) -> FloatArray:
    r"""Standard deviation of a measured phase difference between two elements [rad].

    For N real samples of a tone of known frequency in white Gaussian noise at per-sample SNR
    rho = A^2 / (2 s^2), the CRLB of the phase is 1/(N rho) (Kay, Fundamentals of Statistical
    Signal Processing I, Example 3.14); the difference of two elements with independent noise
    doubles the variance:

    .. math:: \sigma_{\Delta\varphi} = \sqrt{\frac{2}{N\,10^{SNR/10}}}

    Beyond the paper (which takes sigma as a constant); used by ``sigma_model = "snr"``.

    Parameters
    ----------
    snr_db : array_like
        Per-sample SNR [dB].
    n_samples : array_like
        Number of independent samples N [-], >= 1.

    Returns
    -------
    ndarray
        sigma [rad].
    """
    snr = check_range("snr_db", snr_db, lo=-300.0, hi=300.0, unit="dB")
    n = check_range("n_samples", n_samples, lo=1.0)
    return np.sqrt(2.0 / (n * 10.0 ** (snr / 10.0)))


@dataclass(frozen=True)
class LinkBudget:
    """The inputs of the active sonar equation, Eq. (1) of [1], as one frozen value (SI, dB).

    The closed forms of Eqs. (1) and (9) (:func:`echo_margin`, :func:`signal_to_noise_ratio`,
    :func:`max_transmission_loss`, :func:`detection_range`) take it as ``link=``, and its
    methods call them (pvlib's ``PVSystem`` over its functions): usblkit passes a
    ``LinkBudget`` (built once by ``Scenario.link_budget()``), never the nine values. Validated
    on construction. A field other than ``spreading`` may be an array: a batch of links,
    broadcast against the other fields and the distance (e.g. r_c over 1000 frequencies in one
    call); the scalar fields are stored as float, the arrays read-only.

    Attributes
    ----------
    source_level : float
        SL [dB re 1 uPa at 1 m].
    target_strength : float
        TS [dB].
    n_transducers : float
        n_tr [-], >= 1.
    detection_threshold : float
        DT [dB].
    frequency : float
        Centre frequency [Hz].
    wind_speed : float
        [m/s].
    shipping : float
        Shipping activity [-], in [0, 1].
    bandwidth : float
        Receiver noise bandwidth B [Hz] (default 1 Hz, the paper's implicit choice).
    spreading : float
        Spreading factor k of :func:`transmission_loss`.
    """

    source_level: float
    target_strength: float
    n_transducers: float
    detection_threshold: float
    frequency: float
    wind_speed: float
    shipping: float
    bandwidth: float = 1.0
    spreading: float = 2.0

    def __post_init__(self) -> None:
        for name, kw in _RANGES.items():
            value = check_range(name, getattr(self, name), **kw)
            value.setflags(write=False)
            scalar = name == "spreading" or value.ndim == 0  # k is one number for all links
            object.__setattr__(self, name, float(value) if scalar else value)

    def echo_margin(self, distance: ArrayLike) -> FloatArray:
        """EM at one-way range ``distance`` [m], :func:`echo_margin` [dB]."""
        return echo_margin(distance, link=self)

    def signal_to_noise_ratio(self, distance: ArrayLike) -> FloatArray:
        """SNR of the echo at one-way range ``distance`` [m] (EM with DT = 0) [dB]."""
        return signal_to_noise_ratio(distance, link=self)

    def max_transmission_loss(self) -> FloatArray:
        """TL_max [dB], :func:`max_transmission_loss`."""
        return max_transmission_loss(link=self)

    def detection_range(self) -> float:
        """r_c [m] of a scalar link, :func:`detection_range` (Eq. 9)."""
        return float(detection_range(link=self))

    def noise_level(self) -> float:
        """NL, the ambient-noise spectrum level at the frequency [dB re 1 uPa²/Hz] (Eq. 8)."""
        return float(
            noise_spectrum_level(self.frequency, wind_speed=self.wind_speed, shipping=self.shipping)
        )

    def transmission_loss(self, distance: ArrayLike) -> FloatArray:
        """TL at one-way range ``distance`` [m], :func:`transmission_loss` [dB]."""
        return transmission_loss(distance, frequency=self.frequency, spreading=self.spreading)
