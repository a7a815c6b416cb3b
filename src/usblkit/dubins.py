r"""Dubins curves: shortest paths of bounded curvature between two planar poses.

A vehicle moving forward at unit speed with turning radius at least :math:`\rho` reaches a goal
pose :math:`(x_1, y_1, \psi_1)` from a start pose :math:`(x_0, y_0, \psi_0)` along a shortest
path made of three segments, each a left arc (L), a straight line (S) or a right arc (R), and the
word is one of LSL, LSR, RSL, RSR, RLR, LRL (Dubins 1957 [1]). This module evaluates all six
words for every pose pair and keeps the shortest: an exhaustive search, with no use of the
classification of the (alpha, beta) plane by Shkel & Lumelsky [2] (revised by Lim et al. in
2023), so correctness rests on the six closed forms alone.

Why hand-written
----------------
pydubins no longer builds on Python >= 3.11 and grows a spurious :math:`2\pi\rho` loop when the
goal lies on the start turning circle; PythonRobotics is not a package; OMPL is a heavy compiled
dependency, exposes only the length from Python, and its current ``DubinsStateSpace.cpp``
picks the word of long paths with that classification, its switching functions evaluated with
``sqrtf``/``atan2f`` (single precision). The planner needs tens of thousands of
lengths per route, per word and in batch, so the batch form here is pure NumPy over leading axes
and the scalar form is plain :mod:`math`. OMPL's ``DubinsStateSpace`` is the test oracle.

Normalised frame
----------------
Lengths are divided by :math:`\rho` and the frame rotated so that the goal lies on the +x axis:

.. math::
    d = \frac{\lVert (x_1 - x_0, y_1 - y_0) \rVert}{\rho}, \quad
    \theta = \operatorname{atan2}(y_1 - y_0, x_1 - x_0), \quad
    \alpha = \psi_0 - \theta, \quad \beta = \psi_1 - \theta.

The start is at the origin with heading :math:`\alpha`, the goal at :math:`(d, 0)` with heading
:math:`\beta`. With :math:`s_a = \sin\alpha` etc., the turning-circle centres are

.. math::
    C^L_0 = (-s_a, c_a), \quad C^R_0 = (s_a, -c_a), \quad
    C^L_1 = (d - s_b, c_b), \quad C^R_1 = (d + s_b, -c_b).

A segment triple :math:`(t, p, q)` (arc angles and straight length, all in units of
:math:`\rho`) is, with :math:`\operatorname{wrap}` the reduction into :math:`[0, 2\pi)`:

* LSL: :math:`v = C^L_1 - C^L_0`, :math:`\varphi = \arg v`, :math:`t = \operatorname{wrap}
  (\varphi - \alpha)`, :math:`p = |v|`, :math:`q = \operatorname{wrap}(\beta - \varphi)`.
* RSR: :math:`v = C^R_1 - C^R_0`, :math:`t = \operatorname{wrap}(\alpha - \varphi)`,
  :math:`p = |v|`, :math:`q = \operatorname{wrap}(\varphi - \beta)`.
* LSR: :math:`v = C^R_1 - C^L_0`, feasible for :math:`|v| \ge 2`, :math:`p = \sqrt{|v|^2 - 4}`,
  straight heading :math:`\psi = \varphi + \operatorname{atan2}(2, p)`,
  :math:`t = \operatorname{wrap}(\psi - \alpha)`, :math:`q = \operatorname{wrap}(\psi - \beta)`.
* RSL: :math:`v = C^L_1 - C^R_0`, feasible for :math:`|v| \ge 2`, :math:`p = \sqrt{|v|^2 - 4}`,
  :math:`\psi = \varphi - \operatorname{atan2}(2, p)`, :math:`t = \operatorname{wrap}
  (\alpha - \psi)`, :math:`q = \operatorname{wrap}(\beta - \psi)`.
* RLR: :math:`v = C^R_1 - C^R_0`, feasible for :math:`|v| \le 4`; the middle circle touches both,
  :math:`\gamma = 2 \arcsin(|v| / 4)`, middle arc :math:`p \in \{2\pi - \gamma, \gamma\}`,
  :math:`t = \operatorname{wrap}(\alpha - \varphi + p/2)`,
  :math:`q = \operatorname{wrap}(\alpha - \beta - t + p)`.
* LRL: :math:`v = C^L_1 - C^L_0`, feasible for :math:`|v| \le 4`, :math:`p` as for RLR,
  :math:`t = \operatorname{wrap}(\varphi - \alpha + p/2)`,
  :math:`q = \operatorname{wrap}(\beta - \alpha - t + p)`.

The length is :math:`L = \rho (t + p + q)`. These are the formulas of Shkel & Lumelsky [2]
rewritten with the centre vector :math:`v`: :math:`p = |v|` from its components keeps full
precision when two circles (nearly) coincide, where the usual
:math:`p = \sqrt{2 + d^2 - 2\cos(\alpha - \beta) + 2d(s_a - s_b)}` (OMPL, pydubins) loses half
the digits (an error ~1e-8 rho on a pure arc), and :math:`\gamma = 2\arcsin(|v|/4)` replaces
:math:`\arccos(1 - |v|^2/8)` for the same reason. Both CCC branches are evaluated per word:
the short one is the shorter of its word in some configurations, which :func:`path` and
:func:`all_word_lengths` report. The shortest-path functions search the long branch only,
which is exact by Dubins' theorem [1] that the middle arc of an optimal CCC path exceeds
:math:`\pi`; all six words are still evaluated for every pair.

Degenerate cases
----------------
* Coincident centres (:math:`|v| < 10^{-10}`, e.g. the goal on the start turning circle with the
  same sense of rotation, or coincident poses): the direction :math:`\varphi` is then rounding
  noise and would send :math:`t + q` to the pure arc *plus* :math:`2\pi` at random. It is set to
  :math:`\varphi = \alpha`, which makes the path the pure arc (:math:`t = 0`).
* Tolerance-aware wrap: an arc that should be 0 but comes out as :math:`2\pi - \epsilon` from
  rounding is snapped to 0 when :math:`\epsilon < 10^{-10}` rad (the end pose then moves by at
  most :math:`10^{-10}\rho`).
* Tangent circles, :math:`\bigl||v| - 2\bigr| \le 10^{-10}` for LSR/RSL: the straight is set to
  :math:`p = 0`. From :math:`|v| = 2 + \eta` the computed :math:`p = 2\sqrt{\eta}` turns a
  rounding residue :math:`\eta \sim 10^{-16}` into :math:`p \sim 10^{-8}` and the arcs by as
  much, enough to defeat the wrap tolerance above. The end pose moves by at most
  :math:`10^{-10}\rho`, the length only by :math:`O(p^3)` (to first order the arcs absorb the
  missing straight: :math:`t + p + q = \text{const} + \pi - p + p + O(p^3)`).
* CCC words are accepted up to :math:`|v| \le 4 + 10^{-10}` (the middle circle then touches
  both). Near :math:`|v| = 4` the middle arc :math:`2\pi - 2\arcsin(|v|/4)` is inherently
  ill-conditioned (:math:`\sim\sqrt{\epsilon}`), as it is in every implementation.

References
----------
[1] L. E. Dubins, "On curves of minimal length with a constraint on average curvature, and with
    prescribed initial and terminal positions and tangents", American Journal of Mathematics
    79(3), 497-516, 1957. doi:10.2307/2372560
[2] A. M. Shkel and V. Lumelsky, "Classification of the Dubins set", Robotics and Autonomous
    Systems 34(4), 179-202, 2001. doi:10.1016/S0921-8890(00)00127-5
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_positive

__all__ = [
    "MAX_SAMPLES",
    "WORDS",
    "DubinsPath",
    "DubinsSegment",
    "all_word_lengths",
    "all_word_lengths_flat",
    "word_totals_flat",
    "path",
    "shortest_lengths",
    "shortest_path",
]

#: The six Dubins words; ``WORDS[code]`` names the integer codes returned by the batch functions.
WORDS: tuple[str, ...] = ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")
_WORD_CODE = {w: i for i, w in enumerate(WORDS)}
_CURVATURE = {"L": 1.0, "S": 0.0, "R": -1.0}

_TAU = 2.0 * math.pi
#: Arcs within this many radians below 2*pi are rounding noise of a zero arc.
_WRAP_TOL = 1e-10
#: Normalised centre distance below which two turning circles are taken as the same circle.
_SAME_CIRCLE = 1e-10
#: Normalised slack on the tangency conditions |v| >= 2 (CSC inner tangents) and |v| <= 4 (CCC).
_TANGENT_TOL = 1e-10

#: Pairs per block of the batch functions: the ~100 temporaries of a block stay in cache
#: (a block loop, not a loop over pairs; 1.7x faster than one pass over 10^5 pairs).
_BLOCK = 8192

#: Most poses :meth:`DubinsPath.sample` returns (10⁷ rows of 3 float64 = 240 MB).
MAX_SAMPLES = 10_000_000

IntArray = npt.NDArray[np.int8]
BoolArray = npt.NDArray[np.bool_]


# --------------------------------------------------------------------------------------------
# Path objects
# --------------------------------------------------------------------------------------------
def _advance(
    x: float, y: float, h: float, kappa: float, s: float, rho: float
) -> tuple[float, float, float]:
    """Pose after arc length ``s`` [m] with signed curvature ``kappa / rho`` (chord form)."""
    if kappa == 0.0:
        return x + s * math.cos(h), y + s * math.sin(h), h
    dh = kappa * s / rho
    chord = 2.0 * rho * math.sin(0.5 * s / rho)
    mid = h + 0.5 * dh
    return x + chord * math.cos(mid), y + chord * math.sin(mid), h + dh


def _wrap_pi(h: FloatArray) -> FloatArray:
    """Angle into [-pi, pi)."""
    return np.asarray((h + math.pi) % _TAU - math.pi, dtype=float)


@dataclass(frozen=True, slots=True)
class DubinsSegment:
    """One segment of a Dubins path.

    Attributes
    ----------
    kind : str
        ``"L"`` (counter-clockwise arc), ``"S"`` (straight) or ``"R"`` (clockwise arc).
    length : float
        Arc length of the segment [m].
    start, end : tuple of 3 float
        Poses (x [m], y [m], yaw [rad]) at both ends; ``end[2]`` is not wrapped, so
        ``end[2] - start[2]`` is the signed heading change.
    turning_radius : float
        Radius of the arcs [m].
    """

    kind: str
    length: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    turning_radius: float


@dataclass(frozen=True)
class DubinsPath:
    """A Dubins path: a word, three segment lengths and the start pose.

    Attributes
    ----------
    word : str
        One of :data:`WORDS`, e.g. ``"LSR"``.
    segment_lengths : tuple of 3 float
        Arc lengths of the three segments [m], each >= 0.
    turning_radius : float
        Turning radius rho [m], > 0.
    start : tuple of 3 float
        Start pose (x [m], y [m], yaw [rad], counter-clockwise from +x).
    """

    word: str
    segment_lengths: tuple[float, float, float]
    turning_radius: float
    start: tuple[float, float, float]

    def __post_init__(self) -> None:
        if self.word not in _WORD_CODE:
            raise ValueError(f"word must be one of {WORDS}; got {self.word!r}")
        if not (self.turning_radius > 0.0 and math.isfinite(self.turning_radius)):
            raise ValueError(f"turning_radius must be in (0, inf) m; got {self.turning_radius!r}")
        if len(self.segment_lengths) != 3 or not all(
            0.0 <= s < math.inf for s in self.segment_lengths
        ):
            raise ValueError(
                f"segment_lengths must be 3 finite values >= 0 m; got {self.segment_lengths!r}"
            )
        if len(self.start) != 3 or not all(math.isfinite(v) for v in self.start):
            raise ValueError(f"start must be a finite pose (x, y, yaw); got {self.start!r}")

    @classmethod
    def _trusted(
        cls,
        word: str,
        segment_lengths: tuple[float, float, float],
        turning_radius: float,
        start: tuple[float, float, float],
    ) -> DubinsPath:
        """Construct without the checks, for values this module has just computed.

        A frozen dataclass ``__init__`` costs ~0.8 us (one ``object.__setattr__`` per field),
        a quarter of :func:`shortest_path`; filling ``__dict__`` directly costs ~0.2 us.
        """
        obj = object.__new__(cls)
        attrs = obj.__dict__
        attrs["word"] = word
        attrs["segment_lengths"] = segment_lengths
        attrs["turning_radius"] = turning_radius
        attrs["start"] = start
        return obj

    @property
    def length(self) -> float:
        """Total length [m]."""
        a, b, c = self.segment_lengths
        return a + b + c

    @property
    def word_code(self) -> int:
        """Index of :attr:`word` in :data:`WORDS`."""
        return _WORD_CODE[self.word]

    def segment(self, i: int) -> DubinsSegment:
        """Segment ``i`` (0, 1 or 2) with its end poses."""
        if i not in (0, 1, 2):
            raise ValueError(f"segment index i must be 0, 1 or 2; got {i!r}")
        rho = self.turning_radius
        x, y, h = self.start
        for j in range(i):
            x, y, h = _advance(x, y, h, _CURVATURE[self.word[j]], self.segment_lengths[j], rho)
        kind = self.word[i]
        end = _advance(x, y, h, _CURVATURE[kind], self.segment_lengths[i], rho)
        return DubinsSegment(kind, self.segment_lengths[i], (x, y, h), end, rho)

    def endpoint(self) -> FloatArray:
        """End pose (x [m], y [m], yaw [rad] in [-pi, pi)), shape (3,)."""
        x, y, h = self.start
        rho = self.turning_radius
        for kind, s in zip(self.word, self.segment_lengths, strict=True):
            x, y, h = _advance(x, y, h, _CURVATURE[kind], s, rho)
        return np.array([x, y, float(_wrap_pi(np.asarray(h)))])

    def pose_at(self, arclength: ArrayLike) -> FloatArray:
        """Poses at the given arc lengths along the path.

        Parameters
        ----------
        arclength : array_like, shape (...)
            Distances from the start [m], in [0, :attr:`length`].

        Returns
        -------
        ndarray, shape (..., 3)
            (x [m], y [m], yaw [rad] in [-pi, pi)).
        """
        s = as_float_array("arclength", arclength)
        total = self.length
        tol = 1e-12 * max(total, self.turning_radius)
        if np.any((s < -tol) | (s > total + tol)):
            bad = s[(s < -tol) | (s > total + tol)].flat[0]
            raise ValueError(f"arclength must be in [0, {total:g}] m; got {bad:g}")
        s = np.clip(s, 0.0, total)
        rho = self.turning_radius
        # Poses at the segment boundaries.
        knots = [self.start]
        for kind, seg in zip(self.word, self.segment_lengths, strict=True):
            knots.append(_advance(*knots[-1], _CURVATURE[kind], seg, rho))
        bounds = np.cumsum((0.0, *self.segment_lengths))
        idx = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, 2)
        k0 = np.asarray(knots[:3], dtype=float)[idx]
        x0, y0, h0 = k0[..., 0], k0[..., 1], k0[..., 2]
        kappa = np.array([_CURVATURE[k] for k in self.word])[idx]
        u = s - bounds[idx]  # distance into the segment [m]
        dh = kappa * u / rho
        chord = np.where(kappa == 0.0, u, 2.0 * rho * np.sin(0.5 * u / rho))
        mid = h0 + 0.5 * dh
        out = np.stack(
            [x0 + chord * np.cos(mid), y0 + chord * np.sin(mid), _wrap_pi(h0 + dh)], axis=-1
        )
        return np.asarray(out, dtype=float)

    def sample(self, step: float) -> FloatArray:
        """Poses every ``step`` metres from the start, the end pose included.

        Parameters
        ----------
        step : float
            Spacing along the path [m], > 0, and at least ``length / MAX_SAMPLES``
            (:data:`MAX_SAMPLES` = 10⁷ poses, 240 MB) so that a tiny step cannot exhaust memory.

        Returns
        -------
        ndarray, shape (N, 3)
            (x [m], y [m], yaw [rad] in [-pi, pi)); ``N = ceil(length / step) + 1`` (1 for a
            zero-length path). The last row is the end pose.
        """
        step = float(check_positive("step", step, unit="m"))
        total = self.length
        n = total / step
        if n > MAX_SAMPLES:
            raise ValueError(
                f"step = {step:g} m would give {n:.3g} poses along this {total:g} m path; at "
                f"most {MAX_SAMPLES:.0e} (step >= {total / MAX_SAMPLES:.3g} m)"
            )
        s = np.arange(0.0, total, step)
        if s.size and total - s[-1] < 1e-9 * step:
            s = s[:-1]  # would duplicate the end pose
        return self.pose_at(np.append(s, total))


# --------------------------------------------------------------------------------------------
# Scalar core (plain math)
# --------------------------------------------------------------------------------------------
_Triple = tuple[float, float, float]


def _solve(d: float, alpha: float, beta: float) -> list[_Triple | None]:
    """Normalised (t, p, q) of the six words in :data:`WORDS` order, None where infeasible.

    Used by :func:`path`; :func:`_shortest` is the same algebra specialised to the minimum.
    The wraps are written inline (``x % TAU``, snapped to 0 above ``TOP``).
    """
    TAU, TOP = _TAU, _TAU - _WRAP_TOL
    sin, cos, atan2, hypot, asin = math.sin, math.cos, math.atan2, math.hypot, math.asin
    sa, ca, sb, cb = sin(alpha), cos(alpha), sin(beta), cos(beta)
    out: list[_Triple | None] = [None, None, None, None, None, None]

    # Same-sense circles: LSL and LRL share v = C1^L - C0^L, RSR and RLR share C1^R - C0^R.
    lx, ly = d - sb + sa, cb - ca
    dl = hypot(lx, ly)
    phl = atan2(ly, lx) if dl > _SAME_CIRCLE else alpha
    rx, ry = d + sb - sa, ca - cb
    dr = hypot(rx, ry)
    phr = atan2(ry, rx) if dr > _SAME_CIRCLE else alpha

    t = (phl - alpha) % TAU
    q = (beta - phl) % TAU
    out[0] = (0.0 if t > TOP else t, dl, 0.0 if q > TOP else q)  # LSL
    t = (alpha - phr) % TAU
    q = (phr - beta) % TAU
    out[3] = (0.0 if t > TOP else t, dr, 0.0 if q > TOP else q)  # RSR

    # Opposite-sense circles: inner tangents; psi = arg v +- atan2(2, p) as a single atan2.
    ux, uy = d + sa + sb, -ca - cb  # LSR: C1^R - C0^L
    D = hypot(ux, uy)
    if D >= 2.0 - _TANGENT_TOL:
        p = math.sqrt((D - 2.0) * (D + 2.0)) if D > 2.0 + _TANGENT_TOL else 0.0
        psi = atan2(uy * p + 2.0 * ux, ux * p - 2.0 * uy)
        t = (psi - alpha) % TAU
        q = (psi - beta) % TAU
        out[1] = (0.0 if t > TOP else t, p, 0.0 if q > TOP else q)
    ux, uy = d - sa - sb, ca + cb  # RSL: C1^L - C0^R
    D = hypot(ux, uy)
    if D >= 2.0 - _TANGENT_TOL:
        p = math.sqrt((D - 2.0) * (D + 2.0)) if D > 2.0 + _TANGENT_TOL else 0.0
        psi = atan2(uy * p - 2.0 * ux, ux * p + 2.0 * uy)
        t = (alpha - psi) % TAU
        q = (beta - psi) % TAU
        out[2] = (0.0 if t > TOP else t, p, 0.0 if q > TOP else q)

    # CCC: both branches of the middle circle, keep the shorter (the long one on a tie).
    for k, dist, base, turn in (
        (4, dr, alpha - phr, alpha - beta),  # RLR
        (5, dl, phl - alpha, beta - alpha),  # LRL
    ):
        if dist <= 4.0 + _TANGENT_TOL:
            g = 2.0 * asin(min(0.25 * dist, 1.0))
            p = TAU - g
            t = (base + 0.5 * p) % TAU
            t = 0.0 if t > TOP else t
            q = (turn - t + p) % TAU
            q = 0.0 if q > TOP else q
            t2 = (base + 0.5 * g) % TAU
            t2 = 0.0 if t2 > TOP else t2
            q2 = (turn - t2 + g) % TAU
            q2 = 0.0 if q2 > TOP else q2
            out[k] = (t2, g, q2) if t2 + g + q2 < t + p + q else (t, p, q)
    return out


def _pose(name: str, value: Any) -> tuple[float, float, float]:
    try:
        a, b, c = value
        x, y, h = float(a), float(b), float(c)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a pose (x, y, yaw); got {value!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(h)):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return x, y, h


def _radius(turning_radius: float) -> float:
    try:
        rho = float(turning_radius)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"turning_radius must be a number; got {turning_radius!r}") from exc
    if not (rho > 0.0 and math.isfinite(rho)):
        raise ValueError(f"turning_radius must be in (0, inf) m; got {turning_radius!r}")
    return rho


def _normalise(
    start: tuple[float, float, float], goal: tuple[float, float, float], rho: float
) -> tuple[float, float, float]:
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    th = math.atan2(dy, dx)
    return math.hypot(dx, dy) / rho, start[2] - th, goal[2] - th


def _shortest(
    d: float,
    alpha: float,
    beta: float,
    sin: Callable[[float], float] = math.sin,
    cos: Callable[[float], float] = math.cos,
    atan2: Callable[[float, float], float] = math.atan2,
    hypot: Callable[[float, float], float] = math.hypot,
    sqrt: Callable[[float], float] = math.sqrt,
    asin: Callable[[float], float] = math.asin,
) -> tuple[int, float, float, float]:
    """Word code and normalised (t, p, q) of the shortest word; same algebra as :func:`_solve`.

    Words are visited in :data:`WORDS` order with a strict ``<``, so an exact tie goes to the
    first word, as in :func:`numpy.argmin`. A word's remaining work is skipped only when a lower
    bound of its length (its straight, or its middle arc) is already no shorter than the best so
    far, so the search stays exhaustive. The math functions are bound as default arguments
    (local lookups) for speed.

    Why one long function (allowed with a reason): it is the scalar hot path of the
    exact planner (millions of calls per plan); per-word helpers would add six Python calls
    and tuple packings per call and defeat the pruning, which reads ``best`` between words.
    The six word blocks are marked by comments in :data:`WORDS` order.
    """
    TAU, TOP = _TAU, _TAU - _WRAP_TOL
    LO, HI2, HI = 2.0 - _TANGENT_TOL, 2.0 + _TANGENT_TOL, 4.0 + _TANGENT_TOL
    sa, ca, sb, cb = sin(alpha), cos(alpha), sin(beta), cos(beta)

    lx, ly = d - sb + sa, cb - ca
    dl = hypot(lx, ly)
    phl = atan2(ly, lx) if dl > _SAME_CIRCLE else alpha
    rx, ry = d + sb - sa, ca - cb
    dr = hypot(rx, ry)
    phr = atan2(ry, rx) if dr > _SAME_CIRCLE else alpha

    # LSL
    t = (phl - alpha) % TAU
    if t > TOP:
        t = 0.0
    q = (beta - phl) % TAU
    if q > TOP:
        q = 0.0
    code, bt, bp, bq = 0, t, dl, q
    best = t + dl + q
    # LSR
    ux, uy = d + sa + sb, -ca - cb
    D = hypot(ux, uy)
    if D >= LO:
        p = sqrt((D - 2.0) * (D + 2.0)) if D > HI2 else 0.0
        if p < best:
            psi = atan2(uy * p + 2.0 * ux, ux * p - 2.0 * uy)
            t = (psi - alpha) % TAU
            if t > TOP:
                t = 0.0
            q = (psi - beta) % TAU
            if q > TOP:
                q = 0.0
            if t + p + q < best:
                code, bt, bp, bq, best = 1, t, p, q, t + p + q
    # RSL
    ux, uy = d - sa - sb, ca + cb
    D = hypot(ux, uy)
    if D >= LO:
        p = sqrt((D - 2.0) * (D + 2.0)) if D > HI2 else 0.0
        if p < best:
            psi = atan2(uy * p - 2.0 * ux, ux * p + 2.0 * uy)
            t = (alpha - psi) % TAU
            if t > TOP:
                t = 0.0
            q = (beta - psi) % TAU
            if q > TOP:
                q = 0.0
            if t + p + q < best:
                code, bt, bp, bq, best = 2, t, p, q, t + p + q
    # RSR
    if dr < best:
        t = (alpha - phr) % TAU
        if t > TOP:
            t = 0.0
        q = (phr - beta) % TAU
        if q > TOP:
            q = 0.0
        if t + dr + q < best:
            code, bt, bp, bq, best = 3, t, dr, q, t + dr + q
    # RLR, LRL: the long branch p = 2 pi - g only (Dubins: the middle arc of an optimal CCC
    # path exceeds pi; the short branch p = g is never the optimum). Unrolled: hot path.
    if dr <= HI:
        g = 2.0 * asin(0.25 * dr) if dr < 4.0 else math.pi
        base, turn = alpha - phr, alpha - beta
        p = TAU - g
        if p < best:
            t = (base + 0.5 * p) % TAU
            if t > TOP:
                t = 0.0
            q = (turn - t + p) % TAU
            if q > TOP:
                q = 0.0
            if t + p + q < best:
                code, bt, bp, bq, best = 4, t, p, q, t + p + q
    if dl <= HI:
        g = 2.0 * asin(0.25 * dl) if dl < 4.0 else math.pi
        base, turn = phl - alpha, beta - alpha
        p = TAU - g
        if p < best:
            t = (base + 0.5 * p) % TAU
            if t > TOP:
                t = 0.0
            q = (turn - t + p) % TAU
            if q > TOP:
                q = 0.0
            if t + p + q < best:
                code, bt, bp, bq = 5, t, p, q
    return code, bt, bp, bq


def shortest_path(
    start: Sequence[float] | FloatArray,
    goal: Sequence[float] | FloatArray,
    *,
    turning_radius: float,
) -> DubinsPath:
    """Shortest Dubins path between two poses (scalar, plain :mod:`math`).

    Parameters
    ----------
    start, goal : sequence of 3 float
        Poses (x [m], y [m], yaw [rad], counter-clockwise from +x).
    turning_radius : float
        Minimum turning radius rho [m], > 0.

    Returns
    -------
    DubinsPath
        The shortest of the six words (the first in :data:`WORDS` order on an exact tie).
        Coincident poses give a zero-length LSL path.
    """
    # Fast path for plain numbers; anything odd falls through to the checks with messages.
    try:
        x0, y0, h0 = start
        x1, y1, h1 = goal
        s = (float(x0), float(y0), float(h0))
        dx, dy, rho = float(x1) - s[0], float(y1) - s[1], float(turning_radius)
        ok = math.isfinite(dx + dy + h0 + h1 + s[0] + s[1]) and 0.0 < rho < math.inf
    except (TypeError, ValueError):
        ok = False
    if not ok:  # raise the precise error (or go on after a harmless overflow in the sum)
        s = _pose("start", start)
        x1, y1, h1 = _pose("goal", goal)
        rho = _radius(turning_radius)
        dx, dy = x1 - s[0], y1 - s[1]
        if not (math.isfinite(dx) and math.isfinite(dy)):
            raise ValueError(f"goal - start must be finite; got ({dx}, {dy})")
    th = math.atan2(dy, dx)
    code, t, p, q = _shortest(math.hypot(dx, dy) / rho, s[2] - th, float(h1) - th)
    out = object.__new__(DubinsPath)  # DubinsPath._trusted, inlined: this is the hot path
    attrs = out.__dict__
    attrs["word"] = WORDS[code]
    attrs["segment_lengths"] = (rho * t, rho * p, rho * q)
    attrs["turning_radius"] = rho
    attrs["start"] = s
    return out


_INFEASIBLE_REASON = {
    "LSR": "the start's left and the goal's right turning circles overlap (centre distance < 2ρ)",
    "RSL": "the start's right and the goal's left turning circles overlap (centre distance < 2ρ)",
    "RLR": "the right turning circles are more than 4ρ apart",
    "LRL": "the left turning circles are more than 4ρ apart",
}


def path(
    start: Sequence[float] | FloatArray,
    goal: Sequence[float] | FloatArray,
    *,
    turning_radius: float,
    word: str,
) -> DubinsPath:
    """The Dubins path of a given word between two poses.

    Parameters
    ----------
    start, goal : sequence of 3 float
        Poses (x [m], y [m], yaw [rad]).
    turning_radius : float
        Turning radius rho [m], > 0.
    word : str
        One of :data:`WORDS` (case-insensitive). For RLR and LRL the shorter of the two
        middle-circle branches is returned.

    Returns
    -------
    DubinsPath

    Raises
    ------
    ValueError
        Unknown word, or the word is infeasible for this pose pair (LSR/RSL need the
        opposite-sense circles at least 2ρ apart, RLR/LRL the same-sense circles at most 4ρ
        apart; LSL and RSR are always feasible).
    """
    key = str(word).upper()
    if key not in _WORD_CODE:
        raise ValueError(f"word must be one of {WORDS}; got {word!r}")
    s = _pose("start", start)
    g = _pose("goal", goal)
    rho = _radius(turning_radius)
    tpq = _solve(*_normalise(s, g, rho))[_WORD_CODE[key]]
    if tpq is None:
        raise ValueError(
            f"word {key!r} is infeasible from start {s} to goal {g} with turning_radius "
            f"{rho:g} m: {_INFEASIBLE_REASON[key]}"
        )
    t, p, q = tpq
    return DubinsPath._trusted(key, (rho * t, rho * p, rho * q), rho, s)


# --------------------------------------------------------------------------------------------
# Batch core (NumPy over leading axes)
# --------------------------------------------------------------------------------------------
def _wrap_array(x: FloatArray) -> FloatArray:
    """Reduce into [0, 2 pi), values within _WRAP_TOL below 2 pi snapped to 0 (in place).

    ``x - 2 pi floor((x + tol) / 2 pi)`` lands in [-tol, 0) exactly when the reduced value is
    within ``tol`` of 2 pi; the clamp then makes it 0. Cheaper than ``np.mod`` + ``np.where``.
    """
    r = np.floor((x + _WRAP_TOL) / _TAU)
    r *= -_TAU
    r += x
    return np.maximum(r, 0.0, out=r)


def _batch_inputs(
    starts: ArrayLike, goals: ArrayLike, turning_radius: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[int, ...]]:
    """Validated, broadcast and flattened (d, alpha, beta, rho) and the batch shape."""
    s = check_last_axis("starts", as_float_array("starts", starts), 3)
    g = check_last_axis("goals", as_float_array("goals", goals), 3)
    rho = check_positive("turning_radius", turning_radius, unit="m")
    try:
        shape = np.broadcast_shapes(s.shape[:-1], g.shape[:-1], rho.shape)
    except ValueError as exc:
        raise ValueError(
            f"starts (..., 3), goals (..., 3) and turning_radius must broadcast; got shapes "
            f"{s.shape}, {g.shape} and {rho.shape}"
        ) from exc
    s = np.broadcast_to(s, (*shape, 3)).reshape(-1, 3)
    g = np.broadcast_to(g, (*shape, 3)).reshape(-1, 3)
    r = np.broadcast_to(rho, shape).reshape(-1)
    dx = g[:, 0] - s[:, 0]
    dy = g[:, 1] - s[:, 1]
    th = np.arctan2(dy, dx)
    d = np.sqrt(dx * dx + dy * dy) / r
    return d, s[:, 2] - th, g[:, 2] - th, r, shape


class _WordTable:
    """The output of :func:`_words_normalised`: totals (6, n) and optionally (t, p, q) (6, n, 3)."""

    def __init__(
        self, n: int, segments: bool, out: FloatArray | None = None, scale: float | None = None
    ) -> None:
        self.total = np.empty((6, n))
        # scale: totals in metres, (t rho + p rho) + q rho, as the sum of the scaled segments
        # of all_word_lengths (bit for bit), without storing the segments
        self.scale = scale
        # (t, p, q) written straight into the caller's (n, 6, 3) array when given (a view)
        self.tpq = (
            None if not segments else np.empty((6, n, 3)) if out is None else out.transpose(1, 0, 2)
        )

    def store(
        self, k: int, t: FloatArray, p: FloatArray, q: FloatArray, bad: BoolArray | None
    ) -> None:
        """Word ``k`` has segments (t, p, q); ``inf`` where ``bad``."""
        tot = self.total[k]
        if self.scale is None:
            np.add(t, p, out=tot)
            tot += q
        else:
            np.add(t * self.scale, p * self.scale, out=tot)
            tot += q * self.scale
        if bad is not None:
            tot[bad] = np.inf
        if self.tpq is not None:
            self.tpq[k, :, 0] = t
            self.tpq[k, :, 1] = p
            self.tpq[k, :, 2] = q
            if bad is not None:
                self.tpq[k, bad] = np.inf


def _same_sense_circles(
    d: FloatArray, alpha: FloatArray, trig: tuple[FloatArray, FloatArray, FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Distance and direction of C1^L - C0^L (LSL, LRL) and C1^R - C0^R (RSR, RLR)."""
    sa, ca, sb, cb = trig
    lx = d - sb + sa
    ly = cb - ca
    dl = np.sqrt(lx * lx + ly * ly)
    phl = np.arctan2(ly, lx)
    same = dl <= _SAME_CIRCLE
    phl[same] = alpha[same]
    rx = d + sb - sa
    ry = ca - cb
    dr = np.sqrt(rx * rx + ry * ry)
    phr = np.arctan2(ry, rx)
    same = dr <= _SAME_CIRCLE
    phr[same] = alpha[same]
    return dl, phl, dr, phr


