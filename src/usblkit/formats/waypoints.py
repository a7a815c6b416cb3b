r"""Dubins routes as autopilot waypoint lists: arcs replaced by chords within a tolerance.

An autopilot (ArduPilot Rover in boat mode, PX4) follows straight lines between waypoints. A
Dubins route is made of straights and arcs of the turning radius :math:`\rho`; each straight
needs only its end points, each arc of turn angle :math:`\theta` becomes :math:`n` equal chords
whose end points lie *on* the arc (the vehicle passes through every waypoint, and every contact
pose of the planner is a waypoint).

Chord count (sagitta)
---------------------
A chord subtending :math:`\Delta` on a circle of radius :math:`\rho` leaves the arc by at most
its sagitta, at its midpoint:

.. math::
    s(\Delta) = \rho \left(1 - \cos\frac{\Delta}{2}\right) \le \varepsilon
    \iff \Delta \le \Delta_\varepsilon = 2 \arccos\left(1 - \frac{\varepsilon}{\rho}\right),

so an arc of angle :math:`\theta` needs :math:`n = \lceil \theta / \Delta_{\max} \rceil` chords
with :math:`\Delta_{\max} = \min(\Delta_\varepsilon, \pi/2)`; the cross-track deviation of the
polyline from the route is :math:`\rho(1 - \cos(\theta / 2n)) \le \varepsilon`.

Never sharper than the turning radius
-------------------------------------
The vertices of one arc lie on its circle, so the circle through any three consecutive
waypoints of an arc has radius :math:`\rho`; where an arc meets a straight or another arc the
circle through the three waypoints around the junction has radius
:math:`R = |AC| / (2 \sin\angle B) > \rho` (the angle at the junction B is obtuse, so
:math:`|AC| > |AB|`, and :math:`|AB| = 2\rho \sin(\Delta/2)` with :math:`\sin\angle B =
\sin(\Delta/2)` for a tangent junction). The polyline's discrete curvature therefore never
exceeds :math:`1/\rho`. The cap :math:`\Delta \le \pi/2` (a large tolerance would otherwise
cut a half turn into one chord, a 180° corner) keeps every waypoint's heading change to at
most a quarter turn; it is the binding limit when :math:`\varepsilon > \rho(1 - \cos 45°)
\approx 0.29 \rho` (the paper's :math:`\rho = 3` m with the default 1 m).

Hand-written because it is geometry of this package's own :class:`usblkit.dubins.DubinsPath`
(no library turns a Dubins word into chords with a bound).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usblkit import dubins
from usblkit._types import FloatArray
from usblkit._validation import check_positive

__all__ = ["Waypoints", "chord_count", "max_chord_angle", "route_waypoints"]

_QUARTER = 0.5 * math.pi
_EPS_LEN = 1e-9  # [m] segments shorter than this carry no waypoint


def max_chord_angle(turning_radius: float, chord_tolerance: float) -> float:
    r"""Largest angle a chord may subtend on an arc: :math:`\min(2\arccos(1 - \varepsilon/\rho),
    \pi/2)` [rad].

    Parameters
    ----------
    turning_radius : float
        rho [m], > 0.
    chord_tolerance : float
        epsilon, the allowed cross-track deviation [m], > 0.
    """
    rho = float(check_positive("turning_radius", turning_radius, unit="m"))
    eps = float(check_positive("chord_tolerance", chord_tolerance, unit="m"))
    if eps >= rho * (1.0 - math.cos(0.25 * math.pi)):
        return _QUARTER
    return min(2.0 * math.acos(1.0 - eps / rho), _QUARTER)


def chord_count(arc_angle: float, *, turning_radius: float, chord_tolerance: float) -> int:
    r"""Chords for an arc of angle :math:`\theta`: :math:`\lceil \theta / \Delta_{\max} \rceil`,
    at least 1 (module docstring).

    Parameters
    ----------
    arc_angle : float
        theta [rad], >= 0.
    turning_radius, chord_tolerance : float
        rho and epsilon [m].
    """
    d_max = max_chord_angle(turning_radius, chord_tolerance)
    theta = float(arc_angle)
    if not (theta >= 0.0 and math.isfinite(theta)):
        raise ValueError(f"arc_angle must be in [0, inf) rad; got {arc_angle!r}")
    # the 1e-12 keeps an arc of exactly k * d_max at k chords despite rounding
    return max(1, math.ceil(theta / d_max - 1e-12))


@dataclass(frozen=True, eq=False)
class Waypoints:
    """A waypoint polyline in the local frame.

    Attributes
    ----------
    xy : ndarray, (N, 2)
        Waypoints (east, north) [m], the first the route's start, the last its goal.
    heading : ndarray, (N,)
        Route yaw at each waypoint (counter-clockwise from east) [rad].
    leg_end : ndarray of bool, (N,)
        True where a leg of the route ends (the contacts and the goal).
    chord_tolerance : float
        epsilon [m].
    turning_radius : float
        rho [m].
    """

    xy: FloatArray
    heading: FloatArray
    leg_end: np.ndarray
    chord_tolerance: float
    turning_radius: float

    def __len__(self) -> int:
        return int(self.xy.shape[0])


def _leg_knots(leg: dubins.DubinsPath, chord_tolerance: float) -> FloatArray:
    """Arc lengths along one leg of its waypoints after the start (the leg's end included)."""
    rho = leg.turning_radius
    knots: list[FloatArray] = []
    offset = 0.0
    for kind, length in zip(leg.word, leg.segment_lengths, strict=True):
        if length > _EPS_LEN:
            n = (
                1
                if kind == "S"
                else chord_count(length / rho, turning_radius=rho, chord_tolerance=chord_tolerance)
            )
            knots.append(offset + length * np.arange(1, n + 1) / n)
        offset += length
    if not knots:
        return np.zeros(0)
    s = np.concatenate(knots)
    s[-1] = min(s[-1], leg.length)
    return s


def route_waypoints(
    legs: Sequence[dubins.DubinsPath], *, chord_tolerance: float = 1.0
) -> Waypoints:
    """Waypoints of a chain of Dubins legs (a :class:`usblkit.planning.Route`'s ``legs``).

    Parameters
    ----------
    legs : sequence of DubinsPath
        Consecutive legs (each starts where the previous one ends), one turning radius.
    chord_tolerance : float
        Largest cross-track deviation of the polyline from the route, epsilon [m], > 0.

    Returns
    -------
    Waypoints
        Every straight's end, every arc cut into :func:`chord_count` chords.
    """
    if not legs:
        raise ValueError("legs must contain at least one Dubins path; got none")
    eps = float(check_positive("chord_tolerance", chord_tolerance, unit="m"))
    rho = legs[0].turning_radius
    poses = [np.asarray(legs[0].pose_at(0.0), dtype=float)[None, :]]
    ends = [np.array([False])]
    for leg in legs:
        s = _leg_knots(leg, eps)
        if s.size == 0:
            ends[-1][-1] = True
            continue
        poses.append(np.asarray(leg.pose_at(s), dtype=float).reshape(-1, 3))
        flag = np.zeros(s.size, dtype=bool)
        flag[-1] = True
        ends.append(flag)
    p = np.concatenate(poses)
    return Waypoints(
        xy=p[:, :2].copy(),
        heading=p[:, 2].copy(),
        leg_end=np.concatenate(ends),
        chord_tolerance=eps,
        turning_radius=float(rho),
    )
