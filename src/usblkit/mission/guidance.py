"""USV guidance: which track the USV flies, decided at every step (a Dubins car at speed v).

A guidance policy implements :class:`Guidance`: :meth:`~Guidance.start` gives the first
:class:`Leg`, and :meth:`~Guidance.decide` looks at the :class:`Epoch` of a step (the leg being
flown, how far along it the USV is, the formation's known plan) and returns a new leg or None
(keep flying). :func:`fly` runs a policy over the mission and is all the simulation knows about
guidance, so a policy (a station-keeping or an information-seeking one) is one new class.

:class:`TourPlanner`, the default policy: the USV follows a closed tour from
:func:`usblkit.planning.plan_route` through every AUV circle, from and back to its start pose
relative to the formation (:meth:`~TourPlanner.plan`); at the end of a tour it repeats the tour
translated with the formation (:meth:`~TourPlanner.repeat`), joined by a connector from
:func:`usblkit.dubins.shortest_path` (:meth:`~TourPlanner.connect`), and it re-plans when the
formation has moved more than ``replan_distance`` since the last plan (fall-backs: ``touch``
mode, then a half-turn :meth:`~TourPlanner.loiter`). Tours are planned and translated for the
formation half a tour ahead (its motion is the known mission plan).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from usblkit import dubins, planning
from usblkit._types import FloatArray
from usblkit.vocab import PlannerMode

__all__ = [
    "Belief",
    "Epoch",
    "FormationPlan",
    "Guidance",
    "Leg",
    "Pilot",
    "TourPlanner",
    "Track",
    "UsvTrack",
    "fly",
]


@dataclass(frozen=True)
class Track:
    """A sampled route the USV follows by arclength.

    Attributes
    ----------
    poses : ndarray, shape (N, 3)
        Samples (x [m], y [m], heading [rad], headings unwrapped).
    cum : ndarray, shape (N,)
        Cumulative chord length [m].
    kind : str
        "tour", "tour-touch" (planned in touch mode) or "loiter".
    """

    poses: FloatArray
    cum: FloatArray
    kind: str

    @classmethod
    def from_poses(cls, poses: FloatArray, kind: str) -> Track:
        """The track through ``poses`` (N, 3), headings unwrapped."""
        poses = np.asarray(poses, dtype=float).copy()
        poses[:, 2] = np.unwrap(poses[:, 2])
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
        return cls(poses, cum, kind)

    @property
    def length(self) -> float:
        """Length [m]."""
        return float(self.cum[-1])

    def pose(self, s: float) -> FloatArray:
        """Pose at arclength s [m] (clipped to the track), heading wrapped to [-π, π)."""
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self.cum, s, side="right")) - 1
        i = min(max(i, 0), len(self.cum) - 2)
        seg = self.cum[i + 1] - self.cum[i]
        w = (s - self.cum[i]) / seg if seg > 0.0 else 0.0
        out = self.poses[i] + w * (self.poses[i + 1] - self.poses[i])
        out[2] = (out[2] + math.pi) % (2.0 * math.pi) - math.pi
        return out


@dataclass(frozen=True)
class FormationPlan:
    """What the USV knows of the formation: its planned task points and its own start pose.

    Attributes
    ----------
    task_point : ndarray, shape (T, m, 2)
        Task-point centres at every step [m] (the mission plan).
    min_spacing : ndarray, shape (m,)
        Planner circle radii r̂_k [m].
    usv_start : ndarray, shape (3,)
        USV start pose (x [m], y [m], heading [rad]).
    depth : ndarray, shape (m,), optional
        AUV depths [m] (the AUVs report them; the information-based policies need them).
    """

    task_point: FloatArray
    min_spacing: FloatArray
    usv_start: FloatArray
    depth: FloatArray | None = None

    def ahead(self, n: int, lead: int) -> int:
        """The step ``lead`` steps after n (held at the last step)."""
        return min(n + lead, self.task_point.shape[0] - 1)

    def anchor(self, n: int, lead: int) -> FloatArray:
        """The start pose relative to the formation's centroid, carried to step n + lead."""
        rel = self.usv_start[:2] - self.task_point[0].mean(axis=0)
        return np.append(self.task_point[self.ahead(n, lead)].mean(axis=0) + rel, self.usv_start[2])


@dataclass(frozen=True)
class Leg:
    """What the USV flies until the next decision.

    Attributes
    ----------
    track : Track
        The route being flown (a connector followed by a tour).
    tour : Track
        The closed tour as planned (what a repeat translates).
    plan_offset : ndarray, shape (2,)
        Task point of the first AUV at the plan's anticipated step [m].
    lead : int
        Steps ahead at which the formation is anticipated (half a tour).
    replanned : bool
        True when this leg comes from a new plan (logged as a re-plan).
    """

    track: Track
    tour: Track
    plan_offset: FloatArray
    lead: int
    replanned: bool


