r"""Optimal AUV formations for USBL cooperative location: §3.3 and the r_m of §3.4 of [1].

For m AUVs at a common slant range S₀ and elevation gamma₀ (s = sin⁴gamma₀), SPEC §3 gives

.. math:: \det J_m = \left(\frac{K^2}{\sigma^2}\right)^2\frac{m^2 s + (1 - s)^2 F}{S_0^4},
          \qquad F = \sum_{i<j}\sin^2(\varphi_i - \varphi_j)
          = \frac{m^2}{4} - \frac{1}{4}\Big|\sum_k e^{2i\varphi_k}\Big|^2,

so the optimum is F = m²/4, reached exactly when sum_k e^{2i phi_k} = 0. The optimum is never
unique: rotating the formation about the USV, or moving one AUV to the opposite bearing
(phi -> phi + pi), leaves det J_m unchanged, and for m >= 4 there is a continuum of optima (e.g.
the paper's m = 4 family with alpha12 = alpha34 = 90°, which has F = 4 for every alpha13).

The unequal-range optimum (:func:`optimize_formation`) is a small smooth problem solved with
SciPy (BFGS from deterministic Halton multi-starts, analytic gradient); the rest are closed
forms and :func:`scipy.optimize.brentq`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import fisher
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_positive, check_range
from usblkit.usbl import UsblArray
from usblkit.vocab import RmPolicy

__all__ = [
    "FormationResult",
    "azimuths_m3",
    "azimuths_m4",
    "optimal_azimuths",
    "optimize_formation",
    "r_m",
    "ring",
    "spread",
]


def ring(
    *,
    azimuths: ArrayLike,
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    center: ArrayLike = (0.0, 0.0),
) -> FloatArray:
    """AUV positions of a ring formation around the USV, (..., m, 3) [m].

    AUV k at ``center + p_k (cos phi_k, sin phi_k)`` and depth z_k.

    Parameters
    ----------
    azimuths : array_like, shape (..., m)
        Bearings phi_k from the USV [rad], CCW from +x.
    horizontal_distance : array_like
        p [m], >= 0; broadcast against ``azimuths`` (scalar, (..., 1) or (..., m)).
    depth : array_like
        z [m], >= 0, positive down; broadcast like ``horizontal_distance``.
    center : array_like, shape (..., 2)
        The USV's position [m].

    Returns
    -------
    ndarray, shape (..., m, 3)
    """
    phi = as_float_array("azimuths", azimuths)
    if phi.ndim == 0:
        raise ValueError(f"azimuths must have shape (..., m); got shape {phi.shape}")
    p = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m")
    z = check_range("depth", depth, lo=0.0, unit="m")
    c = as_float_array("center", center)
    if c.ndim == 0 or c.shape[-1] != 2:
        raise ValueError(f"center must have shape (..., 2); got shape {c.shape}")
    phi, p, z = np.broadcast_arrays(phi, p, z)
    x = c[..., None, 0] + p * np.cos(phi)
    y = c[..., None, 1] + p * np.sin(phi)
    x, y, z = np.broadcast_arrays(x, y, z)
    return np.stack([x, y, z], axis=-1)


def spread(azimuths: ArrayLike) -> FloatArray:
    r"""Angular spread F = sum_{i<j} sin²(phi_i - phi_j) of a formation, (..., m) -> (...).

    .. math:: F = \frac{m^2}{4} - \frac{1}{4}\Big|\sum_k e^{2i\varphi_k}\Big|^2

    (from sin²x = (1 - cos 2x)/2 and abs(sum e^{2i phi})² = m + 2 sum_{i<j} cos 2(phi_i - phi_j)).
    In [0, m²/4].
    """
    phi = as_float_array("azimuths", azimuths)
    if phi.ndim == 0:
        raise ValueError(f"azimuths must have shape (..., m); got shape {phi.shape}")
    m = phi.shape[-1]
    z = np.sum(np.exp(2j * phi), axis=-1)
    return np.maximum(m * m / 4.0 - (z.real**2 + z.imag**2) / 4.0, 0.0)


def optimal_azimuths(m: int) -> FloatArray:
    """One optimal formation of m equal-range AUVs: phi_k = k pi / m, k = 0..m-1 [rad].

    For m >= 2, sum_k e^{2 i k pi/m} = 0, so F = m²/4 (the maximum); m = 2 gives 0° and 90°,
    m = 3 gives 0°, 60°, 120° (alpha = 60°; the equilateral 0°, 120°, 240° is the same up to
    phi -> phi + pi), m = 4 gives 0°, 45°, 90°, 135°. For m = 1 the bearing is irrelevant
    (the best single-AUV position is directly below the USV, §3.3 of [1]) and 0 is returned.
    Not unique: see the module docstring.
    """
    if isinstance(m, bool) or int(m) != m or m < 1:
        raise ValueError(f"m must be an integer >= 1; got {m!r}")
    return np.arange(int(m), dtype=float) * (math.pi / int(m))


def azimuths_m3(theta: ArrayLike) -> FloatArray:
    """m = 3 formation of Fig. 8 of [1]: alpha12 = alpha23 = theta, bearings (0, theta, 2 theta).

    Parameters
    ----------
    theta : array_like
        [rad].

    Returns
    -------
    ndarray, shape (..., 3)
        [rad]. Optimal (F = 9/4) at theta = 60° and 120°; F(90°) = 2.
    """
    t = as_float_array("theta", theta)
    return np.stack([np.zeros_like(t), t, 2.0 * t], axis=-1)


def azimuths_m4(theta: ArrayLike) -> FloatArray:
    """m = 4 formation of Fig. 9 of [1]: alpha12 = alpha34 = 90°, alpha13 = theta.

    Bearings (0, pi/2, theta, theta + pi/2). Then sum e^{2i phi} = 1 - 1 + e^{2i theta}
    - e^{2i theta} = 0, so F = 4 = m²/4 for EVERY theta: the paper's claim that theta = 90° is
    the optimum (and its Figs. 5(c)-(d), 9) cannot be reproduced (SPEC §4 erratum).

    Returns
    -------
    ndarray, shape (..., 4)
        [rad].
    """
    t = as_float_array("theta", theta)
    z = np.zeros_like(t)
    return np.stack([z, z + math.pi / 2.0, t, t + math.pi / 2.0], axis=-1)


@dataclass(frozen=True)
class FormationResult:
    """A numerically optimal formation.

    Attributes
    ----------
    azimuths : ndarray, shape (m,)
        Bearings [rad] with the first AUV at 0 and every bearing wrapped to [0, pi) (phi and
        phi + pi are equivalent).
    determinant : float
        det J_m at the optimum [1/m⁴].
    log10_det : float
        lg det J_m.
    pair_fraction : float
        sum_{i<j} b_i b_j sin² alpha_ij / ((sum b)²/4) in [0, 1], b_k = (1 - s_k)/S_k²: how
        much of the angular term's upper bound is reached (1 when sum b_k e^{2i phi_k} = 0).
    n_starts : int
        Number of multi-starts.
    """

    azimuths: FloatArray
    determinant: float
    log10_det: float
    pair_fraction: float
    n_starts: int


def optimize_formation(
    *,
    horizontal_distances: ArrayLike,
    depths: ArrayLike,
    array: UsblArray,
    phase_noise: float,
    n_starts: int = 16,
) -> FormationResult:
    r"""Bearings maximising det J_m for AUVs at given (unequal) ranges and depths.

    Only the angular term of :func:`usblkit.fisher.det_closed_form` depends on the bearings:
    maximise P(phi) = sum_{i<j} b_i b_j sin²(phi_i - phi_j), b_k = (1 - s_k)/S_k², with phi_1 = 0
    fixed (rotation invariance), by BFGS with the analytic gradient
    ∂P/∂phi_k = sum_{j != k} b_k b_j sin 2(phi_k - phi_j) from deterministic (unscrambled
    Halton) starts. P <= (sum b)²/4, with equality iff sum b_k e^{2i phi_k} = 0, which is
    reachable iff max b_k <= sum of the others (triangle inequality).

    Parameters
    ----------
    horizontal_distances, depths : array_like, shape (m,)
        p_k [m], z_k [m] of each AUV (broadcast against each other).
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad].
    n_starts : int
        Multi-starts, >= 1.

    Returns
    -------
    FormationResult
    """
    p = check_range("horizontal_distances", horizontal_distances, lo=0.0, unit="m")
    z = check_range("depths", depths, lo=0.0, unit="m")
    p, z = np.broadcast_arrays(np.atleast_1d(p), np.atleast_1d(z))
    if p.ndim != 1:
        raise ValueError(f"horizontal_distances must have shape (m,); got shape {p.shape}")
    n_starts = int(check_range("n_starts", n_starts, lo=1.0))
    m = p.size
    b, bsum, scale = _angular_weights(p, z)
    best = _best_bearings(b, bsum, scale, n_starts) if m > 1 else np.zeros(1)
    det = float(
        fisher.det_closed_form(
            horizontal_distances=p,
            depths=z,
            azimuths=best,
            array=array,
            phase_noise=phase_noise,
        )
    )
    e = np.sum(b * np.exp(2j * best))
    frac = (bsum * bsum - abs(e) ** 2) / 4.0 / scale if m > 1 else 0.0
    return FormationResult(
        azimuths=best,
        determinant=det,
        log10_det=math.log10(det),
        pair_fraction=float(frac),
        n_starts=n_starts,
    )


def _angular_weights(p: FloatArray, z: FloatArray) -> tuple[FloatArray, float, float]:
    """b_k = (1 - s_k)/S_k² [1/m²], their sum, and the scale (sum b)²/4 of P (1 if sum b = 0)."""
    S2 = p**2 + z**2
    if np.any(S2 <= 0.0):
        raise ValueError("horizontal_distances and depths must not both be 0 (slant range 0)")
    b = (1.0 - (z**2 / S2) ** 2) / S2
    bsum = float(np.sum(b))
    scale = bsum * bsum / 4.0 if bsum > 0.0 else 1.0
    return b, bsum, scale


def _negative_pair(
    x: FloatArray, b: FloatArray, bsum: float, scale: float
) -> tuple[float, FloatArray]:
    """-P(phi)/scale and its gradient in phi_2..phi_m (phi_1 = 0)."""
    phi = np.concatenate([[0.0], x])
    e = np.sum(b * np.exp(2j * phi))
    pair = (bsum * bsum - abs(e) ** 2) / 4.0
    # ∂|e|²/∂phi_k = 2 Re(conj(e) * 2i b_k e^{2i phi_k}) -> dP/dphi_k = -that / 4
    grad = -np.real(np.conj(e) * 2j * b * np.exp(2j * phi)) / 2.0
    return -pair / scale, -grad[1:] / scale


def _best_bearings(b: FloatArray, bsum: float, scale: float, n_starts: int) -> FloatArray:
    """BFGS from ``n_starts`` Halton starts; the best bearings wrapped to [0, pi) (m >= 2)."""
    from scipy.optimize import minimize  # lazily: scipy.stats + optimize cost ~0.5 s to import
    from scipy.stats import qmc

    m = b.size
    starts = qmc.Halton(d=m - 1, scramble=False).random(n_starts + 1)[1:] * math.pi
    best_val, best = math.inf, np.zeros(m)
    for x0 in starts:
        res = minimize(
            _negative_pair,
            x0,
            args=(b, bsum, scale),
            jac=True,
            method="BFGS",
            options={"gtol": 1e-12},
        )
        if res.fun < best_val:
            best_val, best = float(res.fun), np.concatenate([[0.0], res.x])
    best = np.mod(best, math.pi)
    best[np.isclose(best, math.pi, rtol=0.0, atol=1e-12)] = 0.0  # -0 wraps to pi: same
    return best


def _bracket(fun: object, p0: float) -> float:
    """Smallest p = p0 * 2^k with fun(p) > 0 (fun(0) < 0 assumed)."""
    p = p0
    for _ in range(80):
        if fun(p) > 0.0:  # type: ignore[operator]
            return p
        p *= 2.0
    raise ValueError("r_m: no sign change found up to p = 2^80 * depth")  # pragma: no cover


def r_m(
    *,
    azimuths: ArrayLike,
    depth: float,
    array: UsblArray,
    phase_noise: float,
    policy: RmPolicy = "argmax",
    fraction: float = 0.5,
    error_limit: float | None = None,
) -> float:
    r"""The horizontal USV-AUV distance r_m of §3.4 of [1] under a stated policy [m].

    The AUVs form a ring (bearings ``azimuths``) at horizontal distance p and depth z.

    - ``"argmax"``: the paper's r_m = argmax_p det J_m. It is exactly 0 for every m, depth and
      formation: with t = z²/S², det J_m ∝ t² g(t), g(t) = m² t² + F t² (1 - t²)², and
      g'(t) = 4 m² t³ + 2 F t (1 - t²)(1 - 3 t²) > 0 on (0, 1] since F <= m²/4 and
      3x² + 4x + 1 > 0; t decreases strictly in p, so det J_m does too.
    - ``"det_fraction"``: the p where det J_m falls to ``fraction`` (eta) of its p = 0 value.
    - ``"crlb_limit"``: the p where the point error bound eps_p reaches ``error_limit``.

    Both are monotone in p for the optimal formations (eps_p² = 4σ²S²/(K² m (1 + s)) when
    sum e^{2i phi} = 0), and solved with :func:`scipy.optimize.brentq` after doubling a bracket.

    .. note:: Erratum §3.4. "r_m = argmax{det J_m}" is degenerate (always 0, see above), so
       the circle radius r_k = max(r̂_k, r_m, r_s) never uses it; the two other policies give
       a usable standoff distance.

    Parameters
    ----------
    azimuths : array_like, shape (m,)
        Bearings [rad].
    depth : float
        z [m], > 0.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad].
    policy : {"argmax", "det_fraction", "crlb_limit"}
    fraction : float
        eta in (0, 1) for ``"det_fraction"``.
    error_limit : float, optional
        eps_p limit [m] for ``"crlb_limit"`` (required there).

    Returns
    -------
    float
        r_m [m].

    Raises
    ------
    ValueError
        On an unknown policy, or for ``"crlb_limit"`` if the limit is not above the bound at
        p = 0 (unreachable: no distance meets it).
    """
    phi = as_float_array("azimuths", azimuths)
    z = float(check_positive("depth", depth, unit="m"))
    kw: dict[str, Any] = {
        "array": array,
        "phase_noise": float(check_positive("phase_noise", phase_noise, unit="rad")),
    }
    if policy == "argmax":
        fisher.fisher_information_ring(0.0, z, phi, **kw)  # validate the inputs
        return 0.0
    if policy == "det_fraction":
        return _r_m_det_fraction(phi, z, kw, fraction)
    if policy == "crlb_limit":
        return _r_m_crlb_limit(phi, z, kw, error_limit)
    raise ValueError(
        f"policy must be one of 'argmax', 'det_fraction', 'crlb_limit'; got {policy!r}"
    )


def _r_m_det_fraction(phi: FloatArray, z: float, kw: dict[str, Any], fraction: float) -> float:
    """The p where det J_m falls to ``fraction`` of its p = 0 value (policy "det_fraction")."""
    eta = float(check_range("fraction", fraction, lo=0.0, hi=1.0, lo_open=True, hi_open=True))
    det0 = float(fisher.determinant(fisher.fisher_information_ring(0.0, z, phi, **kw)))

    def below(p: float) -> float:
        J = fisher.fisher_information_ring(p, z, phi, **kw)
        return eta - float(fisher.determinant(J)) / det0

    from scipy.optimize import brentq

    hi = _bracket(below, z)
    return float(brentq(below, 0.0, hi, xtol=1e-12 * z, rtol=1e-14))


def _r_m_crlb_limit(
    phi: FloatArray, z: float, kw: dict[str, Any], error_limit: float | None
) -> float:
    """The p where eps_p reaches ``error_limit`` (policy "crlb_limit")."""
    if error_limit is None:
        raise ValueError("policy='crlb_limit' needs error_limit [m]; got None")
    lim = float(check_positive("error_limit", error_limit, unit="m"))
    eps0 = float(fisher.point_error_bound(fisher.fisher_information_ring(0.0, z, phi, **kw)))
    if lim <= eps0:
        raise ValueError(
            f"error_limit must be in ({eps0:g}, inf) m: the point error bound directly above "
            f"the formation (p = 0) is already {eps0:g} m; got {lim:g}"
        )

    def over(p: float) -> float:
        J = fisher.fisher_information_ring(p, z, phi, **kw)
        return float(fisher.point_error_bound(J)) - lim

    from scipy.optimize import brentq

    hi = _bracket(over, z)
    return float(brentq(over, 0.0, hi, xtol=1e-12 * z, rtol=1e-14))
