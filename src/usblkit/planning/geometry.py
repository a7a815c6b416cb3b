"""Geometry of the planner: circle radii, contact poses, exact leg clearance, batched leg costs.

Every function is vectorized over legs and circles; :func:`leg_lengths` is the one place where a
Dubins leg is costed (and, in avoid mode, collision-checked) for the whole planner. The exact
clearance of a leg from a circle (:func:`leg_clearance`) and the choice of the shortest clear
word are compiled loops (:mod:`usblkit._kernels`: loaded on the first avoid-mode leg of the
process, ~0.2 s once); the Dubins word lengths are NumPy (:mod:`usblkit.dubins`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from usblkit import _kernels, dubins
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive

__all__ = [
    "TWO_PI",
    "PlanningError",
    "circle_radii",
    "contact_poses",
    "distance",
    "leg_clearance",
    "leg_lengths",
    "wrap_angle",
]

IntArray = npt.NDArray[np.int8]
TWO_PI = 2.0 * math.pi
_SIGN = {"L": 1, "S": 0, "R": -1}
# (6, 3) turn sign of each segment of each word: +1 left (CCW), 0 straight, -1 right (CW).
_WORD_TURNS = np.array([[_SIGN[c] for c in w] for w in dubins.WORDS], dtype=np.int8)


class PlanningError(ValueError):
    """No route exists for these inputs (a ``ValueError`` whose message says why).

    The attributes say it without parsing the message, for callers that word it for their own
    users (the explorer names the AUV and its controls):

    Attributes
    ----------
    kind : str
        ``"inside"`` (``pose`` lies inside ``circle``, avoid mode), ``"enclosed"`` (``circle``
        lies entirely inside other circles), ``"blocked-end"`` (no leg leaves ``pose`` "start"
        or reaches ``pose`` "goal" without entering a circle), ``"blocked"`` (no route touches
        every circle without entering one), ``"refined-infeasible"``.
    circle : int or None
        Index of the circle concerned (0-based, the order of the ``circles`` argument).
    pose : {"start", "goal"} or None
        The end concerned.
    """

    def __init__(
        self, message: str, *, kind: str, circle: int | None = None, pose: str | None = None
    ) -> None:
        super().__init__(message)
        self.kind = kind
        self.circle = circle
        self.pose = pose


def distance(dx: FloatArray, dy: FloatArray) -> FloatArray:
    """Euclidean norm (sqrt of squares: faster than np.hypot, no overflow at these scales)."""
    return np.sqrt(dx * dx + dy * dy)


def wrap_angle(angle: FloatArray) -> FloatArray:
    """Wrap angles to [-π, π)."""
    return np.mod(np.asarray(angle) + math.pi, TWO_PI) - math.pi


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
    h = wrap_angle(th + d * (math.pi / 2))
    x, y, h = np.broadcast_arrays(x, y, h)
    return np.stack([x, y, h], axis=-1)


def leg_clearance(
    starts: ArrayLike,
    words: ArrayLike,
    segment_lengths: ArrayLike,
    *,
    turning_radius: float,
    centres: ArrayLike,
    radii: ArrayLike,
) -> FloatArray:
    """Exact clearance of Dubins legs from circles: min over the leg of ‖p − c_k‖ − r_k.

    Each leg is three segments (arc, line or arc, arc); the minimum distance from a point q to a
    line segment is the distance to its clamped projection, and to an arc of centre o and radius
    ρ it is abs(‖q − o‖ − ρ) when the polar angle of q seen from o lies inside the arc's sweep,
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
    r = np.asarray(radii, dtype=float).reshape(-1)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    dist = _kernels.leg_distances(s, turns, seg, rho=float(turning_radius), centres=c)
    return dist - r[None, :]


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
    from a to b if ‖c_k − a‖ + ‖c_k − b‖ − 2 r_k ≤ L (every point q of the leg has
    ‖q − a‖ + ‖q − b‖ ≤ L), so the exact distance (:func:`leg_clearance`) is only evaluated for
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
    rho = float(check_positive("turning_radius", turning_radius, unit="m"))
    a, b = np.broadcast_arrays(np.asarray(starts, dtype=float), np.asarray(goals, dtype=float))
    if a.shape[-1:] != (3,):
        raise ValueError(f"starts and goals must have shape (..., 3); got {a.shape}")
    shape = a.shape[:-1]
    if centres is None or radii is None or np.size(radii) == 0:
        return _shaped(*_free_lengths(a, b, rho, max_length, shape), shape)
    a2, b2 = a.reshape(-1, 3), b.reshape(-1, 3)
    n = a2.shape[0]
    cost = np.full(n, np.inf)
    word = np.full(n, -1, dtype=np.int8)
    if max_length is None:
        live = np.arange(n)
        cap = np.full(n, np.inf)
    else:
        cap = np.broadcast_to(np.asarray(max_length, dtype=float), shape).reshape(-1)
        chord = distance(b2[:, 0] - a2[:, 0], b2[:, 1] - a2[:, 1])
        live = np.flatnonzero(chord <= cap)
    if live.size == 0:
        return _shaped(cost, word, shape)
    A, B, capl = a2[live], b2[live], cap[live]
    segs, totals = dubins.all_word_lengths_flat(A, B, rho)
    totals = np.where(np.isfinite(totals) & (totals <= capl[:, None]), totals, np.inf)
    cost[live], word[live] = _shortest_clear_words(
        A, B, segs, totals, centres, radii, rho=rho, tolerance=tolerance
    )
    return _shaped(cost, word, shape)


