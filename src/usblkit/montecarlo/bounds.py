r"""The Cramér–Rao bound each estimator of the Monte Carlo should meet (SPEC §3).

One function per estimator, all with the signature of :data:`BoundModel`, collected in
:data:`BOUND_MODELS` (name -> function, for the paper's estimators of
:data:`usblkit.vocab.ESTIMATORS`; a model registered since brings its own bound);
:func:`bound_covariance` validates its arguments and dispatches through that table.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Protocol

import numpy as np

from usblkit import fisher
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.montecarlo.geometry import relative
from usblkit.usbl import UsblArray
from usblkit.vocab import Estimator

__all__ = ["BOUND_MODELS", "BoundModel", "bound_covariance", "check_estimator"]


class BoundModel(Protocol):
    """A bound: (offsets q (..., m, 2), depths z (..., m)) -> covariance (..., E, 2, 2) [m²]."""

    def __call__(
        self,
        q: FloatArray,
        z: FloatArray,
        *,
        array: UsblArray,
        phase_noise: float,
        range_noise: float,
    ) -> FloatArray: ...


def check_estimator(estimator: str) -> None:
    """``ValueError`` unless ``estimator`` is one of the paper's estimators (those with a bound
    here, :data:`BOUND_MODELS`; an estimator registered since brings its own bound)."""
    if estimator not in BOUND_MODELS:
        names = ", ".join(BOUND_MODELS)
        raise ValueError(f"estimator must be one of {names}; got {estimator!r}")


def _fisher_geometry(q: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
    """USV at the origin and AUV positions (q, z) for :mod:`usblkit.fisher`."""
    return np.zeros((*q.shape[:-2], 2)), np.concatenate([q, z[..., None]], axis=-1)


def known_depth_bound(
    q: FloatArray,
    z: FloatArray,
    *,
    array: UsblArray,
    phase_noise: float,
    range_noise: float,
) -> FloatArray:
    r"""Per-AUV CRLB :math:`J_k^{-1} = (\sigma^2 S^2/K^2)[I + (S^2 + z^2) q q^T/z^4]` [m²]."""
    origin, xyz = _fisher_geometry(q, z)
    J_k = fisher.per_auv_fisher_information(origin, xyz, array=array, phase_noise=phase_noise)
    return fisher.per_auv_crlb(J_k)


def range_bound(
    q: FloatArray,
    z: FloatArray,
    *,
    array: UsblArray,
    phase_noise: float,
    range_noise: float,
) -> FloatArray:
    r"""Per-AUV :math:`C = (\sigma^2 S^2/K^2) I + \sigma_S^2 q q^T/S^2` [m²] (phases + range)."""
    K = array.wavenumber_spacing
    sigma, sigma_S = phase_noise, range_noise
    u, v = q[..., 0], q[..., 1]
    S2 = u * u + v * v + z * z
    c0 = sigma * sigma * S2 / (K * K)
    w = sigma_S * sigma_S / S2
    out = np.empty((*u.shape, 2, 2))
    out[..., 0, 0], out[..., 1, 1] = c0 + w * u * u, c0 + w * v * v
    out[..., 0, 1] = out[..., 1, 0] = w * u * v
    return out


def shared_offset_bound(
    q: FloatArray,
    z: FloatArray,
    *,
    array: UsblArray,
    phase_noise: float,
    range_noise: float,
) -> FloatArray:
    r""":math:`J_m^{-1}`, :math:`J_m = \sum_k J_k` (Eq. (27) of [1], corrected), (..., 1, 2, 2)."""
    origin, xyz = _fisher_geometry(q, z)
    J_m = fisher.fisher_information(origin, xyz, array=array, phase_noise=phase_noise)
    return fisher.crlb(J_m)[..., None, :, :]


#: Estimator name -> its bound.
BOUND_MODELS: Mapping[Estimator, BoundModel] = MappingProxyType(
    {
        "known-depth": known_depth_bound,
        "range": range_bound,
        "shared-offset": shared_offset_bound,
    }
)


def bound_covariance(
    auv_xyz: ArrayLike,
    *,
    estimator: Estimator,
    array: UsblArray,
    phase_noise: float,
    timing_noise: float = 0.0,
    usv_xy: ArrayLike | None = None,
) -> FloatArray:
    r"""The CRLB covariance each estimator should meet [m²].

    ``"known-depth"`` (per AUV, SPEC §3):

    .. math:: J_k^{-1} = \frac{\sigma^2 S^2}{K^2}\Big[I + \frac{S^2 + z^2}{z^4}\,q q^T\Big]

    (the inverse of :math:`J_k = (K^2/\sigma^2 S^2)[I - (1 - \sin^4\gamma)\hat u\hat u^T]`,
    written without :math:`\hat u` so that it holds at p = 0). ``"range"`` (per AUV; phases and
    slant range, depth unknown):

    .. math:: C = \frac{\sigma^2 S^2}{K^2} I + \sigma_S^2 \frac{q q^T}{S^2},
              \quad \sigma_S = c\,\sigma_t/2,

    the horizontal block of :math:`G\,\mathrm{diag}(\sigma^2, \sigma^2, \sigma_S^2)\,G^T`,
    G the Jacobian of the (one-to-one) map (Delta phi_x, Delta phi_y, S) -> (x, y, z).
    ``"shared-offset"``: :math:`J_m^{-1}`, :math:`J_m = \sum_k J_k` (Eq. (27) of [1], corrected
    off-diagonal, SPEC §3).

    Parameters
    ----------
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m], z > 0.
    estimator : {"known-depth", "range", "shared-offset"}
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad], > 0.
    timing_noise : float
        sigma_t of the round-trip time [s], >= 0 (``"range"`` only).
    usv_xy : array_like, shape (..., 2), optional
        USV position [m]; default the origin.

    Returns
    -------
    ndarray
        (..., m, 2, 2) for the per-AUV estimators, (..., 1, 2, 2) for ``"shared-offset"``.
    """
    check_estimator(estimator)
    if not isinstance(array, UsblArray):
        raise ValueError(f"array must be a UsblArray; got {type(array).__name__}")
    sigma = float(check_positive("phase_noise", phase_noise, unit="rad"))
    tau_sigma = float(check_nonnegative("timing_noise", timing_noise, unit="s"))
    sigma_S = array.sound_speed * tau_sigma / 2
    q, z = relative(auv_xyz, usv_xy)
    return BOUND_MODELS[estimator](q, z, array=array, phase_noise=sigma, range_noise=sigma_S)