@dataclass(frozen=True)
class Belief:
    """The filter bank's current estimate, as a closed-loop policy sees it (copies).

    Attributes
    ----------
    x : ndarray, shape (m, 4)
        EKF states [x, y, b_x, b_y] after the previous step's fixes [m, m/s].
    P : ndarray, shape (m, 4, 4)
        Their covariances.
    """

    x: FloatArray
    P: FloatArray


@dataclass(frozen=True)
class Epoch:
    """The state at a decision epoch: step n, the leg being flown and the arclength along it.

    ``belief`` is the filter bank's estimate (None for policies that do not read it: their
    track is flown before the filter pass, see :func:`usblkit.mission.run_mission`).
    """

    step: int
    arclength: float
    leg: Leg
    formation: FormationPlan
    belief: Belief | None = None


class Guidance(Protocol):
    """A guidance policy: the first leg, then at each step a new leg or None (keep flying).

    A policy whose ``reads_estimate`` attribute is True is run in closed loop: its epochs carry
    the filter bank's :class:`Belief` (the step-wise path of :func:`usblkit.mission.run_mission`).
    """

    def start(self, formation: FormationPlan) -> Leg:
        """The leg flown from the start pose at step 0."""
        ...

    def decide(self, epoch: Epoch) -> Leg | None:
        """A new leg at ``epoch`` (flown from its start), or None to keep the current one."""
        ...


@dataclass(frozen=True)
class UsvTrack:
    """The USV over a mission, from :func:`fly`.

    Attributes
    ----------
    poses : ndarray, shape (T, 3)
        True USV pose (x [m], y [m], heading [rad]) at every step.
    replan_steps : tuple of int
        Steps at which a new plan was made.
    replan_kinds : tuple of str
        Kind of each plan's tour.
    """

    poses: FloatArray
    replan_steps: tuple[int, ...]
    replan_kinds: tuple[str, ...]


class Pilot:
    """Flies a policy one step at a time (what :func:`fly` loops over; the closed loop too).

    At every step the USV advances v Δt along its leg; when the policy returns a new leg, the
    USV continues on it by the distance it overshot the old leg's end (0 if it left early).
    """

    def __init__(self, guidance: Guidance, formation: FormationPlan, step_length: float) -> None:
        self.guidance, self.formation, self.step_length = guidance, formation, step_length
        self.leg = guidance.start(formation)
        self.steps, self.kinds = [0], [self.leg.tour.kind]
        self.s = 0.0

    def pose(self) -> FloatArray:
        """The USV pose now (x [m], y [m], heading [rad])."""
        return self.leg.track.pose(self.s)

    def advance(self, n: int, belief: Belief | None = None) -> FloatArray:
        """Move to step n (one step of v Δt, the policy deciding at the epoch); the new pose."""
        self.s += self.step_length
        epoch = Epoch(step=n, arclength=self.s, leg=self.leg, formation=self.formation)
        if belief is not None:
            epoch = Epoch(n, self.s, self.leg, self.formation, belief)
        new = self.guidance.decide(epoch)
        if new is not None:
            self.s = min(max(self.s - self.leg.track.length, 0.0), new.track.length)
            self.leg = new
            if new.replanned:
                self.steps.append(n)
                self.kinds.append(new.tour.kind)
        return self.leg.track.pose(self.s)


def fly(
    guidance: Guidance, formation: FormationPlan, *, n_steps: int, step_length: float
) -> UsvTrack:
    """Fly the USV at constant speed for ``n_steps`` steps of ``step_length`` = v Δt [m].

    At every step the USV advances v Δt along its leg (:class:`Pilot`); when the policy returns
    a new leg, the USV continues on it by the distance it overshot the old leg's end.
    """
    poses = np.empty((n_steps + 1, 3))
    pilot = Pilot(guidance, formation, step_length)
    poses[0] = pilot.pose()
    for n in range(1, n_steps + 1):
        poses[n] = pilot.advance(n)
    return UsvTrack(poses=poses, replan_steps=tuple(pilot.steps), replan_kinds=tuple(pilot.kinds))


