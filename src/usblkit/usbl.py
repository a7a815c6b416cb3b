"""USBL measurement model of the five-element orthogonal array: Eqs. (10)-(15) of [1].

The forward model (direction cosines scaled by the array's phase constant), its two inverses
and a measurement simulator. Everything is a closed form of a few array operations; there is no
library for an orthogonal-array USBL, so it is written out here, vectorized over any leading
batch axes (``usv_xy`` is ``(..., 2)``, a formation ``(..., m, 3)``).

Frame and conventions (SPEC §0, §2)
-----------------------------------
x east, y north, z depth positive down. The USV's array is at (x, y, 0); AUV k at
(x_k, y_k, z_k). With u = x_k - x, v = y_k - y and the slant range S = sqrt(u² + v² + z²), the
far-field phase differences across the X and Y element pairs (spacing d) are

.. math:: \\Delta\\varphi_x = K\\,u/S, \\quad \\Delta\\varphi_y = K\\,v/S, \\quad
          K = 2\\pi f d / c.

The array is body-fixed; with the USV heading psi (radians CCW from +x, SPEC §0) the phases are
measured in the array frame, i.e. of the direction rotated by -psi. All functions here except
:func:`simulate_measurements` take the array axes aligned with x and y (psi = 0), as the paper
does. No phase unwrapping is modelled: with d < lambda/2, |K u/S| <= K < pi (validated).

References
----------
[1] Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks (shared/seed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import (
    as_float_array,
    check_last_axis,
    check_nonnegative,
    check_positive,
    check_range,
)

__all__ = [
    "Measurements",
    "MeasurementNoise",
    "UsblArray",
    "phase_differences",
    "position_from_phases_and_depth",
    "position_from_phases_and_range",
    "range_from_round_trip",
    "relative_geometry",
    "rotate_xy",
    "round_trip_time",
    "simulate_measurements",
    "slant_range",
    "wavenumber_spacing",
]

InvalidPolicy = Literal["raise", "nan", "clip"]


@dataclass(frozen=True)
class UsblArray:
    """The five-element orthogonal array of Fig. 2 of [1].

    Elements O at the origin, Xa = (d/2, 0, 0), Xb = (-d/2, 0, 0), Ya = (0, d/2, 0) and
    Yb = (0, -d/2, 0): |XaXb| = |YaYb| = d (the paper's "OXa = OXb = OYb = d/2" omits OYa).

    Parameters
    ----------
    frequency : float
        Signal frequency f [Hz], > 0.
    spacing : float
        Element-pair spacing d [m], > 0 and < lambda/2 = c/(2f) (no phase ambiguity).
    sound_speed : float
        Sound speed c [m/s], > 0.

    Raises
    ------
    ValueError
        If a parameter is not positive, or d >= c/(2f): then |Delta phi| can exceed pi and the
        measured phase difference is ambiguous.
    """

    frequency: float
    spacing: float
    sound_speed: float

    def __post_init__(self) -> None:
        f = float(check_positive("frequency", self.frequency, unit="Hz"))
        d = float(check_positive("spacing", self.spacing, unit="m"))
        c = float(check_positive("sound_speed", self.sound_speed, unit="m/s"))
        half_wavelength = c / (2.0 * f)
        if d >= half_wavelength:
            raise ValueError(
                f"spacing must be in (0, {half_wavelength:g}) m (half a wavelength c/(2f) at "
                f"f = {f:g} Hz, c = {c:g} m/s) to avoid phase ambiguity; got {d:g}"
            )
        object.__setattr__(self, "frequency", f)
        object.__setattr__(self, "spacing", d)
        object.__setattr__(self, "sound_speed", c)

    @property
    def wavelength(self) -> float:
        """lambda = c / f [m]."""
        return self.sound_speed / self.frequency

    @property
    def wavenumber_spacing(self) -> float:
        """K = 2 pi f d / c [rad]: the phase difference of a source on the pair's axis."""
        return 2.0 * math.pi * self.frequency * self.spacing / self.sound_speed

    @property
    def element_positions(self) -> FloatArray:
        """Element positions (O, Xa, Xb, Ya, Yb) in the array frame, shape (5, 3) [m]."""
        h = self.spacing / 2.0
        return np.array(
            [[0.0, 0.0, 0.0], [h, 0.0, 0.0], [-h, 0.0, 0.0], [0.0, h, 0.0], [0.0, -h, 0.0]]
        )


def wavenumber_spacing(*, frequency: float, spacing: float, sound_speed: float) -> float:
    """K = 2 pi f d / c [rad] of the array, validating d < lambda/2 (no phase ambiguity).

    Parameters
    ----------
    frequency : float
        f [Hz]. spacing : float, d [m]. sound_speed : float, c [m/s].
    """
    return UsblArray(frequency, spacing, sound_speed).wavenumber_spacing


def relative_geometry(
    usv_xy: ArrayLike, auv_xyz: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Offsets u = x_k - x, v = y_k - y, depth z_k and slant range S_k, each (..., m).

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV position(s) [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m], z >= 0 (positive down). Broadcast against ``usv_xy[..., None, :]``.

    Raises
    ------
    ValueError
        On a wrong trailing shape, a negative depth, or an AUV at the array (S = 0).
    """
    usv = check_last_axis("usv_xy", as_float_array("usv_xy", usv_xy), 2)
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if auv.ndim < 2:
        raise ValueError(f"auv_xyz must have shape (..., m, 3); got shape {auv.shape}")
    z = check_nonnegative("auv_xyz depth (z)", auv[..., 2], unit="m")
    u = auv[..., 0] - usv[..., None, 0]
    v = auv[..., 1] - usv[..., None, 1]
    z = np.broadcast_to(z, u.shape)
    S = np.sqrt(u * u + v * v + z * z)
    if np.any(S <= 0.0):
        raise ValueError("auv_xyz must not coincide with the USV array (slant range 0)")
    return u, v, z, S


def slant_range(usv_xy: ArrayLike, auv_xyz: ArrayLike) -> FloatArray:
    """Slant range S_k from the USV array to each AUV, Eq. (15) of [1].

    .. math:: S_k = \\sqrt{(x_k - x)^2 + (y_k - y)^2 + z_k^2}

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV position [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m].

    Returns
    -------
    ndarray, shape (..., m)
        S_k [m].
    """
    return relative_geometry(usv_xy, auv_xyz)[3]


def phase_differences(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
) -> FloatArray:
    """Noise-free phase differences across the X and Y element pairs, Eqs. (13)-(14) of [1].

    .. math:: \\Delta\\varphi_{x,k} = \\frac{2\\pi f d\\,(x_k - x)}{c\\,S_k}, \\quad
              \\Delta\\varphi_{y,k} = \\frac{2\\pi f d\\,(y_k - y)}{c\\,S_k}

    The far-field (plane-wave) model: the exact path difference across a pair differs from
    d u/S by O(d²/S) (checked in the tests against the element geometry).

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV position [m] (array axes along x and y).
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m].
    frequency : float
        [Hz].
    spacing : float
        Pair spacing d [m], < c/(2f).
    sound_speed : float
        [m/s].

    Returns
    -------
    ndarray, shape (..., m, 2)
        (Delta phi_x, Delta phi_y) [rad], each in [-K, K].
    """
    K = wavenumber_spacing(frequency=frequency, spacing=spacing, sound_speed=sound_speed)
    u, v, _, S = relative_geometry(usv_xy, auv_xyz)
    return np.stack([K * u / S, K * v / S], axis=-1)


def round_trip_time(
    slant_range: ArrayLike, *, sound_speed: float, turnaround_delay: float = 0.0
) -> FloatArray:
    """Interrogation round-trip time t = 2 S / c + tau [s].

    Parameters
    ----------
    slant_range : array_like
        S [m], >= 0.
    sound_speed : float
        c [m/s], > 0.
    turnaround_delay : float
        Transponder turnaround delay tau [s], >= 0.

    Returns
    -------
    ndarray
        t [s].
    """
    S = check_nonnegative("slant_range", slant_range, unit="m")
    c = float(check_positive("sound_speed", sound_speed, unit="m/s"))
    tau = float(check_nonnegative("turnaround_delay", turnaround_delay, unit="s"))
    return 2.0 * S / c + tau


def range_from_round_trip(
    round_trip_time: ArrayLike, *, sound_speed: float, turnaround_delay: float = 0.0
) -> FloatArray:
    """Slant range from a round-trip time, S = c (t - tau) / 2 [m] (SPEC §2).

    Parameters
    ----------
    round_trip_time : array_like
        t [s], >= tau.
    sound_speed : float
        c [m/s] assumed by the processor.
    turnaround_delay : float
        tau [s], >= 0.

    Returns
    -------
    ndarray
        S [m].
    """
    c = float(check_positive("sound_speed", sound_speed, unit="m/s"))
    tau = float(check_nonnegative("turnaround_delay", turnaround_delay, unit="s"))
    t = check_range("round_trip_time", round_trip_time, lo=tau, unit="s (>= turnaround_delay)")
    return 0.5 * c * (t - tau)


def _direction_cosines(dphi: ArrayLike, K: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    d = check_last_axis("dphi", as_float_array("dphi", dphi), 2)
    a = d[..., 0] / K
    b = d[..., 1] / K
    return a, b, a * a + b * b


def _bad_direction_message(r2: FloatArray) -> str:
    worst = float(np.sqrt(np.max(r2)))
    return (
        "dphi must satisfy (dphi_x² + dphi_y²)/K² < 1 (a direction below the horizon); got "
        f"sqrt(a² + b²) = {worst:.6g} (noise on a near-horizontal direction); pass "
        "invalid='nan' or 'clip' to keep going"
    )


def position_from_phases_and_range(
    dphi: ArrayLike,
    slant_range: ArrayLike,
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    invalid: InvalidPolicy = "raise",
) -> FloatArray:
    """AUV position relative to the USV from phases and slant range, Eqs. (10)-(12) of [1].

    With a = Delta phi_x / K and b = Delta phi_y / K (the direction cosines),

    .. math:: x = S a, \\quad y = S b, \\quad z = S\\sqrt{1 - a^2 - b^2}

    .. note:: Erratum Eq. (12). The paper prints S² = sqrt(x² + y² + z²); the slant range is
       S = sqrt(x² + y² + z²) (dimensional check; round trip verified in the tests).

    Parameters
    ----------
    dphi : array_like, shape (..., 2)
        Measured (Delta phi_x, Delta phi_y) [rad], array axes along x, y.
    slant_range : array_like, shape (...)
        S [m], >= 0; broadcast against ``dphi[..., 0]``.
    frequency, spacing, sound_speed : float
        Array parameters [Hz], [m], [m/s] assumed by the processor.
    invalid : {"raise", "nan", "clip"}
        What to do where noise makes a² + b² > 1: raise ``ValueError``, return NaN for z, or
        clip z to 0 (x, y are kept).

    Returns
    -------
    ndarray, shape (..., 3)
        (x, y, z) of the AUV relative to the USV array [m], z positive down.
    """
    K = wavenumber_spacing(frequency=frequency, spacing=spacing, sound_speed=sound_speed)
    S = check_nonnegative("slant_range", slant_range, unit="m")
    a, b, r2 = _direction_cosines(dphi, K)
    bad = r2 > 1.0
    if np.any(bad):
        if invalid == "raise":
            raise ValueError(_bad_direction_message(r2))
        if invalid not in ("nan", "clip"):
            raise ValueError(f"invalid must be one of 'raise', 'nan', 'clip'; got {invalid!r}")
    c = np.sqrt(np.clip(1.0 - r2, 0.0, None))
    if invalid == "nan":
        c = np.where(bad, np.nan, c)
    a, b, c, S = np.broadcast_arrays(a, b, c, S)
    return np.stack([S * a, S * b, S * c], axis=-1)


def position_from_phases_and_depth(
    dphi: ArrayLike,
    depth: ArrayLike,
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    invalid: Literal["raise", "nan"] = "raise",
) -> FloatArray:
    """Horizontal AUV offset from the phases and a known depth (no range) [m].

    .. math:: (x, y) = \\frac{z\\,(a, b)}{\\sqrt{1 - a^2 - b^2}}, \\quad a = \\Delta\\varphi_x/K,
              \\; b = \\Delta\\varphi_y/K

    This is the ML estimator of the paper's phases-only model with known depth (SPEC §2): the
    map (x, y) -> (a, b) is one-to-one for z > 0, so the ML estimate is its inverse at the
    (Gaussian, isotropic) measurement.

    Parameters
    ----------
    dphi : array_like, shape (..., 2)
        (Delta phi_x, Delta phi_y) [rad].
    depth : array_like, shape (...)
        Depth z of the AUV below the array [m], >= 0.
    frequency, spacing, sound_speed : float
        [Hz], [m], [m/s].
    invalid : {"raise", "nan"}
        Where a² + b² >= 1 (direction at or above the horizon: no finite solution) raise
        ``ValueError`` or return NaN.

    Returns
    -------
    ndarray, shape (..., 2)
        (x, y) of the AUV relative to the USV [m].
    """
    K = wavenumber_spacing(frequency=frequency, spacing=spacing, sound_speed=sound_speed)
    z = check_nonnegative("depth", depth, unit="m")
    a, b, r2 = _direction_cosines(dphi, K)
    bad = r2 >= 1.0
    if np.any(bad):
        if invalid == "raise":
            raise ValueError(_bad_direction_message(r2))
        if invalid != "nan":
            raise ValueError(f"invalid must be one of 'raise', 'nan'; got {invalid!r}")
    scale = z / np.sqrt(np.where(bad, np.nan, 1.0 - r2))
    return np.stack(np.broadcast_arrays(scale * a, scale * b), axis=-1)


def rotate_xy(xy: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Rotate 2-vectors counter-clockwise by ``angle`` [rad]: (..., 2) -> (..., 2).

    Used to bring array-frame quantities (phase differences or offsets) into the world frame
    with the USV heading: ``world = rotate_xy(array_frame, heading)``.
    """
    p = check_last_axis("xy", as_float_array("xy", xy), 2)
    t = as_float_array("angle", angle)
    c, s = np.cos(t), np.sin(t)
    return np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], axis=-1)


