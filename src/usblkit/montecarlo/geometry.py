"""Geometry of a Monte Carlo run: the AUV positions of its points and their nominal quantities.

:func:`ring_geometry` builds the §4.2 rings; :func:`resolve_geometry` validates either form of
geometry that :func:`usblkit.montecarlo.run_trials` accepts; :func:`nominal_geometry` computes,
once per run, every quantity of the true geometry that the estimator kernels need (offsets,
slant ranges, direction cosines, per-AUV Fisher information and its inverse summed over the
AUVs), laid out (AUV, point, 1) so that a block's points are a slice and the per-sample axis
broadcasts.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.formation import optimal_azimuths, ring

__all__ = [
    "NominalGeometry",
    "TrialGeometry",
    "as_int",
    "nominal_geometry",
    "resolve_geometry",
    "ring_geometry",
]


def as_int(name: str, value: Any, lo: int) -> int:
    """``value`` as an int >= ``lo``, else ``ValueError`` naming ``name`` and the range."""
    try:
        i = operator.index(value)
    except TypeError as exc:
        raise ValueError(f"{name} must be an integer in [{lo}, inf); got {value!r}") from exc
    if i < lo:
        raise ValueError(f"{name} must be an integer in [{lo}, inf); got {i}")
    return i


def ring_geometry(
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    *,
    n_auv: int = 1,
    azimuths: ArrayLike | None = None,
) -> FloatArray:
    """AUV positions of a run's points: m AUVs at distance p and depth z around the USV.

    Parameters
    ----------
    horizontal_distance : array_like, shape (P,) or scalar
        p [m], >= 0: every AUV's horizontal distance from the USV (at the origin).
    depth : array_like, shape (P,) or scalar
        z [m], > 0, broadcast against ``horizontal_distance``.
    n_auv : int
        m >= 1, used when ``azimuths`` is None.
    azimuths : array_like, shape (m,), optional
        AUV azimuths [rad] (CCW from +x); default ``formation.optimal_azimuths(m)``.

    Returns
    -------
    ndarray, shape (P, m, 3)
        (p cos phi_k, p sin phi_k, z) [m].
    """
    p = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    z = check_positive("depth", depth, unit="m")
    if azimuths is None:
        m = as_int("n_auv", n_auv, 1)
        phi = optimal_azimuths(m)
    else:
        phi = as_float_array("azimuths", azimuths).reshape(-1)
        if phi.size < 1:
            raise ValueError("azimuths must hold at least one angle; got an empty array")
    p, z = np.broadcast_arrays(np.atleast_1d(p), np.atleast_1d(z))
    if p.ndim != 1:
        raise ValueError(
            f"horizontal_distance and depth must be scalars or 1-D; got shape {p.shape}"
        )
    return ring(azimuths=phi, horizontal_distance=p[:, None], depth=z[:, None])


def relative(auv_xyz: ArrayLike, usv_xy: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
    """Horizontal offsets AUV - USV (..., m, 2) [m] and depths (..., m) [m] (z > 0 checked)."""
    xyz = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if xyz.ndim < 2:
        raise ValueError(f"auv_xyz must have shape (..., m, 3); got shape {xyz.shape}")
    z = xyz[..., 2]
    if np.any(z <= 0):
        raise ValueError(f"auv_xyz depth (z) must be in (0, inf) m; got {z[z <= 0].flat[0]:g}")
    q = xyz[..., :2]
    if usv_xy is not None:
        usv = check_last_axis("usv_xy", as_float_array("usv_xy", usv_xy), 2)
        q = q - usv[..., None, :]
    return q, np.broadcast_to(z, q.shape[:-1])


def resolve_geometry(
    horizontal_distance: ArrayLike | None,
    depth: ArrayLike | None,
    *,
    n_auv: int | None,
    azimuths: ArrayLike | None,
    auv_xyz: ArrayLike | None,
    usv_xy: ArrayLike | None,
) -> tuple[FloatArray, FloatArray]:
    """The AUV positions (P, m, 3) and USV positions (P, 2) [m] of a run (see ``run_trials``).

    Either a ring (``horizontal_distance``, ``depth``, ``n_auv`` or ``azimuths``; USV at the
    origin) or explicit ``auv_xyz`` with optional ``usv_xy``; a mix raises ``ValueError``.
    """
    if auv_xyz is not None:
        if horizontal_distance is not None or depth is not None or azimuths is not None:
            raise ValueError(
                "auv_xyz excludes horizontal_distance, depth and azimuths; pass one geometry"
            )
        xyz = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
        if xyz.ndim == 2:
            xyz = xyz[None]
        if xyz.ndim != 3:
            raise ValueError(f"auv_xyz must have shape (m, 3) or (P, m, 3); got {xyz.shape}")
        usv = np.zeros((xyz.shape[0], 2))
        if usv_xy is not None:
            usv = check_last_axis("usv_xy", as_float_array("usv_xy", usv_xy), 2)
            usv = np.broadcast_to(usv, (xyz.shape[0], 2)).copy()
    else:
        if horizontal_distance is None or depth is None:
            raise ValueError("pass horizontal_distance and depth (ring geometry) or auv_xyz")
        if usv_xy is not None:
            raise ValueError("usv_xy is only for explicit auv_xyz (rings have the USV at 0)")
        if n_auv is not None:
            m_req = as_int("n_auv", n_auv, 1)
            if azimuths is not None and np.size(azimuths) != m_req:
                raise ValueError(
                    f"n_auv must match the number of azimuths; got n_auv={m_req} with "
                    f"{np.size(azimuths)} azimuths"
                )
        xyz = ring_geometry(
            horizontal_distance, depth, n_auv=1 if n_auv is None else n_auv, azimuths=azimuths
        )
        usv = np.zeros((xyz.shape[0], 2))
    if xyz.shape[0] < 1 or xyz.shape[1] < 1:
        raise ValueError(f"the batch must hold at least one point and one AUV; got {xyz.shape}")
    return xyz, usv


@dataclass(frozen=True, eq=False)
class TrialGeometry:
    """The P geometries ("points") of a Monte Carlo run, validated.

    Build it with :meth:`ring` (m AUVs on a ring around the USV at the origin, §4.2 of [1]) or
    :meth:`of` (explicit positions).
    """

    auv_xyz: FloatArray  #: (P, m, 3) AUV positions (east, north, depth) [m], z > 0
    usv_xy: FloatArray  #: (P, 2) USV positions [m]

    @classmethod
    def ring(
        cls,
        horizontal_distance: ArrayLike,
        depth: ArrayLike,
        *,
        n_auv: int | None = None,
        azimuths: ArrayLike | None = None,
    ) -> TrialGeometry:
        """Rings of :func:`ring_geometry` (p [m] >= 0, z [m] > 0, m AUVs or their azimuths)."""
        xyz, usv = resolve_geometry(
            horizontal_distance, depth, n_auv=n_auv, azimuths=azimuths, auv_xyz=None, usv_xy=None
        )
        return cls(xyz, usv)

    @classmethod
    def of(cls, auv_xyz: ArrayLike, usv_xy: ArrayLike | None = None) -> TrialGeometry:
        """Explicit AUV positions (m, 3) or (P, m, 3) [m] and USV positions (2,) or (P, 2) [m]
        (default the origin)."""
        xyz, usv = resolve_geometry(
            None, None, n_auv=None, azimuths=None, auv_xyz=auv_xyz, usv_xy=usv_xy
        )
        return cls(xyz, usv)


@dataclass(frozen=True)
class NominalGeometry:
    """The true geometry of a run's points as the kernels read it.

    Per-AUV arrays have shape (m, P, 1) (C-contiguous: a block of points is a slice, the
    trailing axis broadcasts over samples); per-point arrays (P, 1). Information is in units
    of K²/sigma² (its inverse in sigma²/K²), i.e. that of direction cosines with unit noise.
    """

    offset_x: FloatArray  #: (m, P, 1) horizontal offset AUV - USV, x [m]
    offset_y: FloatArray  #: (m, P, 1) horizontal offset AUV - USV, y [m]
    depth: FloatArray  #: (m, P, 1) z [m]
    slant_range: FloatArray  #: (m, P, 1) S [m]
    cos_x: FloatArray  #: (m, P, 1) true direction cosine q_x / S (= dphi_x / K)
    cos_y: FloatArray  #: (m, P, 1) true direction cosine q_y / S
    info_xx: FloatArray  #: (m, P, 1) per-AUV information J_k, xx element
    info_xy: FloatArray  #: (m, P, 1) J_k, xy element
    info_yy: FloatArray  #: (m, P, 1) J_k, yy element
    inv_xx: FloatArray  #: (P, 1) (sum_k J_k)^-1, xx element
    inv_xy: FloatArray  #: (P, 1) (sum_k J_k)^-1, xy element
    inv_yy: FloatArray  #: (P, 1) (sum_k J_k)^-1, yy element

    @property
    def n_auv(self) -> int:
        """m."""
        return int(self.depth.shape[0])

    def points(self, p0: int, p1: int) -> NominalGeometry:
        """The geometry of points [p0, p1) (views, no copy)."""
        sl = slice(p0, p1)
        per_auv: tuple[str, ...] = ("offset_x", "offset_y", "depth", "slant_range", "cos_x")
        per_auv += ("cos_y", "info_xx", "info_xy", "info_yy")
        fields: dict[str, FloatArray] = {k: getattr(self, k)[:, sl] for k in per_auv}
        fields.update({k: getattr(self, k)[sl] for k in ("inv_xx", "inv_xy", "inv_yy")})
        return NominalGeometry(**fields)


def _per_point(a: FloatArray) -> FloatArray:
    """(P, m) -> (m, P, 1), contiguous."""
    return np.ascontiguousarray(a.T)[..., None]


def nominal_geometry(xyz: FloatArray, usv: FloatArray) -> tuple[NominalGeometry, FloatArray]:
    r"""Kernel inputs of the true geometry, and sqrt(tr (sum_k J_k)^-1) per point.

    Per AUV (SPEC §3, written without :math:`\hat u` so that it holds at p = 0):

    .. math:: J_k \frac{\sigma^2}{K^2} = \frac{1}{S^2}\Big[I - \frac{S^2 + z^2}{S^4} q q^T\Big]

    Parameters
    ----------
    xyz : ndarray, shape (P, m, 3)
        AUV positions [m].
    usv : ndarray, shape (P, 2)
        USV positions [m].

    Returns
    -------
    geometry : NominalGeometry
    crlb_width : ndarray, shape (P,)
        sqrt(trace (sum_k J_k)^-1) in units of sigma/K [m].
    """
    q, z = relative(xyz, usv)
    q, z = np.ascontiguousarray(q), np.ascontiguousarray(z)
    S = np.sqrt((q * q).sum(-1) + z * z)
    g = q / S[..., None]
    c = (S * S + z * z) / S**4
    S2 = S * S
    jxx = (1.0 - c * q[..., 0] ** 2) / S2
    jxy = -c * q[..., 0] * q[..., 1] / S2
    jyy = (1.0 - c * q[..., 1] ** 2) / S2
    Jxx, Jxy, Jyy = jxx.sum(-1), jxy.sum(-1), jyy.sum(-1)
    detJ = Jxx * Jyy - Jxy**2
    geometry = NominalGeometry(
        offset_x=_per_point(q[..., 0]),
        offset_y=_per_point(q[..., 1]),
        depth=_per_point(z),
        slant_range=_per_point(S),
        cos_x=_per_point(g[..., 0]),
        cos_y=_per_point(g[..., 1]),
        info_xx=_per_point(jxx),
        info_xy=_per_point(jxy),
        info_yy=_per_point(jyy),
        inv_xx=(Jyy / detJ)[:, None],
        inv_xy=(-Jxy / detJ)[:, None],
        inv_yy=(Jxx / detJ)[:, None],
    )
    return geometry, np.sqrt((Jxx + Jyy) / detJ)
