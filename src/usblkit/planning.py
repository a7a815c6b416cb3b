r"""USV route planning through the AUV circles: Section 3.4 and Section 4.1 of [1].

The USV must pass every AUV k at its optimal horizontal distance r_k = max(r̂_k, r_m, r_s) while
obeying its minimum turning radius r_s, and reach a goal pose, with the shortest path. Each AUV is
a circle on the surface; the route touches every circle tangentially (the USV's heading at the
contact point is tangent to the circle) and, in the default ``mode="avoid"``, never enters any
circle (the paper's "circular obstacles"); ``mode="touch"`` allows entering.

Method (SPEC §6)
----------------
1. *Layered graph.* Each circle k carries ``angle_samples`` contact angles θ × two directions
   (CCW: heading θ + π/2, CW: heading θ − π/2), i.e. ``2 * angle_samples`` contact poses. Between
   any two consecutive contacts the USV flies a Dubins curve (radius r_s).
2. *Batched leg costs.* For each ordered circle pair (i, j), the lengths of all six Dubins words
   from every pose of i to every pose of j come from one vectorized call of
   :func:`usblkit.dubins.all_word_lengths`; in avoid mode each candidate word is collision-checked
   exactly against every circle (closed-form distance from a circle centre to a line segment and
   to an arc), the shortest collision-free word is kept, and a pair with none is infeasible.
   Each pair matrix is computed once and reused by every visiting order. Pruning keeps this
   cheap and exact: a coarse pass (every ``angle_samples // 12``-th angle, all orders) and the
   full grid along its best order give a feasible full-grid route of length U; the full grid
   then skips every leg that cannot lie on a route shorter than U — first by
   (Dubins s → a) + |ab| + (Dubins b → g) > U (the Dubins curve is the shortest
   bounded-curvature path), and in avoid mode by the exact Held–Karp bound over the leg lengths
   that ignore the circles (best route through the leg, forward from the start over the circles
   before it and backward from the goal over the rest), so the collision checks are only run
   where they can matter. The exact distance is only evaluated for (leg, circle) pairs that
   pass the ellipse test |c − a| + |c − b| − 2r ≤ L. ``tests/test_planning.py`` checks that the
   pruned search returns exactly the unpruned grid optimum.
3. *Exact search over orders* (m ≤ ``exact_limit`` = 7 by default): Held–Karp dynamic programming
   over (visited set, last circle, contact pose). It is exact over all visiting orders and all
   sampled contact poses, i.e. equal to a separate DP per order (the tests check this), at a
   fraction of the cost because orders share their prefixes.
   *Heuristic* beyond (or ``search="heuristic"``): nearest-neighbour orders from every first
   circle and the coarse pass's best order as seeds, then 2-opt and or-opt moves over orders
   (first improvement, until none improves), each order scored by the same exact chain DP.
   Its gap to the exact search is measured in ``benchmarks/bench_planning.py``.
4. *Refinement.* The contact angles of the best candidates (the best route ending at each circle
   within ``candidate_margin`` of the best) are refined by a shrinking-window DP: a local grid of
   17 angles around every contact angle, the exact chain DP over all of them jointly (one
   batched Dubins call), each window recentred and shrunk 4× once its optimum is inside, down to
   1e-8 rad — a vectorized, multi-dimensional analogue of golden-section search that keeps the
   constraints (an infeasible leg costs +∞) and never increases the length (the current angles
   are always on the grid). Directions (CW/CCW) and the order stay fixed.
5. *Verification.* Before a :class:`Route` is returned it is checked: every leg ends on its
   contact pose, every contact lies on its circle, and in avoid mode the densely sampled route
   never enters a circle. A violation raises instead of returning.

Why hand-written: no maintained Python package plans curvature-constrained routes through
ordered tangent contacts on circles (a Dubins travelling-salesman variant); OMPL plans in
configuration space without "touch this circle" goals. The building blocks are NumPy (batched
geometry) and :mod:`usblkit.dubins`.

Limits of the search space. The avoid mode searches the paper's family of routes: one Dubins leg
(of any of the six words; for CCC the shorter middle-arc branch that :mod:`usblkit.dubins`
reports) between consecutive tangent contacts. A route that *follows* the boundary of a circle
larger than r_s is not in that family (it is when r_k = r_s, where a turn of radius r_s runs along
the boundary), nor is a leg that needs an extra intermediate pose to get round a circle; when no
route of the family exists (e.g. a goal close to a circle and heading away from it) a
``ValueError`` says which end is blocked. In touch mode the family is complete: the shortest
path through given contact poses is a chain of shortest Dubins legs.

References
----------
[1] Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks (shared/seed).
[2] L. E. Dubins, "On curves of minimal length with a constraint on average curvature...",
    Amer. J. Math. 79(3), 1957. doi:10.2307/2372560
[3] M. Held, R. M. Karp, "A dynamic programming approach to sequencing problems",
    J. SIAM 10(1), 1962. doi:10.1137/0110015
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from usblkit import dubins
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.vocab import PLANNER_MODES, PLANNER_SEARCHES

__all__ = [
    "PAPER_EXAMPLE",
    "PlanningProblem",
    "Route",
    "TangentPath",
    "circle_radii",
    "contact_poses",
    "fig4_tangent_path",
    "leg_clearance",
    "leg_lengths",
    "paper_example",
    "plan_route",
]

IntArray = npt.NDArray[np.int8]
TWO_PI = 2.0 * math.pi
_SIGN = {"L": 1, "S": 0, "R": -1}
# (6, 3) turn sign of each segment of each word: +1 left (CCW), 0 straight, -1 right (CW).
_WORD_TURNS = np.array([[_SIGN[c] for c in w] for w in dubins.WORDS], dtype=np.int8)
_MODES = PLANNER_MODES
_SEARCHES = PLANNER_SEARCHES


def _dist(dx: FloatArray, dy: FloatArray) -> FloatArray:
    """Euclidean norm (sqrt of squares: faster than np.hypot, no overflow at these scales)."""
    return np.sqrt(dx * dx + dy * dy)


def _wrap(angle: FloatArray) -> FloatArray:
    """Wrap angles to [-π, π)."""
    return np.mod(np.asarray(angle) + math.pi, TWO_PI) - math.pi


# --------------------------------------------------------------------------------------------
# The paper's closed form (Fig. 4, Eqs. 34-37), corrected
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TangentPath:
    """The right-turn / tangent / left-turn path of Fig. 4 of [1] (local frame).

    All arrays share the batch shape of the inputs. The frame is the paper's: the USV starts at
    the origin O heading +y, turns right on a circle of radius r₁ centred at (r₁, 0).
    """

    length: FloatArray  #: total length r₁φ₁ + |AB| + r₂φ₂ [m]
    phi1: FloatArray  #: centre angle of the arc OA [rad], in [0, 2π)
    phi2: FloatArray  #: centre angle of the arc B T_d [rad], in [0, 2π)
    tangent_length: FloatArray  #: |AB| [m]
    point_a: FloatArray  #: A, (..., 2) [m], Eq. (34)
    point_b: FloatArray  #: B, (..., 2) [m], Eq. (36) corrected
    target: FloatArray  #: T_d, (..., 2) [m], Eq. (35)


def fig4_tangent_path(
    auv_xy: ArrayLike,
    *,
    auv_radius: ArrayLike,
    start_radius: ArrayLike,
    end_radius: ArrayLike,
    heading_change: ArrayLike,
) -> TangentPath:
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
       |AB| = D sin φ₁ + C cos φ₁ = (C − (r₁ + r₂) sin φ₁)/cos φ₁ = √(C² + D² − (r₁ + r₂)²).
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


# --------------------------------------------------------------------------------------------
# Geometry: contact poses, exact leg clearance, batched leg costs
# --------------------------------------------------------------------------------------------


def circle_radii(radii_hat: ArrayLike, *, r_m: float, turning_radius: float) -> FloatArray:
    """Circle radii r_k = max(r̂_k, r_m, r_s) of §3.4 of [1] [m].

    Parameters
    ----------
    radii_hat : array_like, (k,)
        Mission minimum horizontal spacings r̂_k [m], ≥ 0.
    r_m : float
        Horizontal distance that maximises the positioning information [m], ≥ 0.
    turning_radius : float
        USV minimum turning radius r_s [m], > 0.
    """
    rh = check_nonnegative("radii_hat", radii_hat, unit="m")
    rm = float(check_nonnegative("r_m", r_m, unit="m"))
    rs = float(check_positive("turning_radius", turning_radius, unit="m"))
    return np.maximum(rh, max(rm, rs))


def contact_poses(
    centres: ArrayLike, radii: ArrayLike, angles: ArrayLike, directions: ArrayLike
) -> FloatArray:
    """Tangent contact poses on circles.

    Parameters
    ----------
    centres : array_like, (..., 2)
        Circle centres [m].
    radii : array_like, (...)
        Circle radii [m].
    angles : array_like, (...)
        Contact angle θ, polar angle of the contact point seen from the centre [rad].
    directions : array_like, (...)
        +1: the USV circles the centre counter-clockwise (heading θ + π/2); −1: clockwise
        (heading θ − π/2).

    Returns
    -------
    ndarray, (..., 3)
        Poses (x, y, heading) [m, m, rad], heading in [−π, π).
    """
    c = np.asarray(centres, dtype=float)
    r = np.asarray(radii, dtype=float)
    th = np.asarray(angles, dtype=float)
    d = np.asarray(directions, dtype=float)
    x = c[..., 0] + r * np.cos(th)
    y = c[..., 1] + r * np.sin(th)
    h = _wrap(th + d * (math.pi / 2))
    x, y, h = np.broadcast_arrays(x, y, h)
    return np.stack([x, y, h], axis=-1)


def _min_distance(
    s: FloatArray, turns: Any, seg: FloatArray, rho: float, qx: FloatArray, qy: FloatArray
) -> FloatArray:
    """Minimum distance from points (qx, qy), (N or 1, K), to each of N Dubins legs; (N, K)."""
    straight_mid = turns[:, 1] == 0  # CSC words; CCC otherwise (first and last are arcs)
    if straight_mid.all() or not straight_mid.any():
        return _min_distance_uniform(s, turns, seg, rho, qx, qy)
    out = np.empty((s.shape[0], qx.shape[1]))
    per_row = qx.shape[0] > 1
    for sel in (straight_mid, ~straight_mid):
        px, py = (qx[sel], qy[sel]) if per_row else (qx, qy)
        out[sel] = _min_distance_uniform(s[sel], turns[sel], seg[sel], rho, px, py)
    return out


def _min_distance_uniform(
    s: FloatArray, turns: Any, seg: FloatArray, rho: float, qx: FloatArray, qy: FloatArray
) -> FloatArray:
    """:func:`_min_distance` for legs whose middle segments are all straight or all arcs."""
    x, y, h = s[:, 0], s[:, 1], s[:, 2]
    cos_h, sin_h = np.cos(h), np.sin(h)
    # The minimum over a segment is either interior (the radial foot on an arc, the
    # perpendicular foot on a line) or at an end; the ends are shared between consecutive
    # segments, so they are counted once: the leg start here and every segment end below.
    dist = _dist(qx - x[:, None], qy - y[:, None])  # (N, K)
    for j in range(3):
        ell = seg[:, j]
        if turns.shape[0] and turns[0, j] == 0:  # straight segment
            x1, y1, h1, c1, s1 = x + ell * cos_h, y + ell * sin_h, h, cos_h, sin_h
            ux, uy = qx - x[:, None], qy - y[:, None]
            t = ux * cos_h[:, None] + uy * sin_h[:, None]
            d = np.abs(uy * cos_h[:, None] - ux * sin_h[:, None])  # distance to the line
            d[(t <= 0.0) | (t >= ell[:, None])] = np.inf
        else:
            k = turns[:, j].astype(float)
            h1 = h + k * ell / rho
            c1, s1 = np.cos(h1), np.sin(h1)
            ox, oy = x - k * rho * sin_h, y + k * rho * cos_h  # turning centre
            x1, y1 = ox + k * rho * s1, oy - k * rho * c1
            vx, vy = qx - ox[:, None], qy - oy[:, None]
            # polar angle of v = q - o from the arc start direction e0 = k (sin h, -cos h),
            # counted in the turning sense: atan2(k e0 x v, e0 . v) in (-pi, pi]
            rel = np.arctan2(
                cos_h[:, None] * vx + sin_h[:, None] * vy,
                k[:, None] * (sin_h[:, None] * vx - cos_h[:, None] * vy),
            )
            sweep = (ell / rho)[:, None]
            interior = rel <= sweep - TWO_PI * (rel < 0.0)
            d = np.abs(np.sqrt(vx * vx + vy * vy) - rho)
            d[~interior] = np.inf
        dist = np.minimum(dist, d)
        dist = np.minimum(dist, _dist(qx - x1[:, None], qy - y1[:, None]))
        x, y, h, cos_h, sin_h = x1, y1, h1, c1, s1
    return dist


def leg_clearance(
    starts: ArrayLike,
    words: ArrayLike,
    segment_lengths: ArrayLike,
    *,
    turning_radius: float,
    centres: ArrayLike,
    radii: ArrayLike,
) -> FloatArray:
    """Exact clearance of Dubins legs from circles: min over the leg of |p − c_k| − r_k.

    Each leg is three segments (arc, line or arc, arc); the minimum distance from a point q to a
    line segment is the distance to its clamped projection, and to an arc of centre o and radius
    ρ it is | |q − o| − ρ | when the polar angle of q seen from o lies inside the arc's sweep,
    else the distance to the nearer arc end.

    Parameters
    ----------
    starts : array_like, (N, 3)
        Leg start poses [m, m, rad].
    words : array_like of int, (N,)
        Index into :data:`usblkit.dubins.WORDS`.
    segment_lengths : array_like, (N, 3)
        Segment lengths [m] (finite).
    turning_radius : float
        Dubins radius ρ [m].
    centres : array_like, (m, 2)
        Circle centres [m].
    radii : array_like, (m,)
        Circle radii [m].

    Returns
    -------
    ndarray, (N, m)
        Clearance [m]: negative where the leg enters the circle.
    """
    s = np.asarray(starts, dtype=float).reshape(-1, 3)
    turns = _WORD_TURNS[np.asarray(words, dtype=np.intp).reshape(-1)]
    seg = np.asarray(segment_lengths, dtype=float).reshape(-1, 3)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    r = np.asarray(radii, dtype=float).reshape(-1)
    dist = _min_distance(s, turns, seg, float(turning_radius), c[None, :, 0], c[None, :, 1])
    clear = dist - r[None, :]
    return clear


def _shaped(cost: FloatArray, word: Any, shape: tuple[int, ...]) -> tuple[FloatArray, IntArray]:
    return np.asarray(cost.reshape(shape), dtype=float), np.asarray(word.reshape(shape), np.int8)


def leg_lengths(
    starts: ArrayLike,
    goals: ArrayLike,
    *,
    turning_radius: float,
    centres: ArrayLike | None = None,
    radii: ArrayLike | None = None,
    tolerance: float = 0.0,
    max_length: ArrayLike | None = None,
) -> tuple[FloatArray, IntArray]:
    """Shortest (collision-free) Dubins leg lengths between batches of poses.

    One vectorized :func:`usblkit.dubins.all_word_lengths` call; when circles are given, the
    words are collision-checked shortest first and the shortest word that keeps a clearance
    ≥ −``tolerance`` from every circle is kept. A circle k can only be hit by a leg of length L
    from a to b if |c_k − a| + |c_k − b| − 2 r_k ≤ L (every point q of the leg has
    |q − a| + |q − b| ≤ L), so the exact distance (:func:`leg_clearance`) is only evaluated for
    the (leg, circle) pairs that pass this test.

    Parameters
    ----------
    starts, goals : array_like, (..., 3)
        Poses [m, m, rad]; broadcast against each other.
    turning_radius : float
        Dubins radius [m].
    centres, radii : array_like, (m, 2) and (m,), optional
        Circles to avoid; ``None`` (default) for no collision check.
    tolerance : float
        Allowed penetration [m].
    max_length : array_like, optional
        Legs longer than this (broadcast to the batch shape) [m] are not needed: they are
        reported as +inf without being evaluated (pruning; Euclidean distance first).

    Returns
    -------
    lengths : ndarray, (...)
        Leg lengths [m]; +inf where every word collides (or longer than ``max_length``).
    words : ndarray of int8, (...)
        Index into :data:`usblkit.dubins.WORDS`; −1 where infeasible.
    """
    a, b = np.broadcast_arrays(np.asarray(starts, dtype=float), np.asarray(goals, dtype=float))
    shape = a.shape[:-1]
    a2, b2 = a.reshape(-1, 3), b.reshape(-1, 3)
    n = a2.shape[0]
    cost = np.full(n, np.inf)
    word = np.full(n, -1, dtype=np.int8)
    if max_length is None:
        live = np.arange(n)
        cap = np.full(n, np.inf)
    else:
        cap = np.broadcast_to(np.asarray(max_length, dtype=float), shape).reshape(-1)
        chord = _dist(b2[:, 0] - a2[:, 0], b2[:, 1] - a2[:, 1])
        live = np.flatnonzero(chord <= cap)
    if live.size == 0:
        return _shaped(cost, word, shape)
    A, B, capl = a2[live], b2[live], cap[live]
    segs, totals = dubins.all_word_lengths(A, B, turning_radius=turning_radius)
    totals = np.where(np.isfinite(totals) & (totals <= capl[:, None]), totals, np.inf)
    nl = live.size
    if centres is None or radii is None or np.size(radii) == 0:
        w = np.argmin(totals, axis=1)
        c = totals[np.arange(nl), w]
        cost[live] = c
        word[live] = np.where(np.isfinite(c), w, -1)
        return _shaped(cost, word, shape)
    ctr = np.asarray(centres, dtype=float).reshape(-1, 2)
    rad = np.asarray(radii, dtype=float).reshape(-1)
    rho = float(turning_radius)
    # ellipse test: sum of distances from each circle centre to the leg's two ends
    focal = (
        _dist(ctr[None, :, 0] - A[:, None, 0], ctr[None, :, 1] - A[:, None, 1])
        + _dist(ctr[None, :, 0] - B[:, None, 0], ctr[None, :, 1] - B[:, None, 1])
        - 2.0 * rad[None, :]
    )  # (nl, m)
    rank = np.argsort(totals, axis=1, kind="stable")
    pending = np.arange(nl)
    for r in range(totals.shape[1]):
        w = rank[pending, r]
        L = totals[pending, w]
        fin = np.isfinite(L)
        pending, w, L = pending[fin], w[fin], L[fin]
        if pending.size == 0:
            break
        near = focal[pending] <= L[:, None] + tolerance  # (np, m)
        li, ci = np.nonzero(near)
        dmin = _min_distance(
            A[pending[li]],
            _WORD_TURNS[w[li]],
            segs[pending[li], w[li]],
            rho,
            ctr[ci, 0][:, None],
            ctr[ci, 1][:, None],
        )[:, 0]
        bad = np.bincount(li[dmin - rad[ci] < -tolerance], minlength=pending.size) > 0
        ok = ~bad
        cost[live[pending[ok]]] = L[ok]
        word[live[pending[ok]]] = w[ok]
        pending = pending[bad]
    return _shaped(cost, word, shape)


# --------------------------------------------------------------------------------------------
# Result types
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)  # array fields: compare routes with to_dict()
class Route:
    """A planned USV route: start → contact on each circle (in ``order``) → goal.

    Attributes
    ----------
    start, goal : ndarray, (3,)
        Poses [m, m, rad].
    centres : ndarray, (k, 2)
        Circle centres (AUV positions on the surface) [m].
    radii : ndarray, (k,)
        Circle radii r_k = max(r̂_k, r_m, r_s) [m].
    turning_radius : float
        r_s [m].
    mode : str
        ``"avoid"`` or ``"touch"``.
    order : tuple of int
        Visiting order (circle indices).
    contact_angles : ndarray, (k,)
        Polar angle of each contact seen from its circle's centre [rad], in visiting order.
    directions : tuple of int
        +1 CCW / −1 CW about the centre at each contact, in visiting order.
    contacts : ndarray, (k, 3)
        Contact poses [m, m, rad], in visiting order.
    legs : tuple of DubinsPath
        The k + 1 legs.
    min_clearance : ndarray, (k,)
        Per circle (indexed by circle, not by order): min over the route of the distance to the
        centre minus r_k [m]; ≈ 0 (the touch) and ≥ −tolerance in avoid mode, where the
        tolerance is 1e-9 · max(r_k, r_s).
    info : mapping
        Read-only search details: ``method`` (exact / heuristic / fixed order),
        ``discrete_length_m`` (best length on the angle grid, before refinement),
        ``angle_samples``.
    """

    start: FloatArray
    goal: FloatArray
    centres: FloatArray
    radii: FloatArray
    turning_radius: float
    mode: str
    order: tuple[int, ...]
    contact_angles: FloatArray
    directions: tuple[int, ...]
    contacts: FloatArray
    legs: tuple[dubins.DubinsPath, ...]
    min_clearance: FloatArray
    info: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @property
    def length(self) -> float:
        """Total route length [m]."""
        return float(sum(leg.length for leg in self.legs))

    def sample(self, step: float) -> FloatArray:
        """Poses along the route from start to goal, spaced ≤ ``step`` [m]; (N, 3)."""
        check_positive("step", step, unit="m")
        parts = [np.asarray(self.legs[0].sample(step), dtype=float)]
        for leg in self.legs[1:]:
            parts.append(np.asarray(leg.sample(step), dtype=float)[1:])
        return np.concatenate(parts, axis=0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (SI units, radians) for the CLI and reports."""
        return {
            "length_m": self.length,
            "order": [int(k) for k in self.order],
            "contacts": [
                {
                    "circle": int(k),
                    "x_m": float(p[0]),
                    "y_m": float(p[1]),
                    "heading_rad": float(p[2]),
                    "direction": "ccw" if d > 0 else "cw",
                }
                for k, p, d in zip(self.order, self.contacts, self.directions, strict=True)
            ],
            "min_clearance_m": [float(v) for v in self.min_clearance],
            "radii_m": [float(v) for v in self.radii],
            "turning_radius_m": float(self.turning_radius),
            "mode": self.mode,
            "legs": [
                {"word": leg.word, "segment_lengths_m": [float(v) for v in leg.segment_lengths]}
                for leg in self.legs
            ],
        }