def _store_mixed_csc(
    table: _WordTable,
    d: FloatArray,
    alpha: FloatArray,
    beta: FloatArray,
    trig: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> None:
    """LSR (k = 1) and RSL (k = 2): the inner tangents of opposite-sense circles."""
    sa, ca, sb, cb = trig
    for k, sign in ((1, 1.0), (2, -1.0)):  # LSR, RSL
        ux = d + sign * (sa + sb)
        uy = -sign * (ca + cb)
        D = np.sqrt(ux * ux + uy * uy)
        p = np.sqrt(np.maximum((D - 2.0) * (D + 2.0), 0.0))
        p[D <= 2.0 + _TANGENT_TOL] = 0.0
        # arg v +- atan2(2, p) as one atan2 of v * (p +- 2i): no cancellation near +-pi/2
        psi = np.arctan2(uy * p + sign * 2.0 * ux, ux * p - sign * 2.0 * uy)
        if sign > 0:
            t, q = _wrap_array(psi - alpha), _wrap_array(psi - beta)
        else:
            t, q = _wrap_array(alpha - psi), _wrap_array(beta - psi)
        table.store(k, t, p, q, D < 2.0 - _TANGENT_TOL)


def _store_ccc(
    table: _WordTable,
    alpha: FloatArray,
    beta: FloatArray,
    circles: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> None:
    """RLR (k = 4) and LRL (k = 5), only where the same-sense circles are at most 4 apart."""
    dl, phl, dr, phr = circles
    total, tpq = table.total, table.tpq
    for k, dist, ph, sign in ((4, dr, phr, -1.0), (5, dl, phl, 1.0)):  # RLR, LRL
        total[k] = np.inf
        if tpq is not None:
            tpq[k] = np.inf
        idx = np.flatnonzero(dist <= 4.0 + _TANGENT_TOL)
        if idx.size == 0:
            continue
        a_k = alpha[idx]
        base = ph[idx] - a_k  # RLR: alpha - phi ; LRL: phi - alpha
        turn = beta[idx] - a_k  # RLR: alpha - beta ; LRL: beta - alpha
        if sign < 0:
            base = -base
            turn = -turn
        g = np.arcsin(np.minimum(0.25 * dist[idx], 1.0))
        g *= 2.0
        p1 = _TAU - g
        t1 = _wrap_array(base + 0.5 * p1)
        q1 = _wrap_array(turn - t1 + p1)
        L1 = t1 + p1 + q1
        if tpq is None and table.scale is None:  # shortest only: the long branch suffices
            total[k, idx] = L1  # (Dubins, see _shortest)
            continue
        t2 = _wrap_array(base + 0.5 * g)
        q2 = _wrap_array(turn - t2 + g)
        L2 = t2 + g + q2
        short = L2 < L1  # the long branch on a tie
        t_, p_, q_ = np.where(short, t2, t1), np.where(short, g, p1), np.where(short, q2, q1)
        if tpq is not None:
            total[k, idx] = np.where(short, L2, L1)
            tpq[k, idx, 0] = t_
            tpq[k, idx, 1] = p_
            tpq[k, idx, 2] = q_
        else:
            sc = table.scale
            total[k, idx] = (t_ * sc + p_ * sc) + q_ * sc


def _words_normalised(
    d: FloatArray,
    alpha: FloatArray,
    beta: FloatArray,
    *,
    segments: bool,
    out: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """Normalised total length (6, n) of each word and, if asked, its (t, p, q) as (6, n, 3).

    Same algebra as :func:`_solve`, on flat arrays; ``inf`` where a word is infeasible. Written
    for speed (it is the planner's inner loop): squared-sum square roots instead of ``hypot``,
    masked assignment for the rare degenerate elements, one wrap helper. With ``out`` (n, 6, 3)
    the segments are written into it (and the returned (6, n, 3) array is a view of it).
    """
    table = _WordTable(d.shape[0], segments, out)
    _fill_words(table, d, alpha, beta)
    return table.total, table.tpq


def _fill_words(table: _WordTable, d: FloatArray, alpha: FloatArray, beta: FloatArray) -> None:
    """The six words' lengths (and segments) into ``table``: the body of _words_normalised."""
    trig = (np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta))
    circles = _same_sense_circles(d, alpha, trig)
    dl, phl, dr, phr = circles
    table.store(0, _wrap_array(phl - alpha), dl, _wrap_array(beta - phl), None)  # LSL
    _store_mixed_csc(table, d, alpha, beta, trig)  # LSR, RSL
    table.store(3, _wrap_array(alpha - phr), dr, _wrap_array(phr - beta), None)  # RSR
    _store_ccc(table, alpha, beta, circles)  # RLR, LRL


def all_word_lengths(
    starts: ArrayLike, goals: ArrayLike, *, turning_radius: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Segment lengths and total length of every word, vectorized over pose pairs.

    Parameters
    ----------
    starts, goals : array_like, shape (..., 3)
        Poses (x [m], y [m], yaw [rad]); the batch shapes broadcast.
    turning_radius : array_like
        rho [m], > 0, broadcasting with the batch shape.

    Returns
    -------
    segments : ndarray, shape (..., 6, 3)
        Segment lengths [m] of each word in :data:`WORDS` order; ``inf`` for an infeasible
        word. For RLR and LRL the shorter of the two middle-circle branches.
        ``DubinsPath(WORDS[k], tuple(segments[i, k]), rho, tuple(starts[i]))`` rebuilds a path.
    total : ndarray, shape (..., 6)
        ``segments.sum(-1)`` [m]; ``inf`` where infeasible.
    """
    d, alpha, beta, rho, shape = _batch_inputs(starts, goals, turning_radius)
    seg, total = _all_words(d, alpha, beta, rho[:, None, None])
    return seg.reshape(*shape, 6, 3), total.reshape(*shape, 6)


def all_word_lengths_flat(
    starts: FloatArray, goals: FloatArray, turning_radius: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`all_word_lengths` without its checks, for callers that validated once.

    ``starts``, ``goals``: float arrays (n, 3); ``turning_radius`` a float > 0 [m]. The same
    numbers, bit for bit (dividing by the scalar rho is the same operation as by its
    broadcast array); used by the planner's inner loop.
    """
    dx = goals[:, 0] - starts[:, 0]
    dy = goals[:, 1] - starts[:, 1]
    th = np.arctan2(dy, dx)
    d = np.sqrt(dx * dx + dy * dy) / turning_radius
    return _all_words(d, starts[:, 2] - th, goals[:, 2] - th, turning_radius)


def word_totals_flat(starts: FloatArray, goals: FloatArray, turning_radius: float) -> FloatArray:
    """The ``total`` (n, 6) [m] of :func:`all_word_lengths_flat` alone, bit for bit.

    Each word's length is summed from its scaled segments as there, but the (n, 6, 3)
    segments are never stored: the planner's legs that need no collision check.
    """
    dx = goals[:, 0] - starts[:, 0]
    dy = goals[:, 1] - starts[:, 1]
    th = np.arctan2(dy, dx)
    d = np.sqrt(dx * dx + dy * dy) / turning_radius
    return word_totals_normalised(d, starts[:, 2] - th, goals[:, 2] - th, turning_radius)


def word_totals_normalised(
    d: FloatArray, alpha: FloatArray, beta: FloatArray, turning_radius: float
) -> FloatArray:
    """:func:`word_totals_flat` from the normalised inputs (n,): d = ‖goal − start‖ / ρ,
    alpha, beta = the headings minus the direction start -> goal [rad]; totals (n, 6) [m].

    For callers that form d, alpha and beta from broadcast pose batches without copying the
    poses (the planner's leg matrices); the same numbers, bit for bit.
    """
    n = d.shape[0]
    total = np.empty((n, 6))
    for i in range(0, n, _BLOCK):
        j = slice(i, i + _BLOCK)
        table = _WordTable(d[j].shape[0], False, scale=turning_radius)
        _fill_words(table, d[j], alpha[j], beta[j])
        total[j] = table.total.T
    return total


def _all_words(
    d: FloatArray, alpha: FloatArray, beta: FloatArray, rho: FloatArray | float
) -> tuple[FloatArray, FloatArray]:
    """Segments (n, 6, 3) and totals (n, 6) [m] from the normalised inputs, in blocks."""
    n = d.shape[0]
    seg = np.empty((n, 6, 3))
    for i in range(0, n, _BLOCK):
        j = slice(i, i + _BLOCK)
        _words_normalised(d[j], alpha[j], beta[j], segments=True, out=seg[j])
    seg *= rho
    total = seg[..., 0] + seg[..., 1]  # = seg.sum(-1) bit for bit, ~6x cheaper on (n, 6, 3)
    total += seg[..., 2]
    return seg, total


def shortest_lengths(
    starts: ArrayLike, goals: ArrayLike, *, turning_radius: ArrayLike
) -> tuple[FloatArray, IntArray]:
    """Shortest Dubins length and its word for many pose pairs (vectorized).

    Parameters
    ----------
    starts, goals : array_like, shape (..., 3)
        Poses (x [m], y [m], yaw [rad]); the batch shapes broadcast, e.g. (N, 3) against
        (N, 3), or (N, 1, 3) against (1, M, 3) for all pairs.
    turning_radius : array_like
        rho [m], > 0, broadcasting with the batch shape.

    Returns
    -------
    lengths : ndarray, shape (...)
        Shortest length [m].
    words : ndarray of int8, shape (...)
        Index into :data:`WORDS` (the first word on an exact tie).
    """
    d, alpha, beta, rho, shape = _batch_inputs(starts, goals, turning_radius)
    n = d.shape[0]
    lengths = np.empty(n)
    words = np.empty(n, dtype=np.int8)
    for i in range(0, n, _BLOCK):
        j = slice(i, i + _BLOCK)
        total, _ = _words_normalised(d[j], alpha[j], beta[j], segments=False)
        w = np.argmin(total, axis=0)
        words[j] = w
        lengths[j] = total[w, np.arange(w.size)]
    lengths *= rho
    return lengths.reshape(shape), words.reshape(shape)
