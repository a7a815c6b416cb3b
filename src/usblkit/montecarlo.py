r"""Monte Carlo of the USBL position fix against its Cramér–Rao bound: §4.2 and Fig. 7 of [1].

The paper estimates the point error :math:`\epsilon_p^2 = \epsilon_x^2 + \epsilon_y^2` "via
repeated independent sampling of the AUV's positions" (500 repetitions) and compares it with the
Fisher information of §3. This module does that for three estimators, each next to the bound it
should meet:

``"known-depth"``
    Per AUV, the ML estimator of the paper's phases-only model with the depth z known:
    :math:`(x, y) = z(a, b)/\sqrt{1 - a^2 - b^2}`, :math:`a = \Delta\varphi_x/K`,
    :math:`b = \Delta\varphi_y/K` (SPEC §2). Bound: the per-AUV CRLB :math:`J_k^{-1}` (SPEC §3),
    the paper's Fisher information of one AUV.
``"range"``
    Per AUV, Eqs. (10)-(11) with the measured slant range :math:`\hat S = S + e_S`,
    :math:`e_S \sim N(0, \sigma_S^2)`, :math:`\sigma_S = c\sigma_t/2`: :math:`x = \hat S a`,
    :math:`y = \hat S b`. It does not use the depth, so its bound is the horizontal block of the
    CRLB of the model (phases + range, unknown depth):
    :math:`(\sigma S/K)^2 I + \sigma_S^2 qq^T/S^2`, trace :math:`2(\sigma S/K)^2 +
    \sigma_S^2\cos^2\gamma`. It beats the paper's :math:`\operatorname{tr} J_k^{-1} =
    (\sigma S/K)^2 (1 + \sin^{-4}\gamma)` for p > 0 because it uses a measurement (the range)
    that the paper's model does not have. That is not a bug.
``"shared-offset"``
    The ML estimate of the one 2-D unknown common to all m AUVs (the USV position, or equally
    the offset of a rigid formation of known shape) from the stacked phases of all m AUVs:
    Gauss-Newton in its chord form (Fisher scoring with the information fixed at the nominal
    geometry), started at the information-weighted mean of the per-AUV known-depth estimates
    and iterated to convergence (or reported as failed). Bound: :math:`J_m^{-1}`,
    :math:`J_m = \sum_k J_k`: the quantity of the paper's Figs 5-9.

Errors are those of the estimated AUV horizontal position (for ``"shared-offset"``: of the
formation, i.e. minus the error of the USV position). For the per-AUV estimators with m > 1,
the point error of a point is the **mean over its m AUVs** of the per-AUV point errors, the
bound the mean of their CRLB traces (with AUVs at one p and z, e.g. a ring, all the traces are
equal; every per-AUV number stays available in :class:`TrialResult`).

Finite noise. The CRLB is met only asymptotically (sigma -> 0). ``"range"`` is linear in each
noise and exactly unbiased, with variance exceeding its bound by 2 sigma² sigma_S²/K² (nothing
when sigma_t = 0). ``"known-depth"`` is nonlinear, and strongly so near the horizon: to second
order its radial bias is f' sc²/(2c) + f'' sc²/2 and its radial variance is larger by the
factor 1 + sc²[(3 + 16.5c²)/D² + 3/D + 1/(2c²)], with c = cos(gamma), D = sin²(gamma),
sc = sigma/K and f(c) = z c/sqrt(1 - c²). At the paper's settings (z = 800 m) that is +1.4 %
at p = 1600 m, +3 % at 2000 m and ~+15-20 % at 3000 m. With m >= 2 ``"shared-offset"`` is
much closer to its bound, because the other AUVs' tangential information pins the weak radial
direction. Samples where an estimator fails are dropped and counted; dropping them biases
the statistics (survivors are the well-behaved samples), so a nonzero ``n_failed`` is a
warning.

Why hand-written: the estimator kernels are a few fused, in-place array operations that keep
the run within a small factor of the cost of drawing the normal variates (see
benchmarks/bench_montecarlo.py); SciPy's generic least-squares solvers work one problem at a
time, whereas the Gauss-Newton step here is one closed-form 2x2 solve vectorized over millions
of samples. The kernels are tested against :mod:`usblkit.usbl`'s inverses.

Random streams (reproducible for any chunking or thread count)
--------------------------------------------------------------
The P points x n samples of a run are cut into blocks, fixed by (P, n, ``block_size``) alone:
``block_size // n`` whole consecutive points per block when n <= ``block_size``, else each
point split into runs of ``block_size`` samples (the last one shorter). Block j draws from
``Generator(PCG64(SeedSequence(seed).spawn(n_blocks)[j]))``: first the phase noise as an array
(2, m, k, s) in C order (component x/y, AUV, point, sample), then (``"range"`` only, if
sigma_S > 0) the range noise (m, k, s). The same seed therefore gives the same phase noise to
every estimator (common random numbers). A chunk (the unit of work of a thread and of the
``progress`` callback) is a run of whole blocks; each block's statistics are computed by the
same code whatever chunk or thread it falls in, and merged in block order, so the result is
bitwise identical for every ``chunk_size`` and ``n_jobs``.

Streaming statistics
--------------------
Each (block, point) cell contributes power sums of the error e = estimate - truth, i.e. moments
shifted by the true value: count, sum e, sum e e^T, sum |e|^2 e, sum |e|^4. Sums merge by
addition in a fixed order (bitwise reproducible), which a Welford update would not make any more
exact: what makes naive power sums fragile is a mean far from zero, and the shift by the truth
leaves a mean (the bias) far below the spread, so the central moments lose no significant
digits.

References
----------
[1] Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks (shared/seed).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from usblkit import _kernels, fisher
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.formation import optimal_azimuths, ring
from usblkit.usbl import wavenumber_spacing
from usblkit.vocab import ENGINES, ESTIMATORS, Engine, Estimator, check_choice

__all__ = [
    "ESTIMATORS",
    "TrialResult",
    "bound_covariance",
    "fig7_trials",
    "ring_geometry",
    "run_trials",
]

BoolArray = npt.NDArray[np.bool_]

# Column layout of the per-cell power sums (last axis of the sums arrays).
_N, _EX, _EY, _XX, _XY, _YY, _REX, _REY, _RR = range(9)
_NCOL = 9


# ---------------------------------------------------------------------------------------------
# Geometry and bounds
# ---------------------------------------------------------------------------------------------
def _as_int(name: str, value: Any, lo: int) -> int:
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
        m = _as_int("n_auv", n_auv, 1)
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


def bound_covariance(
    auv_xyz: ArrayLike,
    *,
    estimator: Estimator,
    frequency: float,
    spacing: float,
    sound_speed: float,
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
    frequency, spacing, sound_speed : float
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
    _check_estimator(estimator)
    K = wavenumber_spacing(frequency=frequency, spacing=spacing, sound_speed=sound_speed)
    sigma = float(check_positive("phase_noise", phase_noise, unit="rad"))
    sigma_S = sound_speed * float(check_nonnegative("timing_noise", timing_noise, unit="s")) / 2
    q, z = _relative(auv_xyz, usv_xy)
    if estimator == "range":
        u, v = q[..., 0], q[..., 1]
        S2 = u * u + v * v + z * z
        c0 = sigma * sigma * S2 / (K * K)
        w = sigma_S * sigma_S / S2
        out = np.empty((*u.shape, 2, 2))
        out[..., 0, 0], out[..., 1, 1] = c0 + w * u * u, c0 + w * v * v
        out[..., 0, 1] = out[..., 1, 0] = w * u * v
        return out
    xyz = np.concatenate([q, z[..., None]], axis=-1)
    origin = np.zeros((*q.shape[:-2], 2))
    if estimator == "known-depth":
        J_k = fisher.per_auv_fisher_information(
            origin,
            xyz,
            frequency=frequency,
            spacing=spacing,
            sound_speed=sound_speed,
            phase_noise=sigma,
        )
        return fisher.per_auv_crlb(J_k)
    J_m = fisher.fisher_information(
        origin,
        xyz,
        frequency=frequency,
        spacing=spacing,
        sound_speed=sound_speed,
        phase_noise=sigma,
    )
    return fisher.crlb(J_m)[..., None, :, :]


def _relative(auv_xyz: ArrayLike, usv_xy: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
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


def _check_estimator(estimator: str) -> None:
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}; got {estimator!r}")


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrialResult:
    """Monte Carlo statistics of one estimator over a batch of P geometries ("points").

    E is the number of estimates per sample: m for the per-AUV estimators (one per AUV), 1 for
    ``"shared-offset"``. Errors are estimate - truth of the AUV horizontal position [m].

    Attributes
    ----------
    estimator : str
    n_samples : int
        Monte Carlo samples per point (before dropping failures, see ``n_failed``).
    seed, block_size : int
        Define the random streams (with the layout); see the module docstring.
    usv_xy : ndarray, shape (P, 2)
        USV positions [m].
    auv_xyz : ndarray, shape (P, m, 3)
        AUV positions [m].
    frequency, spacing, sound_speed, phase_noise, timing_noise : float
        The run's parameters [Hz], [m], [m/s], [rad], [s].
    n_valid : ndarray of int, shape (P, E)
        Samples that entered the statistics of each estimate.
    bias : ndarray, shape (P, E, 2)
        Sample mean error [m].
    covariance : ndarray, shape (P, E, 2, 2)
        Sample covariance of the error (ddof = 1) [m²].
    bound_covariance : ndarray, shape (P, E, 2, 2)
        The CRLB the estimator should meet [m²] (:func:`bound_covariance`).
    point_error_sq : ndarray, shape (P,)
        epsilon_p² = var x + var y, averaged over the E estimates [m²].
    bound : ndarray, shape (P,)
        trace of ``bound_covariance``, averaged over the E estimates [m²].
    ratio : ndarray, shape (P,)
        ``point_error_sq / bound``; 1 for an efficient estimator.
    ratio_std_error : ndarray, shape (P,)
        Standard error of ``ratio`` estimated from the sample (see :func:`run_trials`).
    n_failed : ndarray of int, shape (P,)
        Samples dropped, summed over the E estimates: ``"known-depth"`` where noise puts the
        direction at or above the horizon (a² + b² >= 1), ``"shared-offset"`` where Gauss-Newton
        did not converge in ``max_iter`` steps. ``"range"`` never fails.
    """

    estimator: str
    n_samples: int
    seed: int
    block_size: int
    usv_xy: FloatArray
    auv_xyz: FloatArray
    frequency: float
    spacing: float
    sound_speed: float
    phase_noise: float
    timing_noise: float
    n_valid: np.ndarray
    bias: FloatArray
    covariance: FloatArray
    bound_covariance: FloatArray
    point_error_sq: FloatArray
    bound: FloatArray
    ratio: FloatArray
    ratio_std_error: FloatArray
    n_failed: np.ndarray
    fourth_central_moment: FloatArray = field(repr=False)

    @property
    def n_points(self) -> int:
        """P, the number of geometries."""
        return int(self.auv_xyz.shape[0])

    @property
    def n_auv(self) -> int:
        """m, AUVs per geometry."""
        return int(self.auv_xyz.shape[1])

    @property
    def horizontal_distance(self) -> FloatArray:
        """Mean over the AUVs of their horizontal distance from the USV, shape (P,) [m]."""
        q = self.auv_xyz[..., :2] - self.usv_xy[:, None, :]
        return np.hypot(q[..., 0], q[..., 1]).mean(axis=-1)

    @property
    def depth(self) -> FloatArray:
        """Mean AUV depth, shape (P,) [m]."""
        return self.auv_xyz[..., 2].mean(axis=-1)

    @property
    def bias_norm(self) -> FloatArray:
        """Largest |bias| over the E estimates, shape (P,) [m]."""
        return np.hypot(self.bias[..., 0], self.bias[..., 1]).max(axis=-1)

    @property
    def point_error(self) -> FloatArray:
        """epsilon_p = sqrt(point_error_sq), shape (P,) [m]."""
        return np.sqrt(self.point_error_sq)

    @property
    def point_error_std_error(self) -> FloatArray:
        """Standard error of ``point_error`` (delta method: SE(eps²) / (2 eps)) [m]."""
        return self.ratio_std_error * self.bound / (2.0 * self.point_error)

    @property
    def bound_point_error(self) -> FloatArray:
        """sqrt(bound), the bound on epsilon_p, shape (P,) [m]."""
        return np.sqrt(self.bound)

    @property
    def log10_det_information(self) -> FloatArray:
        """Empirical lg det of the information, -log10 det(covariance), shape (P, E)."""
        c = self.covariance
        return -np.log10(c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] ** 2)

    @property
    def log10_det_information_std_error(self) -> FloatArray:
        """Standard error of ``log10_det_information`` for Gaussian errors: sqrt(4/n)/ln 10."""
        return np.sqrt(4.0 / self.n_valid) / math.log(10.0)

    @property
    def bound_log10_det_information(self) -> FloatArray:
        """lg det of the bound's information, -log10 det(bound_covariance), shape (P, E)."""
        c = self.bound_covariance
        return -np.log10(c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] ** 2)

    def to_records(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per point.

        Keys: ``horizontal_distance_m``, ``depth_m``, ``n_auv``, ``point_error_sq_m2``,
        ``bound_m2``, ``ratio``, ``ratio_std_error``, ``bias_m`` (largest |bias| over the
        estimates), ``n_failed``. Statistics without valid samples are None.
        """
        p, z, b = self.horizontal_distance, self.depth, self.bias_norm

        def num(x: float) -> float | None:  # NaN (no valid samples) -> None, valid JSON
            return float(x) if math.isfinite(x) else None

        return [
            {
                "horizontal_distance_m": float(p[i]),
                "depth_m": float(z[i]),
                "n_auv": self.n_auv,
                "point_error_sq_m2": num(self.point_error_sq[i]),
                "bound_m2": float(self.bound[i]),
                "ratio": num(self.ratio[i]),
                "ratio_std_error": num(self.ratio_std_error[i]),
                "bias_m": num(b[i]),
                "n_failed": int(self.n_failed[i]),
            }
            for i in range(self.n_points)
        ]


# ---------------------------------------------------------------------------------------------
# Kernels: one block of k points x s samples, component-major arrays (component, AUV, point,
# sample) so that every operation runs over contiguous memory, the per-point truth broadcasts
# as (m, k, 1) without gathers and each (point, block) cell reduces with one sum over the last
# axis.
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Setup:
    estimator: str
    n_samples: int
    m: int
    E: int  # estimates per sample
    sigma_a: float  # phase noise in direction-cosine units, sigma / K
    sigma_S: float  # slant-range noise [m]
    qx: FloatArray  # (m, P, 1) true horizontal offsets AUV - USV [m]
    qy: FloatArray
    z: FloatArray  # (m, P, 1) depths [m]
    S: FloatArray  # (m, P, 1) slant ranges [m]
    gx: FloatArray  # (m, P, 1) true direction cosines q / S (= dphi / K)
    gy: FloatArray
    jxx: FloatArray  # (m, P, 1) per-AUV Fisher information, in units of K²/sigma²
    jxy: FloatArray
    jyy: FloatArray
    ixx: FloatArray  # (P, 1) inverse of sum_k J_k, in units of sigma²/K²
    ixy: FloatArray
    iyy: FloatArray
    max_iter: int
    tol: FloatArray  # (P, 1) Gauss-Newton step tolerance [m]
    compiled: bool = False  # run the blocks with usblkit._kernels (bitwise the same result)
    geometry: dict[str, FloatArray] = field(default_factory=dict)  # (m, P) / (P,) for _kernels


def _kernel_known_depth(st: _Setup, pts: slice, Q: FloatArray) -> BoolArray | None:
    """Errors of (x, y) = z (a, b)/sqrt(1 - a² - b²), in place in Q[_EX], Q[_EY].

    On entry Q[_EX], Q[_EY] (m, k, s) hold standard normal draws. Returns None if every
    sample is valid (a² + b² < 1), else the validity mask.
    """
    ax, ay = Q[_EX], Q[_EY]
    ax *= st.sigma_a
    ax += st.gx[:, pts]  # measured direction cosine a = dphi_x / K
    ay *= st.sigma_a
    ay += st.gy[:, pts]
    t, tmp = Q[_XX], Q[_YY]  # scratch
    np.multiply(ax, ax, out=t)
    np.multiply(ay, ay, out=tmp)
    t += tmp
    valid = None
    if t.max() >= 1.0:
        valid = t < 1.0
        t[~valid] = 0.0  # finite nonsense, zeroed in _cell_sums
    np.subtract(1.0, t, out=t)
    np.sqrt(t, out=t)
    np.divide(st.z[:, pts], t, out=t)  # z / sqrt(1 - a² - b²)
    ax *= t
    ax -= st.qx[:, pts]
    ay *= t
    ay -= st.qy[:, pts]
    return valid


def _kernel_range(st: _Setup, pts: slice, Q: FloatArray, wS: FloatArray | None) -> BoolArray | None:
    """Errors of x = S_hat a, y = S_hat b (Eqs 10-11), in place; never invalid."""
    ax, ay = Q[_EX], Q[_EY]
    if wS is None:
        S_hat = st.S[:, pts]
    else:
        wS *= st.sigma_S
        wS += st.S[:, pts]
        S_hat = wS
    ax *= st.sigma_a
    ax += st.gx[:, pts]
    ax *= S_hat
    ax -= st.qx[:, pts]
    ay *= st.sigma_a
    ay += st.gy[:, pts]
    ay *= S_hat
    ay -= st.qy[:, pts]
    return None


def _kernel_shared_offset(st: _Setup, pts: slice, Q: FloatArray) -> BoolArray | None:
    """ML of the common offset delta of all m AUVs (chord Gauss-Newton / Fisher scoring).

    Model: dphi_k = K (q_k + delta)/|(q_k + delta, z_k)| + noise. Work in direction-cosine
    units (dphi / K), which scales the cost by 1/K² and leaves the minimiser unchanged. Start
    at the mean over AUVs of the per-AUV known-depth estimates of delta. Writes delta (the
    error: the true offset is 0) to Q[_EX, 0], Q[_EY, 0] (k, s); returns the mask of
    converged samples, or None if all converged.
    """
    qx, qy, z = st.qx[:, pts], st.qy[:, pts], st.z[:, pts]  # (m, k, 1)
    Zx = Q[_EX] * st.sigma_a + st.gx[:, pts]  # measured direction cosines (m, k, s)
    Zy = Q[_EY] * st.sigma_a + st.gy[:, pts]
    t = 1.0 - Zx * Zx - Zy * Zy
    ok = t > 0.0
    all_ok = bool(ok.all())
    scale = z / np.sqrt(t if all_ok else np.where(ok, t, 1.0))
    ex = Zx * scale - qx  # per-AUV known-depth estimates of delta
    ey = Zy * scale - qy
    # start: information-weighted mean sum(J_k)^-1 sum(J_k delta_k), J_k at the nominal
    # geometry: first-order efficient, so Gauss-Newton starts within O(sigma²) of the ML
    jxx, jxy, jyy = st.jxx[:, pts], st.jxy[:, pts], st.jyy[:, pts]  # (m, k, 1)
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
    # Fisher scoring with the information fixed at the nominal geometry (a chord variant of
    # Gauss-Newton): delta += A0^-1 sum_k H_k(delta)^T r_k(delta). Its fixed points are exactly
    # the stationary points of the likelihood, sum H^T r = 0 (the ML); A0 = J_m sigma²/K² is
    # within O(|delta|/S) of the Gauss-Newton matrix, so it converges about as fast as
    # Gauss-Newton at half the work per step.
    ixx, ixy, iyy = st.ixx[pts], st.ixy[pts], st.iyy[pts]  # (k, 1): A0^-1
    z2 = z * z
    tol2 = st.tol[pts] ** 2  # (k, 1) [m²]
    converged = np.zeros(dx.shape, dtype=bool)
    gx, gy, inv_S, rx, ry, c = (np.empty(Zx.shape) for _ in range(6))
    tmp = t  # scratch of the same shape
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(st.max_iter):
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
    valid = converged & np.isfinite(dx) & np.isfinite(dy) & (n_ok > 0)
    Q[_EX, 0] = dx
    Q[_EY, 0] = dy
    if valid.all():
        return None
    Q[_EX, 0][~valid] = 0.0
    Q[_EY, 0][~valid] = 0.0
    return valid[None]


def _cell_sums(Q: FloatArray, valid: BoolArray | None) -> FloatArray:
    """Power sums (9, E, k) of the errors in Q[_EX], Q[_EY] (E, k, s) over the samples."""
    ex, ey = Q[_EX], Q[_EY]
    if valid is not None:
        ex[~valid] = 0.0
        ey[~valid] = 0.0
        Q[_N] = valid
    np.multiply(ex, ex, out=Q[_XX])
    np.multiply(ex, ey, out=Q[_XY])
    np.multiply(ey, ey, out=Q[_YY])
    r = Q[_RR]
    np.add(Q[_XX], Q[_YY], out=r)
    np.multiply(r, ex, out=Q[_REX])
    np.multiply(r, ey, out=Q[_REY])
    r *= r
    if valid is not None:
        return Q.sum(axis=-1)
    out = np.empty(Q.shape[:-1])
    out[_N] = Q.shape[-1]  # every sample counts
    out[_EX:] = Q[_EX:].sum(axis=-1)
    return out


def _run_block(
    st: _Setup, blk: tuple[int, int, int], seed_seq: np.random.SeedSequence, buf: FloatArray
) -> FloatArray:
    """Draw, estimate and reduce one block (points [p0, p1), s samples each): (9, E, k)."""
    p0, p1, s = blk
    k = p1 - p0
    E = st.E
    rng = np.random.Generator(np.random.PCG64(seed_seq))
    Q = buf[: _NCOL * st.m * k * s].reshape(_NCOL, st.m, k, s)
    rng.standard_normal(out=Q[_EX : _EY + 1])  # phase noise, (2, m, k, s)
    if st.compiled:
        return _run_block_compiled(st, p0, Q[_EX : _EY + 1], rng)
    pts = slice(p0, p1)
    if st.estimator == "known-depth":
        valid = _kernel_known_depth(st, pts, Q)
    elif st.estimator == "range":
        wS = None
        if st.sigma_S > 0.0:
            wS = np.empty((st.m, k, s))
            rng.standard_normal(out=wS)
        valid = _kernel_range(st, pts, Q, wS)
    else:
        valid = _shared_offset_in_groups(st, p0, Q)
    return _cell_sums(Q[:, :E], valid)


def _run_block_compiled(st: _Setup, p0: int, W: FloatArray, rng: np.random.Generator) -> FloatArray:
    """The compiled kernels on one block of phase draws W (2, m, k, s): (9, E, k)."""
    if st.estimator == "shared-offset":
        return _kernels.shared_offset_sums(
            W, sigma_a=st.sigma_a, geometry=st.geometry, max_iter=st.max_iter, p0=p0
        )
    wS = None
    if st.estimator == "range" and st.sigma_S > 0.0:
        wS = np.empty(W.shape[1:])
        rng.standard_normal(out=wS)
    return _kernels.per_auv_sums(
        W,
        wS,
        estimator=_kernels.KNOWN_DEPTH if st.estimator == "known-depth" else _kernels.RANGE,
        sigma_a=st.sigma_a,
        sigma_S=st.sigma_S,
        geometry=st.geometry,
        p0=p0,
    )


_GROUP = 4096  # AUV-samples per Gauss-Newton group: its ~10 work arrays stay in the L2 cache


def _shared_offset_in_groups(st: _Setup, p0: int, Q: FloatArray) -> BoolArray | None:
    """Run the shared-offset kernel over cache-sized groups of a block (per-sample results)."""
    _, m, k, s = Q.shape
    valid = np.ones((1, k, s), dtype=bool)
    g_pts = max(1, _GROUP // (m * s))  # whole points per group, or
    g_smp = s if g_pts > 1 or m * s <= _GROUP else max(1, _GROUP // m)  # samples per group
    for i0 in range(0, k, g_pts):
        i1 = min(i0 + g_pts, k)
        for j0 in range(0, s, g_smp):
            j1 = min(j0 + g_smp, s)
            v = _kernel_shared_offset(st, slice(p0 + i0, p0 + i1), Q[:, :, i0:i1, j0:j1])
            if v is not None:
                valid[:, i0:i1, j0:j1] = v
    return None if valid.all() else valid


def _use_compiled(engine: str, work: int) -> bool:
    """Whether a run of ``work`` AUV-samples uses the compiled kernels (see ``run_trials``)."""
    check_choice("engine", engine, ENGINES)
    if engine == "auto":
        return (work >= COMPILED_MIN_WORK or _kernels.loaded()) and _kernels.available()
    return engine == "compiled"


#: AUV-samples from which ``engine="auto"`` takes the compiled kernels (or any size once they
#: are loaded in the process): below, loading them (``import numba`` and the cached machine
#: code, ~0.3 s) costs more than it saves.
COMPILED_MIN_WORK = 1 << 22


def _layout(P: int, n: int, block: int) -> list[tuple[int, int, int]]:
    """The blocks (p0, p1, s) of a run: whole points when n <= block, else parts of one point."""
    if n <= block:
        kp = block // n
        return [(p, min(p + kp, P), n) for p in range(0, P, kp)]
    sizes = [min(block, n - s0) for s0 in range(0, n, block)]
    return [(p, p + 1, s) for p in range(P) for s in sizes]


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------
def run_trials(
    horizontal_distance: ArrayLike | None = None,
    depth: ArrayLike | None = None,
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    estimator: Estimator = "known-depth",
    n_auv: int | None = None,
    azimuths: ArrayLike | None = None,
    auv_xyz: ArrayLike | None = None,
    usv_xy: ArrayLike | None = None,
    timing_noise: float = 0.0,
    n_samples: int = 500,
    seed: int = 0,
    chunk_size: int = 1_000_000,
    block_size: int = 16_384,
    n_jobs: int = 1,
    max_iter: int = 50,
    tol: float = 1e-4,
    progress: Callable[[int, int], None] | None = None,
    engine: Engine = "auto",
) -> TrialResult:
    r"""Monte Carlo of a USBL estimator over a batch of geometries, next to its CRLB.

    Geometry: either rings (``horizontal_distance``, ``depth``, ``n_auv`` or ``azimuths``:
    :func:`ring_geometry`, USV at the origin, as in §4.2 of [1]) or explicit ``auv_xyz``
    (with optional ``usv_xy``). Each sample draws independent phase noise N(0, sigma²) on
    both phase differences of every AUV (and, for ``"range"``, slant-range noise
    N(0, (c sigma_t/2)²)), applies the estimator and accumulates the error statistics.

    Parameters
    ----------
    horizontal_distance : array_like, shape (P,) or scalar, optional
        p [m], >= 0 (ring geometry).
    depth : array_like, shape (P,) or scalar, optional
        z [m], > 0 (ring geometry).
    frequency, spacing, sound_speed : float
        f [Hz], d [m] (< c/(2f)), c [m/s]. Paper: 10e3, 0.04, 1500.
    phase_noise : float
        sigma of each phase difference [rad], > 0 (SPEC default 0.01).
    estimator : {"known-depth", "range", "shared-offset"}
        See the module docstring.
    n_auv : int, optional
        m >= 1 AUVs per ring at ``formation.optimal_azimuths(m)`` (default 1, or the number
        of ``azimuths``).
    azimuths : array_like, shape (m,), optional
        Ring azimuths [rad] instead of the optimal ones.
    auv_xyz : array_like, shape (m, 3) or (P, m, 3), optional
        Explicit AUV positions [m] (z > 0); excludes the ring arguments.
    usv_xy : array_like, shape (2,) or (P, 2), optional
        USV positions for ``auv_xyz`` [m]; default the origin.
    timing_noise : float
        sigma_t of the round-trip time [s], >= 0; used by ``"range"`` (sigma_S = c sigma_t/2).
    n_samples : int
        Samples per point, >= 2 (the paper: 500).
    seed : int
        >= 0, root of ``numpy.random.SeedSequence``.
    chunk_size : int
        Target samples (point x sample pairs) per chunk of work, >= 1; rounded to whole
        blocks. Does not change the result.
    block_size : int
        Samples per random stream, >= 1. Part of the stream definition (changes the draws).
    n_jobs : int
        Worker threads over chunks, >= 1. Does not change the result.
    max_iter : int
        Gauss-Newton iterations (``"shared-offset"``), >= 1.
    tol : float
        Gauss-Newton convergence, > 0, relative to the bound: a sample has converged when its
        offset step is <= ``tol * sqrt(trace J_m^-1)``. Samples not converged after
        ``max_iter`` steps are counted in ``n_failed``. The default 1e-4 leaves each estimate
        within ~1e-5 bound-widths of the exact ML (the iteration contracts ~10x per step): at
        the paper's settings epsilon_p² moves by < 1e-6 relative against ``tol=1e-12``, far
        below any Monte Carlo standard error.
    progress : callable, optional
        ``progress(done, total)`` in samples, called in the calling thread after each chunk.
    engine : {"auto", "numpy", "compiled"}
        The estimator kernels: NumPy's, or the compiled ones of :mod:`usblkit._kernels`
        (Numba; fused loops that release the GIL, ~1.3-4x faster); ``"auto"`` takes the
        compiled ones when Numba is installed and the run has at least
        :data:`COMPILED_MIN_WORK` AUV-samples or they are already loaded in the process.
        Does not change the result (bitwise; ``tests/test_kernels.py``). The first compiled
        run after an install compiles the kernels (seconds, then cached).

    Returns
    -------
    TrialResult

    Notes
    -----
    Point error and its standard error. For one estimate with errors e_i (i = 1..n), mean
    :math:`\bar e` and :math:`d_i = |e_i - \bar e|^2`,
    :math:`\hat\epsilon_p^2 = \sum_i d_i/(n - 1)` (the sum of the two sample variances) and,
    to leading order in 1/n,

    .. math:: \operatorname{Var}\hat\epsilon_p^2 \approx \frac{\mu_4 - \epsilon_p^4}{n},
              \quad \mu_4 = E|e - \mu|^4,

    estimated with the sample :math:`\mu_4` and :math:`\epsilon_p^2`. For Gaussian errors with
    covariance eigenvalues :math:`\lambda_{1,2}` this is
    :math:`2(\lambda_1^2 + \lambda_2^2)/n`: a relative error between :math:`\sqrt{1/n}`
    (isotropic) and :math:`\sqrt{2/n}` (one dominant axis), so SPEC's :math:`\sqrt{2/n}` is the
    upper end. For E > 1 estimates (independent AUVs) the variances add:
    :math:`\operatorname{SE}^2 = \sum_e \operatorname{Var}_e / E^2`. The ratio's SE is
    SE / bound.
    """
    _check_estimator(estimator)
    K = wavenumber_spacing(frequency=frequency, spacing=spacing, sound_speed=sound_speed)
    sigma = float(check_positive("phase_noise", phase_noise, unit="rad"))
    sigma_t = float(check_nonnegative("timing_noise", timing_noise, unit="s"))
    n = _as_int("n_samples", n_samples, 2)
    seed_i = _as_int("seed", seed, 0)
    chunk = _as_int("chunk_size", chunk_size, 1)
    block = _as_int("block_size", block_size, 1)
    jobs = _as_int("n_jobs", n_jobs, 1)
    iters = _as_int("max_iter", max_iter, 1)
    tol_f = float(check_positive("tol", tol))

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
            m_req = _as_int("n_auv", n_auv, 1)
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
    q, z = _relative(xyz, usv)
    q, z = np.ascontiguousarray(q), np.ascontiguousarray(z)
    S = np.sqrt((q * q).sum(-1) + z * z)
    P, m = z.shape
    g = q / S[..., None]

    def per_point(a: FloatArray) -> FloatArray:  # (P, m) -> (m, P, 1), contiguous
        return np.ascontiguousarray(a.T)[..., None]

    # J_k / (K²/sigma²) = [I - (S² + z²)/S⁴ q q^T] / S² (SPEC §3, written without u_hat)
    c = (S * S + z * z) / S**4
    S2 = S * S
    jxx = (1.0 - c * q[..., 0] ** 2) / S2
    jxy = -c * q[..., 0] * q[..., 1] / S2
    jyy = (1.0 - c * q[..., 1] ** 2) / S2
    Jxx, Jxy, Jyy = jxx.sum(-1), jxy.sum(-1), jyy.sum(-1)
    detJ = Jxx * Jyy - Jxy**2
    bound_scale = np.sqrt((Jxx + Jyy) / detJ) * sigma / K  # sqrt(trace J_m^-1) [m]
    st = _Setup(
        estimator=estimator,
        n_samples=n,
        m=m,
        E=1 if estimator == "shared-offset" else m,
        sigma_a=sigma / K,
        sigma_S=sound_speed * sigma_t / 2.0,
        qx=per_point(q[..., 0]),
        qy=per_point(q[..., 1]),
        z=per_point(z),
        S=per_point(S),
        gx=per_point(g[..., 0]),
        gy=per_point(g[..., 1]),
        jxx=per_point(jxx),
        jxy=per_point(jxy),
        jyy=per_point(jyy),
        ixx=(Jyy / detJ)[:, None],
        ixy=(-Jxy / detJ)[:, None],
        iyy=(Jxx / detJ)[:, None],
        max_iter=iters,
        tol=(tol_f * bound_scale)[:, None],
        compiled=_use_compiled(engine, P * n * m),
    )
    if st.compiled:
        g2 = {"gx": st.gx, "gy": st.gy, "qx": st.qx, "qy": st.qy, "z": st.z, "S": st.S}
        g2 |= {"jxx": st.jxx, "jxy": st.jxy, "jyy": st.jyy}
        geo = {key: a[..., 0] for key, a in g2.items()}  # (m, P), C-contiguous views
        geo |= {key: getattr(st, key)[:, 0] for key in ("ixx", "ixy", "iyy")}
        geo["tol2"] = st.tol[:, 0] ** 2
        st.geometry.update(geo)

    layout = _layout(P, n, block)

    # child j of SeedSequence(seed).spawn(len(layout)), built on demand (no list of children)
    def child(j: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(seed_i, spawn_key=(j,))

    per_block = (layout[0][1] - layout[0][0]) * layout[0][2]
    per_chunk = max(1, chunk // per_block)
    chunks = [range(j, min(j + per_chunk, len(layout))) for j in range(0, len(layout), per_chunk)]
    total = P * n

    def work(blocks: range) -> list[FloatArray]:
        buf = np.empty(_NCOL * m * per_block)  # workspace reused by the chunk's blocks
        return [_run_block(st, layout[j], child(j), buf) for j in blocks]

    results: list[list[FloatArray]] = []
    done = 0

    def collect(blocks: range, res: list[FloatArray]) -> None:
        nonlocal done
        results.append(res)
        done += sum((layout[j][1] - layout[j][0]) * layout[j][2] for j in blocks)
        if progress is not None:
            progress(done, total)

    if jobs == 1 or len(chunks) == 1:
        for c in chunks:
            collect(c, work(c))
    else:
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            for c, res in zip(chunks, pool.map(work, chunks), strict=True):
                collect(c, res)

    cells = np.concatenate([r for res in results for r in res], axis=-1)  # (9, E, n_cells)
    # cells are in block order, i.e. point-major; each point's cells are consecutive
    cell_point = np.concatenate([np.arange(p0, p1) for p0, p1, _ in layout])
    point_starts = np.searchsorted(cell_point, np.arange(P)).astype(np.intp)
    sums = cells if cells.shape[-1] == P else np.add.reduceat(cells, point_starts, axis=-1)
    return _finalise(
        st,
        np.moveaxis(sums, (0, 2), (2, 0)),  # (P, E, 9)
        xyz,
        usv,
        seed_i,
        block,
        frequency,
        spacing,
        sound_speed,
        sigma,
        sigma_t,
    )


def _finalise(
    st: _Setup,
    sums: FloatArray,
    xyz: FloatArray,
    usv: FloatArray,
    seed: int,
    block: int,
    frequency: float,
    spacing: float,
    sound_speed: float,
    sigma: float,
    sigma_t: float,
) -> TrialResult:
    cnt = sums[..., _N]
    n_valid = np.rint(cnt).astype(np.int64)
    nn = np.where(cnt > 1, cnt, np.nan)  # statistics need two samples; NaN otherwise
    mx, my = sums[..., _EX] / nn, sums[..., _EY] / nn
    cxx = sums[..., _XX] / nn - mx * mx  # biased (1/n) central moments
    cxy = sums[..., _XY] / nn - mx * my
    cyy = sums[..., _YY] / nn - my * my
    w = mx * mx + my * my
    R = (sums[..., _XX] + sums[..., _YY]) / nn
    mu4 = (
        sums[..., _RR] / nn
        - 4.0 * (mx * sums[..., _REX] + my * sums[..., _REY]) / nn
        + 2.0 * w * R
        + 4.0
        * (mx * mx * sums[..., _XX] + 2 * mx * my * sums[..., _XY] + my * my * sums[..., _YY])
        / nn
        - 3.0 * w * w
    )
    tr_biased = cxx + cyy
    var_eps2 = np.maximum(mu4 - tr_biased**2, 0.0) / nn  # Var of one estimate's eps_p²
    corr = nn / (nn - 1.0)
    cov = np.empty((*cxx.shape, 2, 2))
    cov[..., 0, 0], cov[..., 0, 1] = cxx * corr, cxy * corr
    cov[..., 1, 0], cov[..., 1, 1] = cxy * corr, cyy * corr
    bcov = bound_covariance(
        xyz,
        estimator=st.estimator,  # type: ignore[arg-type]
        frequency=frequency,
        spacing=spacing,
        sound_speed=sound_speed,
        phase_noise=sigma,
        timing_noise=sigma_t,
        usv_xy=usv,
    )
    E = cov.shape[1]
    eps2 = (cov[..., 0, 0] + cov[..., 1, 1]).mean(axis=-1)
    bnd = (bcov[..., 0, 0] + bcov[..., 1, 1]).mean(axis=-1)
    se = np.sqrt(var_eps2.sum(axis=-1)) / E
    total_per_point = st.n_samples * E
    return TrialResult(
        estimator=st.estimator,
        n_samples=st.n_samples,
        seed=seed,
        block_size=block,
        usv_xy=usv,
        auv_xyz=xyz,
        frequency=float(frequency),
        spacing=float(spacing),
        sound_speed=float(sound_speed),
        phase_noise=sigma,
        timing_noise=sigma_t,
        n_valid=n_valid,
        bias=np.stack([mx, my], axis=-1),
        covariance=cov,
        bound_covariance=bcov,
        point_error_sq=eps2,
        bound=bnd,
        ratio=eps2 / bnd,
        ratio_std_error=se / bnd,
        n_failed=total_per_point - n_valid.sum(axis=-1),
        fourth_central_moment=mu4,
    )


def fig7_trials(
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    depth: float = 800.0,
    horizontal_distance: ArrayLike = (0.0, 250.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0),
    n_auv: tuple[int, ...] = (1, 2, 3, 4),
    estimator: Estimator = "shared-offset",
    n_samples: int = 500,
    seed: int = 0,
    n_jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[int, TrialResult]:
    """The Monte Carlo runs of Fig. 7 of [1]: one :func:`run_trials` per formation size m.

    Rings at ``formation.optimal_azimuths(m)``, depth z, USV at the origin; by default the
    ``"shared-offset"`` estimator, whose bound is the paper's J_m^-1. Each m uses the same
    ``seed`` (so the m curves share their random streams where their layouts coincide).
    ``progress(done, total)`` counts samples over all the runs.

    Returns
    -------
    dict
        m -> :class:`TrialResult`.
    """
    p = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    sizes = [_as_int("n_auv", m, 1) for m in n_auv]
    total = len(sizes) * p.size * _as_int("n_samples", n_samples, 2)
    offset = 0
    out: dict[int, TrialResult] = {}
    for m in sizes:

        def relay(done: int, _total: int, base: int = offset) -> None:
            if progress is not None:
                progress(base + done, total)

        out[m] = run_trials(
            p,
            depth,
            frequency=frequency,
            spacing=spacing,
            sound_speed=sound_speed,
            phase_noise=phase_noise,
            estimator=estimator,
            n_auv=m,
            n_samples=n_samples,
            seed=seed,
            n_jobs=n_jobs,
            progress=relay,
        )
        offset += p.size * n_samples
    return out