def _free_lengths(
    a: FloatArray, b: FloatArray, rho: float, max_length: ArrayLike | None, shape: tuple[int, ...]
) -> tuple[FloatArray, IntArray]:
    """Shortest Dubins lengths (flat) of broadcast pose batches, no collision check.

    The normalised inputs are formed from the broadcast views (the poses are never copied out
    to (n, 3)); legs whose chord exceeds ``max_length`` are +inf, and are not evaluated when
    that skips a quarter of them or more. The same numbers as :func:`usblkit.dubins.
    word_totals_flat` of the copied poses, bit for bit.
    """
    dx = (b[..., 0] - a[..., 0]).reshape(-1)
    dy = (b[..., 1] - a[..., 1]).reshape(-1)
    n = dx.shape[0]
    chord = distance(dx, dy)
    cap = None
    live: Any = slice(None)
    if max_length is not None:
        cap = np.broadcast_to(np.asarray(max_length, dtype=float), shape).reshape(-1)
        ok = chord <= cap
        count = int(np.count_nonzero(ok))
        if count == 0:
            return np.full(n, np.inf), np.full(n, -1, dtype=np.int8)
        if count <= 0.75 * n:
            live = np.flatnonzero(ok)
    th = np.arctan2(dy[live], dx[live])
    alpha = a[..., 2].reshape(-1)[live] - th
    beta = b[..., 2].reshape(-1)[live] - th
    totals = dubins.word_totals_normalised(chord[live] / rho, alpha, beta, rho)
    w = np.argmin(totals, axis=1)
    c = totals[np.arange(w.size), w]
    if cap is not None:
        c[~(c <= cap[live])] = np.inf  # over the cap (or infeasible): pruned
    cost = np.full(n, np.inf)
    word = np.full(n, -1, dtype=np.int8)
    cost[live] = c
    word[live] = np.where(np.isfinite(c), w, -1)
    return cost, word


def _shortest_clear_words(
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

    Words are tried shortest first; a circle is checked exactly only when the leg passes its
    ellipse test (:func:`usblkit._kernels.shortest_clear_words`, compiled). Returns (length,
    word), +inf and -1 where none is.
    """
    cost, word = _kernels.shortest_clear_words(
        A, B, segs, totals, np.asarray(centres, dtype=float), np.asarray(radii, dtype=float),
        _WORD_TURNS, rho=rho, tolerance=tolerance,
    )  # fmt: skip
    return cost, np.asarray(word, dtype=np.int8)
