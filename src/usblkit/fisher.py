r"""Fisher information of USBL cooperative location: Eqs. (16)-(33) of [1].

Model (SPEC §3). The state is the USV position X = [x, y] (depth known); each AUV k gives the
two phase differences h_k(X) = K q_k / S_k, q_k = (x_k - x, y_k - y), with Gaussian noise
R = sigma² I. The Fisher information is J = sum_k H_kᵀ R⁻¹ H_k with H_k = ∂h_k/∂X.

Two views of the same measurements
----------------------------------
*Shared unknown* (the paper's J_m, :func:`fisher_information`): one 2-D unknown common to all
AUVs — the USV position, or equivalently a common offset of a rigid formation relative to the
USV. Every AUV informs the same unknown, so J_m = sum_k J_k and the formation's azimuths matter:
an AUV's information is weak radially (eigenvalue K² sin⁴γ/(σ²S²)) and strong tangentially
(K²/(σ²S²)), and spreading the bearings fills the weak directions (§3.3, :mod:`usblkit.formation`).

*Per-AUV view* (:func:`per_auv_fisher_information`, :func:`per_auv_crlb`,
:func:`block_diagonal`): the USV position is taken as known (GPS) and each AUV's own horizontal
position is the unknown; the FIM of the m unknowns is block diagonal diag(J_1, ..., J_m) and
AUV k's CRLB is J_k⁻¹, which depends on its own range and elevation only, never on the formation
angles. (J_k is the same matrix in both views: ∂h_k/∂P_k = -∂h_k/∂X.)

Extensions (beyond the paper, each an option and FD-verified in the tests): measured slant
range (``timing_noise``; sigma_S = c sigma_t / 2), unknown depth (``depth="unknown"``: the state
becomes the 3-D USV/formation offset [x, y, z]), AUV depth sensors (``depth_noise``, with the
3-D state) and an SNR-driven phase noise (``phase_noise=SnrPhaseNoise(...)``, the
``sigma_model = "snr"`` of SPEC §3).

Why hand-written: the matrices are 2×2 (or 3×3) closed forms evaluated on grids of 10⁶ USV
positions; ``np.linalg`` on stacks of tiny matrices is slower and allocates (..., m, 2, 2)
temporaries, so the sums over AUVs accumulate the three (six) unique entries as arrays of the
grid's shape, and determinants and inverses are the explicit 2×2 / 3×3 formulas.

References
----------
[1] The paper of :mod:`usblkit` (its reference is there).

[2] S. M. Kay, Fundamentals of Statistical Signal Processing: Estimation Theory, Prentice Hall,
    1993, §3.9 (Fisher information of a Gaussian model with parameter-free covariance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit import acoustics, ocean
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import (
    as_float_array,
    check_last_axis,
    check_positive,
    check_range,
)
from usblkit.usbl import (
    Attitude,
    Installation,
    MeasurementNoise,
    SeaJacobian,
    UsblArray,
    relative_geometry,
    sea_jacobian,
)
from usblkit.vocab import DepthMode

__all__ = [
    "SnrPhaseNoise",
    "block_diagonal",
    "crlb",
    "det_closed_form",
    "det_equal_range",
    "determinant",
    "fisher_information",
    "fisher_information_ring",
    "fisher_information_with_nuisance",
    "information_determinant",
    "log10_det",
    "log10_det_ring",
    "measurement_jacobian",
    "per_auv_crlb",
    "per_auv_fisher_information",
    "per_auv_fisher_polar",
    "point_error_bound",
    "sea_nuisance_jacobian",
    "sea_per_auv_fisher_information",
]


@dataclass(frozen=True)
class SnrPhaseNoise:
    """Range-dependent phase noise from the link budget (``sigma_model = "snr"``, SPEC §1, §3).

    sigma(S) = sqrt(2 / (N 10^(SNR(S)/10))) with SNR(S) the echo margin at one-way range S with
    DT = 0 (:meth:`usblkit.acoustics.LinkBudget.signal_to_noise_ratio`) and N = ``n_samples``
    (:func:`usblkit.acoustics.phase_noise_from_snr`). The frequency is the link's (the
    array's: ``Scenario.link_budget()`` and ``Scenario.array()`` share ``[sonar]``).

    Attributes
    ----------
    link : usblkit.acoustics.LinkBudget
        SL, TS, n_tr, f, wind, shipping, B and k of the echo (its DT is not used).
    n_samples : float
        Independent samples per phase estimate N [-], >= 1.

    .. note:: With the paper's SL = 500 dB the SNR exceeds the +300 dB accepted by
       :func:`~usblkit.acoustics.phase_noise_from_snr` (sigma would be ~1e-17 rad): use a
       realistic source level (e.g. 190 dB) with this model.
    """

    link: acoustics.LinkBudget
    n_samples: float

    def __post_init__(self) -> None:
        if not isinstance(self.link, acoustics.LinkBudget):
            raise ValueError(f"link must be a LinkBudget; got {type(self.link).__name__}")
        object.__setattr__(
            self, "n_samples", float(check_range("n_samples", self.n_samples, lo=1.0))
        )

    def sigma(self, slant_range: ArrayLike) -> FloatArray:
        """Phase-difference standard deviation at slant range S [m] -> [rad]."""
        snr = self.link.signal_to_noise_ratio(slant_range)
        return acoustics.phase_noise_from_snr(snr, n_samples=self.n_samples)


PhaseNoise = float | ArrayLike | SnrPhaseNoise


def _sigma(phase_noise: PhaseNoise, S: FloatArray) -> FloatArray:
    """Phase sigma broadcast against S (..., m) [rad]."""
    if isinstance(phase_noise, SnrPhaseNoise):
        return phase_noise.sigma(S)
    return check_positive("phase_noise", phase_noise, unit="rad")


def _sigma_for_auv(phase_noise: PhaseNoise, k: int, m: int) -> PhaseNoise:
    """The k-th AUV's slice of a per-AUV sigma array (..., m), or the model itself."""
    if isinstance(phase_noise, SnrPhaseNoise):
        return phase_noise
    sig = check_positive("phase_noise", phase_noise, unit="rad")
    if sig.ndim == 0:
        return sig
    if sig.shape[-1] not in (1, m):
        raise ValueError(
            f"phase_noise must broadcast against (..., m={m}) AUVs; got shape {sig.shape}"
        )
    return sig[..., k if sig.shape[-1] == m else 0][..., None]


