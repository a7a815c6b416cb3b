r"""USBL error budget at sea: position error per source vs slant range and elevation.

The fix is the standard USBL one: phases (direction) and the travel time (range) of one AUV
give its 3-D position, by ray tracing through the sound-speed profile
(:func:`usblkit.usbl.position_from_phases_and_time_at_sea`). For each source of error the
position error of that fix is

- a 1σ term, propagated exactly to first order through the at-sea Jacobian: with H = dh/dX
  (square, 3 × 3) the fix is X = h⁻¹(measurements) and a measurement perturbation G δν moves
  it by H⁻¹ G δν, so each source contributes P_s = H⁻¹ G_s Σ_s G_sᵀ H⁻ᵀ and the 1σ 3-D error
  is sqrt(trace P_s) (the sources are independent: the total is the root sum of squares,
  equal to sqrt(trace J⁻¹) of :func:`usblkit.fisher.sea_per_auv_fisher_information`);
- a bias: "refraction ignored" is the fix of a processor that assumes straight rays at the
  sound speed of the array (the paper's model) evaluated against ray-traced truth, exactly
  (no linearisation): ‖X_straight - X_true‖.

Sources: phase noise (the paper's sigma), timing noise (range), heading, roll/pitch,
misalignment residual (after calibration), sound-speed error (a uniform offset of the
profile), refraction ignored. Errors are also given as a percentage of the slant range, the
form in which USBL makers state accuracy.

Geometry: the AUV at slant range S and elevation e (depression angle of the straight line
below the horizontal) from the array: horizontal distance S cos e, depth z_a + S sin e.
Points in a shadow zone of the profile (no direct ray) or below its deepest node (the
seabed of a shallow-water cast) are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import ocean, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_range
from usblkit.fisher import SeaNoise, sea_nuisance_jacobian

__all__ = ["ILLUSTRATIVE_NOISE", "SOURCES", "ErrorBudget", "error_budget"]

#: Illustrative 1σ values of a survey-grade installation (not from the paper, which has only
#: the phase noise): AHRS heading 0.1°, roll/pitch 0.05°, misalignment residual after a
#: calibration 0.1° per axis, a profile 1 m/s off, and a 0.1 ms round-trip timing jitter.
#: Radians, m/s and s; the phase noise comes from the scenario.
ILLUSTRATIVE_NOISE = {
    "timing": 1e-4,
    "heading": float(np.radians(0.1)),
    "roll_pitch": float(np.radians(0.05)),
    "misalignment": float(np.radians(0.1)),
    "sound_speed": 1.0,
}

#: the error sources, in the order of :attr:`ErrorBudget.sigma`
SOURCES = (
    "phase noise",
    "timing noise",
    "heading",
    "roll/pitch",
    "misalignment residual",
    "sound-speed error",
    "refraction ignored",
)


@dataclass(frozen=True)
class ErrorBudget:
    """Position error of a one-AUV USBL fix per source on a (elevation, slant range) grid.

    Attributes
    ----------
    slant_range : ndarray, shape (n_s,)
        S [m].
    elevation : ndarray, shape (n_e,)
        e [rad] below the horizontal.
    sigma : ndarray, shape (n_sources, n_e, n_s)
        1σ 3-D position error of each source [m] (0 for the deterministic bias).
    bias : ndarray, shape (n_sources, n_e, n_s)
        Deterministic 3-D position bias [m] (refraction ignored; 0 for the random sources).
    sources : tuple of str
        :data:`SOURCES`.
    profile_name : str
        The sound-speed profile.
    array_depth : float
        [m].
    """

    slant_range: FloatArray
    elevation: FloatArray
    sigma: FloatArray
    bias: FloatArray
    sources: tuple[str, ...]
    profile_name: str
    array_depth: float

    @property
    def total_sigma(self) -> FloatArray:
        """Root sum of squares of the 1σ terms, shape (n_e, n_s) [m]."""
        return np.sqrt(np.sum(self.sigma**2, axis=0))

    @property
    def percent_sigma(self) -> FloatArray:
        """sigma as % of the slant range."""
        return 100.0 * self.sigma / self.slant_range

    @property
    def percent_bias(self) -> FloatArray:
        """bias as % of the slant range."""
        return 100.0 * self.bias / self.slant_range

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays (NaN where shadowed or below the profile)."""
        return {
            "profile": self.profile_name,
            "array_depth_m": self.array_depth,
            "slant_range_m": self.slant_range.tolist(),
            "elevation_deg": np.round(np.degrees(self.elevation), 9).tolist(),
            "sources": {
                name: {"sigma_m": self.sigma[k].tolist(), "bias_m": self.bias[k].tolist()}
                for k, name in enumerate(self.sources)
            },
            "total_sigma_m": self.total_sigma.tolist(),
        }

    def at(self, *, slant_range: float, elevation: float) -> dict[str, dict[str, float]]:
        """Each source's sigma and bias [m, %] at the grid point nearest (S [m], e [rad])."""
        i = int(np.argmin(np.abs(self.elevation - elevation)))
        j = int(np.argmin(np.abs(self.slant_range - slant_range)))
        S = float(self.slant_range[j])
        out = {}
        names = (*self.sources, "total (ray-traced fix)")
        sig = [*self.sigma[:, i, j], self.total_sigma[i, j]]
        bia = [*self.bias[:, i, j], 0.0]
        for name, s, b in zip(names, sig, bia, strict=True):
            s, b = float(s), float(b)
            out[name] = {
                "sigma_m": s,
                "bias_m": b,
                "sigma_percent": 100.0 * s / S,
                "bias_percent": 100.0 * b / S,
            }
        return out

    def rows(self) -> list[dict[str, Any]]:
        """Long-format table: one row per (source, elevation, slant range), plus the total."""
        out: list[dict[str, Any]] = []
        names = (*self.sources, "total (ray-traced fix)")
        sig = np.concatenate([self.sigma, self.total_sigma[None]], axis=0)
        bia = np.concatenate([self.bias, np.zeros_like(self.total_sigma)[None]], axis=0)
        E, S = np.meshgrid(np.round(np.degrees(self.elevation), 9), self.slant_range, indexing="ij")
        for k, name in enumerate(names):
            for (i, j), s in np.ndenumerate(sig[k]):
                out.append(
                    {
                        "source": name,
                        "elevation_deg": float(E[i, j]),
                        "slant_range_m": float(S[i, j]),
                        "sigma_m": float(s),
                        "bias_m": float(bia[k, i, j]),
                        "sigma_percent_of_slant_range": float(100.0 * s / S[i, j]),
                        "bias_percent_of_slant_range": float(100.0 * bia[k, i, j] / S[i, j]),
                    }
                )
        return out