@dataclass(frozen=True)
class MeasurementNoise:
    """Noise and bias of the simulated measurements (beyond the paper); each 0 = off.

    Attributes
    ----------
    phase : float
        Standard deviation of each phase difference [rad] (independent for X and Y and
        across AUVs). The paper's sigma.
    timing : float
        Standard deviation of the round-trip time [s]; slant range sigma_S = c sigma_t / 2.
    depth : float
        Standard deviation of each AUV's depth sensor [m].
    gps : float
        Standard deviation of each horizontal coordinate of the USV's GPS fix [m].
    heading : float
        Standard deviation of the USV's reported heading [rad].
    sound_speed_error : float
        Deterministic bias delta c [m/s]: the true sound speed is c + delta c while the
        processor assumes c. |delta c| < c.
    """

    phase: float = 0.0
    timing: float = 0.0
    depth: float = 0.0
    gps: float = 0.0
    heading: float = 0.0
    sound_speed_error: float = 0.0

    def __post_init__(self) -> None:
        units = {"phase": "rad", "timing": "s", "depth": "m", "gps": "m", "heading": "rad"}
        for name, unit in units.items():
            val = float(check_nonnegative(f"noise.{name}", getattr(self, name), unit=unit))
            object.__setattr__(self, name, val)
        dc = float(as_float_array("noise.sound_speed_error", self.sound_speed_error))
        object.__setattr__(self, "sound_speed_error", dc)


