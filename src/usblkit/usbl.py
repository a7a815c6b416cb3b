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
does. No phase unwrapping is modelled: with d < lambda/2, abs(K u/S) <= K < pi (validated).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from usblkit import ocean
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import (
    as_float_array,
    check_last_axis,
    check_nonnegative,
    check_positive,
    check_range,
    freeze_nonnegative,
)

__all__ = [
    "ArrayPose",
    "Attitude",
    "Installation",
    "SeaGeometryError",
    "SeaJacobian",
    "SeaMeasurement",
    "array_pose",
    "measurements_from_pose",
    "position_from_phases_and_time_at_sea",
    "rotation_matrix",
    "sea_jacobian",
    "sea_measurements",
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
]

InvalidPolicy = Literal["raise", "nan", "clip"]


@dataclass(frozen=True)
class UsblArray:
    """The five-element orthogonal array of Fig. 2 of [1].

    Elements O at the origin, Xa = (d/2, 0, 0), Xb = (-d/2, 0, 0), Ya = (0, d/2, 0) and
    Yb = (0, -d/2, 0): ‖XaXb‖ = ‖YaYb‖ = d (the paper's "OXa = OXb = OYb = d/2" omits OYa).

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
        If a parameter is not positive, or d >= c/(2f): then abs(Delta phi) can exceed pi and the
        measured phase difference is ambiguous.
    """

    frequency: float
    spacing: float
    sound_speed: float

    def __post_init__(self) -> None:
        f = float(check_positive("frequency", self.frequency, unit="Hz"))
        d = float(check_positive("spacing", self.spacing, unit="m"))
        c = float(check_positive("sound_speed", self.sound_speed, unit="m/s"))
        _wavenumber_spacing(f, d, c)  # d < lambda/2
        object.__setattr__(self, "frequency", f)
        object.__setattr__(self, "spacing", d)
        object.__setattr__(self, "sound_speed", c)

    @property
    def wavelength(self) -> float:
        """lambda = c / f [m]."""
        return self.sound_speed / self.frequency

    @functools.cached_property
    def wavenumber_spacing(self) -> float:
        """K = 2 pi f d / c [rad]: the phase difference of a source on the pair's axis."""
        return float(_wavenumber_spacing(self.frequency, self.spacing, self.sound_speed))

    def wavenumber_spacing_at(self, sound_speed: ArrayLike) -> FloatArray:
        """K = 2 pi f d / c [rad] in water of sound speed c [m/s] (scalar or array).

        For a true sound speed that differs from the array's nominal ``sound_speed`` (a
        sound-speed error, or c at the array's depth at sea). Validates d < c/(2f).

        Raises
        ------
        ValueError
            If c <= 0 or d >= c/(2f) somewhere (phase ambiguity).
        """
        return _wavenumber_spacing(self.frequency, self.spacing, sound_speed)

    @property
    def element_positions(self) -> FloatArray:
        """Element positions (O, Xa, Xb, Ya, Yb) in the array frame, shape (5, 3) [m]."""
        h = self.spacing / 2.0
        return np.array(
            [[0.0, 0.0, 0.0], [h, 0.0, 0.0], [-h, 0.0, 0.0], [0.0, h, 0.0], [0.0, -h, 0.0]]
        )


