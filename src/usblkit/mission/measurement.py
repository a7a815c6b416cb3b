r"""USBL measurements of a mission: the link budget grid, the simulated fix and its model.

* :func:`link_geometry` (vectorized over every step and AUV): slant range, echo margin
  (Eq. 1) and phase σ (``sigma_model="snr"``: :func:`usblkit.acoustics.phase_noise_from_snr`
  of SNR = EM + DT), and the measurement Jacobian and noise at the TRUE state for the PCRLB.
* :class:`FixSensor`: one fix by :func:`usblkit.usbl.simulate_measurements` with every noise
  of the measurement model (GPS, heading, depth, timing; fresh draws per fix).
* :func:`usbl_measurement_model`: the predicted measurement h(p), its Jacobian and effective
  noise covariance, Eqs. (13)-(15) of [1] rotated by the USV heading. The filter of
  :mod:`usblkit.mission.estimation` calls this public function for every fix.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from usblkit import usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.mission.config import FixModel

__all__ = [
    "Fix",
    "FixSensor",
    "LinkGeometry",
    "Sensor",
    "link_geometry",
    "usbl_measurement_model",
]

_QUIET = usbl.MeasurementNoise()


# over 80 lines by its docstring only (the model, its nuisance terms and 8 documented
# parameters); the body is ~35 lines of elementwise arithmetic.
def usbl_measurement_model(
    auv_xy: ArrayLike,
    *,
    usv_xy: ArrayLike,
    heading: ArrayLike,
    depth: ArrayLike,
    array: usbl.UsblArray,
    phase_noise: ArrayLike,
    range_noise: float | None = None,
    noise: usbl.MeasurementNoise = _QUIET,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Predicted USBL measurement of an AUV, its Jacobian and effective noise covariance.

    The measurement is the array-frame phase pair (and the slant range when ``range_noise`` is
    given), Eqs. (13)-(15) of [1] with the array rotated by the USV heading ψ:

    .. math:: h(p) = K\,R(-\psi)\,q/S, \quad q = p - g, \quad S = \sqrt{|q|^2 + z^2}

    with g the USV's GPS position and K = 2πfd/c
    (:attr:`usblkit.usbl.UsblArray.wavenumber_spacing`). H = ∂h/∂p = K R(-ψ) (S² I - q qᵀ)/S³
    (the rotated corrected Eqs. 25-26 of :func:`usblkit.fisher.measurement_jacobian`). The GPS
    position, reported heading and reported depth are noisy nuisance inputs; to first order they
    add

    .. math:: R = \mathrm{diag}(\sigma^2, \sigma^2[, \sigma_S^2]) + \sigma_g^2 G G^\mathsf{T}
              + \sigma_\psi^2 g_\psi g_\psi^\mathsf{T} + \sigma_z^2 g_z g_z^\mathsf{T},

    G = ∂h/∂g = -H, g_ψ = ∂h/∂ψ = (h_y, -h_x), g_z = ∂h/∂z = -K R(-ψ) q z/S³ (checked by
    finite differences in the tests). All inputs broadcast over a leading batch shape B; the
    arithmetic is elementwise, so one AUV (B = ()) costs a few tens of microseconds.

    Parameters
    ----------
    auv_xy : array_like, shape ``(*B, 2)``
        AUV horizontal position where the model is evaluated [m].
    usv_xy : array_like, shape ``(*B, 2)``
        USV position [m].
    heading : array_like, shape B
        USV heading ψ [rad], CCW from +x.
    depth : array_like, shape B
        AUV depth z [m], > 0.
    array : usblkit.usbl.UsblArray
        The array (f [Hz], d [m], c [m/s]); K = ``array.wavenumber_spacing``.
    phase_noise : array_like, shape B
        σ of each phase difference [rad], >= 0.
    range_noise : float, optional
        σ_S of the slant range [m]; None: phases only.
    noise : usblkit.usbl.MeasurementNoise
        Its ``gps`` σ_g [m] per axis, ``heading`` σ_ψ [rad] and ``depth`` σ_z [m] enter R (its
        ``phase`` and ``timing`` are the fix's ``phase_noise`` and ``range_noise``). Default:
        no nuisance noise.

    Returns
    -------
    h : ndarray, shape ``(*B, p)``
        Predicted measurement ([rad, rad] or [rad, rad, m]), p = 2 or 3.
    H : ndarray, shape ``(*B, p, 2)``
        ∂h/∂(x, y) of the AUV [rad/m; -].
    R : ndarray, shape ``(*B, p, p)``
        Effective measurement covariance.
    """
    K = array.wavenumber_spacing
    p, g = np.asarray(auv_xy, dtype=float), np.asarray(usv_xy, dtype=float)
    psi, z = np.asarray(heading, dtype=float), np.asarray(depth, dtype=float)
    sig = np.asarray(phase_noise, dtype=float)
    B = np.broadcast_shapes(p.shape[:-1], g.shape[:-1], psi.shape, z.shape, sig.shape)
    u, v = p[..., 0] - g[..., 0], p[..., 1] - g[..., 1]
    S2 = u * u + v * v + z * z
    S = np.sqrt(S2)
    c, s = np.cos(psi), np.sin(psi)
    ua, va = c * u + s * v, -s * u + c * v  # array-frame offset R(-psi) q
    h0, h1 = K * ua / S, K * va / S
    w = K / (S2 * S)
    # world Jacobian d(K q/S)/dp = (K/S^3)(S^2 I - q q^T), then rotated by R(-psi)
    a00, a01, a11 = w * (S2 - u * u), -w * u * v, w * (S2 - v * v)
    n = 2 if range_noise is None else 3
    h, gpsi, gz = np.zeros((*B, n)), np.zeros((*B, n)), np.zeros((*B, n))
    Hp = np.empty((*B, n, 2))
    h[..., 0], h[..., 1] = h0, h1
    Hp[..., 0, 0], Hp[..., 0, 1] = c * a00 + s * a01, c * a01 + s * a11
    Hp[..., 1, 0], Hp[..., 1, 1] = -s * a00 + c * a01, -s * a01 + c * a11
    gpsi[..., 0], gpsi[..., 1] = h1, -h0
    gz[..., 0], gz[..., 1] = -K * ua * z / (S2 * S), -K * va * z / (S2 * S)
    diag = [sig * sig, sig * sig]
    if range_noise is not None:
        h[..., 2] = S
        Hp[..., 2, 0], Hp[..., 2, 1] = u / S, v / S
        gz[..., 2] = z / S
        diag.append(float(range_noise) * float(range_noise))
    R = _effective_noise(diag, Hp, gpsi, gz, noise.gps, noise.heading, noise.depth)
    return h, Hp, R