def _range_sigma(timing_noise: float | None, sound_speed: float) -> float | None:
    if timing_noise is None:
        return None
    return 0.5 * sound_speed * float(check_positive("timing_noise", timing_noise, unit="s"))


def _check_options(
    depth: str, depth_noise: float | None, timing_noise: float | None, *, shared: bool = False
) -> float | None:
    if depth not in ("known", "unknown"):
        raise ValueError(f"depth must be one of 'known', 'unknown'; got {depth!r}")
    if depth == "known":
        if depth_noise is not None:
            raise ValueError(
                "depth_noise applies only with depth='unknown' (with depth='known' the depth "
                f"is exact); got depth_noise={depth_noise!r}"
            )
        return None
    if timing_noise is None and depth_noise is None and not shared:
        raise ValueError(
            "depth='unknown' with phases only is singular: each AUV's phases fix only its "
            "direction, so its information has a null vector along the line of sight; pass "
            "timing_noise (measured slant range) and/or depth_noise (depth sensor)"
        )
    return None if depth_noise is None else float(check_positive("depth_noise", depth_noise))


def _require_observable(J: FloatArray) -> None:
    """Raise if a phases-only 3-D J_m is singular (m = 1 or collinear lines of sight)."""
    scale = np.trace(J, axis1=-2, axis2=-1) / 3.0
    if np.any(determinant(J) <= 1e-9 * scale**3):
        raise ValueError(
            "depth='unknown' with phases only is singular here: the shared 3-D offset needs "
            "at least 2 AUVs with non-collinear lines of sight (each AUV's phases fix only its "
            "direction); add AUVs, or pass timing_noise (slant range) or depth_noise"
        )