@dataclass(frozen=True)
class Measurements:
    """What the USV's processor sees in one (batch of) interrogation(s).

    Shapes: ``sample`` is the ``size`` passed to :func:`simulate_measurements` (empty for
    ``size=None``), ``batch`` the broadcast batch shape of the inputs.

    Attributes
    ----------
    phase_differences : ndarray, shape (*sample, *batch, m, 2)
        Measured (Delta phi_x, Delta phi_y) in the ARRAY frame [rad].
    round_trip_time : ndarray, shape (*sample, *batch, m)
        Measured round-trip time [s].
    slant_range : ndarray, shape (*sample, *batch, m)
        The processor's slant range c (t - tau)/2 with its assumed c [m].
    depth : ndarray, shape (*sample, *batch, m)
        Depths reported by the AUVs' depth sensors [m].
    usv_position : ndarray, shape (*sample, *batch, 2)
        The USV's GPS fix [m].
    usv_heading : ndarray, shape (*sample, *batch)
        The USV's reported heading [rad], CCW from +x.
    """

    phase_differences: FloatArray
    round_trip_time: FloatArray
    slant_range: FloatArray
    depth: FloatArray
    usv_position: FloatArray
    usv_heading: FloatArray

    def world_phase_differences(self) -> FloatArray:
        """Phase differences rotated into the world frame with the REPORTED heading [rad].

        (Delta phi_x, Delta phi_y) are K times a direction's (x, y) cosines, so rotating the
        pair rotates the direction; a heading error therefore rotates the measured bearing.
        """
        return rotate_xy(self.phase_differences, self.usv_heading[..., None])