@dataclass(frozen=True)
class PlanningProblem:
    """Inputs of a planning problem (SI, radians)."""

    start: tuple[float, float, float]  #: (x [m], y [m], heading [rad])
    goal: tuple[float, float, float]  #: (x [m], y [m], heading [rad])
    circles: tuple[tuple[float, float, float], ...]  #: (x [m], y [m], r̂ [m]) per AUV
    turning_radius: float  #: r_s [m]

    def plan(self, **kwargs: Any) -> Route:
        """:func:`plan_route` on this problem (keyword arguments are passed on)."""
        return plan_route(
            self.start, self.goal, self.circles, turning_radius=self.turning_radius, **kwargs
        )


PAPER_EXAMPLE = PlanningProblem(
    start=(20.0, 0.0, math.radians(60.0)),
    goal=(45.0, 20.0, math.radians(60.0)),
    circles=((25.0, 10.0, 3.0), (25.0, 23.0, 4.0), (36.0, 40.0, 3.0)),
    turning_radius=3.0,
)


def paper_example() -> PlanningProblem:
    """The example of §4.1 of [1]: start (20, 0, 60°), goal (45, 20, 60°), three AUVs, r_s = 3 m.

    Headings read as counter-clockwise from +x (SPEC §0).
    """
    return PAPER_EXAMPLE