def _check_geometry(usv_xy: ArrayLike, auv_xyz: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """API entry check: finite (..., 2) USV and (..., m, 3) AUV arrays with m >= 1, non-empty."""
    usv = check_last_axis("usv_xy", as_float_array("usv_xy", usv_xy), 2)
    auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
    if auv.ndim < 2 or auv.shape[-2] == 0:
        raise ValueError(f"auv_xyz must have shape (..., m, 3) with m >= 1; got shape {auv.shape}")
    if usv.size == 0 or auv.size == 0:
        raise ValueError(
            f"usv_xy and auv_xyz must not be empty; got shapes {usv.shape} and {auv.shape}"
        )
    return usv, auv


# --------------------------------------------------------------------------------------------
# Jacobian


def measurement_jacobian(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
) -> FloatArray:
    r"""Jacobian of the phase measurements w.r.t. the USV position, Eqs. (25)-(26) of [1].

    .. math:: H_k = \frac{\partial h_k}{\partial X} = -\frac{K}{S_k^3}
              \left(S_k^2 I - q_k q_k^\mathsf{T}\right), \quad q_k = (u, v)

    i.e. ∂Δφ_x/∂x = -K(v² + z²)/S³, ∂Δφ_x/∂y = +K u v/S³, ∂Δφ_y/∂y = -K(u² + z²)/S³.

    .. note:: Erratum Eqs. (25)-(26). The printed off-diagonal entries carry the wrong sign
       (-K u v/S³); checked by central finite differences and sympy in the tests.

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV position [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m].
    array : UsblArray
        f [Hz], d [m], c [m/s].

    Returns
    -------
    ndarray, shape (..., m, 2, 2)
        H[..., k, i, j] = ∂(Δφ_i of AUV k)/∂X_j [rad/m], i over (x, y) phases, j over (x, y).
    """
    usv_xy, auv_xyz = _check_geometry(usv_xy, auv_xyz)
    K = array.wavenumber_spacing
    u, v, z, S = relative_geometry(usv_xy, auv_xyz)
    g = -K / S**3
    S2 = S * S
    row_x = np.stack([g * (S2 - u * u), -g * u * v], axis=-1)
    row_y = np.stack([-g * u * v, g * (S2 - v * v)], axis=-1)
    return np.stack([row_x, row_y], axis=-2)


# --------------------------------------------------------------------------------------------
# Per-AUV information entries (shared by the per-AUV and the accumulated forms)


def _entries(
    u: FloatArray,
    v: FloatArray,
    z: FloatArray,
    S: FloatArray,
    *,
    K: float,
    sigma: FloatArray,
    sigma_S: float | None,
    depth: str,
    sigma_z: float | None,
) -> dict[str, FloatArray]:
    """Unique entries of J_k: 'xx', 'xy', 'yy' (+ 'xz', 'yz', 'zz' for depth='unknown')."""
    S2 = S * S
    kk = (K / sigma) ** 2
    if depth == "known":
        # J_k = a I - b q qᵀ, a = K²/(σ²S²), b = K²(S² + z²)/(σ²S⁶) (the SPEC §3 polar form
        # K²/(σ²S²)[I - (1 - sin⁴γ) ûûᵀ] written without the p = 0 singularity of û);
        # a measured range adds q qᵀ/(S² σ_S²) (cos²γ ûûᵀ/σ_S²).
        a = kk / S2
        b = a * (S2 + z * z) / (S2 * S2)
        if sigma_S is not None:
            b = b - 1.0 / (S2 * sigma_S**2)
        bu = b * u
        return {"xx": a - bu * u, "xy": -bu * v, "yy": a - b * v * v}
    # 3-D state, r = (u, v, z): J = K²/(σ²S⁶)[S⁴ P - S²(q̃ rᵀ + r q̃ᵀ) + p² r rᵀ]
    # with P = diag(1, 1, 0), q̃ = (u, v, 0); range adds r rᵀ/(S² σ_S²); depth adds e_z e_zᵀ/σ_z².
    c = kk / (S2 * S2 * S2)
    p2 = u * u + v * v
    t = p2 - 2.0 * S2
    e = {
        "xx": c * (S2 * S2 + t * u * u),
        "xy": c * t * u * v,
        "yy": c * (S2 * S2 + t * v * v),
        "xz": -c * z * z * u * z,
        "yz": -c * z * z * v * z,
        "zz": c * p2 * z * z,
    }
    if sigma_S is not None:
        w = 1.0 / (S2 * sigma_S**2)
        r = {"x": u, "y": v, "z": z}
        for key in e:
            e[key] = e[key] + w * r[key[0]] * r[key[1]]
    if sigma_z is not None:
        e["zz"] = e["zz"] + 1.0 / sigma_z**2
    return e


def _assemble(e: dict[str, FloatArray], n: int) -> FloatArray:
    if n == 2:
        rows = [[e["xx"], e["xy"]], [e["xy"], e["yy"]]]
    else:
        rows = [
            [e["xx"], e["xy"], e["xz"]],
            [e["xy"], e["yy"], e["yz"]],
            [e["xz"], e["yz"], e["zz"]],
        ]
    shape = np.broadcast_shapes(*(np.shape(x) for row in rows for x in row))
    out = np.empty((*shape, n, n))
    for i, row in enumerate(rows):
        for j, x in enumerate(row):
            out[..., i, j] = x
    return out


def per_auv_fisher_information(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    phase_noise: PhaseNoise,
    timing_noise: float | None = None,
    depth: DepthMode = "known",
    depth_noise: float | None = None,
) -> FloatArray:
    r"""Fisher information J_k of each AUV's measurements, Eq. (27) of [1] (corrected).

    Phases only, depth known (the paper):

    .. math:: J_k = \frac{K^2}{\sigma^2 S_k^2}\left[I - (1 - \sin^4\gamma_k)\,
              \hat u_k \hat u_k^\mathsf{T}\right], \quad \sin\gamma_k = z_k / S_k

    i.e. J_xx = K²[(v² + z²)² + u²v²]/(σ²S⁶), J_xy = -K²(S² + z²)uv/(σ²S⁶).

    .. note:: Erratum Eq. (27). The printed off-diagonal K²(S² + z²)² x y/(σ²S⁶) has a
       squared factor and the wrong sign; the diagonal is right. Checked against
       H_kᵀ H_k/σ² with a finite-difference H_k and against sympy in the tests.

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV position [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUV positions [m].
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float, array_like (..., m) or SnrPhaseNoise
        Phase-difference standard deviation sigma [rad] (constant, or per AUV), or a
        link-budget model giving sigma(S_k) (``sigma_model = "snr"``).
    timing_noise : float, optional
        Round-trip timing sigma_t [s] > 0: adds the measured slant range with
        sigma_S = c sigma_t / 2 (with depth known, J_k += cos²γ ûûᵀ/σ_S²).
    depth : {"known", "unknown"}
        "unknown": the state is the 3-D offset [x, y, z] of the USV array (equivalently minus a
        common offset of the formation), z positive down; needs ``timing_noise`` or
        ``depth_noise`` (phases alone leave each J_k singular along the line of sight).
    depth_noise : float, optional
        Depth-sensor sigma_z [m] > 0 of each AUV (only with ``depth="unknown"``): adds
        e_z e_zᵀ/σ_z².

    Returns
    -------
    ndarray, shape (..., m, n, n)
        J_k [1/m²], n = 2 (depth known) or 3. For large grids where only the sum is needed
        use :func:`fisher_information`, which never forms this (..., m, n, n) array.
    """
    usv_xy, auv_xyz = _check_geometry(usv_xy, auv_xyz)
    K = array.wavenumber_spacing
    sigma_z = _check_options(depth, depth_noise, timing_noise)
    sigma_S = _range_sigma(timing_noise, array.sound_speed)
    u, v, z, S = relative_geometry(usv_xy, auv_xyz)
    sigma = _sigma(phase_noise, S)
    e = _entries(u, v, z, S, K=K, sigma=sigma, sigma_S=sigma_S, depth=depth, sigma_z=sigma_z)
    return _assemble(e, 2 if depth == "known" else 3)


def fisher_information(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    phase_noise: PhaseNoise,
    timing_noise: float | None = None,
    depth: DepthMode = "known",
    depth_noise: float | None = None,
) -> FloatArray:
    r"""Fisher information J_m = sum_k J_k of the shared unknown, Eqs. (21)-(27) of [1].

    .. math:: J_m = \sum_{k=1}^m H_k^\mathsf{T} R^{-1} H_k

    Accumulates the unique entries over the AUVs (a short loop over m), so a grid of USV
    positions of shape (...) costs a few arrays of that shape, never (..., m, 2, 2).
    Parameters and options as in :func:`per_auv_fisher_information` (the per-AUV view).

    Returns
    -------
    ndarray, shape (..., n, n)
        J_m [1/m²], n = 2 (depth known) or 3 (``depth="unknown"``).
    """
    K = array.wavenumber_spacing
    sigma_z = _check_options(depth, depth_noise, timing_noise, shared=True)
    sigma_S = _range_sigma(timing_noise, array.sound_speed)
    usv, auv = _check_geometry(usv_xy, auv_xyz)
    m = auv.shape[-2]
    fixed = _fixed_formation(auv, phase_noise, depth, K)
    if fixed is not None:
        jxx, jxy, jyy = _fisher_2d_grid(usv, auv[:, :2], *fixed, sigma_S)
        return _assemble({"xx": jxx, "xy": jxy, "yy": jyy}, 2)
    acc: dict[str, FloatArray] = {}
    for k in range(m):
        u, v, z, S = relative_geometry(usv, auv[..., k : k + 1, :])
        sigma = _sigma(_sigma_for_auv(phase_noise, k, m), S)
        e = _entries(u, v, z, S, K=K, sigma=sigma, sigma_S=sigma_S, depth=depth, sigma_z=sigma_z)
        for key, val in e.items():
            val = val[..., 0]
            if key not in acc:
                acc[key] = np.array(val, copy=True)
            elif acc[key].shape == np.broadcast_shapes(acc[key].shape, val.shape):
                acc[key] += val  # in place: no new grid-sized array
            else:
                acc[key] = acc[key] + val
    J = _assemble(acc, 2 if depth == "known" else 3)
    if depth == "unknown" and timing_noise is None and depth_noise is None:
        _require_observable(J)
    return J


_CHUNK = 1 << 13  # grid points per block: the ~12 work arrays stay in the L2 cache


def _fixed_formation(
    auv: FloatArray, phase_noise: PhaseNoise, depth: str, K: float
) -> tuple[FloatArray, FloatArray] | None:
    """(z, K²/σ²) per AUV when one formation (m, 3) meets a grid with depth known, else None."""
    if auv.ndim != 2 or depth != "known" or isinstance(phase_noise, SnrPhaseNoise):
        return None
    m = auv.shape[0]
    sig = check_positive("phase_noise", phase_noise, unit="rad")
    if sig.ndim > 1 or sig.size not in (1, m):
        return None
    z = check_range("auv_xyz depth (z)", auv[:, 2], lo=0.0, unit="m")
    return z, (K / np.broadcast_to(sig, (m,))) ** 2


def _fisher_2d_grid(
    usv: FloatArray, auv_xy: FloatArray, z: FloatArray, kk: FloatArray, sigma_S: float | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """J_xx, J_xy, J_yy of a fixed formation (m, 3) at a grid of USV positions (..., 2).

    The same entries as :func:`_entries`, depth known, evaluated block by block with in-place
    arithmetic on preallocated buffers (a loop over blocks of 8192 points, not over points),
    which keeps the working set in cache: ~3x faster than whole-grid temporaries.
    """
    batch = usv.shape[:-1]
    flat = usv.reshape(-1, 2)
    n = flat.shape[0]
    out = np.empty((3, n))
    size = max(1, min(n, _CHUNK))
    u, v, S2, w, a, b, t = (np.empty(size) for _ in range(7))
    asum = np.empty(size)
    z2 = z * z
    inv_range_var = 0.0 if sigma_S is None else 1.0 / sigma_S**2
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        c = hi - lo
        uu, vv, s2, ww, aa, bb, tt = u[:c], v[:c], S2[:c], w[:c], a[:c], b[:c], t[:c]
        jxx, jxy, jyy, jaa = out[0, lo:hi], out[1, lo:hi], out[2, lo:hi], asum[:c]
        for acc in (jxx, jxy, jyy, jaa):
            acc.fill(0.0)
        x0, y0 = flat[lo:hi, 0], flat[lo:hi, 1]
        for k in range(auv_xy.shape[0]):
            np.subtract(auv_xy[k, 0], x0, out=uu)
            np.subtract(auv_xy[k, 1], y0, out=vv)
            np.multiply(uu, uu, out=s2)
            np.multiply(vv, vv, out=tt)
            s2 += tt
            s2 += z2[k]
            if z2[k] == 0.0 and np.any(s2 == 0.0):
                raise ValueError("auv_xyz must not coincide with the USV array (slant range 0)")
            np.divide(1.0, s2, out=ww)  # 1/S²
            np.multiply(ww, kk[k], out=aa)  # a = K²/(σ²S²)
            np.multiply(ww, z2[k], out=tt)
            tt += 1.0  # (S² + z²)/S²
            np.multiply(aa, ww, out=bb)
            bb *= tt  # b = K²(S² + z²)/(σ²S⁶)
            if inv_range_var:
                ww *= inv_range_var
                bb -= ww  # measured range: b -= 1/(S² σ_S²)
            jaa += aa
            np.multiply(bb, uu, out=tt)  # b u
            np.multiply(tt, vv, out=ww)
            jxy -= ww
            tt *= uu
            jxx -= tt
            bb *= vv
            bb *= vv
            jyy -= bb
        jxx += jaa
        jyy += jaa
    return out[0].reshape(batch), out[1].reshape(batch), out[2].reshape(batch)


def information_determinant(
    usv_xy: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    phase_noise: PhaseNoise,
    timing_noise: float | None = None,
) -> FloatArray:
    r"""det J_m of the shared unknown (depth known) at a grid of USV positions [1/m⁴].

    .. math:: \det J_m = J_{xx} J_{yy} - J_{xy}^2, \quad J_m = \sum_k J_k

    with J_k of Eq. (27) of [1] (corrected, see :func:`per_auv_fisher_information`),
    computed straight from the accumulated entries (no (..., 2, 2) array). Equal, bit for bit,
    to ``determinant(fisher_information(...))``.

    Parameters
    ----------
    usv_xy : array_like, shape (..., 2)
        USV positions [m].
    auv_xyz : array_like, shape (m, 3) or (..., m, 3)
        AUV positions [m]; one fixed formation (m, 3) takes the fast grid path.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float, array_like (m,) or SnrPhaseNoise
        sigma [rad] (see :func:`per_auv_fisher_information`).
    timing_noise : float, optional
        Round-trip timing sigma_t [s]: adds the measured slant range.

    Returns
    -------
    ndarray, shape (...)
        det J_m [1/m⁴].
    """
    K = array.wavenumber_spacing
    sigma_S = _range_sigma(timing_noise, array.sound_speed)
    usv, auv = _check_geometry(usv_xy, auv_xyz)
    fixed = _fixed_formation(auv, phase_noise, "known", K)
    if fixed is None:
        J = fisher_information(
            usv,
            auv,
            array=array,
            phase_noise=phase_noise,
            timing_noise=timing_noise,
        )
        return determinant(J)
    z, kk = fixed
    jxx, jxy, jyy = _fisher_2d_grid(usv, auv[:, :2], z, kk, sigma_S)
    jxx *= jyy  # det = J_xx J_yy - J_xy J_yx, as determinant()
    jxy *= jxy
    jxx -= jxy
    return jxx


# --------------------------------------------------------------------------------------------
# Determinant, inverse, bounds (explicit 2x2 / 3x3 formulas)


def _check_square(J: ArrayLike) -> FloatArray:
    A = as_float_array("J", J)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2] or A.shape[-1] not in (2, 3):
        raise ValueError(f"J must have shape (..., 2, 2) or (..., 3, 3); got shape {A.shape}")
    return A


def determinant(J: ArrayLike) -> FloatArray:
    """Determinant of stacked 2×2 or 3×3 matrices by the explicit formula, (..., n, n) -> (...)."""
    A = _check_square(J)
    if A.shape[-1] == 2:
        return A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    return (
        A[..., 0, 0] * (A[..., 1, 1] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 1])
        - A[..., 0, 1] * (A[..., 1, 0] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 0])
        + A[..., 0, 2] * (A[..., 1, 0] * A[..., 2, 1] - A[..., 1, 1] * A[..., 2, 0])
    )