def _effective_noise(
    diag: list[Any],
    G: FloatArray,
    gpsi: FloatArray,
    gz: FloatArray,
    gps_noise: float,
    heading_noise: float,
    depth_noise: float,
) -> FloatArray:
    """R = diag + σ_g² G Gᵀ + σ_ψ² g_ψ g_ψᵀ + σ_z² g_z g_zᵀ (terms with σ = 0 skipped)."""
    n = G.shape[-2]
    R = np.zeros((*G.shape[:-2], n, n))
    for i, d in enumerate(diag):
        R[..., i, i] = d
    if gps_noise:
        R += gps_noise * gps_noise * (G @ np.swapaxes(G, -1, -2))
    if heading_noise:
        R += heading_noise * heading_noise * (gpsi[..., :, None] * gpsi[..., None, :])
    if depth_noise:
        R += depth_noise * depth_noise * (gz[..., :, None] * gz[..., None, :])
    return R


@dataclass(frozen=True)
class LinkGeometry:
    """Geometry and link budget of every (step, AUV) pair, from :func:`link_geometry`.

    Attributes
    ----------
    slant_range : ndarray, shape (T, m)
        True slant range S [m].
    echo_margin : ndarray, shape (T, m)
        EM at S without fading (Eq. 1) [dB].
    sigma : ndarray, shape (T, m)
        Phase σ without fading [rad] (constant, or from the SNR EM + DT).
    jacobian : ndarray, shape (T, m, p, 2)
        ∂h/∂(x, y) at the true AUV position (for the PCRLB).
    noise : ndarray, shape (T, m, p, p)
        The nuisance (GPS, heading, depth) and range part of R at the truth; the phase part
        σ² of each fix is added per fix (:meth:`fix_information`).
    """

    slant_range: FloatArray
    echo_margin: FloatArray
    sigma: FloatArray
    jacobian: FloatArray
    noise: FloatArray

    def fix_information(self, n: int, k: int, sigma: float) -> tuple[FloatArray, FloatArray]:
        """(H (p, 4), R (p, p)) of a fix of AUV k at step n with phase σ, at the TRUE state."""
        p = self.jacobian.shape[-2]
        H = np.zeros((p, 4))
        H[:, :2] = self.jacobian[n, k]
        phase_block = np.zeros((p, p))
        phase_block[0, 0] = phase_block[1, 1] = 1.0
        return H, self.noise[n, k] + sigma**2 * phase_block


