"""Estimator kernels of the Monte Carlo and the registry: name -> (kernel, bound).

A kernel is a pure function ``kernel(inputs, draws) -> Estimates`` of the nominal geometry of a
block's points (:class:`KernelInputs`) and the block's standard normal draws
(:class:`usblkit.montecarlo.streams.Draws`); it returns the errors estimate - truth of every
sample and which samples are valid. It reads its inputs and never writes them, so a kernel can
be replaced (e.g. by a compiled one) as long as it returns the same numbers; the driver
(:mod:`usblkit.montecarlo.trials`) does not care how they are computed. Arrays are laid out
(component, AUV, point, sample), so every operation runs over contiguous memory and the
per-point truth (m, k, 1) broadcasts over the samples.

To add an estimator: its name in :data:`usblkit.vocab.ESTIMATORS`, its bound in
:data:`usblkit.montecarlo.bounds.BOUND_MODELS`, its kernel and an :class:`EstimatorModel`
entry in :data:`ESTIMATOR_MODELS` (optionally with a compiled twin that fuses the kernel with
the power sums, :mod:`usblkit.montecarlo.compiled`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from usblkit._types import FloatArray
from usblkit.montecarlo.bounds import BOUND_MODELS, BoundModel
from usblkit.montecarlo.compiled import COMPILED_SUMS, CompiledSums
from usblkit.montecarlo.geometry import NominalGeometry
from usblkit.montecarlo.streams import Draws
from usblkit.vocab import Estimator

__all__ = [
    "ESTIMATOR_MODELS",
    "EstimatorModel",
    "Estimates",
    "Kernel",
    "KernelInputs",
    "known_depth_kernel",
    "range_kernel",
    "shared_offset_kernel",
]

BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class KernelInputs:
    """What a kernel knows of a block besides its draws."""

    geometry: NominalGeometry  #: true geometry of the block's points
    sigma_a: float  #: phase noise in direction-cosine units, sigma / K
    sigma_S: float  #: slant-range noise c sigma_t / 2 [m]
    max_iter: int  #: Gauss-Newton iterations (``"shared-offset"``)
    step_tol: FloatArray  #: (k, 1) Gauss-Newton step tolerance [m]

    def points(self, p0: int, p1: int) -> KernelInputs:
        """The inputs of points [p0, p1) (views)."""
        return KernelInputs(
            geometry=self.geometry.points(p0, p1),
            sigma_a=self.sigma_a,
            sigma_S=self.sigma_S,
            max_iter=self.max_iter,
            step_tol=self.step_tol[p0:p1],
        )


@dataclass(frozen=True)
class Estimates:
    """Errors estimate - truth of the AUV horizontal position, (E, k, s) [m].

    ``valid`` is None when every sample is valid, else a boolean mask of the same shape;
    errors of invalid samples are finite but meaningless (the statistics drop them).
    """

    x: FloatArray
    y: FloatArray
    valid: BoolArray | None


Kernel = Callable[[KernelInputs, Draws], Estimates]


def known_depth_kernel(inputs: KernelInputs, draws: Draws) -> Estimates:
    """(x, y) = z (a, b)/sqrt(1 - a² - b²) per AUV (SPEC §2); invalid where a² + b² >= 1."""
    g = inputs.geometry
    ax = draws.phase[0] * inputs.sigma_a
    ax += g.cos_x  # measured direction cosine a = dphi_x / K
    ay = draws.phase[1] * inputs.sigma_a
    ay += g.cos_y
    t = ax * ax
    t += ay * ay
    valid = None
    if t.max() >= 1.0:
        valid = t < 1.0
        t[~valid] = 0.0  # finite nonsense, dropped by the statistics
    np.subtract(1.0, t, out=t)
    np.sqrt(t, out=t)
    np.divide(g.depth, t, out=t)  # z / sqrt(1 - a² - b²)
    ax *= t
    ax -= g.offset_x
    ay *= t
    ay -= g.offset_y
    return Estimates(ax, ay, valid)


def range_kernel(inputs: KernelInputs, draws: Draws) -> Estimates:
    """x = S_hat a, y = S_hat b with S_hat = S + sigma_S w (Eqs 10-11); never invalid."""
    g = inputs.geometry
    if draws.range is None:
        S_hat = g.slant_range
    else:
        S_hat = draws.range * inputs.sigma_S
        S_hat += g.slant_range
    ax = draws.phase[0] * inputs.sigma_a
    ax += g.cos_x
    ax *= S_hat
    ax -= g.offset_x
    ay = draws.phase[1] * inputs.sigma_a
    ay += g.cos_y
    ay *= S_hat
    ay -= g.offset_y
    return Estimates(ax, ay, None)


_GROUP = 4096  # AUV-samples per Gauss-Newton group: its ~10 work arrays stay in the L2 cache


def shared_offset_kernel(inputs: KernelInputs, draws: Draws) -> Estimates:
    """ML of the offset shared by all m AUVs, over cache-sized groups of the block.

    Each sample's result depends on its own draws only, so the grouping changes nothing but
    the speed. See :func:`_shared_offset_group` for the estimator.
    """
    _, m, k, s = draws.phase.shape
    ex, ey = np.empty((1, k, s)), np.empty((1, k, s))
    valid = np.ones((1, k, s), dtype=bool)
    g_pts = max(1, _GROUP // (m * s))  # whole points per group, or
    g_smp = s if g_pts > 1 or m * s <= _GROUP else max(1, _GROUP // m)  # samples per group
    for i0 in range(0, k, g_pts):
        i1 = min(i0 + g_pts, k)
        sub = inputs.points(i0, i1)
        for j0 in range(0, s, g_smp):
            j1 = min(j0 + g_smp, s)
            phase = draws.phase[:, :, i0:i1, j0:j1]
            ex[0, i0:i1, j0:j1], ey[0, i0:i1, j0:j1], v = _shared_offset_group(sub, phase)
            valid[0, i0:i1, j0:j1] = v
    return Estimates(ex, ey, None if valid.all() else valid)


def _shared_offset_start(
    g: NominalGeometry, Zx: FloatArray, Zy: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Start of Gauss-Newton: information-weighted mean of the per-AUV known-depth estimates.

    sum(J_k)^-1 sum(J_k delta_k), J_k at the nominal geometry: first-order efficient, so
    Gauss-Newton starts within O(sigma²) of the ML. Returns (dx, dy) (k, s) and the mask of
    samples with at least one AUV below the horizon.
    """
    qx, qy, z = g.offset_x, g.offset_y, g.depth  # (m, k, 1)
    t = 1.0 - Zx * Zx - Zy * Zy
    ok = t > 0.0
    all_ok = bool(ok.all())
    scale = z / np.sqrt(t if all_ok else np.where(ok, t, 1.0))
    ex = Zx * scale - qx  # per-AUV known-depth estimates of delta
    ey = Zy * scale - qy
    jxx, jxy, jyy = g.info_xx, g.info_xy, g.info_yy  # (m, k, 1)
    if not all_ok:
        jxx, jxy, jyy = jxx * ok, jxy * ok, jyy * ok
        ex[~ok] = 0.0
        ey[~ok] = 0.0
    axx, axy, ayy = jxx.sum(axis=0), jxy.sum(axis=0), jyy.sum(axis=0)
    bx = (jxx * ex + jxy * ey).sum(axis=0)
    by = (jxy * ex + jyy * ey).sum(axis=0)
    n_ok = ok.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = axx * ayy - axy * axy
        dx = (ayy * bx - axy * by) / det  # (k, s)
        dy = (axx * by - axy * bx) / det
    return dx, dy, n_ok > 0


