"""NumPy oracles of the compiled Monte Carlo kernels (tests only).

The library runs each estimator once, as a compiled loop (:mod:`usblkit._compiled`); these are
the same estimators written as whole-array NumPy operations, in the order of operations the
compiled loops follow, so the tests can compare the two bit for bit
(``tests/test_kernels.py``). They are themselves checked against :mod:`usblkit.usbl`'s inverses
and ``scipy.optimize.least_squares`` (``tests/test_montecarlo*.py``).

A kernel here reads the nominal geometry of a block's points (:class:`OracleInputs`, (m, k, 1)
per AUV, (k, 1) per point) and the block's draws and returns its errors; :func:`cell_sums`
reduces them to the power sums the driver merges; :func:`oracle_sums` wraps both as a
``sums`` entry of :data:`usblkit.montecarlo.ESTIMATOR_MODELS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from usblkit._types import FloatArray
from usblkit.montecarlo.estimators import Estimates, KernelInputs
from usblkit.montecarlo.geometry import NominalGeometry
from usblkit.montecarlo.statistics import FIELDS, PowerSums
from usblkit.montecarlo.streams import Draws


@dataclass(frozen=True)
class OracleInputs:
    """What a NumPy kernel knows of a block besides its draws."""

    geometry: NominalGeometry  #: true geometry of the block's points, (m, k, 1) / (k, 1)
    sigma_a: float  #: phase noise in direction-cosine units, sigma / K
    sigma_S: float  #: slant-range noise c sigma_t / 2 [m]
    max_iter: int  #: Gauss-Newton iterations (``"shared-offset"``)
    step_tol2: FloatArray  #: (k, 1) squared Gauss-Newton step tolerance [m²]

    @staticmethod
    def of_block(inputs: KernelInputs, p0: int, p1: int) -> OracleInputs:
        """The oracle's view of points [p0, p1) of the library's kernel inputs (views)."""
        a = inputs.arrays
        per_auv = {
            "offset_x": "qx", "offset_y": "qy", "depth": "z", "slant_range": "S",
            "cos_x": "gx", "cos_y": "gy", "info_xx": "jxx", "info_xy": "jxy", "info_yy": "jyy",
        }  # fmt: skip
        fields = {f: a[k][:, p0:p1, None] for f, k in per_auv.items()}
        fields |= {f"inv_{c}": a[f"i{c}"][p0:p1, None] for c in ("xx", "xy", "yy")}
        return OracleInputs(
            geometry=NominalGeometry(**fields),
            sigma_a=inputs.sigma_a,
            sigma_S=inputs.sigma_S,
            max_iter=inputs.max_iter,
            step_tol2=a["tol2"][p0:p1, None],
        )

    def points(self, p0: int, p1: int) -> OracleInputs:
        """The inputs of points [p0, p1) (views)."""
        return OracleInputs(
            geometry=self.geometry.points(p0, p1),
            sigma_a=self.sigma_a,
            sigma_S=self.sigma_S,
            max_iter=self.max_iter,
            step_tol2=self.step_tol2[p0:p1],
        )


BoolArray = npt.NDArray[np.bool_]


def known_depth_kernel(inputs: OracleInputs, draws: Draws) -> Estimates:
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


def range_kernel(inputs: OracleInputs, draws: Draws) -> Estimates:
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


def shared_offset_kernel(inputs: OracleInputs, draws: Draws) -> Estimates:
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
    inputs: OracleInputs, phase: FloatArray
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
    tol2 = inputs.step_tol2  # (k, 1) [m²]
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


def cell_sums(est: Estimates) -> PowerSums:
    """Power sums (9, E, k) of a block's errors (E, k, s) over its samples (valid ones only)."""
    ex, ey, valid = est.x, est.y, est.valid
    Q = np.empty((len(FIELDS), *ex.shape))
    Q[1], Q[2] = ex, ey
    if valid is not None:
        Q[0] = valid
        Q[1][~valid] = 0.0
        Q[2][~valid] = 0.0
    ex, ey = Q[1], Q[2]
    np.multiply(ex, ex, out=Q[3])
    np.multiply(ex, ey, out=Q[4])
    np.multiply(ey, ey, out=Q[5])
    r = Q[8]
    np.add(Q[3], Q[5], out=r)
    np.multiply(r, ex, out=Q[6])
    np.multiply(r, ey, out=Q[7])
    r *= r
    if valid is not None:
        return PowerSums(Q.sum(axis=-1))
    out = np.empty(Q.shape[:-1])
    out[0] = Q.shape[-1]  # every sample counts
    out[1:] = Q[1:].sum(axis=-1)
    return PowerSums(out)


NUMPY_KERNELS: dict[str, Callable[[OracleInputs, Draws], Estimates]] = {
    "known-depth": known_depth_kernel,
    "range": range_kernel,
    "shared-offset": shared_offset_kernel,
}


def oracle_sums(name: str) -> Callable[[KernelInputs, Draws, int], FloatArray]:
    """The NumPy kernel of estimator ``name`` and :func:`cell_sums`, as a registry ``sums``."""
    kernel = NUMPY_KERNELS[name]

    def sums(inputs: KernelInputs, draws: Draws, p0: int) -> FloatArray:
        k = draws.phase.shape[2]
        return cell_sums(kernel(OracleInputs.of_block(inputs, p0, p0 + k), draws)).data

    return sums