def _wavenumber_spacing(f: float, d: float, c: ArrayLike) -> Any:
    """K = 2 pi f d / c [rad], the one formula of K, for f > 0 [Hz] and d > 0 [m] (validated).

    Checks c > 0 [m/s] and d < c/(2f) (no phase ambiguity). Scalar or array c.
    """
    c = np.asarray(c, dtype=float)
    if np.any(c <= 0.0) or np.any(d >= c / (2.0 * f)):
        lo = float(np.nanmin(c))
        raise ValueError(
            f"spacing must be in (0, {lo / (2.0 * f):g}) m (half a wavelength c/(2f) at "
            f"f = {f:g} Hz, c = {lo:g} m/s) to avoid phase ambiguity; got {d:g}"
        )
    return 2.0 * math.pi * f * d / c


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
    array: UsblArray,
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
    array : UsblArray
        f [Hz], pair spacing d [m] and c [m/s] (K = ``array.wavenumber_spacing``).

    Returns
    -------
    ndarray, shape (..., m, 2)
        (Delta phi_x, Delta phi_y) [rad], each in [-K, K].
    """
    K = array.wavenumber_spacing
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


def _direction_cosines(
    dphi: ArrayLike, K: float | FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    d = check_last_axis("dphi", as_float_array("dphi", dphi), 2)
    a = d[..., 0] / K
    b = d[..., 1] / K
    return a, b, a * a + b * b


def _array_direction(
    dphi: ArrayLike, K: float | FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Direction cosines a = dphi_x/K, b = dphi_y/K of the array frame, c = sqrt(1 - a² - b²)
    (0 where noise makes a² + b² > 1) and a² + b²: the inversion of Eqs. (13)-(14) shared by
    the paper's fix and the fix at sea."""
    a, b, r2 = _direction_cosines(dphi, K)
    return a, b, np.sqrt(np.clip(1.0 - r2, 0.0, None)), r2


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
    array: UsblArray,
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
    array : UsblArray
        The array (f [Hz], d [m], c [m/s]) the processor assumes.
    invalid : {"raise", "nan", "clip"}
        What to do where noise makes a² + b² > 1: raise ``ValueError``, return NaN for z, or
        clip z to 0 (x, y are kept).

    Returns
    -------
    ndarray, shape (..., 3)
        (x, y, z) of the AUV relative to the USV array [m], z positive down.
    """
    K = array.wavenumber_spacing
    S = check_nonnegative("slant_range", slant_range, unit="m")
    a, b, c, r2 = _array_direction(dphi, K)
    bad = r2 > 1.0
    if np.any(bad):
        if invalid == "raise":
            raise ValueError(_bad_direction_message(r2))
        if invalid not in ("nan", "clip"):
            raise ValueError(f"invalid must be one of 'raise', 'nan', 'clip'; got {invalid!r}")
    if invalid == "nan":
        c = np.where(bad, np.nan, c)
    a, b, c, S = np.broadcast_arrays(a, b, c, S)
    return np.stack([S * a, S * b, S * c], axis=-1)


def position_from_phases_and_depth(
    dphi: ArrayLike,
    depth: ArrayLike,
    *,
    array: UsblArray,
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
    array : UsblArray
        f [Hz], d [m], c [m/s].
    invalid : {"raise", "nan"}
        Where a² + b² >= 1 (direction at or above the horizon: no finite solution) raise
        ``ValueError`` or return NaN.

    Returns
    -------
    ndarray, shape (..., 2)
        (x, y) of the AUV relative to the USV [m].
    """
    K = array.wavenumber_spacing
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
    """The noise of the measurements, paper and at sea: one object for every model; each 0 =
    off (the paper: ``phase`` alone).

    The simulator (:func:`simulate_measurements`, the missions) draws ``phase``, ``timing``,
    ``depth``, ``gps``, ``heading`` and applies ``sound_speed_error``; the at-sea models
    (:func:`usblkit.fisher.sea_per_auv_fisher_information`, the ``"sea-*"`` Monte Carlo, the
    error budget) read ``phase``, ``timing`` and the nuisances ``roll_pitch``, ``heading``,
    ``misalignment``, ``sound_speed`` (:meth:`nuisance_covariance`).

    Attributes
    ----------
    phase : float
        Standard deviation of each phase difference [rad] (independent for X and Y and
        across AUVs). The paper's sigma.
    timing : float
        Standard deviation of the round-trip time [s]; slant range sigma_S = c sigma_t / 2
        (one-way time sigma timing / 2).
    depth : float
        Standard deviation of each AUV's depth sensor [m].
    gps : float
        Standard deviation of each horizontal coordinate of the USV's GPS fix [m].
    heading : float
        Standard deviation of the USV's reported heading [rad], redrawn every ping.
    sound_speed_error : float
        Deterministic bias delta c [m/s]: the true sound speed is c + delta c while the
        processor assumes c. abs(delta c) < c.
    roll_pitch : float
        Standard deviation of roll and pitch from the AHRS, each [rad], redrawn every ping.
    misalignment : float
        Residual of the mounting misalignment after calibration, per axis [rad].
    sound_speed : float
        Standard deviation of a uniform offset of the whole profile [m/s].
    """

    phase: float = 0.0
    timing: float = 0.0
    depth: float = 0.0
    gps: float = 0.0
    heading: float = 0.0
    sound_speed_error: float = 0.0
    roll_pitch: float = 0.0
    misalignment: float = 0.0
    sound_speed: float = 0.0

    def __post_init__(self) -> None:
        units = {"phase": "rad", "timing": "s", "depth": "m", "gps": "m", "heading": "rad",
                 "roll_pitch": "rad", "misalignment": "rad", "sound_speed": "m/s"}  # fmt: skip
        freeze_nonnegative(self, units, prefix="noise.")
        dc = float(as_float_array("noise.sound_speed_error", self.sound_speed_error))
        object.__setattr__(self, "sound_speed_error", dc)

    def display(self) -> dict[str, float]:
        """The at-sea standard deviations for outputs, in the units people read: phase [rad],
        timing [s], heading, roll/pitch and misalignment [deg], sound speed [m/s]."""
        return {
            "phase_rad": self.phase,
            "timing_s": self.timing,
            "heading_deg": math.degrees(self.heading),
            "roll_pitch_deg": math.degrees(self.roll_pitch),
            "misalignment_residual_deg": math.degrees(self.misalignment),
            "sound_speed_error_m_s": self.sound_speed,
        }

    def measurement_covariance(self, *, with_time: bool) -> FloatArray:
        """R of one AUV's (Delta phi_x, Delta phi_y[, T]) [rad², s²] (T the one-way time)."""
        d = [self.phase**2, self.phase**2] + ([(0.5 * self.timing) ** 2] if with_time else [])
        return np.diag(d)

    def nuisance_covariance(self) -> FloatArray:
        """Sigma of (roll, pitch, heading, mis roll, mis pitch, mis yaw, speed offset)."""
        return np.diag(
            [self.roll_pitch**2, self.roll_pitch**2, self.heading**2]
            + [self.misalignment**2] * 3
            + [self.sound_speed**2]
        )


