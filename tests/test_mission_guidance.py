"""Tests of usblkit.mission.guidance, each stage driven alone with injected components.

- Track: linear interpolation by arclength, clipping, heading wrap;
- TourPlanner.loiter: a half turn of length πρ to the pose (x - 2ρ sin h, y + 2ρ cos h, h + π);
- connect: a Dubins connector from the pose into the given path;
- plan: fall-backs (requested mode -> touch -> loiter) with an injected route planner;
- decide: keep flying / repeat translated / re-plan, on a hand-made formation plan;
- fly: the Guidance protocol with a policy written here; the overshoot carries over.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from usblkit import dubins
from usblkit.mission.guidance import Epoch, FormationPlan, Leg, TourPlanner, Track, fly

RHO = 3.0
PLANNER = TourPlanner(turning_radius=RHO, usv_speed=2.0, time_step=1.0, replan_distance=10.0)


def _straight_planner(calls):
    """A route planner that records its modes and returns a 40 m straight line ahead."""

    def plan_route(start, goal, circles, *, mode, **kwargs):
        calls.append(mode)
        x, y, h = start
        return dubins.shortest_path(
            start, (x + 40 * math.cos(h), y + 40 * math.sin(h), h), turning_radius=RHO
        )

    return plan_route


def _failing(modes_that_fail, calls):
    inner = _straight_planner(calls)

    def plan_route(*args, mode, **kwargs):
        if mode in modes_that_fail:
            calls.append(mode)
            raise ValueError("no route")
        return inner(*args, mode=mode, **kwargs)

    return plan_route


def _formation(T=200, speed=0.0):
    task = np.zeros((T, 2, 2))
    task[:, 1, 0] = 20.0
    task[..., 0] += speed * np.arange(T)[:, None]
    return FormationPlan(task, np.array([3.0, 3.0]), np.array([10.0, -30.0, 0.0]))


def test_track_interpolates_by_arclength():
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 10.0, math.pi / 2]])
    tr = Track.from_poses(poses, "tour")
    assert tr.length == 11.0
    assert_allclose(tr.pose(2.5), [1.5, 2.0, 0.0])
    assert_allclose(tr.pose(8.0), [3.0, 7.0, math.pi / 4])
    assert_allclose(tr.pose(-1.0), [0.0, 0.0, 0.0])
    assert_allclose(tr.pose(99.0), [3.0, 10.0, math.pi / 2])
    # headings are unwrapped (3 -> -3 rad is a 0.28 rad left turn through pi), then wrapped
    across = Track.from_poses(np.array([[0.0, 0.0, 3.0], [1.0, 0.0, -3.0]]), "tour")
    assert_allclose(across.pose(0.5)[2], -math.pi, atol=1e-12)


def test_loiter_is_a_half_turn():
    x, y, h = 5.0, -2.0, 0.4
    tr = PLANNER.loiter(np.array([x, y, h]))
    assert tr.kind == "loiter"
    assert_allclose(tr.length, math.pi * RHO, rtol=2e-3)  # chords of an arc: slightly shorter
    end = tr.pose(tr.length)
    assert_allclose(end[:2], [x - 2 * RHO * math.sin(h), y + 2 * RHO * math.cos(h)], atol=1e-9)
    assert_allclose(np.cos(end[2] - (h + math.pi)), 1.0, atol=1e-12)
    # every point on the start turning circle (centre to the left)
    centre = np.array([x - RHO * math.sin(h), y + RHO * math.cos(h)])
    assert_allclose(np.hypot(*(tr.poses[:, :2] - centre).T), RHO, atol=1e-9)


def test_connect_starts_at_the_pose_and_ends_with_the_path():
    path = Track.from_poses(np.array([[50.0, 0.0, 0.0], [60.0, 0.0, 0.0]]), "tour")
    tr = PLANNER.connect(np.array([0.0, 0.0, math.pi / 2]), path.poses, "tour")
    assert_allclose(tr.poses[0, :2], [0.0, 0.0], atol=1e-12)
    assert_allclose(tr.poses[-2:], path.poses)
    assert tr.length > 60.0  # a detour: it starts heading north
    # no connector when already there
    same = PLANNER.connect(path.poses[0], path.poses, "tour")
    assert_allclose(same.poses, path.poses)


def test_plan_falls_back_to_touch_then_loiter():
    pose = np.array([0.0, 0.0, 0.0])
    task, r = np.array([[10.0, 5.0]]), np.array([3.0])
    calls: list[str] = []
    ok = TourPlanner(RHO, 2.0, 1.0, route_planner=_straight_planner(calls)).plan(pose, task, r)
    assert (ok.kind, calls) == ("tour", ["avoid"])
    calls = []
    touch = TourPlanner(RHO, 2.0, 1.0, route_planner=_failing({"avoid"}, calls)).plan(pose, task, r)
    assert (touch.kind, calls) == ("tour-touch", ["avoid", "touch"])
    calls = []
    none = TourPlanner(RHO, 2.0, 1.0, route_planner=_failing({"avoid", "touch"}, calls))
    assert none.plan(pose, task, r).kind == "loiter"
    assert calls == ["avoid", "touch"]
    calls = []
    touch_only = TourPlanner(RHO, 2.0, 1.0, mode="touch", route_planner=_failing({"touch"}, calls))
    assert touch_only.plan(pose, task, r).kind == "loiter"
    assert calls == ["touch"]


def test_decide_keeps_repeats_and_replans():
    calls: list[str] = []
    planner = TourPlanner(
        RHO, 2.0, 1.0, replan_distance=10.0, route_planner=_straight_planner(calls)
    )
    still = _formation()
    leg = planner.start(still)
    assert leg.replanned
    assert leg.lead == round(0.5 * leg.tour.length / 2.0)  # half a tour in steps
    assert planner.decide(Epoch(5, 3.0, leg, still)) is None
    rep = planner.decide(Epoch(30, leg.track.length + 0.5, leg, still))
    assert rep is not None
    assert not rep.replanned
    assert rep.tour is leg.tour
    tail = rep.track.poses[-len(leg.tour.poses) :]
    assert_allclose(tail[:, :2], leg.tour.poses[:, :2])  # not translated
    assert_allclose(np.cos(tail[:, 2] - leg.tour.poses[:, 2]), 1.0)  # headings up to 2 pi
    assert_allclose(rep.track.poses[0], leg.track.pose(leg.track.length))
    # a formation moving at 0.5 m/s: at step 10 it is 10 m + lead ahead -> re-plan
    moving = _formation(speed=0.5)
    leg = planner.start(moving)
    n = max(0, math.ceil(10.0 / 0.5) - leg.lead) + 1
    new = planner.decide(Epoch(n, 1.0, leg, moving))
    assert new is not None
    assert new.replanned
    assert_allclose(new.plan_offset, moving.task_point[min(n + leg.lead, 199), 0])
    assert len(calls) == 3


def test_decide_repeat_translates_with_the_formation():
    calls: list[str] = []
    planner = TourPlanner(
        RHO, 2.0, 1.0, replan_distance=1e9, route_planner=_straight_planner(calls)
    )
    moving = _formation(speed=0.1)
    leg = planner.start(moving)
    n = 25
    rep = planner.decide(Epoch(n, leg.track.length, leg, moving))
    shift = moving.task_point[n + leg.lead, 0] - leg.plan_offset
    assert_allclose(rep.track.poses[-len(leg.tour.poses) :, :2], leg.tour.poses[:, :2] + shift)


class _BackAndForth:
    """A policy written against the Guidance protocol: a 10 m line, then back, forever."""

    def start(self, formation):
        return self._leg(formation.usv_start, True)

    def decide(self, epoch):
        if epoch.arclength < epoch.leg.track.length:
            return None
        end = epoch.leg.track.pose(epoch.leg.track.length)
        return self._leg(np.array([end[0], end[1], end[2] + math.pi]), False)

    @staticmethod
    def _leg(pose, replanned):
        x, y, h = pose
        poses = np.array([[x, y, h], [x + 10 * math.cos(h), y + 10 * math.sin(h), h]])
        tr = Track.from_poses(poses, "tour")
        return Leg(tr, tr, np.zeros(2), 0, replanned)


def test_fly_any_policy_and_carry_the_overshoot():
    f = _formation()
    usv = fly(_BackAndForth(), f, n_steps=12, step_length=3.0)
    x = usv.poses[:, 0] - f.usv_start[0]
    # 0, 3, 6, 9, then 12 -> 2 m back from the end: 8, 5, 2, then -1 -> 1, 4, ...
    assert_allclose(x[:9], [0, 3, 6, 9, 8, 5, 2, 1, 4], atol=1e-12)
    assert usv.replan_steps == (0,)
    assert usv.replan_kinds == ("tour",)