def error_budget(
    *,
    slant_range: ArrayLike,
    elevation: ArrayLike,
    profile: ocean.SoundSpeedProfile,
    noise: SeaNoise,
    array: usbl.UsblArray,
    array_depth: float = 0.0,
    attitude: usbl.Attitude | None = None,
    installation: usbl.Installation | None = None,
) -> ErrorBudget:
    """Error budget of the one-AUV USBL fix (see the module docstring for the model).

    Parameters
    ----------
    slant_range : array_like, shape (n_s,)
        S [m], > 0.
    elevation : array_like, shape (n_e,)
        e [rad], in (0, pi/2].
    profile : usblkit.ocean.SoundSpeedProfile
        The water (truth, and the ray-traced processor's model).
    noise : usblkit.fisher.SeaNoise
        1σ of each random source (phase > 0 or timing > 0 not required: a 0 source is 0).
    array : usblkit.usbl.UsblArray
        f [Hz], d [m] (K from c at the array's depth in ``profile``).
    array_depth : float
        z_a [m] of the array (inside the profile); the AUV is at z_a + S sin e.
    attitude : usblkit.usbl.Attitude, optional
        Nominal attitude (roll, pitch, heading) [rad], scalars; default level, heading 0.
    installation : usblkit.usbl.Installation, optional
        Nominal misalignment (the residual is ``noise.misalignment``) and lever arm.

    Returns
    -------
    ErrorBudget
    """
    S = check_range("slant_range", slant_range, lo=0.0, lo_open=True, unit="m").reshape(-1)
    e = check_range("elevation", elevation, lo=0.0, hi=np.pi / 2, lo_open=True, unit="rad")
    e = e.reshape(-1)
    za = float(profile.check_depth("array_depth", array_depth))
    Eg, Sg = np.meshgrid(e, S, indexing="ij")
    p = Sg * np.cos(Eg)
    z = za + Sg * np.sin(Eg)
    outside = z > profile.depth[-1]  # below the profile (the seabed of a shallow cast)
    z = np.where(outside, za + 1.0, z)
    # the antenna above the array so that the array (with the lever arm) is at z_a, x = y = 0
    inst = installation or usbl.Installation()
    att = attitude or usbl.Attitude()
    pose0 = usbl.array_pose(np.zeros(3), attitude=att, installation=inst)
    antenna = -pose0.position + np.array([0.0, 0.0, za])
    shadow = _shadow(profile, za, z, p) | outside
    pp = np.where(shadow, 1.0, p)
    zz = np.where(shadow, za + 1.0, z)
    auv = np.stack([pp, np.zeros_like(pp), zz], axis=-1)[..., None, :]  # (n_e, n_s, 1, 3)
    kw: dict[str, Any] = {
        "array": array, "profile": profile, "attitude": att, "installation": inst,
    }  # fmt: skip
    jac = usbl.sea_jacobian(antenna, auv, **kw)
    Hi = np.linalg.inv(jac.auv_position[..., 0, :, :])  # (n_e, n_s, 3, 3)
    G = sea_nuisance_jacobian(jac)[..., 0, :, :]  # (n_e, n_s, 3, 7)
    eye = np.eye(3)
    columns = {  # source -> (measurement-space perturbation columns, their sigmas)
        "phase noise": (eye[:, :2], [noise.phase] * 2),
        "timing noise": (eye[:, 2:], [0.5 * noise.timing]),
        "heading": (G[..., 2:3], [noise.heading]),
        "roll/pitch": (G[..., 0:2], [noise.roll_pitch] * 2),
        "misalignment residual": (G[..., 3:6], [noise.misalignment] * 3),
        "sound-speed error": (G[..., 6:7], [noise.sound_speed]),
    }
    sigma = np.zeros((len(SOURCES), *Eg.shape))
    for k, name in enumerate(SOURCES[:-1]):
        cols, sig = columns[name]
        D = Hi @ (cols * np.asarray(sig))  # (..., 3, n) error per unit-variance draw
        sigma[k] = np.sqrt(np.sum(D * D, axis=(-2, -1)))
    bias = np.zeros_like(sigma)
    bias[-1] = _refraction_bias(antenna, auv, kw)
    sigma[:, shadow] = np.nan
    bias[:, shadow] = np.nan
    return ErrorBudget(
        slant_range=S,
        elevation=e,
        sigma=sigma,
        bias=bias,
        sources=SOURCES,
        profile_name=profile.name,
        array_depth=za,
    )


def _shadow(
    profile: ocean.SoundSpeedProfile, za: float, z: FloatArray, p: FloatArray
) -> FloatArray:
    """True where no direct ray from the array depth reaches (p, z)."""
    ray = ocean.eigenray(profile, source_depth=za, receiver_depth=z, horizontal_distance=p)
    return np.asarray(ray.status != ocean.RayStatus.OK)


def _refraction_bias(antenna: FloatArray, auv: FloatArray, kw: dict[str, Any]) -> FloatArray:
    """|straight-ray fix - truth| [m] from the noise-free measurements (exact, no linearising)."""
    m = usbl.sea_measurements(antenna, auv, **kw)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=antenna, straight_rays=True, **kw
    )
    return np.linalg.norm(fix - auv, axis=-1)[..., 0]
