r"""The at-sea models of the Monte Carlo: attitude, installation and refraction (beyond the paper).

Two entries of :data:`usblkit.montecarlo.ESTIMATOR_MODELS`, run by the one driver
(:func:`usblkit.montecarlo.run_trials`, ``estimator="sea-ray-traced"`` or ``"sea-straight"``,
with ``sea=SeaSetup(...)`` and a :class:`usblkit.usbl.MeasurementNoise`). Each sample of a point
draws, from its block's stream (:func:`usblkit.montecarlo.streams.block_generator`), first the
paper's draws (phase noise (2, m, k, s), then the timing noise (m, k, s)), then the vessel's
true attitude = reported + N(0, diag(sigma_r², sigma_r², sigma_psi²)) (the AHRS error), the true
misalignment = nominal + N(0, sigma_m² I) (the calibration residual, redrawn per sample so the
ensemble is the Gaussian of the bound) and the true profile = nominal + N(0, sigma_c²) (a
uniform sound-speed error), each (3, k, s) or (k, s). The truth is simulated with
:func:`usblkit.usbl.measurements_from_pose` (exact eigenrays); the processor knows only the
nominal values and fixes every AUV in 3-D with
:func:`usblkit.usbl.position_from_phases_and_time_at_sea`, ray-traced (efficient to first
order: its error covariance meets the bound of
:func:`usblkit.fisher.sea_per_auv_fisher_information` as the noise goes to 0) or with straight
rays (the paper's processor: biased by refraction).

The errors are 3-D (east, north, depth), one estimate per AUV; a sample without a fix
(direction at or above the horizon, ray turned) is dropped and counted in ``n_failed``. With
zero attitude, no installation error and isovelocity water the model is the paper's: the
horizontal errors are those of the ``"range"`` estimator on the same draws
(``tests/test_montecarlo_sea.py``). The AUVs of one sample share the vessel's attitude and the
water, so their errors are correlated: the standard error of the ratio, which adds the AUVs'
variances as independent (:mod:`usblkit.montecarlo.statistics`), is exact for m = 1 only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit import _kernels, ocean, usbl
from usblkit._types import FloatArray
from usblkit.fisher import sea_per_auv_fisher_information
from usblkit.montecarlo.setup import Estimates, Trial
from usblkit.montecarlo.streams import Block

__all__ = ["SeaDraws", "SeaInputs", "bound", "draw", "errors", "kernel", "prepare", "sums"]


@dataclass(frozen=True, eq=False)
class SeaInputs:
    """What the at-sea kernel knows of a run besides the draws (every point)."""

    antenna: FloatArray  #: (P, 3) GNSS antenna [m]
    auv: FloatArray  #: (P, m, 3) true AUV positions [m]
    attitude: usbl.Attitude  #: reported roll, pitch, heading [rad] (scalars)
    installation: usbl.Installation  #: nominal misalignment and lever arm
    noise: usbl.MeasurementNoise
    profile: ocean.SoundSpeedProfile  #: the nominal water
    array: usbl.UsblArray  #: f [Hz], d [m] (K from c at the array's depth)
    straight: bool  #: the processor's rays: straight (the paper's) or traced


@dataclass(frozen=True)
class SeaDraws:
    """Standard normal draws of one block, in the order they are drawn."""

    phase: FloatArray  #: (2, m, k, s)
    range: FloatArray  #: (m, k, s) timing noise
    attitude: FloatArray  #: (3, k, s) roll, pitch, heading
    misalignment: FloatArray  #: (3, k, s)
    sound_speed: FloatArray  #: (k, s)


def prepare(trial: Trial, *, straight: bool) -> SeaInputs:
    """The run's antenna positions (USV xy at ``sea.antenna_depth``) and nominal conditions."""
    g, sea = trial.geometry, trial.sea
    depth = np.full((g.usv_xy.shape[0], 1), float(sea.antenna_depth))
    antenna = np.concatenate([g.usv_xy, depth], -1)
    return SeaInputs(
        antenna=antenna,
        auv=g.auv_xyz,
        attitude=sea.attitude,
        installation=sea.installation,
        noise=trial.noise,
        profile=trial.profile,
        array=trial.array,
        straight=straight,
    )