@dataclass(frozen=True)
class Measurements:
    """What the USV's processor sees in one (batch of) interrogation(s).

    Shapes: ``sample`` is the ``size`` passed to :func:`simulate_measurements` (empty for
    ``size=None``), ``batch`` the broadcast batch shape of the inputs.

    Attributes
    ----------
    phase_differences : ndarray, shape ``(*sample, *batch, m, 2)``
        Measured (Delta phi_x, Delta phi_y) in the ARRAY frame [rad].
    round_trip_time : ndarray, shape ``(*sample, *batch, m)``
        Measured round-trip time [s].
    slant_range : ndarray, shape ``(*sample, *batch, m)``
        The processor's slant range c (t - tau)/2 with its assumed c [m].
    depth : ndarray, shape ``(*sample, *batch, m)``
        Depths reported by the AUVs' depth sensors [m].
    usv_position : ndarray, shape ``(*sample, *batch, 2)``
        The USV's GPS fix [m].
    usv_heading : ndarray, shape ``(*sample, *batch)``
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
    array: UsblArray,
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
    array : UsblArray
        f [Hz], d [m], and the sound speed c assumed by the processor [m/s].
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
    consts = MeasurementConstants.checked(
        noise=noise, array=array, turnaround_delay=turnaround_delay
    )
    psi = as_float_array("heading", heading)
    u, v, z, S, psi_b, usv_b = _batched_geometry(usv_xy, auv_xyz, psi)
    return _measure(consts, (u, v, z, S), psi_b, usv_b, noise.phase, _sample_shape(size), rng)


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
        array: UsblArray,
        turnaround_delay: float = 0.0,
    ) -> MeasurementConstants:
        """Validate the arguments of :func:`simulate_measurements` once."""
        if not isinstance(noise, MeasurementNoise):
            raise ValueError(f"noise must be a MeasurementNoise; got {type(noise).__name__}")
        if not isinstance(array, UsblArray):
            raise ValueError(f"array must be a UsblArray; got {type(array).__name__}")
        c_true = _true_sound_speed(noise, array.sound_speed)
        return cls(
            K_true=float(array.wavenumber_spacing_at(c_true)),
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
    return _measure(consts, (u, v, z, S), psi, usv_xy, phase_noise, (), rng)


def _measure(
    consts: MeasurementConstants,
    geometry: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    psi_b: FloatArray,
    usv_b: FloatArray,
    phase_noise: float,
    sample: tuple[int, ...],
    rng: np.random.Generator,
) -> Measurements:
    """The measurement model and its draws on validated, broadcast geometry (see above).

    ``geometry`` is (u, v, z, S) [m] of :func:`relative_geometry`, broadcast to the batch.
    """
    u, v, z, S = geometry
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


# ==========================================================================================
# At sea: attitude, installation and refraction (beyond the paper)
# ==========================================================================================
#
# Frames (all right-handed where rotations act; see docs/equations.md §"At sea")
# -----------------------------------------------------------------------------
# * World, as everywhere in usblkit: x east, y north, z depth (positive DOWN), "END". A vector
#   in END is turned into the right-handed level frame ENU by F = diag(1, 1, -1).
# * Body (vessel) frame FLU: x forward, y to PORT, z up. With zero attitude it is ENU rotated
#   by the heading psi about the vertical (psi CCW from east = the project's heading).
# * Array frame: FLU-like axes of the transducer head. The X pair measures the direction
#   cosine along its x axis, the Y pair along its y axis (so with zero attitude and
#   misalignment the array's x axis is the vessel's bow, y its port side, as in
#   :func:`simulate_measurements`).
# Attitude (roll phi, pitch theta, heading psi) and the mounting misalignment (roll, pitch,
# yaw) use the marine sign conventions -- roll positive starboard side DOWN, pitch positive
# bow UP, heading/yaw positive turning the bow to port (CCW seen from above) -- and the
# Tait-Bryan z-y'-x'' order (yaw first, then pitch, then roll, about the moving axes):
#
#     R(phi, theta, psi) = Rz(psi) @ Ry(-theta) @ Rx(phi)      (body FLU -> level ENU)
#
# Ry(-theta) because the FLU y axis points to port: a positive rotation about it would put
# the bow down. The array's orientation is R_wa = R(attitude) @ R(misalignment), and a world
# direction n (END) is seen in the array frame as n_a = R_waᵀ F n. The array sits at
# antenna + F R(attitude) l, l the lever arm in the body frame (forward, port, up) [m].


def rotation_matrix(*, roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Rotation Rz(yaw) Ry(-pitch) Rx(roll) from FLU body axes to ENU level axes, (..., 3, 3).

    Parameters
    ----------
    roll : array_like
        phi [rad], positive starboard side down.
    pitch : array_like
        theta [rad], positive bow up.
    yaw : array_like
        psi [rad], positive bow to port (CCW from +x seen from above; the project's heading).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        R with columns the body axes (forward, port, up) in ENU coordinates.
    """
    r = as_float_array("roll", roll)
    p = as_float_array("pitch", pitch)
    y = as_float_array("yaw", yaw)
    return _rotation(r, p, y)