# --------------------------------------------------------------------------------------------
# Search
# --------------------------------------------------------------------------------------------


@dataclass
class _Graph:
    """Nodes and leg-cost matrices of the layered graph (internal, mutable while built)."""

    angles: list[FloatArray]
    dirs: list[FloatArray]
    poses: list[FloatArray]
    S0: list[FloatArray]  # start -> nodes of k
    G: list[FloatArray]  # nodes of k -> goal
    M: dict[tuple[int, int], FloatArray]  # nodes of i -> nodes of j


def _chain_dp(
    order: tuple[int, ...], S0: list[FloatArray], M: Any, G: list[FloatArray]
) -> tuple[float, list[int]]:
    """Exact DP along one visiting order; returns (length, node index per layer)."""
    cost = S0[order[0]]
    back = []
    for a, b in itertools.pairwise(order):
        cand = cost[:, None] + M[a, b]
        idx = np.argmin(cand, axis=0)
        cost = cand[idx, np.arange(cand.shape[1])]
        back.append(idx)
    total = cost + G[order[-1]]
    node = int(np.argmin(total))
    best = float(total[node])
    nodes = [node]
    for idx in reversed(back):
        node = int(idx[node])
        nodes.append(node)
    return best, nodes[::-1]


def _subset_tables(
    S0: list[FloatArray], M: dict[tuple[int, int], FloatArray], m: int
) -> dict[tuple[int, int], FloatArray]:
    """Held–Karp values T[(mask, k)]: shortest chain from the start through exactly the circles
    of ``mask``, ending at each node of circle k (k in mask)."""
    full = (1 << m) - 1
    best: dict[tuple[int, int], FloatArray] = {(1 << k, k): S0[k] for k in range(m)}
    for mask in range(1, full):
        for k in range(m):
            ck = best.get((mask, k))
            if ck is None or not np.isfinite(ck).any():
                continue
            for j in range(m):
                if mask & (1 << j):
                    continue
                v = np.min(ck[:, None] + M[(k, j)], axis=0)
                key = (mask | (1 << j), j)
                cur = best.get(key)
                best[key] = v if cur is None else np.minimum(cur, v)
    return best