def _adjugate(A: FloatArray) -> FloatArray:
    if A.shape[-1] == 2:
        adj = np.empty_like(A)
        adj[..., 0, 0] = A[..., 1, 1]
        adj[..., 1, 1] = A[..., 0, 0]
        adj[..., 0, 1] = -A[..., 0, 1]
        adj[..., 1, 0] = -A[..., 1, 0]
        return adj
    adj = np.empty_like(A)
    for i in range(3):
        for j in range(3):
            r = [x for x in range(3) if x != j]
            c = [x for x in range(3) if x != i]
            minor = (
                A[..., r[0], c[0]] * A[..., r[1], c[1]] - A[..., r[0], c[1]] * A[..., r[1], c[0]]
            )
            adj[..., i, j] = minor if (i + j) % 2 == 0 else -minor
    return adj


def crlb(J: ArrayLike) -> FloatArray:
    """Cramér-Rao lower bound J⁻¹ [m²] of a stack of 2×2 or 3×3 FIMs (adjugate / det).

    Raises
    ------
    ValueError
        If any J is singular or not positive definite (det <= 0): the bound does not exist.
    """
    A = _check_square(J)
    det = determinant(A)
    if np.any(det <= 0.0):
        raise ValueError(
            "J must be positive definite (det > 0) for a CRLB; got det = "
            f"{float(det[det <= 0.0].flat[0]) if np.ndim(det) else float(det):g}"
        )
    return _adjugate(A) / det[..., None, None]


