r"""Monte Carlo of the at-sea USBL fix against its bound (attitude, installation, refraction).

The sibling of :func:`usblkit.montecarlo.run_trials` for the at-sea measurement model (beyond
the paper, issue 15): the paper's estimators stay in the fused-kernel pipeline of ``trials``;
this driver simulates with exact eigenrays and fixes each AUV in 3-D, which no paper kernel
does. Same seeding rule: block j of ``block_size`` samples draws from
:func:`usblkit.montecarlo.streams.block_generator` (``SeedSequence(seed, spawn_key=(j,))``).

Each sample draws, independently: the vessel's true attitude = reported + N(0, diag(sigma_r²,
sigma_r², sigma_psi²)) (the AHRS error), the true misalignment = nominal + N(0, sigma_m² I)
(the calibration residual; redrawn per sample so that the ensemble is the Gaussian of the
bound), the true profile = nominal + N(0, sigma_c²) (a uniform sound-speed error), and the
phase and timing noise. The truth is simulated with :func:`usblkit.usbl.measurements_from_pose`
(exact eigenrays); the processor knows only the nominal values and fixes every AUV with
:func:`usblkit.usbl.position_from_phases_and_time_at_sea`, either ray-traced (``"ray-traced"``,
efficient to first order: its error covariance meets the bound of
:func:`usblkit.fisher.sea_per_auv_fisher_information` as the noise goes to 0) or with straight
rays (``"straight"``, the paper's model: biased by refraction).

Statistics per point and AUV: bias, covariance, and the ratio of the mean squared deviation
from the mean, averaged over the AUVs, to the bound's trace; its standard error from the
sample of ‖e - mean‖² (the same estimator as :mod:`usblkit.montecarlo`). The mean squared
error including the bias is reported too (what a straight-ray processor pays).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import ocean, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis
from usblkit.fisher import SeaNoise, sea_per_auv_fisher_information
from usblkit.montecarlo.streams import block_generator
from usblkit.vocab import RayModel

__all__ = ["Processor", "SeaTrialResult", "run_sea_trials"]

Processor = RayModel


@dataclass(frozen=True)
class SeaTrialResult:
    """Monte Carlo statistics of the at-sea fix over P geometries of m AUVs (3-D errors).

    Attributes
    ----------
    processor : str
    n_samples, seed : int
    auv_xyz : ndarray, shape (P, m, 3)
    n_valid : ndarray of int, shape (P, m)
    bias : ndarray, shape (P, m, 3)
        Mean error [m].
    covariance : ndarray, shape (P, m, 3, 3)
        Sample covariance (ddof = 1) [m²].
    bound_covariance : ndarray, shape (P, m, 3, 3)
        J⁻¹ with the nuisance terms [m²].
    point_error_sq : ndarray, shape (P,)
        Mean over AUVs of trace(covariance) [m²].
    mean_square_error : ndarray, shape (P,)
        Mean over AUVs of E|e|² (bias included) [m²].
    bound : ndarray, shape (P,)
        Mean over AUVs of trace(bound_covariance) [m²].
    ratio, ratio_std_error : ndarray, shape (P,)
        point_error_sq / bound and its standard error.
    n_failed : ndarray of int, shape (P,)
        Samples without a fix (direction at or above the horizon, ray turned), all AUVs.
    """

    processor: str
    n_samples: int
    seed: int
    auv_xyz: FloatArray
    n_valid: np.ndarray
    bias: FloatArray
    covariance: FloatArray
    bound_covariance: FloatArray
    point_error_sq: FloatArray
    mean_square_error: FloatArray
    bound: FloatArray
    ratio: FloatArray
    ratio_std_error: FloatArray
    n_failed: np.ndarray


def _draw_errors(
    *,
    auv: FloatArray,
    antenna: FloatArray,
    attitude: tuple[float, float, float],
    installation: usbl.Installation,
    noise: SeaNoise,
    profile: ocean.SoundSpeedProfile,
    frequency: float,
    spacing: float,
    processor: Processor,
    n: int,
    rng: np.random.Generator,
) -> FloatArray:
    """Errors fix - truth of n samples at every point, shape (n, P, m, 3) (NaN: no fix)."""
    roll, pitch, heading = attitude
    d_att = rng.standard_normal((n, 1, 3)) * [noise.roll_pitch, noise.roll_pitch, noise.heading]
    d_mis = rng.standard_normal((n, 1, 3)) * noise.misalignment
    d_c = rng.standard_normal((n, 1)) * noise.sound_speed
    R_wb = usbl.rotation_matrix(
        roll=roll + d_att[..., 0], pitch=pitch + d_att[..., 1], yaw=heading + d_att[..., 2]
    )
    mis = np.asarray(installation.misalignment) + d_mis
    R_ba = usbl.rotation_matrix(roll=mis[..., 0], pitch=mis[..., 1], yaw=mis[..., 2])
    lever = np.asarray(installation.lever_arm)
    position = antenna + np.array([1.0, 1.0, -1.0]) * (R_wb @ lever)
    pose = usbl.ArrayPose(position=position, rotation=R_wb @ R_ba)
    kw: dict[str, Any] = {"frequency": frequency, "spacing": spacing, "profile": profile}
    m = usbl.measurements_from_pose(pose, auv, speed_offset=d_c, **kw)
    dphi = m.phase_differences + noise.phase * rng.standard_normal(m.phase_differences.shape)
    T = m.travel_time + 0.5 * noise.timing * rng.standard_normal(m.travel_time.shape)
    fix = usbl.position_from_phases_and_time_at_sea(
        dphi, np.maximum(T, 0.0), antenna_xyz=antenna, roll=roll, pitch=pitch, heading=heading,
        installation=installation, straight_rays=processor == "straight", **kw,
    )  # fmt: skip
    return fix - auv


def run_sea_trials(
    auv_xyz: ArrayLike,
    *,
    antenna_xyz: ArrayLike,
    frequency: float,
    spacing: float,
    profile: ocean.SoundSpeedProfile,
    noise: SeaNoise,
    roll: float = 0.0,
    pitch: float = 0.0,
    heading: float = 0.0,
    installation: usbl.Installation | None = None,
    processor: Processor = "ray-traced",
    n_samples: int = 500,
    seed: int = 0,
    block_size: int = 4096,
) -> SeaTrialResult:
    """Monte Carlo of the one-AUV-at-a-time at-sea fix (module docstring) next to its bound.

    Parameters
    ----------
    auv_xyz : array_like, shape (P, m, 3) or (m, 3)
        True AUV positions (east, north, depth) [m].
    antenna_xyz : array_like, shape (P, 3) or (3,)
        GNSS antenna [m].
    frequency, spacing : float
        [Hz], [m].
    profile : usblkit.ocean.SoundSpeedProfile
        The nominal profile (truth = nominal + a drawn offset).
    noise : usblkit.fisher.SeaNoise
        phase > 0 and timing > 0 (3 measurements for 3 unknowns).
    roll, pitch, heading : float
        Reported attitude [rad].
    installation : usblkit.usbl.Installation, optional
        Nominal misalignment and lever arm.
    processor : {"ray-traced", "straight"}
    n_samples : int
        >= 2 samples per point.
    seed : int
        Root of ``numpy.random.SeedSequence``; block j of ``block_size`` samples uses
        ``block_generator(seed, j)``.
    block_size : int
        Samples per block (memory); with the seed it defines the draws.

    Returns
    -------
    SeaTrialResult
    """
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    auv = auv[None] if auv.ndim == 2 else auv
    if auv.ndim != 3:
        raise ValueError(f"auv_xyz must have shape (P, m, 3) or (m, 3); got {auv.shape}")
    ant = check_last_axis("antenna_xyz", as_float_array("antenna_xyz", antenna_xyz), 3)
    ant = np.broadcast_to(ant, (auv.shape[0], 3))
    if processor not in ("ray-traced", "straight"):
        raise ValueError(f"processor must be one of 'ray-traced', 'straight'; got {processor!r}")
    if noise.phase <= 0.0 or noise.timing <= 0.0:
        raise ValueError(
            "noise.phase and noise.timing must be > 0 (the 3-D fix needs phases and a range); "
            f"got phase={noise.phase:g}, timing={noise.timing:g}"
        )
    if int(n_samples) < 2 or int(block_size) < 1:
        raise ValueError(
            f"n_samples must be >= 2 and block_size >= 1; got {n_samples}, {block_size}"
        )
    inst = installation or usbl.Installation()
    kw: dict[str, Any] = {"frequency": frequency, "spacing": spacing, "profile": profile}
    J = sea_per_auv_fisher_information(
        ant, auv, noise=noise, roll=roll, pitch=pitch, heading=heading, installation=inst, **kw
    )
    bound_cov = np.asarray(np.linalg.inv(J), dtype=float)
    n = int(n_samples)
    n_blocks = -(-n // int(block_size))
    errors = np.concatenate(
        [
            _draw_errors(
                auv=auv,
                antenna=ant,
                attitude=(roll, pitch, heading),
                installation=inst,
                noise=noise,
                processor=processor,
                n=min(block_size, n - j * block_size),
                rng=block_generator(seed, j),
                **kw,
            )  # fmt: skip
            for j in range(n_blocks)
        ]
    )  # (n, P, m, 3): a loop over blocks of samples, not over samples
    return _statistics(errors, bound_cov, auv, processor=processor, seed=seed)


def _statistics(
    e: FloatArray, bound_cov: FloatArray, auv: FloatArray, *, processor: str, seed: int
) -> SeaTrialResult:
    ok = np.all(np.isfinite(e), axis=(-1, -2))  # (n, P): every AUV of the sample has a fix
    n_valid = ok.sum(axis=0)
    w = ok[..., None, None]
    ez = np.where(w, e, 0.0)
    cnt = n_valid[:, None, None].astype(float)
    mean = ez.sum(axis=0) / cnt
    d = np.where(w, e - mean, 0.0)
    cov = np.einsum("npmi,npmj->pmij", d, d) / (cnt[..., None] - 1.0)
    d2 = np.where(ok, np.mean(np.sum(d * d, axis=-1), axis=-1), np.nan)  # (n, P)
    pe = np.nanmean(d2, axis=0) * n_valid / (n_valid - 1.0)
    mse = np.nanmean(np.where(ok, np.mean(np.sum(ez * ez, axis=-1), axis=-1), np.nan), axis=0)
    bound = np.mean(np.trace(bound_cov, axis1=-2, axis2=-1), axis=-1)
    se = np.nanstd(d2, axis=0, ddof=1) / np.sqrt(n_valid) / bound
    return SeaTrialResult(
        processor=processor,
        n_samples=int(e.shape[0]),
        seed=int(seed),
        auv_xyz=auv,
        n_valid=np.broadcast_to(n_valid[:, None], auv.shape[:2]).copy(),
        bias=mean,
        covariance=cov,
        bound_covariance=bound_cov,
        point_error_sq=pe,
        mean_square_error=mse,
        bound=bound,
        ratio=pe / bound,
        ratio_std_error=se,
        n_failed=(e.shape[0] - n_valid).astype(int),
    )