def _rotation(r: ArrayLike, p: ArrayLike, y: ArrayLike) -> FloatArray:
    """:func:`rotation_matrix` of finite float arrays (checked by the caller: the validated
    fields of :class:`Attitude` and :class:`Installation`)."""
    r, p, y = np.broadcast_arrays(r, p, y)
    cr, sr = np.cos(r), np.sin(r)
    cp, sp = np.cos(p), np.sin(p)
    cy, sy = np.cos(y), np.sin(y)
    # Rz(y) Ry(-p) Rx(r), multiplied out
    R = np.empty((*r.shape, 3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = -sy * cr - cy * sp * sr
    R[..., 0, 2] = sy * sr - cy * sp * cr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = cy * cr - sy * sp * sr
    R[..., 1, 2] = -cy * sr - sy * sp * cr
    R[..., 2, 0] = sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


_GENERATORS = {  # so(3) generators: d/da Rx(a) = Rx(a) Gx, etc.
    "x": np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "y": np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]),
    "z": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
}
_FLIP = np.array([1.0, 1.0, -1.0])  # END <-> ENU


def _rotation_derivatives(roll: FloatArray, pitch: FloatArray, yaw: FloatArray) -> FloatArray:
    """dR/d(roll, pitch, yaw) of :func:`rotation_matrix`, shape (..., 3, 3, 3) (last = angle)."""
    zero = np.zeros_like(roll)
    Rz = _rotation(zero, zero, yaw)
    Ry = _rotation(zero, pitch, zero)
    Rx = _rotation(roll, zero, zero)
    G = _GENERATORS
    d_roll = Rz @ Ry @ Rx @ G["x"]
    d_pitch = Rz @ Ry @ (-G["y"]) @ Rx  # d/dp Ry(-p) = -Ry(-p) Gy (Gy commutes with Ry)
    d_yaw = G["z"] @ Rz @ Ry @ Rx
    return np.stack([d_roll, d_pitch, d_yaw], axis=-1)