def point_error_bound(J: ArrayLike) -> FloatArray:
    r"""Point error bound eps_p = sqrt((J⁻¹)_xx + (J⁻¹)_yy) [m] (§4.2 of [1]).

    .. math:: \epsilon_p^2 = \epsilon_x^2 + \epsilon_y^2 = \operatorname{tr} J^{-1}
              \;\text{(horizontal block for a 3-D state)}
    """
    C = crlb(J)
    return np.sqrt(C[..., 0, 0] + C[..., 1, 1])


def log10_det(J: ArrayLike) -> FloatArray:
    """lg det J (Figs. 5, 7-9 of [1]); -inf where det = 0.

    Raises
    ------
    ValueError
        If a determinant is negative beyond rounding (J not positive semi-definite).
    """
    A = _check_square(J)
    det = determinant(A)
    neg = det < 0.0
    if np.any(neg):  # rounding of a (near-)singular J, or not PSD at all?
        n = A.shape[-1]
        scale = np.abs(np.trace(A, axis1=-2, axis2=-1)) ** n
        if np.any(det[neg] < -64.0 * np.finfo(float).eps * np.broadcast_to(scale, det.shape)[neg]):
            raise ValueError("J must be positive semi-definite; got a negative determinant")
        det = np.where(neg, 0.0, det)
    with np.errstate(divide="ignore"):
        return np.log10(det)


def per_auv_crlb(J_k: ArrayLike) -> FloatArray:
    """Per-AUV view: each AUV's own CRLB J_k⁻¹ [m²], (..., m, n, n) -> (..., m, n, n).

    Independent of the formation angles (see the module docstring).
    """
    return crlb(J_k)


def block_diagonal(J_k: ArrayLike) -> FloatArray:
    """Per-AUV view: the FIM of the m separate unknowns, diag(J_1, ..., J_m), (..., m·n, m·n)."""
    A = as_float_array("J_k", J_k)
    if A.ndim < 3 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f"J_k must have shape (..., m, n, n); got shape {A.shape}")
    m, n = A.shape[-3], A.shape[-1]
    out = np.zeros((*A.shape[:-3], m * n, m * n))
    for k in range(m):
        out[..., k * n : (k + 1) * n, k * n : (k + 1) * n] = A[..., k, :, :]
    return out


# --------------------------------------------------------------------------------------------
# Closed forms (SPEC §3) and the ring formation used by the (p, z) maps