def simulate_measurements(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    noise: MeasurementNoise,
    rng: np.random.Generator,
    frequency: float,
    spacing: float,
    sound_speed: float,
    heading: ArrayLike = 0.0,
    turnaround_delay: float = 0.0,
    size: int | tuple[int, ...] | None = None,
) -> Measurements:
    """Simulate noisy USBL measurements of m AUVs from the USV (SPEC §2, beyond the paper).

    Model, with c the sound speed the processor assumes and c_true = c + delta c:

    - phases: Delta phi = (2 pi f d / c_true) R(-psi) q / S + n_phi, n_phi ~ N(0, sigma² I),
      measured in the array frame of the USV with true heading psi (a sound-speed error
      changes the true wavelength, so the processor's K = 2 pi f d / c is off by c_true / c);
    - round trip: t = 2 S / c_true + tau + n_t; the processor's range is c (t - tau) / 2, so
      a sound-speed error scales the range by c / c_true;
    - depth: z_k + n_z; GPS: (x, y) + n_gps; heading: psi + n_psi. The processor rotates the
      array-frame bearing by the REPORTED heading (:meth:`Measurements.world_phase_differences`)
      so a heading error rotates the measured direction about the USV.

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        True USV position [m].
    auv_xyz : array_like, shape (..., m, 3)
        True AUV positions [m].
    noise : MeasurementNoise
        Noise levels; all zero gives the noise-free model.
    rng : numpy.random.Generator
        Source of randomness.
    frequency, spacing, sound_speed : float
        Array parameters [Hz], [m], and the sound speed assumed by the processor [m/s].
    heading : array_like, shape (...)
        True USV heading psi [rad], CCW from +x; broadcast against the batch shape.
    turnaround_delay : float
        Transponder turnaround delay tau [s].
    size : int or tuple of int, optional
        Leading sample shape: ``size=n`` draws (n, ..., m, 2) phases in one call.

    Returns
    -------
    Measurements
    """
    _check_noise_and_rng(noise, rng)
    array = UsblArray(frequency, spacing, sound_speed)
    c_true = _true_sound_speed(noise, sound_speed)
    tau = float(check_nonnegative("turnaround_delay", turnaround_delay, unit="s"))
    psi = as_float_array("heading", heading)
    u, v, z, S, psi_b, usv_b = _batched_geometry(usv_xy, auv_xyz, psi)
    consts = MeasurementConstants(
        K_true=2.0 * math.pi * array.frequency * array.spacing / c_true,
        c_true=c_true,
        sound_speed=array.sound_speed,
        turnaround_delay=tau,
        noise=noise,
    )
    return _measure(consts, u, v, z, S, psi_b, usv_b, noise.phase, _sample_shape(size), rng)


