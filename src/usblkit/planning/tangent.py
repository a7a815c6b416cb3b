r"""The paper's closed-form tangent path of Fig. 4 of [1] (Eqs. 34-37), corrected."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.planning.geometry import TWO_PI

__all__ = ["TangentPath", "tangent_path"]


@dataclass(frozen=True, eq=False)
class TangentPath:
    """The right-turn / tangent / left-turn path of Fig. 4 of [1] (local frame).

    All arrays share the batch shape of the inputs. The frame is the paper's: the USV starts at
    the origin O heading +y, turns right on a circle of radius r₁ centred at (r₁, 0).
    """

    length: FloatArray  #: total length r₁φ₁ + ‖AB‖ + r₂φ₂ [m]
    phi1: FloatArray  #: centre angle of the arc OA [rad], in [0, 2π)
    phi2: FloatArray  #: centre angle of the arc B T_d [rad], in [0, 2π)
    tangent_length: FloatArray  #: ‖AB‖ [m]
    point_a: FloatArray  #: A, (..., 2) [m], Eq. (34)
    point_b: FloatArray  #: B, (..., 2) [m], Eq. (36) corrected
    target: FloatArray  #: T_d, (..., 2) [m], Eq. (35)


def tangent_path(
    auv_xy: ArrayLike,
    *,
    auv_radius: ArrayLike,
    start_radius: ArrayLike,
    end_radius: ArrayLike,
    heading_change: ArrayLike,
) -> TangentPath:
    # Over 80 lines by its docstring (Eqs. 34-37 and their erratum); the body is 30 lines.
    r"""Closed-form CLC path of Fig. 4 of [1], Eqs. (34)-(37), corrected.

    In the paper's local frame (USV at the origin heading +y, δ the USV heading, β the heading
    at the target), the USV turns right by φ₁ on a circle of radius r₁ centred at (r₁, 0), flies
    the inner common tangent AB, and turns left by φ₂ on a circle of radius r₂ that is externally
    tangent to the AUV circle (centre (x₃, y₃), radius r₃) at the target point T_d:

    .. math::
        P_A &= (r_1 - r_1\cos\varphi_1,\; r_1\sin\varphi_1)                           && (34)\\
        P_{T_d} &= (x_3 - r_3\cos(\beta-\delta),\; y_3 - r_3\sin(\beta-\delta))        && (35)\\
        P_B &= (x_3 - (r_3+r_2)\cos(\beta-\delta) + r_2\cos(\varphi_2+\delta-\beta),\;
               y_3 - (r_3+r_2)\sin(\beta-\delta) - r_2\sin(\varphi_2+\delta-\beta))     && (36)\\
        C &= y_3 - (r_3+r_2)\sin(\beta-\delta),\quad D = x_3 - (r_3+r_2)\cos(\beta-\delta) - r_1\\
        \sin(\varphi_1-\zeta) &= \frac{r_1+r_2}{\sqrt{C^2+D^2}},\ \tan\zeta = D/C,\quad
        \varphi_2 = \varphi_1 + (\beta-\delta)                                          && (37)\\
        L &= r_1\varphi_1 + r_2\varphi_2 + \sqrt{C^2 + D^2 - (r_1+r_2)^2}.

    (C, D) is the vector between the two turning centres, so the tangent length is that of the
    inner common tangent of two circles of radii r₁, r₂.

    .. note:: Erratum (§3.4 of [1]). Eq. (36), hence Eq. (37), prints sin(δ − β) in the centre
       term; the second circle's centre lies on the ray from the AUV through T_d, so it must be
       sin(β − δ) as in Eq. (35). The printed length (C + (r₁ + r₂) sin φ₁)/cos φ₁ has the wrong
       sign: the tangency condition C sin φ₁ − D cos φ₁ = r₁ + r₂ gives
       ‖AB‖ = D sin φ₁ + C cos φ₁ = (C − (r₁ + r₂) sin φ₁)/cos φ₁ = √(C² + D² − (r₁ + r₂)²).
       Checked in ``tests/test_planning.py`` against the Dubins RSL word (r₁ = r₂) and by
       constructing the path (tangency at A and B) for r₁ ≠ r₂.

    Parameters
    ----------
    auv_xy : array_like, (..., 2)
        AUV circle centre (x₃, y₃) in the local frame [m].
    auv_radius : array_like
        r₃, radius of the AUV circle [m], ≥ 0.
    start_radius, end_radius : array_like
        r₁ and r₂, radii of the two turns [m], > 0.
    heading_change : array_like
        β − δ, heading at T_d minus the start heading [rad] (positive = CCW).

    Returns
    -------
    TangentPath
        NaN where the two turning circles overlap (√(C² + D²) < r₁ + r₂: no inner tangent).
    """
    xy = check_last_axis("auv_xy", as_float_array("auv_xy", auv_xy), 2)
    r3 = check_nonnegative("auv_radius", auv_radius, unit="m")
    r1 = check_positive("start_radius", start_radius, unit="m")
    r2 = check_positive("end_radius", end_radius, unit="m")
    dh = as_float_array("heading_change", heading_change)
    x3, y3 = xy[..., 0], xy[..., 1]
    C = y3 - (r3 + r2) * np.sin(dh)
    D = x3 - (r3 + r2) * np.cos(dh) - r1
    R = np.hypot(C, D)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (r1 + r2) / R
        ok = ratio <= 1.0
        zeta = np.arctan2(D, C)
        phi1 = np.where(ok, np.mod(zeta + np.arcsin(np.where(ok, ratio, 0.0)), TWO_PI), np.nan)
        phi2 = np.mod(phi1 + dh, TWO_PI)
        ab = np.where(ok, np.sqrt(np.maximum(R * R - (r1 + r2) ** 2, 0.0)), np.nan)
    pa = np.stack([r1 - r1 * np.cos(phi1), r1 * np.sin(phi1)], axis=-1)
    pb = np.stack(
        [
            x3 - (r3 + r2) * np.cos(dh) + r2 * np.cos(phi2 - dh),
            y3 - (r3 + r2) * np.sin(dh) - r2 * np.sin(phi2 - dh),
        ],
        axis=-1,
    )
    td = np.stack([x3 - r3 * np.cos(dh), y3 - r3 * np.sin(dh)], axis=-1)
    return TangentPath(
        length=r1 * phi1 + r2 * phi2 + ab,
        phi1=phi1,
        phi2=phi2,
        tangent_length=ab,
        point_a=pa,
        point_b=pb,
        target=td,
    )
