"""The compiled estimators of the Monte Carlo: kernel and power sums fused (issue 19).

Each function here replaces, for one block, ``cell_sums(kernel(inputs.points(p0, p1), draws))``
of :mod:`usblkit.montecarlo.estimators` and :mod:`usblkit.montecarlo.statistics` by one call
to :mod:`usblkit._kernels` (Numba; imported on the first call). The numbers are the same, bit
for bit (tests/test_kernels.py): the compiled loops repeat the NumPy kernels' arithmetic and
NumPy's pairwise summation. They are registered as :attr:`EstimatorModel.compiled` and chosen
by ``run_trials(engine=...)``.

A compiled function reads the run's whole geometry as (m, P) / (P,) arrays
(:func:`flat_geometry`, built once per run) and the block's first point ``p0``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

from usblkit import _kernels
from usblkit._types import FloatArray
from usblkit.montecarlo.geometry import NominalGeometry
from usblkit.montecarlo.streams import Draws

__all__ = [
    "COMPILED_SUMS",
    "CompiledSums",
    "flat_geometry",
    "known_depth_sums",
    "range_sums",
    "shared_offset_sums",
]

#: ``f(geometry, draws, p0, sigma_a, sigma_S, max_iter) -> (9, E, k)`` power sums of a block.
CompiledSums = Callable[[Mapping[str, FloatArray], Draws, int, float, float, int], FloatArray]


def flat_geometry(g: NominalGeometry, step_tol: FloatArray) -> Mapping[str, FloatArray]:
    """The kernels' view of the geometry: (m, P) per AUV, (P,) per point (views; tol squared)."""
    per_auv = {
        "qx": g.offset_x,
        "qy": g.offset_y,
        "z": g.depth,
        "S": g.slant_range,
        "gx": g.cos_x,
        "gy": g.cos_y,
        "jxx": g.info_xx,
        "jxy": g.info_xy,
        "jyy": g.info_yy,
    }
    out = {key: a[..., 0] for key, a in per_auv.items()}  # (m, P, 1) -> (m, P), contiguous
    out |= {"ixx": g.inv_xx[:, 0], "ixy": g.inv_xy[:, 0], "iyy": g.inv_yy[:, 0]}
    out["tol2"] = step_tol[:, 0] ** 2  # as the NumPy kernel's step_tol**2
    return MappingProxyType(out)


def known_depth_sums(
    geo: Mapping[str, FloatArray],
    draws: Draws,
    p0: int,
    sigma_a: float,
    sigma_S: float,
    max_iter: int,
) -> FloatArray:
    """Power sums of the known-depth estimator (SPEC §2) over one block, (9, m, k)."""
    return _kernels.per_auv_sums(
        draws.phase,
        None,
        estimator=_kernels.KNOWN_DEPTH,
        sigma_a=sigma_a,
        sigma_S=sigma_S,
        geometry=dict(geo),
        p0=p0,
    )


def range_sums(
    geo: Mapping[str, FloatArray],
    draws: Draws,
    p0: int,
    sigma_a: float,
    sigma_S: float,
    max_iter: int,
) -> FloatArray:
    """Power sums of the range estimator (Eqs 10-11) over one block, (9, m, k)."""
    return _kernels.per_auv_sums(
        draws.phase,
        draws.range,
        estimator=_kernels.RANGE,
        sigma_a=sigma_a,
        sigma_S=sigma_S,
        geometry=dict(geo),
        p0=p0,
    )


def shared_offset_sums(
    geo: Mapping[str, FloatArray],
    draws: Draws,
    p0: int,
    sigma_a: float,
    sigma_S: float,
    max_iter: int,
) -> FloatArray:
    """Power sums of the shared-offset ML (chord Gauss-Newton) over one block, (9, 1, k)."""
    return _kernels.shared_offset_sums(
        draws.phase, sigma_a=sigma_a, geometry=dict(geo), max_iter=max_iter, p0=p0
    )


#: Estimator name -> its compiled power sums.
COMPILED_SUMS: Mapping[str, CompiledSums] = MappingProxyType(
    {
        "known-depth": known_depth_sums,
        "range": range_sums,
        "shared-offset": shared_offset_sums,
    }
)