def _pruned_avoid_matrices(
    g: _Graph,
    pb: _Problem,
    m: int,
    bound: float,
    lb_in: list[FloatArray],
    lb_out: list[FloatArray],
) -> dict[tuple[int, int], FloatArray]:
    """Avoid-mode leg matrices, collision-checked only where a route shorter than ``bound``
    could use the leg; +inf elsewhere (exact pruning).

    With ℓ the leg lengths ignoring the circles (never more than the avoid-mode lengths), a
    route that visits the circle set S (i last) before the leg a → b and the rest (j first)
    after it is at least F[S, i](a) + ℓ(a, b) + B[rest, j](b), with F and B the Held–Karp values
    over ℓ forward from the start and backward from the goal (the first and last legs with
    their avoid-mode lengths, which a route's first and last legs are); the minimum over S is
    the bound.
    """
    rho = pb.rho
    Mt: dict[tuple[int, int], FloatArray] = {}
    for i in range(m):
        for j in range(m):
            if i != j:
                cap = bound - lb_in[i][:, None] - lb_out[j][None, :]
                Mt[(i, j)] = leg_lengths(
                    g.poses[i][:, None, :],
                    g.poses[j][None, :, :],
                    turning_radius=rho,
                    max_length=cap,
                )[0]
    F = _subset_tables(g.S0, Mt, m)
    Mr = {(j, i): v.T for (i, j), v in Mt.items()}
    B = _subset_tables(g.G, Mr, m)  # B[(mask, k)]: from k through mask (k first) to the goal
    full = (1 << m) - 1
    out: dict[tuple[int, int], FloatArray] = {}
    kw = pb.kw()
    for (i, j), lt in Mt.items():
        lb = np.full(lt.shape, np.inf)
        for before in range(1, full + 1):
            if not before & (1 << i) or before & (1 << j):
                continue
            f = F.get((before, i))
            b = B.get((full ^ before, j))
            if f is not None and b is not None:
                np.minimum(lb, f[:, None] + b[None, :], out=lb)
        need = np.isfinite(lt) & (lb + lt <= bound)
        mat = np.full(lt.shape, np.inf)
        ia, ib = np.nonzero(need)
        if ia.size:
            mat[ia, ib] = leg_lengths(g.poses[i][ia], g.poses[j][ib], **kw)[0]
        out[(i, j)] = mat
    return out