def draw(rng: np.random.Generator, inputs: SeaInputs, block: Block) -> SeaDraws:
    """A block's draws: phase, timing (as the paper's ``"range"``), attitude, misalignment,
    sound speed."""
    m = inputs.auv.shape[1]
    k, s = block.n_points, block.samples
    return SeaDraws(
        phase=rng.standard_normal((2, m, k, s)),
        range=rng.standard_normal((m, k, s)),
        attitude=rng.standard_normal((3, k, s)),
        misalignment=rng.standard_normal((3, k, s)),
        sound_speed=rng.standard_normal((k, s)),
    )


def errors(inputs: SeaInputs, d: SeaDraws, p0: int) -> FloatArray:
    """Errors fix - truth (3, m, k, s) [m] of a block's samples (NaN: no fix)."""
    k = d.sound_speed.shape[0]
    sl = slice(p0, p0 + k)
    antenna, auv, noise = inputs.antenna[sl], inputs.auv[sl], inputs.noise
    att = inputs.attitude
    sd = np.array([noise.roll_pitch, noise.roll_pitch, noise.heading])
    d_att = d.attitude.transpose(2, 1, 0) * sd  # (s, k, 3)
    d_mis = d.misalignment.transpose(2, 1, 0) * noise.misalignment
    d_c = d.sound_speed.T * noise.sound_speed  # (s, k)
    R_wb = usbl.rotation_matrix(
        roll=np.asarray(att.roll) + d_att[..., 0],
        pitch=np.asarray(att.pitch) + d_att[..., 1],
        yaw=np.asarray(att.heading) + d_att[..., 2],
    )
    mis = np.asarray(inputs.installation.misalignment) + d_mis
    R_ba = usbl.rotation_matrix(roll=mis[..., 0], pitch=mis[..., 1], yaw=mis[..., 2])
    lever = np.asarray(inputs.installation.lever_arm)
    position = antenna + np.array([1.0, 1.0, -1.0]) * (R_wb @ lever)
    pose = usbl.ArrayPose(position=position, rotation=R_wb @ R_ba)
    true = usbl.measurements_from_pose(
        pose, auv, speed_offset=d_c, array=inputs.array, profile=inputs.profile
    )
    dphi = true.phase_differences + noise.phase * d.phase.transpose(3, 2, 1, 0)
    T = true.travel_time + 0.5 * noise.timing * d.range.transpose(2, 1, 0)
    fix = usbl.position_from_phases_and_time_at_sea(
        dphi, np.maximum(T, 0.0), antenna_xyz=antenna,
        attitude=att, installation=inputs.installation,
        straight_rays=inputs.straight, array=inputs.array, profile=inputs.profile,
    )  # fmt: skip
    return np.ascontiguousarray((fix - auv).transpose(3, 2, 1, 0))  # (s, k, m, 3) -> (3, m, k, s)


def kernel(inputs: SeaInputs, d: SeaDraws, p0: int) -> Estimates:
    """Errors and validity of a block's samples (with ``z``; invalid samples: 0)."""
    X = errors(inputs, d, p0)
    ok = np.asarray(np.isfinite(X).all(axis=0))
    X[:, ~ok] = 0.0
    return Estimates(X[0], X[1], None if ok.all() else ok, z=X[2])


def sums(inputs: SeaInputs, d: SeaDraws, p0: int) -> FloatArray:
    """Power sums (14, m, k) of a block's 3-D errors (:func:`usblkit._kernels.error_sums`)."""
    X = errors(inputs, d, p0)
    valid = np.asarray(np.isfinite(X).all(axis=0))
    return _kernels.error_sums(X, valid)


def bound(trial: Trial) -> FloatArray:
    """J⁻¹ (P, m, 3, 3) [m²] of each AUV's 3-D position with the nuisance terms."""
    inputs = prepare(trial, straight=False)
    J = sea_per_auv_fisher_information(
        inputs.antenna, inputs.auv, array=inputs.array, profile=inputs.profile,
        noise=inputs.noise, attitude=inputs.attitude, installation=inputs.installation,
    )  # fmt: skip
    return np.asarray(np.linalg.inv(J), dtype=float)