@dataclass(frozen=True)
class MeasurementConstants:
    """The validated, per-run constants of :func:`simulate_measurements` (internal).

    Built once by a caller that simulates many fixes (the mission's fix sensor) so that the
    per-fix work is the model and the draws only: :func:`measure_one` skips every check.
    """

    K_true: float  #: 2 pi f d / c_true [rad]
    c_true: float  #: true sound speed c + delta c [m/s]
    sound_speed: float  #: c assumed by the processor [m/s]
    turnaround_delay: float  #: tau [s]
    noise: MeasurementNoise  #: validated noise levels (``phase`` may be overridden per call)

    @classmethod
    def checked(
        cls,
        *,
        noise: MeasurementNoise,
        frequency: float,
        spacing: float,
        sound_speed: float,
        turnaround_delay: float = 0.0,
    ) -> MeasurementConstants:
        """Validate the arguments of :func:`simulate_measurements` once."""
        if not isinstance(noise, MeasurementNoise):
            raise ValueError(f"noise must be a MeasurementNoise; got {type(noise).__name__}")
        array = UsblArray(frequency, spacing, sound_speed)
        c_true = _true_sound_speed(noise, sound_speed)
        return cls(
            K_true=2.0 * math.pi * array.frequency * array.spacing / c_true,
            c_true=c_true,
            sound_speed=array.sound_speed,
            turnaround_delay=float(
                check_nonnegative("turnaround_delay", turnaround_delay, unit="s")
            ),
            noise=noise,
        )


