"""The planned route: :class:`Route`, built from a chosen plan and verified before return."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from usblkit import dubins
from usblkit._types import FloatArray
from usblkit._validation import check_positive
from usblkit.planning.geometry import (
    PlanningError,
    contact_poses,
    leg_clearance,
    leg_lengths,
    wrap_angle,
)
from usblkit.planning.graph import SearchProblem

__all__ = ["Route", "RoutePlan", "build_route", "verify_route"]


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

    def __reduce__(self) -> tuple[Any, ...]:
        # ``info`` is a read-only view (MappingProxyType), which pickle cannot store: a route
        # crossing a process boundary (the explorer's planning child) is rebuilt from its
        # fields, ``info`` sent as a plain dict and made read-only again
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["info"] = dict(self.info)
        return (_rebuild_route, (values,))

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


def _rebuild_route(values: dict[str, Any]) -> Route:
    """The route of :meth:`Route.__reduce__`'s fields, ``info`` read-only again."""
    return Route(**{**values, "info": MappingProxyType(dict(values["info"]))})


@dataclass(frozen=True, eq=False)
class RoutePlan:
    """A visiting order with its contact angles and directions: what a Route is built from."""

    length: float  #: route length [m] (after refinement, if any)
    order: tuple[int, ...]  #: circle indices in visiting order
    angles: FloatArray  #: contact angle per visited circle [rad]
    directions: tuple[int, ...]  #: +1 CCW / -1 CW per visited circle
    discrete_length: float  #: best length on the angle grid [m]


def build_route(pb: SearchProblem, plan: RoutePlan, info: Mapping[str, Any]) -> Route:
    """The Dubins legs through the plan's contacts, with per-circle clearances (unverified)."""
    start, goal, centres, radii, rho = pb.start, pb.goal, pb.centres, pb.radii, pb.rho
    order, angles, dirs = plan.order, plan.angles, plan.directions
    idx = list(order)
    contacts = (
        contact_poses(centres[idx], radii[idx], angles, np.asarray(dirs, dtype=float))
        if order
        else np.empty((0, 3))
    )
    waypoints = np.vstack([start[None, :], contacts, goal[None, :]])
    _, words = leg_lengths(
        waypoints[:-1], waypoints[1:], **pb.leg_kwargs(pb.avoid and bool(len(radii)))
    )
    if np.any(words < 0):
        raise PlanningError(
            "no route avoids every circle (a refined leg became infeasible)",
            kind="refined-infeasible",
        )
    legs = tuple(
        dubins.path(
            waypoints[i], waypoints[i + 1], turning_radius=rho, word=dubins.WORDS[int(words[i])]
        )
        for i in range(len(waypoints) - 1)
    )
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
    return Route(
        start=start,
        goal=goal,
        centres=centres,
        radii=radii,
        turning_radius=rho,
        mode="avoid" if pb.avoid else "touch",
        order=tuple(int(k) for k in order),
        contact_angles=np.asarray(angles, dtype=float),
        directions=dirs,
        contacts=contacts,
        legs=legs,
        min_clearance=min_clear,
        info=MappingProxyType(dict(info)),
    )


def verify_route(route: Route, tol: float) -> Route:
    """Check every constraint of ``route``; return it, or raise ``RuntimeError``.

    Every leg ends on its contact pose (1e-6 of the largest radius, 1e-6 rad), every contact
    lies on its circle (1e-6 relative), and in avoid mode the route sampled at min(r_s, r_k)/20
    never enters a circle by more than 10 ``tol``.
    """
    rho, centres, radii = route.turning_radius, route.centres, route.radii
    waypoints = np.vstack([route.start[None, :], route.contacts, route.goal[None, :]])
    pos_tol = 1e-6 * max(rho, float(np.max(radii)) if len(radii) else rho)
    for i, leg in enumerate(route.legs):
        end = np.asarray(leg.endpoint(), dtype=float)
        target = waypoints[i + 1]
        dpos = math.hypot(end[0] - target[0], end[1] - target[1])
        dhead = abs(float(wrap_angle(end[2] - target[2])))
        if dpos > pos_tol or dhead > 1e-6:
            raise RuntimeError(f"internal error: leg {i} misses its end pose by {dpos:g} m")
    if route.order:
        idx = list(route.order)
        c = route.contacts
        on = np.hypot(c[:, 0] - centres[idx, 0], c[:, 1] - centres[idx, 1])
        if np.any(np.abs(on - radii[idx]) > 1e-6 * radii[idx]):
            raise RuntimeError("internal error: a contact point is off its circle")
    if route.mode == "avoid" and len(radii):
        _check_sampled_clearance(route, min(rho, float(np.min(radii))) / 20.0, tol)
    return route


#: Poses per block of the sampled clearance check (bounded memory on routes of any length).
_CLEARANCE_BLOCK = 1 << 18


def _check_sampled_clearance(route: Route, step: float, tol: float) -> None:
    """Sample each leg every ``step`` metres, block by block, and check no circle is entered."""
    centres, radii = route.centres, route.radii
    worst, worst_k = math.inf, -1
    for leg in route.legs:
        n = int(math.ceil(leg.length / step)) + 1
        for first in range(0, n, _CLEARANCE_BLOCK):
            s = np.minimum(np.arange(first, min(n, first + _CLEARANCE_BLOCK)) * step, leg.length)
            pts = np.asarray(leg.pose_at(s), dtype=float).reshape(-1, 3)
            gap = (
                np.hypot(
                    pts[:, None, 0] - centres[None, :, 0], pts[:, None, 1] - centres[None, :, 1]
                )
                - radii[None, :]
            )
            g = gap.min(axis=0)
            if float(g.min()) < worst:
                worst, worst_k = float(g.min()), int(np.argmin(g))
    if worst < -10 * tol:
        raise RuntimeError(f"internal error: sampled route enters circle {worst_k} by {-worst:g} m")