@dataclass(frozen=True)
class Installation:
    """How the array is mounted on the vessel (fixed in time).

    Attributes
    ----------
    misalignment : tuple of float
        (roll, pitch, yaw) of the array frame relative to the body frame [rad], same
        conventions as the attitude; R_ba = rotation_matrix(roll, pitch, yaw).
    lever_arm : tuple of float
        Array position relative to the GNSS antenna in the body frame (forward, port, up) [m].
    """

    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("misalignment", "lever_arm"):
            v = as_float_array(name, getattr(self, name))
            if v.shape != (3,):
                raise ValueError(f"{name} must have 3 components; got shape {v.shape}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if max(abs(a) for a in self.misalignment) > math.pi / 4:
            raise ValueError(
                f"misalignment must be in [-0.785398, 0.785398] rad per axis; got "
                f"{self.misalignment}"
            )

    @functools.cached_property
    def misalignment_rotation(self) -> FloatArray:
        """R_ba of the misalignment (roll, pitch, yaw), (3, 3), read-only (computed once)."""
        R = _rotation(*(np.asarray(a) for a in self.misalignment))
        R.flags.writeable = False
        return R

    @functools.cached_property
    def misalignment_derivatives(self) -> FloatArray:
        """dR_ba/d(roll, pitch, yaw) of the misalignment, (3, 3, 3), read-only (once)."""
        dR = _rotation_derivatives(*(np.asarray(a) for a in self.misalignment))
        dR.flags.writeable = False
        return dR

    @functools.cached_property
    def nominal_array_depth(self) -> float:
        """Depth of the array with the vessel level and the GNSS antenna at the surface [m]
        (:func:`array_pose` of antenna (0, 0, 0), zero attitude; computed once: the
        installation is frozen)."""
        return float(array_pose(np.zeros(3), installation=self).position[2])


@dataclass(frozen=True, eq=False)
class Attitude:
    """The vessel's attitude at each ping (batch shapes broadcast), marine conventions.

    Attributes
    ----------
    roll : array_like, shape (...)
        phi [rad], positive starboard side down.
    pitch : array_like, shape (...)
        theta [rad], positive bow up.
    heading : array_like, shape (...)
        psi [rad], positive bow to port (CCW from +x seen from above; the project's heading).
    """

    roll: ArrayLike = 0.0
    pitch: ArrayLike = 0.0
    heading: ArrayLike = 0.0

    def __post_init__(self) -> None:
        for name in ("roll", "pitch", "heading"):
            object.__setattr__(self, name, as_float_array(name, getattr(self, name)))


@dataclass(frozen=True)
class ArrayPose:
    """Where the array is and how it is oriented at one ping (batch shapes broadcast).

    Attributes
    ----------
    position : ndarray, shape (..., 3)
        Array centre in the world frame (east, north, depth) [m].
    rotation : ndarray, shape (..., 3, 3)
        R_wa: array axes (FLU) -> level ENU.
    """

    position: FloatArray
    rotation: FloatArray


def array_pose(
    antenna_xyz: ArrayLike,
    *,
    attitude: Attitude | None = None,
    installation: Installation | None = None,
) -> ArrayPose:
    """Array position antenna + F R(att) l and orientation R(att) R(misalignment).

    Parameters
    ----------
    antenna_xyz : array_like, shape (..., 3)
        GNSS antenna position (east, north, depth) [m]; its depth is negative above water.
    attitude : Attitude, optional
        Vessel attitude [rad] (conventions in the section comment of this module; default
        level, heading 0).
    installation : Installation, optional
        Misalignment and lever arm (default: none).
    """
    att = attitude or Attitude()
    inst = installation or Installation()
    ant = check_last_axis("antenna_xyz", as_float_array("antenna_xyz", antenna_xyz), 3)
    R_wb = _rotation(att.roll, att.pitch, att.heading)
    offset = _FLIP * (R_wb @ np.asarray(inst.lever_arm))
    return ArrayPose(position=ant + offset, rotation=R_wb @ inst.misalignment_rotation)


class SeaGeometryError(ValueError):
    """A target the at-sea model cannot reach: not below the array, outside the sound-speed
    profile, or in a shadow zone (no direct ray).

    ``str(error)`` calls the target "an AUV"; :meth:`about` words the same for another target
    (the calibration says "the transponder"). Depths and distances are in metres.
    """

    def __init__(self, template: str, **values: Any) -> None:
        self.template = template
        self.values = values
        super().__init__(self.about("an AUV"))

    def about(self, target: str) -> str:
        """The message with ``target`` ("an AUV", "the transponder") as the target's name."""
        return self.template.format(target=target, **self.values)


def _check_reachable(za: FloatArray, zr: FloatArray, profile: ocean.SoundSpeedProfile) -> None:
    """:class:`SeaGeometryError` for a target not below the array or outside the profile."""
    top, bottom = float(profile.depth[0]), float(profile.depth[-1])
    if np.any(zr <= za):
        k = np.argmax(zr <= za)
        raise SeaGeometryError(
            "{target} at {depth:g} m depth is not below the array ({array:g} m): a USBL fix "
            "needs the target deeper than the array",
            depth=float(zr.flat[k]), array=float(za.flat[k]),
        )  # fmt: skip
    for name, z in (("array", za), ("target", zr)):
        out = (z < top) | (z > bottom)
        if np.any(out):
            what = "{target}" if name == "target" else "the array"
            raise SeaGeometryError(
                what + " at {depth:g} m depth is outside the sound-speed profile {profile!r}, "
                "which covers {top:g}-{bottom:g} m; give a profile that reaches it",
                depth=float(z[out].flat[0]), profile=profile.name, top=top, bottom=bottom,
            )  # fmt: skip


def _sea_geometry(
    pose: ArrayPose, auv_xyz: ArrayLike, profile: ocean.SoundSpeedProfile, offset: ArrayLike = 0.0
) -> tuple[ocean.Eigenray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Offsets, eigenrays and world launch directions from the array to each AUV."""
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if auv.ndim < 2:
        raise ValueError(f"auv_xyz must have shape (..., m, 3); got shape {auv.shape}")
    d = auv - pose.position[..., None, :]
    u, v = d[..., 0], d[..., 1]
    za = np.broadcast_to(pose.position[..., None, 2], u.shape)
    zr = np.broadcast_to(auv[..., 2], u.shape)
    _check_reachable(za, zr, profile)
    p = np.hypot(u, v)
    off = np.asarray(offset, dtype=float)
    off = off if off.ndim == 0 else off[..., None]  # one offset per ping, shared by the AUVs
    ray = ocean.arrival(
        profile, source_depth=za, receiver_depth=zr, horizontal_distance=p, speed_offset=off
    )
    if np.any(ray.status != ocean.RayStatus.OK):
        raise SeaGeometryError(
            "{target} is in a shadow zone of the array (no {arrival} arrival reaches it); first "
            "at horizontal distance {distance:g} m",
            arrival=profile.arrival,
            distance=float(p[ray.status != 0].flat[0]),
        )
    safe = np.where(p > 0.0, p, 1.0)
    cb, sb = np.where(p > 0.0, u / safe, 1.0), np.where(p > 0.0, v / safe, 0.0)
    th = ray.launch_angle
    n = np.stack([np.cos(th) * cb, np.cos(th) * sb, np.sin(th)], axis=-1)  # END
    return ray, p, cb, sb, n


@dataclass(frozen=True)
class SeaMeasurement:
    """Noise-free measurements at sea (:func:`sea_measurements`).

    Attributes
    ----------
    phase_differences : ndarray, shape (..., m, 2)
        (Delta phi_x, Delta phi_y) in the array frame [rad], with K = 2 pi f d / c(z_array).
    travel_time : ndarray, shape (..., m)
        One-way travel time of the eigenray [s] (the round trip is 2 T + tau).
    direction : ndarray, shape (..., m, 3)
        Unit launch direction of the eigenray from the array, world END.
    array_frame_direction : ndarray, shape (..., m, 3)
        The same direction in the array frame (FLU).
    wavenumber_spacing : ndarray, shape (...)
        K at the array [rad].
    pose : ArrayPose
    """

    phase_differences: FloatArray
    travel_time: FloatArray
    direction: FloatArray
    array_frame_direction: FloatArray
    wavenumber_spacing: FloatArray
    pose: ArrayPose


def _wavenumber_at(
    array: UsblArray, profile: ocean.SoundSpeedProfile, depth: ArrayLike, offset: ArrayLike
) -> FloatArray:
    """K = 2 pi f d / (c(z_a) + c0) of the array at depth z_a in ``profile`` [rad]."""
    if not isinstance(array, UsblArray):
        raise ValueError(f"array must be a UsblArray; got {type(array).__name__}")
    return array.wavenumber_spacing_at(profile.speed_at(depth) + np.asarray(offset, dtype=float))


def sea_measurements(
    antenna_xyz: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    profile: ocean.SoundSpeedProfile,
    attitude: Attitude | None = None,
    installation: Installation | None = None,
    speed_offset: ArrayLike = 0.0,
) -> SeaMeasurement:
    r"""Noise-free phases and travel times with attitude, installation and refraction.

    .. math:: \Delta\varphi = K_a\,[e_x, e_y]^\mathsf{T} R_{wa}^\mathsf{T} F\, n(\theta_0, \beta),
              \quad K_a = \frac{2\pi f d}{c(z_a)}, \quad
              n = (\cos\theta_0\cos\beta, \cos\theta_0\sin\beta, \sin\theta_0)

    with theta_0 the eigenray's launch angle from the array depth z_a to the AUV depth at the
    horizontal distance p, beta the AUV's azimuth from the array, and T the eigenray's travel
    time. The paper's Eqs. (13)-(14) are the special case of zero attitude and misalignment,
    no lever arm and isovelocity water (tested to 1e-13).

    Parameters
    ----------
    antenna_xyz : array_like, shape (..., 3)
        GNSS antenna (east, north, depth) [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m], deeper than the array.
    array : UsblArray
        f [Hz] and d [m] (d < lambda/2 at the array). Its nominal ``sound_speed`` is not used
        at sea: K = 2 pi f d / c(z_a) with c from ``profile`` at the array's depth.
    profile : SoundSpeedProfile
        The water the sound travels through (also sets c at the array).
    attitude : Attitude, optional
        Vessel attitude (roll, pitch, heading) [rad], shape (...) each; default level.
    installation : Installation, optional
    speed_offset : array_like, shape (...)
        Uniform offset added to the profile's speeds [m/s] (one per ping): a sound-speed error.

    Returns
    -------
    SeaMeasurement
    """
    pose = array_pose(antenna_xyz, attitude=attitude, installation=installation)
    return measurements_from_pose(
        pose, auv_xyz, array=array, profile=profile, speed_offset=speed_offset,
    )  # fmt: skip


def measurements_from_pose(
    pose: ArrayPose,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    profile: ocean.SoundSpeedProfile,
    speed_offset: ArrayLike = 0.0,
) -> SeaMeasurement:
    """:func:`sea_measurements` for a given array pose (position and R_wa, any batch shape).

    For callers that build the orientation themselves, e.g. a Monte Carlo drawing a
    misalignment error per sample: ``ArrayPose(position, R_wb @ rotation_matrix(...))``.
    """
    ray, _, _, _, n = _sea_geometry(pose, auv_xyz, profile, speed_offset)
    K = _wavenumber_at(array, profile, pose.position[..., 2], speed_offset)
    n_a = np.einsum("...ji,...kj->...ki", pose.rotation, _FLIP * n)
    dphi = K[..., None, None] * n_a[..., :2]
    return SeaMeasurement(
        phase_differences=dphi,
        travel_time=ray.travel_time,
        direction=n,
        array_frame_direction=n_a,
        wavenumber_spacing=K,
        pose=pose,
    )


@dataclass(frozen=True)
class SeaJacobian:
    """Derivatives of h = (Delta phi_x, Delta phi_y, T) per AUV (:func:`sea_jacobian`).

    Every array has shape (..., m, 3, n): rows (Delta phi_x [rad], Delta phi_y [rad], T [s]),
    columns the parameters below.

    Attributes
    ----------
    auv_position : ndarray, (..., m, 3, 3)
        w.r.t. the AUV's (east, north, depth) [per m].
    antenna_position : ndarray, (..., m, 3, 3)
        w.r.t. the GNSS antenna's (east, north, depth) [per m] (the USV as the unknown).
    attitude : ndarray, (..., m, 3, 3)
        w.r.t. (roll, pitch, heading) [per rad] (rotation and lever arm).
    misalignment : ndarray, (..., m, 3, 3)
        w.r.t. the misalignment (roll, pitch, yaw) [per rad].
    lever_arm : ndarray, (..., m, 3, 3)
        w.r.t. the lever arm (forward, port, up) [per m]: the array moves by F R(att) dl.
    value : ndarray, (..., m, 3)
        h itself, (Delta phi_x, Delta phi_y, T), as :func:`sea_measurements` gives it.
    speed_offset : ndarray, (..., m, 3, 1)
        w.r.t. a uniform offset c0 added to the whole profile [per m/s] (rays and K).
    """

    auv_position: FloatArray
    antenna_position: FloatArray
    attitude: FloatArray
    misalignment: FloatArray
    lever_arm: FloatArray
    speed_offset: FloatArray
    value: FloatArray


def sea_jacobian(
    antenna_xyz: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    profile: ocean.SoundSpeedProfile,
    attitude: Attitude | None = None,
    installation: Installation | None = None,
    speed_offset: ArrayLike = 0.0,
) -> SeaJacobian:
    r"""Exact Jacobian of :func:`sea_measurements` (chain rule through the eigenray).

    With n(theta_0, beta) the launch direction, p the horizontal distance and r, t the radial
    and tangential horizontal unit vectors,

    .. math:: \frac{\partial n_h}{\partial (u, v)} = -\sin\theta_0\,\theta_p\, r r^\mathsf{T}
              + \frac{\cos\theta_0}{p}\, t t^\mathsf{T}, \quad
              \frac{\partial n_z}{\partial (u, v)} = \cos\theta_0\,\theta_p\, r^\mathsf{T},
              \quad \frac{\partial n}{\partial z} = \theta_z (-\sin\theta_0\, r, \cos\theta_0)

    with theta_p, theta_z and the time derivatives T_p = xi, T_z = sin(theta_r)/c_r from
    :func:`usblkit.ocean.eigenray_derivatives`; at p = 0, cos(theta_0)/p -> -theta_p. The
    attitude enters through dR_wa (so(3) generators) and through the lever arm (the array
    moves, which changes u, v and the source depth, hence the ray and K); the speed offset
    through the ray and K = 2 pi f d/(c_a + c0). Finite-difference tested.

    Parameters
    ----------
    Same as :func:`sea_measurements`.

    Returns
    -------
    SeaJacobian
    """
    inst = installation or Installation()
    att = attitude or Attitude()
    pose = array_pose(antenna_xyz, attitude=att, installation=inst)
    ray, p, cb, sb, n = _sea_geometry(pose, auv_xyz, profile, speed_offset)
    der = ocean.eigenray_derivatives(profile, ray)
    za = pose.position[..., 2]
    K = _wavenumber_at(array, profile, za, speed_offset)[..., None]  # (..., 1)
    ca = (profile.speed_at(za) + np.asarray(speed_offset, dtype=float))[..., None]
    ga = ocean.source_side_gradient(profile, za, down=True)[..., None]
    th = ray.launch_angle
    ct, st = np.cos(th), np.sin(th)
    th_p, th_z = der.launch_angle_distance, der.launch_angle_receiver_depth
    q = np.where(p > 0.0, ct / np.where(p > 0.0, p, 1.0), -th_p)  # cos(theta)/p
    A = -st * th_p
    # dn/d(u, v, z_auv), END rows, shape (..., m, 3, 3)
    dn = np.empty((*n.shape, 3))
    dn[..., 0, 0] = A * cb * cb + q * sb * sb
    dn[..., 0, 1] = (A - q) * cb * sb
    dn[..., 1, 0] = dn[..., 0, 1]
    dn[..., 1, 1] = A * sb * sb + q * cb * cb
    dn[..., 2, 0] = ct * th_p * cb
    dn[..., 2, 1] = ct * th_p * sb
    dn[..., 0, 2] = -st * th_z * cb
    dn[..., 1, 2] = -st * th_z * sb
    dn[..., 2, 2] = ct * th_z
    Rt = np.swapaxes(pose.rotation, -1, -2)[..., None, :2, :]  # (..., 1, 2, 3): rows e_x, e_y
    n_enu = _FLIP * n
    dphi = K[..., None, None] * (Rt @ (_FLIP[:, None] * dn))  # (..., m, 2, 3)
    dT = np.stack([der.travel_time_distance * cb, der.travel_time_distance * sb,
                   der.travel_time_receiver_depth], axis=-1)[..., None, :]  # fmt: skip
    H_auv = np.concatenate([dphi, dT], axis=-2)

    # the array's own depth: ray from a moved source, and K through c(z_a)
    dn_dzs = np.stack([-st * cb, -st * sb, ct], axis=-1) * der.launch_angle_source_depth[..., None]
    phases = K[..., None] * np.einsum("...ij,...kj->...ki", Rt[..., 0, :, :], n_enu)
    dphi_zs = K[..., None] * np.einsum("...ij,...kj->...ki", Rt[..., 0, :, :], _FLIP * dn_dzs)
    dphi_zs = dphi_zs - phases * (ga / ca)[..., None]
    dH_dzs = np.concatenate([dphi_zs, der.travel_time_source_depth[..., None]], axis=-1)
    H_ant = -H_auv.copy()  # moving the array horizontally = moving the AUV the other way
    H_ant[..., 2] = dH_dzs  # vertical: a deeper array (not a shallower AUV: c(z) differs)

    # attitude: rotation of the array frame and the lever arm's motion of the array
    r, pt, hd = att.roll, att.pitch, att.heading
    dR_wb = _rotation_derivatives(*np.broadcast_arrays(r, pt, hd))  # (..., 3, 3, 3)
    R_ba = inst.misalignment_rotation
    lever = np.asarray(inst.lever_arm)
    H_att = np.empty(H_auv.shape)
    for k in range(3):
        dRwa = dR_wb[..., k] @ R_ba
        rot = K[..., None] * np.einsum("...ji,...mj->...mi", dRwa, n_enu)[..., :2]
        d_pos = _FLIP * (dR_wb[..., k] @ lever)  # (..., 3) motion of the array
        move = np.einsum("...mij,...j->...mi", H_ant, d_pos)
        H_att[..., k] = move + np.concatenate([rot, np.zeros((*rot.shape[:-1], 1))], axis=-1)
    R_wb = _rotation(r, pt, hd)
    H_lever = H_ant @ (_FLIP[:, None] * R_wb)[..., None, :, :]  # d(array position)/dl = F R_wb
    dR_ba = inst.misalignment_derivatives
    H_mis = np.zeros(H_auv.shape)
    for k in range(3):
        dRwa = R_wb @ dR_ba[..., k]
        H_mis[..., :2, k] = K[..., None] * np.einsum("...ji,...mj->...mi", dRwa, n_enu)[..., :2]

    # uniform speed offset: the ray (theta_0, T) and K = 2 pi f d / (c_a + c0)
    dn_dc = np.stack([-st * cb, -st * sb, ct], axis=-1) * der.launch_angle_speed_offset[..., None]
    dphi_c = K[..., None] * np.einsum("...ij,...kj->...ki", Rt[..., 0, :, :], _FLIP * dn_dc)
    dphi_c = dphi_c - phases / ca[..., None]
    H_c = np.concatenate([dphi_c, der.travel_time_speed_offset[..., None]], axis=-1)[..., None]
    return SeaJacobian(
        auv_position=H_auv,
        antenna_position=H_ant,
        attitude=H_att,
        misalignment=H_mis,
        lever_arm=H_lever,
        speed_offset=H_c,
        value=np.concatenate([phases, ray.travel_time[..., None]], axis=-1),
    )


def position_from_phases_and_time_at_sea(
    dphi: ArrayLike,
    travel_time: ArrayLike,
    *,
    antenna_xyz: ArrayLike,
    array: UsblArray,
    profile: ocean.SoundSpeedProfile,
    attitude: Attitude | None = None,
    installation: Installation | None = None,
    speed_offset: ArrayLike = 0.0,
    straight_rays: bool = False,
) -> FloatArray:
    """AUV position from array-frame phases and the one-way travel time (the fix at sea).

    The phases give the array-frame direction (a, b, -sqrt(1 - a² - b²)) (the AUV below the
    array plane), rotated to the world by R_wa; with ``straight_rays=False`` the ray with that
    launch direction is followed for the travel time in ``profile``
    (:func:`usblkit.ocean.ray_endpoint_at_time`); with ``straight_rays=True`` (the paper's
    processor) the AUV is put at c(z_a) T along the launch direction.

    Parameters
    ----------
    dphi : array_like, shape (..., m, 2)
        Measured phases [rad].
    travel_time : array_like, shape (..., m)
        One-way time T [s] (the round trip minus the turnaround, halved).
    antenna_xyz, array, profile, attitude, installation
        As :func:`sea_measurements`: what the processor believes.
    speed_offset : array_like, shape (...)
        Offset the processor adds to the profile's speeds [m/s].
    straight_rays : bool
        Ignore refraction (the paper's model) instead of tracing the ray.

    Returns
    -------
    ndarray, shape (..., m, 3)
        AUV (east, north, depth) [m]; NaN where the phases give no direction
        ((dphi_x² + dphi_y²)/K² >= 1, whatever the attitude), the direction is not below the
        horizon or the ray turns before the travel time is used up.
    """
    pose = array_pose(antenna_xyz, attitude=attitude, installation=installation)
    za = pose.position[..., 2]
    K = _wavenumber_at(array, profile, za, speed_offset)[..., None]
    off = np.asarray(speed_offset, dtype=float)
    a, b, c_a, r2 = _array_direction(dphi, K)  # as the paper's fix (Eqs. 10-12)
    T = check_nonnegative("travel_time", travel_time, unit="s")
    n_a = np.stack([a, b, -c_a], axis=-1)
    n_enu = np.einsum("...ij,...kj->...ki", pose.rotation, n_a)
    n = _FLIP * n_enu  # END
    horiz = np.hypot(n[..., 0], n[..., 1])
    down = (n[..., 2] > 0.0) & (r2 < 1.0)  # a² + b² >= 1 is no direction, tilted or not
    az = np.arctan2(n[..., 1], n[..., 0])
    theta = np.arctan2(n[..., 2], horiz)
    origin = pose.position[..., None, :]
    if straight_rays:
        S = (profile.speed_at(za) + off)[..., None] * T
        out = origin + S[..., None] * n
        return np.where(down[..., None], out, np.nan)
    zs = np.broadcast_to(za[..., None], theta.shape)
    end = ocean.ray_endpoint_at_time(
        profile,
        source_depth=zs,
        launch_angle=np.where(down, theta, 0.5 * math.pi),
        travel_time=np.broadcast_to(T, theta.shape),
        speed_offset=off if off.ndim == 0 else off[..., None],
    )
    x = end.horizontal_distance
    out = np.stack(
        [origin[..., 0] + x * np.cos(az), origin[..., 1] + x * np.sin(az), end.depth], axis=-1
    )
    return np.where(down[..., None], out, np.nan)