def _shared_offset_group(
    inputs: KernelInputs, phase: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """ML of the common offset delta of all m AUVs (chord Gauss-Newton / Fisher scoring).

    Model: dphi_k = K (q_k + delta)/|(q_k + delta, z_k)| + noise. Work in direction-cosine
    units (dphi / K), which scales the cost by 1/K² and leaves the minimiser unchanged.
    Fisher scoring with the information fixed at the nominal geometry (a chord variant of
    Gauss-Newton): delta += A0^-1 sum_k H_k(delta)^T r_k(delta). Its fixed points are exactly
    the stationary points of the likelihood, sum H^T r = 0 (the ML); A0 = J_m sigma²/K² is
    within O(|delta|/S) of the Gauss-Newton matrix, so it converges about as fast as
    Gauss-Newton at half the work per step. Returns delta (the error: the true offset is 0),
    (k, s) each, and the mask of converged samples (errors zeroed elsewhere).
    """
    g = inputs.geometry
    qx, qy, z = g.offset_x, g.offset_y, g.depth  # (m, k, 1)
    Zx = phase[0] * inputs.sigma_a + g.cos_x  # measured direction cosines (m, k, s)
    Zy = phase[1] * inputs.sigma_a + g.cos_y
    dx, dy, has_fix = _shared_offset_start(g, Zx, Zy)
    ixx, ixy, iyy = g.inv_xx, g.inv_xy, g.inv_yy  # (k, 1): A0^-1
    z2 = z * z
    tol2 = inputs.step_tol**2  # (k, 1) [m²]
    converged = np.zeros(dx.shape, dtype=bool)
    gx, gy, inv_S, rx, ry, c, tmp = (np.empty(Zx.shape) for _ in range(7))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(inputs.max_iter):
            np.add(qx, dx, out=gx)  # u = q + delta
            np.add(qy, dy, out=gy)
            np.multiply(gx, gx, out=inv_S)
            np.multiply(gy, gy, out=tmp)
            inv_S += tmp
            inv_S += z2
            np.sqrt(inv_S, out=inv_S)
            np.divide(1.0, inv_S, out=inv_S)  # 1/S
            gx *= inv_S  # g = u/S, the predicted direction cosines
            gy *= inv_S
            np.subtract(Zx, gx, out=rx)  # residuals r = Z - g
            np.subtract(Zy, gy, out=ry)
            np.multiply(gx, rx, out=c)
            np.multiply(gy, ry, out=tmp)
            c += tmp  # g^T r
            # H^T r with H = d(u/S)/d delta = (I - g g^T)/S (symmetric)
            np.multiply(gx, c, out=tmp)
            rx -= tmp
            rx *= inv_S
            np.multiply(gy, c, out=tmp)
            ry -= tmp
            ry *= inv_S
            bx, by = rx.sum(axis=0), ry.sum(axis=0)  # (k, s)
            sx = ixx * bx + ixy * by
            sy = ixy * bx + iyy * by
            sx[converged] = 0.0  # a converged sample keeps its iterate: each sample's result
            sy[converged] = 0.0  # depends on its own draws only, not on its neighbours'
            dx += sx
            dy += sy
            step2 = sx * sx + sy * sy
            converged |= step2 <= tol2
            if np.all(converged | ~np.isfinite(step2)):
                break
    valid = converged & np.isfinite(dx) & np.isfinite(dy) & has_fix
    dx[~valid] = 0.0
    dy[~valid] = 0.0
    return dx, dy, valid


@dataclass(frozen=True)
class EstimatorModel:
    """One estimator of the Monte Carlo: its kernel, its bound and what it needs drawn."""

    name: Estimator
    kernel: Kernel
    bound: BoundModel
    per_auv: bool  #: one estimate per AUV (E = m), else one per sample (E = 1)
    range_noise: bool  #: draws slant-range noise (when sigma_S > 0)
    #: kernel and power sums fused and compiled (:mod:`usblkit.montecarlo.compiled`): the same
    #: numbers, bit for bit; used by ``run_trials(engine="compiled")``, None if there is none
    compiled: CompiledSums | None = None

    def n_estimates(self, n_auv: int) -> int:
        """E, estimates per sample."""
        return n_auv if self.per_auv else 1


#: Estimator name (:data:`usblkit.vocab.ESTIMATORS`) -> model.
ESTIMATOR_MODELS: Mapping[Estimator, EstimatorModel] = MappingProxyType(
    {
        "known-depth": EstimatorModel(
            "known-depth",
            known_depth_kernel,
            BOUND_MODELS["known-depth"],
            True,
            False,
            compiled=COMPILED_SUMS["known-depth"],
        ),
        "range": EstimatorModel(
            "range", range_kernel, BOUND_MODELS["range"], True, True, COMPILED_SUMS["range"]
        ),
        "shared-offset": EstimatorModel(
            "shared-offset",
            shared_offset_kernel,
            BOUND_MODELS["shared-offset"],
            False,
            False,
            compiled=COMPILED_SUMS["shared-offset"],
        ),
    }
)