def _held_karp(g: _Graph, m: int) -> list[tuple[float, tuple[int, ...], list[int]]]:
    """Exact DP over (visited set, last circle, node); best route ending at each circle."""
    best: dict[tuple[int, int], tuple[FloatArray, FloatArray, FloatArray]] = {}
    for k in range(m):
        n = g.S0[k].size
        best[(1 << k, k)] = (g.S0[k], np.full(n, -1), np.full(n, -1))
    full = (1 << m) - 1
    for mask in range(1, full + 1):
        for k in range(m):
            entry = best.get((mask, k))
            if entry is None or not np.isfinite(entry[0]).any():
                continue
            ck = entry[0]
            for j in range(m):
                if mask & (1 << j):
                    continue
                cand = ck[:, None] + g.M[(k, j)]
                a = np.argmin(cand, axis=0)
                v = cand[a, np.arange(cand.shape[1])]
                key = (mask | (1 << j), j)
                if key not in best:
                    best[key] = (v, np.full(v.size, k), a)
                else:
                    cv, pc, pn = best[key]
                    better = v < cv
                    best[key] = (
                        np.where(better, v, cv),
                        np.where(better, k, pc),
                        np.where(better, a, pn),
                    )
    out = []
    for k in range(m):
        entry = best.get((full, k))
        if entry is None:
            continue
        total = entry[0] + g.G[k]
        b = int(np.argmin(total))
        if not np.isfinite(total[b]):
            continue
        seq: list[tuple[int, int]] = []
        mask, kk, bb = full, k, b
        while kk >= 0:
            seq.append((kk, bb))
            _, pc, pn = best[(mask, kk)]
            mask ^= 1 << kk
            kk, bb = int(pc[bb]), int(pn[bb])
        seq.reverse()
        out.append((float(total[b]), tuple(s[0] for s in seq), [s[1] for s in seq]))
    return sorted(out, key=lambda t: t[0])


def _heuristic_orders(
    g: _Graph, m: int, extra_seeds: tuple[tuple[int, ...], ...] = ()
) -> list[tuple[float, tuple[int, ...], list[int]]]:
    """Nearest-neighbour starts (and ``extra_seeds``) + 2-opt / or-opt over orders, each order
    scored by the exact chain DP."""

    def fmin(a: FloatArray) -> float:
        return float(np.min(a)) if a.size else math.inf

    D0 = np.array([fmin(g.S0[k]) for k in range(m)])
    D = np.full((m, m), np.inf)
    for (i, j), mat in g.M.items():
        D[i, j] = fmin(mat)

    def score(order: tuple[int, ...]) -> tuple[float, list[int]]:
        return _chain_dp(order, g.S0, g.M, g.G)

    seeds: list[tuple[int, ...]] = []
    for first in range(m):
        order = [first]
        while len(order) < m:
            rest = [j for j in range(m) if j not in order]
            order.append(min(rest, key=lambda j: D[order[-1], j]))
        seeds.append(tuple(order))
    nn = [int(np.argmin(D0))]
    while len(nn) < m:
        rest = [j for j in range(m) if j not in nn]
        nn.append(min(rest, key=lambda j: D[nn[-1], j]))
    seeds.append(tuple(nn))
    seeds.extend(extra_seeds)
    results: dict[tuple[int, ...], tuple[float, list[int]]] = {}
    for seed in dict.fromkeys(seeds):
        current = seed
        cur_len, cur_nodes = score(current)
        improved = True
        while improved:
            improved = False
            moves: list[tuple[int, ...]] = []
            for i in range(m - 1):
                for j in range(i + 1, m):
                    moves.append(current[:i] + current[i : j + 1][::-1] + current[j + 1 :])
            for i in range(m):
                others = current[:i] + current[i + 1 :]
                for j in range(m):
                    if j != i:
                        moves.append(others[:j] + (current[i],) + others[j:])
            for cand in dict.fromkeys(moves):
                length, nodes = score(cand)
                if length < cur_len * (1.0 - 1e-12):
                    current, cur_len, cur_nodes = cand, length, nodes
                    improved = True
                    break
        results[current] = (cur_len, cur_nodes)
    out = [(v[0], k, v[1]) for k, v in results.items() if math.isfinite(v[0])]
    return sorted(out, key=lambda t: t[0])