def _sin4(horizontal_distance: FloatArray, depth: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Squared slant range S² and s = sin⁴γ = z⁴/S⁴."""
    S2 = horizontal_distance**2 + depth**2
    if np.any(S2 <= 0.0):
        raise ValueError("horizontal_distance and depth must not both be 0 (slant range 0)")
    return S2, (depth**2 / S2) ** 2


def per_auv_fisher_polar(
    *,
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    azimuth: ArrayLike,
    array: UsblArray,
    phase_noise: ArrayLike,
) -> FloatArray:
    r"""Per-AUV FIM in polar form (SPEC §3), Eq. (28) of [1] (corrected), (...) -> (..., 2, 2).

    .. math:: J_k = \frac{K^2}{\sigma^2 S^2}\left[I - (1 - s)\,\hat u\hat u^\mathsf{T}\right],
              \quad s = \sin^4\gamma = z^4/S^4, \; \hat u = (\cos\varphi, \sin\varphi)

    Parameters
    ----------
    horizontal_distance : array_like
        p = ‖(u, v)‖ [m], >= 0.
    depth : array_like
        z [m], >= 0.
    azimuth : array_like
        phi, the bearing of the AUV from the USV [rad], CCW from +x.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : array_like
        sigma [rad].

    Returns
    -------
    ndarray, shape (..., 2, 2)
        [1/m²].
    """
    K = array.wavenumber_spacing
    p = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m")
    z = check_range("depth", depth, lo=0.0, unit="m")
    phi = as_float_array("azimuth", azimuth)
    sig = check_positive("phase_noise", phase_noise, unit="rad")
    S2, s = _sin4(p, z)
    a = (K / sig) ** 2 / S2
    w = a * (1.0 - s)
    c, sn = np.cos(phi), np.sin(phi)
    return _assemble({"xx": a - w * c * c, "xy": -w * c * sn, "yy": a - w * sn * sn}, 2)


def det_closed_form(
    *,
    horizontal_distances: ArrayLike,
    depths: ArrayLike,
    azimuths: ArrayLike,
    array: UsblArray,
    phase_noise: float,
) -> FloatArray:
    r"""det J_m in closed form: Eq. (31) and the first line of Eq. (32) of [1] (corrected).

    .. math:: \det J_m = \left(\frac{K^2}{\sigma^2}\right)^2\left[
              \Big(\sum_k \frac{1}{S_k^2}\Big)\Big(\sum_k \frac{s_k}{S_k^2}\Big)
              + \sum_{i<j}\frac{(1 - s_i)(1 - s_j)\sin^2\alpha_{ij}}{S_i^2 S_j^2}\right]

    with s_k = sin⁴γ_k and alpha_ij = phi_i - phi_j. (det(aI - B) = a² - a tr B + det B
    with B = sum_k b_k û_k û_kᵀ and det B = sum_{i<j} b_i b_j sin² alpha_ij, Cauchy-Binet.)

    .. note:: Erratum Eqs. (32)-(33). Eq. (31) equals this (4 A_i A_j = (1 - s_i)(1 - s_j)/
       (S_i² S_j²)), but the second line of Eq. (32) and Eq. (33) do not follow from it;
       the tests evaluate the printed forms and show them disagreeing with the FD FIM.

    Parameters
    ----------
    horizontal_distances, depths, azimuths : array_like, shape (..., m)
        p_k [m], z_k [m], phi_k [rad] of each AUV relative to the USV; broadcast.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad] (common to all AUVs, as in the paper).

    Returns
    -------
    ndarray, shape (...)
        det J_m [1/m⁴].
    """
    K = array.wavenumber_spacing
    sig = float(check_positive("phase_noise", phase_noise, unit="rad"))
    p = check_range("horizontal_distances", horizontal_distances, lo=0.0, unit="m")
    z = check_range("depths", depths, lo=0.0, unit="m")
    phi = as_float_array("azimuths", azimuths)
    if phi.ndim == 0 or phi.shape[-1] == 0:
        raise ValueError(f"azimuths must have shape (..., m) with m >= 1; got shape {phi.shape}")
    p, z, phi = np.broadcast_arrays(p, z, phi)
    S2, s = _sin4(p, z)
    w = 1.0 / S2
    b = w * (1.0 - s)
    # sum_{i<j} b_i b_j sin²(phi_i - phi_j) = [(sum b)² - |sum b e^{2i phi}|²] / 4
    pair = (np.sum(b, axis=-1) ** 2 - np.abs(np.sum(b * np.exp(2j * phi), axis=-1)) ** 2) / 4.0
    return (K / sig) ** 4 * (np.sum(w, axis=-1) * np.sum(w * s, axis=-1) + pair)


def det_equal_range(
    *,
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    spread: ArrayLike,
    n_auvs: int,
    array: UsblArray,
    phase_noise: float,
) -> FloatArray:
    r"""det J_m for m AUVs at a common slant range S₀ and elevation gamma₀ (SPEC §3, Eq. 33).

    .. math:: \det J_m = \left(\frac{K^2}{\sigma^2}\right)^2 \frac{1}{S_0^4}
              \left[m^2 s + (1 - s)^2 F\right], \quad F = \sum_{i<j}\sin^2\alpha_{ij}

    .. note:: Erratum Eq. (33). The paper prints [3 m s + (s + 1)² F]/S₀⁴; the first term
       must be m² s (the product of the two sums of m terms) and the second (1 - s)² F.

    Parameters
    ----------
    horizontal_distance, depth : array_like
        p [m], z [m] of every AUV.
    spread : array_like
        F [-] (:func:`usblkit.formation.spread`), in [0, m²/4].
    n_auvs : int
        m >= 1.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad].

    Returns
    -------
    ndarray
        det J_m [1/m⁴].
    """
    K = array.wavenumber_spacing
    sig = float(check_positive("phase_noise", phase_noise, unit="rad"))
    m = int(check_range("n_auvs", n_auvs, lo=1.0))
    p = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m")
    z = check_range("depth", depth, lo=0.0, unit="m")
    F = check_range("spread", spread, lo=0.0, hi=m * m / 4.0 + 1e-9 * m * m)
    S2, s = _sin4(p, z)
    return (K / sig) ** 4 / (S2 * S2) * (m * m * s + (1.0 - s) ** 2 * F)


def _ring(
    horizontal_distance: ArrayLike, depth: ArrayLike, azimuths: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, float, float]:
    """Checked p [m], z [m], bearings phi_k [rad] of a ring and C = sum cos 2phi_k, D = sum
    sin 2phi_k."""
    p = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m")
    z = check_range("depth", depth, lo=0.0, unit="m")
    phi = as_float_array("azimuths", azimuths)
    if phi.ndim != 1 or phi.size == 0:
        raise ValueError(f"azimuths must have shape (m,), m >= 1; got shape {phi.shape}")
    C, D = float(np.sum(np.cos(2.0 * phi))), float(np.sum(np.sin(2.0 * phi)))
    return p, z, phi, C, D


def fisher_information_ring(
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    azimuths: ArrayLike,
    *,
    array: UsblArray,
    phase_noise: float | SnrPhaseNoise,
) -> FloatArray:
    r"""J_m of a ring formation on a grid of (p, z), cheaply (the maps of Fig. 5 of [1]).

    The USV is at the origin; AUV k at horizontal distance p, bearing phi_k and depth z (all
    AUVs at the same p and z: SPEC's convention for the (p, z) maps). With
    C = sum cos 2phi_k, D = sum sin 2phi_k, a = K²/(σ²S²) and s = z⁴/S⁴,

    .. math:: J_m = a\left[m I - \frac{1 - s}{2}\begin{pmatrix} m + C & D \\ D & m - C
              \end{pmatrix}\right]

    so a grid point costs O(1), whatever m.

    Parameters
    ----------
    horizontal_distance : array_like, shape (...)
        p [m], >= 0.
    depth : array_like, shape (...)
        z [m], >= 0; broadcast against p (not both 0).
    azimuths : array_like, shape (m,)
        phi_k [rad].
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float or SnrPhaseNoise
        sigma [rad], or sigma(S) from the link budget.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        J_m [1/m²].
    """
    K = array.wavenumber_spacing
    p, z, phi, C, D = _ring(horizontal_distance, depth, azimuths)
    m = phi.size
    S2, s = _sin4(p, z)
    sig = _sigma(phase_noise, np.sqrt(S2))
    a = (K / sig) ** 2 / S2
    h = 0.5 * a * (1.0 - s)
    am = a * m
    return _assemble({"xx": am - h * (m + C), "xy": -h * D, "yy": am - h * (m - C)}, 2)


def log10_det_ring(
    horizontal_distance: ArrayLike,
    depth: ArrayLike,
    azimuths: ArrayLike,
    *,
    array: UsblArray,
    phase_noise: float | SnrPhaseNoise,
) -> FloatArray:
    r"""lg det J_m of a ring formation on a grid of (p, z): the maps of Figs. 5, 8, 9 of [1].

    The entries of :func:`fisher_information_ring` and the determinant of :func:`log10_det`,

    .. math:: \det J_m = J_{xx} J_{yy} - J_{xy}^2,

    fused in blocks of 8192 points with in-place arithmetic (no (..., 2, 2) array and no
    grid-sized temporaries): bit for bit ``log10_det(fisher_information_ring(...))``, ~3x
    faster. Arguments as :func:`fisher_information_ring`.

    Returns
    -------
    ndarray, shape (...)
        lg det J_m [lg(1/m⁴)]; -inf where det J_m = 0.
    """
    K = array.wavenumber_spacing
    p, z, phi, C, D = _ring(horizontal_distance, depth, azimuths)
    if isinstance(phase_noise, SnrPhaseNoise):
        J = fisher_information_ring(
            p,
            z,
            phi,
            array=array,
            phase_noise=phase_noise,
        )
        return log10_det(J)
    sig = check_positive("phase_noise", phase_noise, unit="rad")
    m = phi.size
    P, Z, SIG = np.broadcast_arrays(p, z, sig)
    shape = P.shape
    Pf, Zf, Sf = (np.ascontiguousarray(a).reshape(-1) for a in (P, Z, SIG))
    n = Pf.size
    out = np.empty(n)
    size = max(1, min(n, _CHUNK))
    S2, s, a, h, t, xx, yy = (np.empty(size) for _ in range(7))
    tiny = -64.0 * np.finfo(float).eps
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        c = hi - lo
        s2, ss, aa, hh, tt, jx, jy = S2[:c], s[:c], a[:c], h[:c], t[:c], xx[:c], yy[:c]
        pp, zz = Pf[lo:hi], Zf[lo:hi]
        np.multiply(pp, pp, out=s2)  # S² = p² + z²
        np.multiply(zz, zz, out=tt)
        s2 += tt
        if np.any(s2 <= 0.0):
            raise ValueError("horizontal_distance and depth must not both be 0 (slant range 0)")
        np.divide(tt, s2, out=ss)
        ss *= ss  # s = sin⁴γ = (z²/S²)²
        np.divide(K, Sf[lo:hi], out=aa)
        aa *= aa
        aa /= s2  # a = K²/(σ²S²)
        np.subtract(1.0, ss, out=hh)
        hh *= aa
        hh *= 0.5  # h = a (1 - s)/2
        np.multiply(aa, m, out=tt)  # a m
        np.multiply(hh, m + C, out=jx)
        np.subtract(tt, jx, out=jx)  # J_xx = a m - h (m + C)
        np.multiply(hh, m - C, out=jy)
        np.subtract(tt, jy, out=jy)  # J_yy = a m - h (m - C)
        np.multiply(hh, D, out=hh)  # |J_xy| = h |D|
        hh *= hh
        np.add(jx, jy, out=tt)  # trace, for the rounding test of log10_det
        jx *= jy
        jx -= hh  # det
        neg = jx < 0.0
        if np.any(neg):
            if np.any(jx[neg] < tiny * np.abs(tt[neg]) ** 2):
                raise ValueError("J must be positive semi-definite; got a negative determinant")
            jx[neg] = 0.0
        with np.errstate(divide="ignore"):
            np.log10(jx, out=out[lo:hi])
    return out.reshape(shape)


# --------------------------------------------------------------------------------------------
# At sea: nuisance parameters (attitude, installation, sound speed) as Gaussian terms
# (beyond the paper). Built on usblkit.usbl.sea_jacobian.


def fisher_information_with_nuisance(
    jacobian: ArrayLike,
    noise_covariance: ArrayLike,
    nuisance_jacobian: ArrayLike | None = None,
    nuisance_covariance: ArrayLike | None = None,
) -> FloatArray:
    r"""Fisher information of a linearised Gaussian model with random nuisance parameters.

    The measurement is h(X, nu) + n with n ~ N(0, R) and nu ~ N(0, Sigma) independent of n and
    redrawn at every ping (attitude noise) or unknown but random (a misalignment residual, a
    sound-speed error). To first order h = H X + G nu + n, so the measurement covariance is
    R + G Sigma Gᵀ and [2, §3.9]

    .. math:: J = H^\mathsf{T} \left(R + G \Sigma G^\mathsf{T}\right)^{-1} H

    Parameters
    ----------
    jacobian : array_like, shape (..., n_meas, n_state)
        H = dh/dX.
    noise_covariance : array_like, shape (..., n_meas, n_meas)
        R, symmetric positive definite.
    nuisance_jacobian : array_like, shape (..., n_meas, n_nu), optional
        G = dh/dnu.
    nuisance_covariance : array_like, shape (..., n_nu, n_nu), optional
        Sigma (both or neither of the nuisance arguments).

    Returns
    -------
    ndarray, shape (..., n_state, n_state)
    """
    H = as_float_array("jacobian", jacobian)
    R = as_float_array("noise_covariance", noise_covariance)
    if (nuisance_jacobian is None) != (nuisance_covariance is None):
        raise ValueError("pass both nuisance_jacobian and nuisance_covariance, or neither")
    if nuisance_jacobian is not None and nuisance_covariance is not None:
        G = as_float_array("nuisance_jacobian", nuisance_jacobian)
        Sig = as_float_array("nuisance_covariance", nuisance_covariance)
        R = R + G @ Sig @ np.swapaxes(G, -1, -2)
    return np.swapaxes(H, -1, -2) @ np.linalg.solve(R, H)


def sea_nuisance_jacobian(jac: SeaJacobian) -> FloatArray:
    """G = dh/d(roll, pitch, heading, mis roll, mis pitch, mis yaw, c0), (..., m, 3, 7)."""
    return np.concatenate([jac.attitude, jac.misalignment, jac.speed_offset], axis=-1)


def sea_per_auv_fisher_information(
    antenna_xyz: ArrayLike,
    auv_xyz: ArrayLike,
    *,
    array: UsblArray,
    profile: ocean.SoundSpeedProfile,
    noise: MeasurementNoise,
    depth: DepthMode = "unknown",
    attitude: Attitude | None = None,
    installation: Installation | None = None,
) -> FloatArray:
    """Per-AUV Fisher information of its position at sea, with the nuisance terms.

    Measurements per AUV: (Delta phi_x, Delta phi_y) and, if ``noise.timing > 0``, the
    one-way travel time; the model and its exact Jacobian are :func:`usblkit.usbl.sea_jacobian`
    (refraction through ``profile``, attitude, misalignment); the attitude, misalignment and
    sound-speed terms enter as R + G Sigma Gᵀ (:func:`fisher_information_with_nuisance`).
    With zero nuisance, isovelocity water and ``depth="known"`` this is the paper's J_k
    (:func:`per_auv_fisher_information`; tested).

    Parameters
    ----------
    antenna_xyz : array_like, shape (..., 3)
        USV GNSS antenna (east, north, depth) [m].
    auv_xyz : array_like, shape (..., m, 3)
        AUVs [m].
    array : UsblArray
        f [Hz], d [m] (K from c at the array's depth in ``profile``).
    profile : usblkit.ocean.SoundSpeedProfile
    noise : usblkit.usbl.MeasurementNoise
        phase > 0 required.
    depth : {"unknown", "known"}
        Unknown: 3-D AUV position (east, north, depth); known: the horizontal position only.
    attitude, installation
        As :func:`usblkit.usbl.sea_measurements`.

    Returns
    -------
    ndarray, shape (..., m, n, n)
        n = 3 (depth unknown) or 2 (known) [1/m²].
    """
    if depth not in ("known", "unknown"):
        raise ValueError(f"depth must be one of 'known', 'unknown'; got {depth!r}")
    if noise.phase <= 0.0:
        raise ValueError(f"noise.phase must be in (0, inf) rad; got {noise.phase:g}")
    jac = sea_jacobian(
        antenna_xyz, auv_xyz, array=array, profile=profile, attitude=attitude,
        installation=installation,
    )  # fmt: skip
    with_time = noise.timing > 0.0
    rows = slice(0, 3 if with_time else 2)
    cols = slice(0, 3 if depth == "unknown" else 2)
    H = jac.auv_position[..., rows, cols]
    G = sea_nuisance_jacobian(jac)[..., rows, :]
    R = noise.measurement_covariance(with_time=with_time)
    return fisher_information_with_nuisance(H, R, G, noise.nuisance_covariance())