def measure_one(
    consts: MeasurementConstants,
    usv_xy: FloatArray,
    auv_xyz: FloatArray,
    heading: float,
    phase_noise: float,
    rng: np.random.Generator,
) -> Measurements:
    """One fix of one AUV, unchecked: ``simulate_measurements(usv_xy, auv_xyz[None], ...)``.

    The same arithmetic and draws as :func:`simulate_measurements` with ``noise.phase =
    phase_noise`` (bit for bit; tests/test_usbl.py), without its argument checks: the caller
    validated ``consts`` once and passes a float (2,) USV position, a (3,) AUV position at
    depth >= 0 away from the array, a float heading [rad] and a phase sigma >= 0 [rad].
    """
    u = auv_xyz[0:1] - usv_xy[0:1]  # (m = 1,), as relative_geometry
    v = auv_xyz[1:2] - usv_xy[1:2]
    z = auv_xyz[2:3]
    S = np.sqrt(u * u + v * v + z * z)
    psi = np.asarray(heading, dtype=float)
    return _measure(consts, u, v, z, S, psi, usv_xy, phase_noise, (), rng)


def _measure(
    consts: MeasurementConstants,
    u: FloatArray,
    v: FloatArray,
    z: FloatArray,
    S: FloatArray,
    psi_b: FloatArray,
    usv_b: FloatArray,
    phase_noise: float,
    sample: tuple[int, ...],
    rng: np.random.Generator,
) -> Measurements:
    """The measurement model and its draws on validated, broadcast geometry (see above)."""
    noise, K_true, c_true, tau = consts.noise, consts.K_true, consts.c_true, consts.turnaround_delay
    # true direction in the array frame: rotate the world offset by -psi
    cos_psi, sin_psi = np.cos(psi_b)[..., None], np.sin(psi_b)[..., None]
    ua = cos_psi * u + sin_psi * v
    va = -sin_psi * u + cos_psi * v
    dphi = np.stack([K_true * ua / S, K_true * va / S], axis=-1)
    t = 2.0 * S / c_true + tau

    # draws in a fixed order (phases, times, depth, GPS, heading): results depend on it
    dphi_m = _noisy(dphi, phase_noise, sample, rng)
    t_m = _noisy(t, noise.timing, sample, rng)
    return Measurements(
        phase_differences=dphi_m,
        round_trip_time=t_m,
        slant_range=0.5 * consts.sound_speed * (t_m - tau),
        depth=_noisy(z, noise.depth, sample, rng),
        usv_position=_noisy(usv_b, noise.gps, sample, rng),
        usv_heading=_noisy(psi_b, noise.heading, sample, rng),
    )


def _check_noise_and_rng(noise: MeasurementNoise, rng: np.random.Generator) -> None:
    if not isinstance(noise, MeasurementNoise):
        raise ValueError(f"noise must be a MeasurementNoise; got {type(noise).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")


def _true_sound_speed(noise: MeasurementNoise, sound_speed: float) -> float:
    """c_true = c + delta c [m/s], which must stay positive."""
    c_true = sound_speed + noise.sound_speed_error
    if c_true <= 0.0:
        raise ValueError(
            f"noise.sound_speed_error must be in ({-sound_speed:g}, inf) m/s; "
            f"got {noise.sound_speed_error:g}"
        )
    return c_true


def _batched_geometry(
    usv_xy: ArrayLike, auv_xyz: ArrayLike, psi: FloatArray
) -> tuple[FloatArray, ...]:
    """u, v, z, S (..., m), heading (...) and USV (..., 2), broadcast to one batch shape."""
    usv = check_last_axis("usv_xy", as_float_array("usv_xy", usv_xy), 2)
    u, v, z, S = relative_geometry(usv, auv_xyz)
    batch = np.broadcast_shapes(u.shape[:-1], usv.shape[:-1], psi.shape)
    m = u.shape[-1]
    u, v, z, S = (np.broadcast_to(a, (*batch, m)) for a in (u, v, z, S))
    return u, v, z, S, np.broadcast_to(psi, batch), np.broadcast_to(usv, (*batch, 2))


def _sample_shape(size: int | tuple[int, ...] | None) -> tuple[int, ...]:
    sample: tuple[int, ...] = () if size is None else (size,) if isinstance(size, int) else size
    sample = tuple(int(n) for n in sample)
    if any(n < 0 for n in sample):
        raise ValueError(f"size must be non-negative; got {size!r}")
    return sample


def _noisy(
    mean: FloatArray, sigma: float, sample: tuple[int, ...], rng: np.random.Generator
) -> FloatArray:
    """``mean`` + N(0, sigma²) noise with the leading ``sample`` shape (no draw if sigma = 0)."""
    shape = (*sample, *mean.shape)
    if sigma == 0.0:
        return np.broadcast_to(mean, shape).copy()
    return mean + sigma * rng.standard_normal(shape)