def link_geometry(
    true_position: FloatArray,
    usv_pose: FloatArray,
    *,
    link: LinkBudget,
    noise: usbl.MeasurementNoise,
    fix: FixModel,
    range_noise: float | None,
    array: usbl.UsblArray,
) -> LinkGeometry:
    """Slant range, echo margin, phase σ and true-state measurement model of every (step, AUV).

    Parameters
    ----------
    true_position : ndarray, shape (T, m, 3)
        True AUV positions [m].
    usv_pose : ndarray, shape (T, 3)
        USV poses (x [m], y [m], heading [rad]).
    link : usblkit.acoustics.LinkBudget
        The sonar equation's inputs.
    noise : usblkit.usbl.MeasurementNoise
        ``noise.phase`` is σ of ``sigma_model="constant"``; gps/heading/depth enter R.
    fix : usblkit.mission.config.FixModel
        Phase σ model (:meth:`~usblkit.mission.config.FixModel.phase_sigma`).
    range_noise : float or None
        σ_S [m] of the slant range (None: phases only).
    array : usblkit.usbl.UsblArray
        The USBL array.

    Returns
    -------
    LinkGeometry
    """
    pos = true_position
    d_xy = pos[..., :2] - usv_pose[:, None, :2]
    S = np.sqrt(np.sum(d_xy * d_xy, axis=-1) + pos[..., 2] ** 2)  # (T, m)
    em = link.echo_margin(S)
    sigma = fix.phase_sigma(S, link=link, noise=noise)
    _, H, R = usbl_measurement_model(
        pos[..., :2],
        usv_xy=usv_pose[:, None, :2],
        heading=usv_pose[:, None, 2],
        depth=pos[..., 2],
        array=array,
        phase_noise=0.0,
        range_noise=range_noise,
        noise=noise,
    )
    return LinkGeometry(slant_range=S, echo_margin=em, sigma=sigma, jacobian=H, noise=R)


@dataclass(frozen=True)
class Fix:
    """One simulated USBL fix: the measurement and the noisy inputs the filter uses.

    Attributes
    ----------
    z : ndarray, shape (p,)
        Array-frame phase pair [rad] (and the slant range [m] with timing noise).
    usv_xy : ndarray, shape (2,)
        The USV's GPS position [m].
    heading : float
        The USV's reported heading [rad].
    depth : float
        The AUV's reported depth [m].
    sigma : float
        Phase σ of this fix [rad].
    """

    z: FloatArray
    usv_xy: FloatArray
    heading: float
    depth: float
    sigma: float


class Sensor(Protocol):
    """What the filter bank and the interrogation cycle need of a fix sensor."""

    def measure(
        self, usv_pose: FloatArray, auv_xyz: FloatArray, sigma: float, rng: np.random.Generator
    ) -> Fix:
        """Simulate one fix."""
        ...

    def model(self, x: FloatArray, fix: Fix) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(h, H, R) of a fix at the state x."""
        ...


@dataclass(frozen=True)
class FixSensor:
    """Simulates fixes and evaluates their model (:func:`usbl_measurement_model`).

    Attributes
    ----------
    noise : usblkit.usbl.MeasurementNoise
        Measurement noise (``phase`` is replaced per fix by the fix's σ).
    range_noise : float or None
        σ_S [m] of the slant range; None: the filter uses the phases only.
    turnaround_delay : float
        Transponder turnaround delay τ [s].
    array : usblkit.usbl.UsblArray
        The USBL array.
    """

    noise: usbl.MeasurementNoise
    range_noise: float | None
    turnaround_delay: float
    array: usbl.UsblArray

    @functools.cached_property
    def constants(self) -> usbl.MeasurementConstants:
        """The validated constants of the fixes (checked once, not per fix)."""
        return usbl.MeasurementConstants.checked(
            noise=self.noise,
            array=self.array,
            turnaround_delay=self.turnaround_delay,
        )

    def measure(
        self, usv_pose: FloatArray, auv_xyz: FloatArray, sigma: float, rng: np.random.Generator
    ) -> Fix:
        """A fix of the AUV at ``auv_xyz`` (3,) from the USV at ``usv_pose`` (3,).

        Fresh draws of every noise per fix (:func:`usblkit.usbl.simulate_measurements`): fixes
        that share a step must not share GPS, heading, depth or timing errors.
        """
        # the model and draws of usbl.simulate_measurements, its checks done once (constants)
        usv_xy = np.asarray(usv_pose[:2], dtype=float)
        meas = usbl.measure_one(
            self.constants, usv_xy, np.asarray(auv_xyz, dtype=float), usv_pose[2], sigma, rng
        )
        z = meas.phase_differences[0]
        if self.range_noise is not None:
            z = np.append(z, meas.slant_range[0])
        return Fix(
            z=z,
            usv_xy=meas.usv_position,
            heading=float(meas.usv_heading),
            depth=float(meas.depth[0]),
            sigma=sigma,
        )

    def model(self, x: FloatArray, fix: Fix) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(h, H (p, 4), R) of ``fix`` at the state x = [x, y, b_x, b_y] (H zero on b)."""
        h, Hp, R = usbl_measurement_model(
            x[:2],
            usv_xy=fix.usv_xy,
            heading=fix.heading,
            depth=fix.depth,
            array=self.array,
            phase_noise=fix.sigma,
            range_noise=self.range_noise,
            noise=self.noise,
        )
        H = np.zeros((h.shape[-1], 4))
        H[:, :2] = Hp
        return h, H, R
