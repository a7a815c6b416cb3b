"""NumPy oracle of the planner's compiled clearance checks (tests only).

The planner's clearance of Dubins legs from circles and its choice of the shortest clear word
are compiled loops (:func:`usblkit._kernels.leg_distances`,
:func:`usblkit._kernels.shortest_clear_words`); these are the same computations as whole-array
NumPy operations (what the planner ran before), in the same order of operations, so the tests
can compare the two (``tests/test_planning_compiled.py``). They are themselves checked against
sampled legs (``tests/test_planning_geometry.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit.planning.geometry import _WORD_TURNS, TWO_PI, distance

IntArray = Any


def min_distance(
    s: FloatArray, turns: Any, seg: FloatArray, rho: float, qx: FloatArray, qy: FloatArray
) -> FloatArray:
    """Minimum distance from points (qx, qy), (N or 1, K), to each of N Dubins legs; (N, K)."""
    straight_mid = turns[:, 1] == 0  # CSC words; CCC otherwise (first and last are arcs)
    if straight_mid.all() or not straight_mid.any():
        return min_distance_uniform(s, turns, seg, rho, qx, qy)
    out = np.empty((s.shape[0], qx.shape[1]))
    per_row = qx.shape[0] > 1
    for sel in (straight_mid, ~straight_mid):
        px, py = (qx[sel], qy[sel]) if per_row else (qx, qy)
        out[sel] = min_distance_uniform(s[sel], turns[sel], seg[sel], rho, px, py)
    return out


def min_distance_uniform(
    s: FloatArray, turns: Any, seg: FloatArray, rho: float, qx: FloatArray, qy: FloatArray
) -> FloatArray:
    """:func:`min_distance` for legs whose middle segments are all straight or all arcs."""
    x, y, h = s[:, 0], s[:, 1], s[:, 2]
    cos_h, sin_h = np.cos(h), np.sin(h)
    # The minimum over a segment is either interior (the radial foot on an arc, the
    # perpendicular foot on a line) or at an end; the ends are shared between consecutive
    # segments, so they are counted once: the leg start here and every segment end below.
    dist = distance(qx - x[:, None], qy - y[:, None])  # (N, K)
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
        dist = np.minimum(dist, distance(qx - x1[:, None], qy - y1[:, None]))
        x, y, h, cos_h, sin_h = x1, y1, h1, c1, s1
    return dist


def shortest_clear_words(
    A: FloatArray,
    B: FloatArray,
    segs: FloatArray,
    totals: FloatArray,
    centres: ArrayLike,
    radii: ArrayLike,
    *,
    rho: float,
    tolerance: float,
) -> tuple[FloatArray, IntArray]:
    """Per leg A -> B, the shortest word (of ``totals``, (n, 6)) clear of every circle.

    Words are tried shortest first; a circle is checked exactly (:func:`min_distance`) only
    when the leg passes its ellipse test. Returns (length, word), +inf and -1 where none is.
    """
    nl = A.shape[0]
    cost = np.full(nl, np.inf)
    word = np.full(nl, -1, dtype=np.int8)
    ctr = np.asarray(centres, dtype=float).reshape(-1, 2)
    rad = np.asarray(radii, dtype=float).reshape(-1)
    # ellipse test: sum of distances from each circle centre to the leg's two ends
    focal = (
        distance(ctr[None, :, 0] - A[:, None, 0], ctr[None, :, 1] - A[:, None, 1])
        + distance(ctr[None, :, 0] - B[:, None, 0], ctr[None, :, 1] - B[:, None, 1])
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
        dmin = min_distance(
            A[pending[li]],
            _WORD_TURNS[w[li]],
            segs[pending[li], w[li]],
            rho,
            ctr[ci, 0][:, None],
            ctr[ci, 1][:, None],
        )[:, 0]
        bad = np.bincount(li[dmin - rad[ci] < -tolerance], minlength=pending.size) > 0
        ok = ~bad
        cost[pending[ok]] = L[ok]
        word[pending[ok]] = w[ok]
        pending = pending[bad]
    return cost, word
