r"""USBL fixes of a mission at sea: attitude, installation and refraction.

:class:`SeaFixSensor` has the interface of :class:`~usblkit.mission.measurement.FixSensor`
(``measure`` a fix, evaluate its ``model``), so the filter bank and the interrogation cycle do
not change. The truth of every fix is :func:`usblkit.usbl.sea_measurements` (exact eigenrays
through the true profile, the vessel's true attitude, the mounting); the filter's model is the
same function and its exact Jacobian :func:`usblkit.usbl.sea_jacobian` at the estimate with
the REPORTED attitude, GPS and depth, through the true profile (``ray_model="ray-traced"``)
or through isovelocity water at the sound speed of the array (``"straight"``, the paper's
model: the cost of ignoring refraction shows in the NEES and the RMS error).

Measurement: z = (Delta phi_x, Delta phi_y[, c_r T]) with T the one-way travel time and c_r the
model's sound speed at the array's nominal depth (a processor's slant range: a constant scale
of the time, so its noise is sigma_S = c_r sigma_t / 2). The nuisance inputs (GPS, heading,
roll and pitch, depth) enter the model's covariance to first order through the exact Jacobian:

.. math:: R = \mathrm{diag}(\sigma^2, \sigma^2[, \sigma_S^2]) + \sigma_g^2 A A^\mathsf{T}
          + \sigma_\psi^2 g_\psi g_\psi^\mathsf{T} + \sigma_r^2 (g_\phi g_\phi^\mathsf{T}
          + g_\theta g_\theta^\mathsf{T}) + \sigma_z^2 g_z g_z^\mathsf{T}

(A = dh/d(antenna x, y), g the attitude and depth columns).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from usblkit import ocean, usbl
from usblkit._types import FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.mission.config import MissionSetup, SeaConditions
from usblkit.mission.measurement import Fix, LinkGeometry, link_geometry

__all__ = ["SeaFix", "SeaFixSensor", "mission_link_geometry", "sea_link_information"]


@dataclass(frozen=True)
class SeaFix(Fix):
    """A fix at sea: :class:`Fix` plus the reported roll and pitch [rad]."""

    roll: float = 0.0
    pitch: float = 0.0


def _antenna(xy: FloatArray) -> FloatArray:
    return np.array([float(xy[0]), float(xy[1]), 0.0])


@dataclass(frozen=True)
class SeaFixSensor:
    """Simulates fixes at sea and evaluates the filter's model of them (module docstring).

    Attributes
    ----------
    noise : usblkit.usbl.MeasurementNoise
        phase (replaced per fix), timing, depth, gps, heading; ``sound_speed_error`` offsets
        the TRUE profile (the processor keeps the nominal one).
    use_range : bool
        The filter also uses c_r T (then ``noise.timing`` > 0).
    turnaround_delay : float
        [s] (only in the TDMA timing).
    array : usblkit.usbl.UsblArray
        The array (its frequency and spacing; the water is ``sea.profile``).
    sea : SeaConditions
    """

    noise: usbl.MeasurementNoise
    use_range: bool
    turnaround_delay: float
    array: usbl.UsblArray
    sea: SeaConditions

    @property
    def nominal_array_depth(self) -> float:
        """Array depth with zero attitude, antenna at the surface [m]."""
        return self.sea.installation.nominal_array_depth

    @functools.cached_property
    def model_profile(self) -> ocean.SoundSpeedProfile:
        """The filter's water: the true profile, or isovelocity at c(array) (straight rays);
        made once per sensor (frozen)."""
        if self.sea.ray_model == "ray-traced":
            return self.sea.profile
        c = float(self.sea.profile.speed_at(self.nominal_array_depth))
        return ocean.SoundSpeedProfile.isovelocity(c)

    @functools.cached_property
    def range_speed(self) -> float:
        """c_r: the model's sound speed at the nominal array depth [m/s] (once per sensor)."""
        return float(self.model_profile.speed_at(self.nominal_array_depth))

    @property
    def range_noise(self) -> float | None:
        """sigma_S = c_r sigma_t / 2 [m] of the measured c_r T, None: phases only."""
        return 0.5 * self.range_speed * self.noise.timing if self.use_range else None

    @functools.cached_property
    def _kw(self) -> dict[str, object]:
        return {
            "array": self.array,
            "installation": self.sea.installation,
        }

    def measure(
        self, usv_pose: FloatArray, auv_xyz: FloatArray, sigma: float, rng: np.random.Generator
    ) -> SeaFix:
        """A fix of the AUV at ``auv_xyz`` (3,) from the USV at ``usv_pose`` (3,).

        Draw order: motion phases (2), phase noise (2), timing, depth, GPS (2), heading, roll,
        pitch.
        """
        sea, nz = self.sea, self.noise
        u = rng.uniform(0.0, 2.0 * math.pi, 2)
        roll, pitch = sea.roll_amplitude * math.sin(u[0]), sea.pitch_amplitude * math.sin(u[1])
        truth = usbl.sea_measurements(
            _antenna(usv_pose[:2]), auv_xyz[None, :],
            attitude=usbl.Attitude(roll, pitch, float(usv_pose[2])), profile=sea.profile,
            speed_offset=nz.sound_speed_error, **self._kw,  # type: ignore[arg-type]
        )  # fmt: skip
        std = rng.standard_normal(10)
        dphi = truth.phase_differences[0] + sigma * std[0:2]
        T = float(truth.travel_time[0]) + 0.5 * nz.timing * std[2]
        z = dphi if self.range_noise is None else np.append(dphi, self.range_speed * T)
        return SeaFix(
            z=z,
            usv_xy=usv_pose[:2] + nz.gps * std[4:6],
            heading=float(usv_pose[2]) + nz.heading * std[6],
            depth=float(auv_xyz[2]) + nz.depth * std[3],
            sigma=sigma,
            roll=roll + nz.roll_pitch * std[7],
            pitch=pitch + nz.roll_pitch * std[8],
        )

    def model(self, x: FloatArray, fix: Fix) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(h, H (p, 4), R) of ``fix`` at the state x = [x, y, b_x, b_y] (H zero on b)."""
        roll = getattr(fix, "roll", 0.0)
        pitch = getattr(fix, "pitch", 0.0)
        jac = usbl.sea_jacobian(
            _antenna(fix.usv_xy), [[float(x[0]), float(x[1]), fix.depth]],
            attitude=usbl.Attitude(roll, pitch, fix.heading), profile=self.model_profile,
            **self._kw,  # type: ignore[arg-type]
        )  # fmt: skip
        sigma_S = self.range_noise
        p = 2 if sigma_S is None else 3
        scale = np.array([1.0, 1.0, self.range_speed])[:p, None]
        h = jac.value[0, :p] * scale[:, 0]
        Hp = jac.auv_position[0, :p, :2] * scale
        A = jac.antenna_position[0, :p, :2] * scale
        g_att = jac.attitude[0, :p, :] * scale  # roll, pitch, heading columns
        g_z = jac.auv_position[0, :p, 2] * scale[:, 0]
        diag = [fix.sigma**2, fix.sigma**2] + ([] if sigma_S is None else [sigma_S**2])
        nz = self.noise
        rp = nz.roll_pitch
        R = (
            np.diag(diag)
            + nz.gps**2 * (A @ A.T)
            + rp**2 * (np.outer(g_att[:, 0], g_att[:, 0]) + np.outer(g_att[:, 1], g_att[:, 1]))
            + nz.heading**2 * np.outer(g_att[:, 2], g_att[:, 2])
            + nz.depth**2 * np.outer(g_z, g_z)
        )
        H = np.zeros((p, 4))
        H[:, :2] = Hp
        return h, H, R


def sea_link_information(
    true_position: FloatArray, usv_pose: FloatArray, sensor: SeaFixSensor
) -> tuple[FloatArray, FloatArray]:
    """Jacobian (T, m, p, 2) and nuisance noise (T, m, p, p) at the TRUE state (for the PCRLB).

    The true water and zero mean attitude; the phase part sigma² of each fix is added per fix
    (:meth:`usblkit.mission.measurement.LinkGeometry.fix_information`).
    """
    T = true_position.shape[0]
    ant = np.concatenate([usv_pose[:, :2], np.zeros((T, 1))], axis=-1)
    jac = usbl.sea_jacobian(
        ant, true_position, attitude=usbl.Attitude(heading=usv_pose[:, 2]),
        profile=sensor.sea.profile, array=sensor.array,
        installation=sensor.sea.installation,
    )  # fmt: skip
    p = 2 if sensor.range_noise is None else 3
    scale = np.array([1.0, 1.0, sensor.range_speed])[:p, None]
    H = jac.auv_position[..., :p, :2] * scale
    A = jac.antenna_position[..., :p, :2] * scale
    g = jac.attitude[..., :p, :] * scale
    gz = jac.auv_position[..., :p, 2:3] * scale
    nz = sensor.noise
    rp = nz.roll_pitch
    tr = np.swapaxes
    R = (
        nz.gps**2 * (A @ tr(A, -1, -2))
        + rp**2 * (g[..., 0:2] @ tr(g[..., 0:2], -1, -2))
        + nz.heading**2 * (g[..., 2:3] @ tr(g[..., 2:3], -1, -2))
        + nz.depth**2 * (gz @ tr(gz, -1, -2))
    )
    if p == 3:
        R[..., 2, 2] += float(sensor.range_noise) ** 2  # type: ignore[arg-type]
    return H, R


def mission_link_geometry(
    setup: MissionSetup,
    true_position: FloatArray,
    usv_pose: FloatArray,
    *,
    link: LinkBudget,
    sea: SeaFixSensor | None,
) -> LinkGeometry:
    """:func:`~usblkit.mission.measurement.link_geometry` of a setup along the tracks.

    ``true_position`` (T, m, 3) [m], ``usv_pose`` (T, 3); ``link`` the setup's link budget (or
    its cached form). At sea (``sea`` given) the true-state Jacobian and nuisance noise (for
    the PCRLB) are the at-sea model's (:func:`sea_link_information`).
    """
    geometry = link_geometry(
        true_position,
        usv_pose,
        link=link,
        noise=setup.noise,
        fix=setup.fix,
        range_noise=setup.range_noise,
        array=setup.array,
    )
    if sea is None:
        return geometry
    H, R = sea_link_information(true_position, usv_pose, sea)
    return replace(geometry, jacobian=H, noise=R)