def _refine(
    order: tuple[int, ...],
    angles: FloatArray,
    dirs: FloatArray,
    *,
    start: FloatArray,
    goal: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    rho: float,
    avoid: bool,
    tol: float,
    half_width: float,
    points: int = 17,
    min_width: float = 1e-8,
    max_iter: int = 60,
) -> tuple[float, FloatArray]:
    """Shrinking-window DP over the contact angles of one order (directions kept)."""
    m = len(order)
    ctr = centres[list(order)]
    rad = radii[list(order)]
    dirs = np.asarray(dirs, dtype=float)
    theta = np.asarray(angles, dtype=float).copy()
    offsets = np.linspace(-1.0, 1.0, points)
    kw: dict[str, Any] = {"turning_radius": rho}
    if avoid:
        kw.update(centres=centres, radii=radii, tolerance=tol)
    w = np.full(m, float(half_width))  # per-angle half-width of the window [rad]
    best = math.inf
    for _ in range(max_iter):
        grid = theta[:, None] + w[:, None] * offsets[None, :]  # (m, q)
        poses = contact_poses(ctr[:, None, :], rad[:, None], grid, dirs[:, None])  # (m, q, 3)
        q = points
        # one batched call: start -> layer 0, layer i -> layer i+1 (all q*q pairs), last -> goal
        a = np.concatenate(
            [
                np.broadcast_to(start, (q, 3)),
                np.broadcast_to(poses[:-1, :, None, :], (m - 1, q, q, 3)).reshape(-1, 3),
                poses[-1],
            ]
        )
        b = np.concatenate(
            [
                poses[0],
                np.broadcast_to(poses[1:, None, :, :], (m - 1, q, q, 3)).reshape(-1, 3),
                np.broadcast_to(goal, (q, 3)),
            ]
        )
        costs, _ = leg_lengths(a, b, **kw)
        s0, gl = costs[:q], costs[-q:]
        mats = costs[q:-q].reshape(m - 1, q, q)
        S0 = [s0] + [np.empty(0)] * (m - 1)
        G = [np.empty(0)] * (m - 1) + [gl]
        M = {(i, i + 1): mats[i] for i in range(m - 1)}
        length, nodes = _chain_dp(tuple(range(m)), S0, M, G)
        if not math.isfinite(length):
            break
        theta = grid[np.arange(m), nodes]
        best = length
        # shrink the window of every angle whose optimum is inside it; keep (recentred) the
        # others, which are still moving
        inner = np.array([0 < n < points - 1 for n in nodes])
        w = np.where(inner, w / 4.0, w)
        if np.all(w < min_width):
            break
    return best, np.mod(theta, TWO_PI)