@dataclass(frozen=True)
class TourPlanner:
    """Closed tours through the AUV circles, repeated with the formation and re-planned.

    Attributes
    ----------
    turning_radius : float
        USV Dubins radius r_s [m].
    usv_speed : float
        USV speed v [m/s].
    time_step : float
        Δt [s] (a tour's half length in steps is the anticipation lead).
    mode : {"avoid", "touch"}
        Mode of :func:`usblkit.planning.plan_route`.
    standoff : float
        r_m of :func:`usblkit.planning.plan_route` [m].
    angle_samples : int
        Contact angles of :func:`usblkit.planning.plan_route`.
    replan_distance : float
        Re-plan when the formation moved this far since the last plan [m].
    route_planner : callable, optional
        Replaces :func:`usblkit.planning.plan_route` (same signature; a test injects a failing
        one). None: ``planning.plan_route``, looked up at call time.
    """

    turning_radius: float
    usv_speed: float
    time_step: float
    mode: PlannerMode = "avoid"
    standoff: float = 0.0
    angle_samples: int = 12
    replan_distance: float = 100.0
    route_planner: Callable[..., Any] | None = None

    @property
    def sample_step(self) -> float:
        """Spacing of the track samples [m]: min(0.5, r_s / 8, v Δt / 2)."""
        return min(0.5, self.turning_radius / 8.0, 0.5 * self.usv_speed * self.time_step)

    def plan(self, pose: FloatArray, task_xy: FloatArray, min_spacing: FloatArray) -> Track:
        """A closed tour from ``pose`` through every AUV circle and back (fall-backs on failure)."""
        circles = np.column_stack([task_xy, min_spacing])
        route_planner = self.route_planner or planning.plan_route
        modes: list[PlannerMode] = [self.mode] + (["touch"] if self.mode != "touch" else [])
        for md in modes:
            try:
                route = route_planner(
                    pose,
                    pose,
                    circles,
                    turning_radius=self.turning_radius,
                    mode=md,
                    r_m=self.standoff,
                    options=planning.PlannerOptions(angle_samples=self.angle_samples, refine=False),
                )
            except ValueError:
                continue
            kind = "tour" if md == self.mode else "tour-touch"
            return Track.from_poses(route.sample(self.sample_step), kind)
        return self.loiter(pose)

    def loiter(self, pose: FloatArray) -> Track:
        """A half turn to the left (a pure arc: the goal lies on the start turning circle)."""
        x, y, h = (float(v) for v in pose)
        rho = self.turning_radius
        goal = (x - 2.0 * rho * math.sin(h), y + 2.0 * rho * math.cos(h), h + math.pi)
        half = dubins.shortest_path((x, y, h), goal, turning_radius=rho)
        return Track.from_poses(np.asarray(half.sample(self.sample_step)), "loiter")

    def connect(self, pose: FloatArray, path_poses: FloatArray, kind: str) -> Track:
        """``path_poses`` preceded by the shortest Dubins connector from ``pose``."""
        link = dubins.shortest_path(pose, path_poses[0], turning_radius=self.turning_radius)
        parts = [path_poses]
        if link.length > 1e-9:
            parts.insert(0, np.asarray(link.sample(self.sample_step))[:-1])
        return Track.from_poses(np.concatenate(parts, axis=0), kind)

    def lead(self, tour: Track) -> int:
        """Half a tour in steps (0 for a loiter): how far ahead the formation is anticipated."""
        if tour.kind == "loiter":
            return 0
        return int(round(0.5 * tour.length / self.usv_speed / self.time_step))

    def start(self, formation: FormationPlan) -> Leg:
        """The first tour, planned from the start pose for the formation at step 0."""
        tour = self.plan(formation.usv_start, formation.task_point[0], formation.min_spacing)
        return Leg(tour, tour, formation.task_point[0, 0].copy(), self.lead(tour), True)

    def repeat(self, leg: Leg, n: int, formation: FormationPlan) -> Leg:
        """The tour again, translated with the formation (the circles move rigidly)."""
        shift = np.append(
            formation.task_point[formation.ahead(n, leg.lead), 0] - leg.plan_offset, 0.0
        )
        end = leg.track.pose(leg.track.length)
        track = self.connect(end, leg.tour.poses + shift, leg.tour.kind)
        return Leg(track, leg.tour, leg.plan_offset, leg.lead, False)

    def replan(self, leg: Leg, n: int, pose: FloatArray, formation: FormationPlan) -> Leg:
        """A new tour from the start anchor for the formation ahead, reached by a connector."""
        ahead = formation.ahead(n, leg.lead)
        tour = self.plan(
            formation.anchor(n, leg.lead), formation.task_point[ahead], formation.min_spacing
        )
        track = self.connect(pose, tour.poses, tour.kind)
        return Leg(track, tour, formation.task_point[ahead, 0].copy(), self.lead(tour), True)

    def decide(self, epoch: Epoch) -> Leg | None:
        """Re-plan if the formation moved (or a loiter ended), repeat a finished tour, or None."""
        leg, n, s, f = epoch.leg, epoch.step, epoch.arclength, epoch.formation
        moved = (
            math.dist(f.task_point[f.ahead(n, leg.lead), 0], leg.plan_offset) > self.replan_distance
        )
        done = s >= leg.track.length
        if moved or (done and leg.track.kind == "loiter"):
            return self.replan(leg, n, leg.track.pose(s), f)
        if done:
            return self.repeat(leg, n, f)
        return None