def plan_route(
    start: ArrayLike,
    goal: ArrayLike,
    circles: ArrayLike,
    *,
    turning_radius: float,
    mode: Literal["avoid", "touch"] = "avoid",
    r_m: float = 0.0,
    angle_samples: int = 72,
    fixed_order: tuple[int, ...] | list[int] | None = None,
    search: Literal["auto", "exact", "heuristic"] = "auto",
    exact_limit: int = 7,
    refine: bool = True,
    candidate_margin: float = 0.02,
) -> Route:
    """Shortest USV route from ``start`` to ``goal`` touching every AUV circle (§3.4 of [1]).

    Parameters
    ----------
    start, goal : array_like, (3,)
        USV poses (x [m], y [m], heading [rad], CCW from +x).
    circles : array_like, (k, 3)
        Per AUV: surface position (x, y) [m] and minimum horizontal spacing r̂_k [m] ≥ 0.
        The circle radius is r_k = max(r̂_k, r_m, turning_radius).
    turning_radius : float
        USV minimum turning radius r_s [m], > 0 (every leg is a Dubins curve of this radius).
    mode : {"avoid", "touch"}
        ``"avoid"``: never enter any circle (start and goal must lie outside them);
        ``"touch"``: only the tangential contacts are required.
    r_m : float
        Optimal horizontal distance from the Fisher information [m], ≥ 0 (SPEC §4: exactly 0
        for the paper's argmax definition; other policies in :mod:`usblkit.formation`).
    angle_samples : int
        Contact angles per circle of the discrete search (≥ 4); times two directions.
    fixed_order : sequence of int, optional
        Visit the circles in this order (a permutation of ``range(k)``) instead of searching.
    search : {"auto", "exact", "heuristic"}
        Order search: ``"exact"`` Held–Karp over all orders, ``"heuristic"`` nearest neighbour +
        2-opt/or-opt, ``"auto"`` exact when k ≤ ``exact_limit``.
    exact_limit : int
        Largest k searched exactly by ``search="auto"``.
    refine : bool
        Refine the contact angles continuously after the discrete search.
    candidate_margin : float
        Discrete candidates (the best route ending at each circle) within this relative margin
        of the best are refined too; the shortest refined route is returned.

    Returns
    -------
    Route

    Raises
    ------
    ValueError
        Bad arguments; in avoid mode a start or goal inside a circle, a circle whose whole
        boundary lies inside other circles, or no route that avoids every circle.
    """
    s = check_last_axis("start", as_float_array("start", start), 3)
    gl = check_last_axis("goal", as_float_array("goal", goal), 3)
    if s.shape != (3,) or gl.shape != (3,):
        raise ValueError(f"start and goal must have shape (3,); got {s.shape} and {gl.shape}")
    circ = as_float_array("circles", circles)
    if circ.size == 0:
        circ = circ.reshape(0, 3)
    if circ.ndim != 2 or circ.shape[1] != 3:
        raise ValueError(f"circles must have shape (k, 3) of (x, y, r_hat); got {circ.shape}")
    rho = float(check_positive("turning_radius", turning_radius, unit="m"))
    if mode not in _MODES:
        raise ValueError(f"mode must be one of {_MODES}; got {mode!r}")
    if search not in _SEARCHES:
        raise ValueError(f"search must be one of {_SEARCHES}; got {search!r}")
    if not isinstance(angle_samples, int | np.integer) or angle_samples < 4:
        raise ValueError(f"angle_samples must be an integer >= 4; got {angle_samples!r}")
    avoid = mode == "avoid"
    m = circ.shape[0]
    centres = circ[:, :2].copy()
    radii = circle_radii(circ[:, 2], r_m=r_m, turning_radius=rho)
    scale = max(float(np.max(radii)) if m else rho, rho)
    tol = 1e-9 * scale
    s = s.copy()
    gl = gl.copy()
    s[2], gl[2] = float(_wrap(s[2])), float(_wrap(gl[2]))

    if fixed_order is not None:
        order_fixed = tuple(int(k) for k in fixed_order)
        if sorted(order_fixed) != list(range(m)):
            raise ValueError(
                f"fixed_order must be a permutation of range({m}); got {tuple(fixed_order)}"
            )

    if avoid and m:
        for name, p in (("start", s), ("goal", gl)):
            gap = np.hypot(p[0] - centres[:, 0], p[1] - centres[:, 1]) - radii
            if np.any(gap < -tol):
                k = int(np.argmin(gap))
                raise ValueError(
                    f"{name} ({p[0]:g}, {p[1]:g}) lies inside circle {k} (centre "
                    f"({centres[k, 0]:g}, {centres[k, 1]:g}), radius {radii[k]:g} m) in avoid "
                    f"mode; move it outside or use mode='touch'"
                )

    kw: dict[str, Any] = {"turning_radius": rho}
    if avoid:
        kw.update(centres=centres, radii=radii, tolerance=tol)

    if m == 0:
        return _build_route(s, gl, centres, radii, rho, mode, (), np.empty(0), (), tol, {})

    problem = _Problem(
        start=s,
        goal=gl,
        centres=centres,
        radii=radii,
        rho=rho,
        avoid=avoid,
        tol=tol,
        fixed_order=order_fixed if fixed_order is not None else None,
        exact=fixed_order is None
        and (search == "exact" or (search == "auto" and m <= exact_limit)),
    )
    stride = max(1, angle_samples // _COARSE_SAMPLES)
    # Pass 1 (every stride-th angle of the grid): a feasible route whose length bounds the
    # optimum; its grid is a subset of the full grid, so the full-grid optimum is never longer.
    results = _solve(problem, angle_samples, stride, math.inf, refine and stride == 1, 0.0)
    if stride > 1:
        bound = math.inf
        subset_bound = problem.avoid and problem.exact and m >= 3  # see _pruned_avoid_matrices
        if results and problem.fixed_order is None and not subset_bound:
            # Pass 1b: the full grid along the coarse pass's best order, a tighter bound (still
            # the length of a feasible full-grid route, so the pruning below stays exact).
            along = replace(problem, fixed_order=results[0][1], exact=False)
            tight = _solve(along, angle_samples, 1, results[0][0], False, 0.0)
            bound = tight[0][0] if tight else results[0][0]
        elif results:
            bound = results[0][0]
        # Pass 2 (full grid): only legs that can lie on a route shorter than the bound (no
        # pruning when the coarse grid found no feasible route). The heuristic also starts its
        # local search from the coarse pass's order (pruned legs cost +inf, so every improving
        # move stays finite).
        if results:
            problem = replace(problem, seed_orders=(results[0][1],))
        results = _solve(problem, angle_samples, 1, bound, refine, candidate_margin)
    if not results:
        raise ValueError(
            "no route touches every circle without entering one (avoid mode): the circles block "
            "every Dubins leg between contact poses; try mode='touch', a smaller r_m or "
            "turning_radius, or more angle_samples"
            if avoid
            else "no route found (every leg infeasible)"
        )
    results.sort(key=lambda t: t[0])
    length, order, th, dr, info = results[0]
    info = dict(info, method=problem.method, angle_samples=angle_samples)
    return _build_route(
        s, gl, centres, radii, rho, mode, order, th, tuple(int(d) for d in dr), tol, info
    )


_COARSE_SAMPLES = 12


@dataclass(frozen=True)
class _Problem:
    start: FloatArray
    goal: FloatArray
    centres: FloatArray
    radii: FloatArray
    rho: float
    avoid: bool
    tol: float
    fixed_order: tuple[int, ...] | None
    exact: bool
    seed_orders: tuple[tuple[int, ...], ...] = ()

    @property
    def method(self) -> str:
        if self.fixed_order is not None:
            return "fixed order"
        return "exact (Held-Karp)" if self.exact else "heuristic (nearest neighbour + 2-opt/or-opt)"

    def kw(self, avoid: bool | None = None) -> dict[str, Any]:
        kw: dict[str, Any] = {"turning_radius": self.rho}
        if self.avoid if avoid is None else avoid:
            kw.update(centres=self.centres, radii=self.radii, tolerance=self.tol)
        return kw


def _solve(
    pb: _Problem, samples: int, stride: int, bound: float, refine: bool, margin: float
) -> list[tuple[float, tuple[int, ...], FloatArray, FloatArray, dict[str, Any]]]:
    """Discrete search on a grid of ``samples`` angles, then refinement of the candidates.

    Legs that cannot lie on a route shorter than ``bound`` are pruned: a route through the leg
    a → b is at least (shortest Dubins s → a) + (leg) + (shortest Dubins b → g), because the
    Dubins curve is the shortest curvature-bounded path between two poses (Dubins 1957).
    """
    m = pb.centres.shape[0]
    centres, radii, tol = pb.centres, pb.radii, pb.tol
    kw = pb.kw()
    base = TWO_PI * np.arange(0, samples, stride) / samples
    g = _Graph(angles=[], dirs=[], poses=[], S0=[], G=[], M={})
    lb_in, lb_out = [], []
    for k in range(m):
        th = np.concatenate([base, base])
        dr = np.concatenate([np.ones(base.size), -np.ones(base.size)])
        poses = contact_poses(centres[k], radii[k], th, dr)
        if pb.avoid:
            gap = (
                np.hypot(
                    poses[:, None, 0] - centres[None, :, 0], poses[:, None, 1] - centres[None, :, 1]
                )
                - radii[None, :]
            )
            gap[:, k] = 0.0
            keep = np.all(gap >= -tol, axis=1)
            if not keep.any():
                raise ValueError(
                    f"circle {k} (centre ({centres[k, 0]:g}, {centres[k, 1]:g}), radius "
                    f"{radii[k]:g} m) lies entirely inside other circles: no contact point "
                    f"avoids them"
                )
            th, dr, poses = th[keep], dr[keep], poses[keep]
        g.angles.append(th)
        g.dirs.append(dr)
        g.poses.append(poses)
        g.S0.append(leg_lengths(pb.start[None, :], poses, **kw)[0])
        g.G.append(leg_lengths(poses, pb.goal[None, :], **kw)[0])
        if math.isfinite(bound):
            if pb.avoid:
                lb_in.append(leg_lengths(pb.start[None, :], poses, turning_radius=pb.rho)[0])
                lb_out.append(leg_lengths(poses, pb.goal[None, :], turning_radius=pb.rho)[0])
            else:
                lb_in.append(g.S0[k])
                lb_out.append(g.G[k])
    needed = (
        list(itertools.pairwise(pb.fixed_order))
        if pb.fixed_order is not None
        else [(i, j) for i in range(m) for j in range(m) if i != j]
    )
    slack = 1e-9 * bound if math.isfinite(bound) else 0.0
    if pb.avoid and pb.exact and math.isfinite(bound) and m >= 3:  # as in plan_route
        # collision checks only for legs that can still lie on a route shorter than the bound
        g.M = _pruned_avoid_matrices(g, pb, m, bound + slack, lb_in, lb_out)
    else:
        for i, j in needed:
            cap = (
                bound + slack - lb_in[i][:, None] - lb_out[j][None, :]
                if math.isfinite(bound)
                else None
            )
            g.M[(i, j)] = leg_lengths(
                g.poses[i][:, None, :], g.poses[j][None, :, :], max_length=cap, **kw
            )[0]
    if pb.fixed_order is not None:
        length, nodes = _chain_dp(pb.fixed_order, g.S0, g.M, g.G)
        candidates = [(length, pb.fixed_order, nodes)] if math.isfinite(length) else []
    elif pb.exact:
        candidates = _held_karp(g, m)
    else:
        candidates = _heuristic_orders(g, m, pb.seed_orders)
    if not candidates:
        if pb.avoid and all(not np.isfinite(v).any() for v in g.G):
            raise ValueError(
                f"goal ({pb.goal[0]:g}, {pb.goal[1]:g}, {pb.goal[2]:g} rad) cannot be reached by a "
                "Dubins leg from any contact pose without entering a circle (avoid mode): it is "
                "too close to a circle for its heading; move it away or use mode='touch'"
            )
        if pb.avoid and all(not np.isfinite(v).any() for v in g.S0):
            raise ValueError(
                f"start ({pb.start[0]:g}, {pb.start[1]:g}, {pb.start[2]:g} rad) cannot leave "
                "towards any contact pose by a Dubins leg without entering a circle (avoid "
                "mode): it is too close to a circle for its heading; move it away or use "
                "mode='touch'"
            )
        return []
    best_disc = candidates[0][0]
    candidates = [c for c in candidates if c[0] <= best_disc * (1.0 + margin)]
    out = []
    for length, order, nodes in candidates:
        th = np.array([g.angles[k][n] for k, n in zip(order, nodes, strict=True)])
        dr = np.array([g.dirs[k][n] for k, n in zip(order, nodes, strict=True)])
        if refine:
            length, th = _refine(
                order,
                th,
                dr,
                start=pb.start,
                goal=pb.goal,
                centres=centres,
                radii=radii,
                rho=pb.rho,
                avoid=pb.avoid,
                tol=tol,
                half_width=TWO_PI * stride / samples,
            )
        info = {"discrete_length_m": best_disc}
        out.append((length, order, th, dr, info))
    return out


def _build_route(
    start: FloatArray,
    goal: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    rho: float,
    mode: str,
    order: tuple[int, ...],
    angles: FloatArray,
    dirs: tuple[int, ...],
    tol: float,
    info: dict[str, Any],
) -> Route:
    """Assemble the legs, compute clearances and verify every constraint."""
    avoid = mode == "avoid"
    idx = list(order)
    contacts = (
        contact_poses(centres[idx], radii[idx], angles, np.asarray(dirs, dtype=float))
        if order
        else np.empty((0, 3))
    )
    waypoints = np.vstack([start[None, :], contacts, goal[None, :]])
    kw: dict[str, Any] = {"turning_radius": rho}
    if avoid and len(radii):
        kw.update(centres=centres, radii=radii, tolerance=tol)
    lengths, words = leg_lengths(waypoints[:-1], waypoints[1:], **kw)
    if np.any(words < 0):
        raise ValueError("no route avoids every circle (a refined leg became infeasible)")
    legs = tuple(
        dubins.path(
            waypoints[i], waypoints[i + 1], turning_radius=rho, word=dubins.WORDS[int(words[i])]
        )
        for i in range(len(waypoints) - 1)
    )
    # --- verification: endpoints, contacts on circles, no entry in avoid mode ---
    pos_tol = 1e-6 * max(rho, float(np.max(radii)) if len(radii) else rho)
    for i, leg in enumerate(legs):
        end = np.asarray(leg.endpoint(), dtype=float)
        target = waypoints[i + 1]
        dpos = math.hypot(end[0] - target[0], end[1] - target[1])
        dhead = abs(float(_wrap(end[2] - target[2])))
        if dpos > pos_tol or dhead > 1e-6:
            raise RuntimeError(f"internal error: leg {i} misses its end pose by {dpos:g} m")
    if order:
        on = np.hypot(contacts[:, 0] - centres[idx, 0], contacts[:, 1] - centres[idx, 1])
        if np.any(np.abs(on - radii[idx]) > 1e-6 * radii[idx]):
            raise RuntimeError("internal error: a contact point is off its circle")
    if len(radii):
        segs = np.array([leg.segment_lengths for leg in legs], dtype=float)
        clr = leg_clearance(
            waypoints[:-1],
            words.astype(np.intp),
            segs,
            turning_radius=rho,
            centres=centres,
            radii=radii,
        )
        min_clear = clr.min(axis=0)
    else:
        min_clear = np.empty(0)
    route = Route(
        start=start,
        goal=goal,
        centres=centres,
        radii=radii,
        turning_radius=rho,
        mode=mode,
        order=tuple(int(k) for k in order),
        contact_angles=np.asarray(angles, dtype=float),
        directions=dirs,
        contacts=contacts,
        legs=legs,
        min_clearance=min_clear,
        info=MappingProxyType(dict(info)),
    )
    if avoid and len(radii):
        pts = route.sample(min(rho, float(np.min(radii))) / 20.0)
        gap = (
            np.hypot(pts[:, None, 0] - centres[None, :, 0], pts[:, None, 1] - centres[None, :, 1])
            - radii[None, :]
        )
        if np.any(gap < -10 * tol):
            k = int(np.argmin(gap.min(axis=0)))
            raise RuntimeError(
                f"internal error: sampled route enters circle {k} by {-gap.min():g} m"
            )
    return route
