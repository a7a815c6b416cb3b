r"""Guidance out: the registered policies on the live belief, and their goals to the autopilot.

:class:`LiveGuidance` runs a policy of :data:`usblkit.policy_registry.GUIDANCE_REGISTRY`
(``tour``, ``station``, ``info``, and any registered since; built by its factory from the
scenario's :class:`usblkit.mission.config.MissionSetup`) on what the live filters know, every
``decision_interval`` [s] of stream time:

* the **formation plan** (:class:`usblkit.mission.guidance.FormationPlan`) is the AUVs' filtered
  positions carried ahead at their mean velocity over the last :data:`VELOCITY_WINDOW` seconds
  (the live stand-in for the mission's known plan), on the policy's time step Δt; its row 0
  is the formation when the guidance started and ``usv_start`` the USV's pose then (what a
  tour's anchor is relative to), the decision is asked at step k = decision_interval / Δt;
* the **belief** (:class:`usblkit.mission.guidance.Belief`) is each filter's state in the
  mission's convention :math:`[x, y, b_x, b_y]` with the drift :math:`b = -v` (the mission's
  transition :math:`x_{k+1} = x_k - b\,\Delta t` is the constant-velocity one), its covariance
  :math:`D P D`, :math:`D = \mathrm{diag}(1, 1, -1, -1)`;
* the **USV pose** is the last GNSS position with the true heading (HDT/THS; else the course
  over ground of the last two GNSS fixes) turned into the frame's yaw
  (:math:`\psi = \pi/2 - (H - \gamma)`, γ the convergence); the progress along the leg flown is
  the arclength of the leg's sample nearest to the USV.

The **goal** is the pose on the policy's leg one decision interval of USV travel ahead
(:math:`s + v\,T_d`, clipped to the leg). When the belief is stale (no target has a fix younger
than ``stale`` [s], or no target yet), the goal is the USV's own position: **hold**.

:class:`Autopilot` sends the goals over MAVLink 2 (pymavlink's ``common`` dialect) as a ground
station (system 255, component 190 ``MAV_COMP_ID_MISSIONPLANNER``): a ``HEARTBEAT`` every
second (``MAV_TYPE_GCS``), and per goal either ``SET_POSITION_TARGET_GLOBAL_INT``
(``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``, type mask 0x0DF8: position only; what ArduPilot Rover
and PX4 follow in GUIDED/offboard mode), at most ``rate`` per second and repeated every
``resend`` [s], or (``mission``) an upload of the next leg as a mission (``MISSION_COUNT``, then
one ``MISSION_ITEM_INT`` per ``MISSION_REQUEST_INT``/``MISSION_REQUEST`` until ``MISSION_ACK``;
the items of :func:`usblkit.formats.mavlink.mission_items`). The autopilot's system and
component are taken from its first ``HEARTBEAT`` (1, 1 before). ``dry_run`` opens no
connection and sends nothing: every message is built the same way and only logged.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.live.engine import LiveTracker
from usblkit.mission.guidance import Belief, Epoch, FormationPlan, Guidance, Leg

__all__ = [
    "TYPE_MASK_POSITION",
    "Autopilot",
    "Decision",
    "LiveGuidance",
    "mavlink_address",
]

#: Mean velocity of a target over this window [s] carries the formation ahead.
VELOCITY_WINDOW = 120.0
#: POSITION_TARGET_TYPEMASK: ignore velocity, acceleration, yaw and yaw rate (position only).
TYPE_MASK_POSITION = 8 | 16 | 32 | 64 | 128 | 256 | 1024 | 2048
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
GCS_SYSTEM, GCS_COMPONENT = 255, 190


@dataclass(frozen=True)
class Decision:
    """One guidance decision: where the USV goes and why (JSON-ready by :meth:`record`).

    Attributes
    ----------
    time : float
        Stream time [s since the epoch].
    kind : {"goal", "hold"}
    goal : ndarray, (2,)
        Local (east, north) [m].
    latitude, longitude : float
        The goal [rad].
    policy : str
    reason : str
        Why (``"policy"``, ``"stale belief"``, ``"no target yet"``).
    leg : Leg or None
        The policy's leg (None for a hold).
    inputs : dict
        What the policy saw (plan, belief, pose, step): enough to ask it again.
    """

    time: float
    kind: str
    goal: FloatArray
    latitude: float
    longitude: float
    policy: str
    reason: str
    leg: Leg | None
    inputs: dict[str, Any]

    def record(self) -> dict[str, Any]:
        """The decision as JSON-ready values (degrees at this edge)."""
        return {
            "time_s": self.time,
            "kind": self.kind,
            "policy": self.policy,
            "reason": self.reason,
            "goal_east_m": float(self.goal[0]),
            "goal_north_m": float(self.goal[1]),
            "goal_latitude_deg": math.degrees(self.latitude),
            "goal_longitude_deg": math.degrees(self.longitude),
            "leg_length_m": None if self.leg is None else self.leg.track.length,
            **self.inputs,
        }


class LiveGuidance:
    """A registered policy on the live belief (module docstring).

    Parameters
    ----------
    name : str
        The policy's name in the registry.
    policy : Guidance
        The policy (``GUIDANCE_REGISTRY.get(name)(setup)``).
    setup : MissionSetup
        The scenario's mission setup (Δt, decision interval, USV speed, AUV circles and depths).
    stale : float
        Age of the newest fix [s] beyond which the USV holds its position.
    """

    def __init__(self, name: str, policy: Guidance, setup: Any, *, stale: float = 60.0) -> None:
        self.name, self.policy, self.setup, self.stale = name, policy, setup, stale
        cfg = setup.config
        self.time_step = float(cfg.time_step)
        self.interval = float(cfg.decision_interval)
        self.step = max(1, int(round(self.interval / self.time_step)))
        self.horizon_steps = int(
            round(max(600.0, 2.0 * self.interval, cfg.horizon) / self.time_step)
        )
        self.leg: Leg | None = None
        self.s = 0.0
        self.start_rows: FloatArray | None = None
        self.start_pose: FloatArray | None = None
        self.targets: tuple[str, ...] = ()
        self.last_time = -math.inf

    def due(self, tracker: LiveTracker) -> bool:
        """Whether a decision is due (``decision_interval`` of stream time since the last)."""
        now = tracker.data_time()
        return math.isfinite(now) and now - self.last_time >= self.interval

    def usv_pose(self, tracker: LiveTracker) -> FloatArray | None:
        """(x, y, yaw) of the USV in the frame (module docstring), None before a GNSS fix."""
        en = tracker.usv_east_north()
        if en is None or tracker.usv is None or tracker.origin is None:
            return None
        _, lat, lon = tracker.usv
        gamma = float(geodesy.enu_convergence(lat, lon, origin=tracker.origin))
        heading = tracker.usv_heading
        if not math.isfinite(heading) and tracker.usv_previous is not None:
            _, lat0, lon0 = tracker.usv_previous
            d = geodesy.local_from_geodetic(lat0, lon0, origin=tracker.origin)
            step = en - np.asarray(d, dtype=float).reshape(2)
            if np.hypot(*step) > 0.0:
                return np.array([en[0], en[1], math.atan2(step[1], step[0])])
        if not math.isfinite(heading):
            heading = 0.0
        return np.array([en[0], en[1], float(geodesy.yaw_from_heading(heading - gamma))])

    def _velocity(self, tracker: LiveTracker, target: str) -> FloatArray:
        hist = tracker.history[target]
        t1, e1, n1 = hist[-1]
        t0, e0, n0 = next(h for h in hist if t1 - h[0] <= VELOCITY_WINDOW)
        if t1 - t0 < 10.0:
            return np.zeros(2)
        return np.array([(e1 - e0) / (t1 - t0), (n1 - n0) / (t1 - t0)])

    def _plan(self, tracker: LiveTracker, pose: FloatArray) -> tuple[FormationPlan, Belief]:
        names = self.targets
        fleet = self.setup.fleet
        m = len(names)
        now = np.array([tracker.tracks[n].mean[:2] for n in names])
        vel = np.array([self._velocity(tracker, n) for n in names])
        if self.start_rows is None or self.start_rows.shape[0] != m:
            self.start_rows, self.start_pose = now.copy(), pose.copy()
        k, J = self.step, self.horizon_steps
        rows = np.empty((k + J + 1, m, 2))
        rows[0] = self.start_rows
        rows[1 : k + 1] = now
        rows[k + 1 :] = now + vel * (np.arange(1, J + 1)[:, None, None] * self.time_step)
        depth = np.array([tracker.tracks[n].depth for n in names])
        depth = np.where(np.isfinite(depth) & (depth > 0.0), depth, np.resize(fleet.xyz[:, 2], m))
        assert self.start_pose is not None
        plan = FormationPlan(
            task_point=rows,
            min_spacing=np.resize(np.asarray(fleet.min_spacing, dtype=float), m),
            usv_start=self.start_pose,
            depth=depth,
        )
        D = np.diag([1.0, 1.0, -1.0, -1.0])
        x = np.array([tracker.tracks[n].mean for n in names]) @ D
        P = np.array([D @ tracker.tracks[n].covariance @ D for n in names])
        return plan, Belief(x=x, P=P)

    def _progress(self, pose: FloatArray) -> float:
        assert self.leg is not None
        track = self.leg.track
        reach = self.setup.usv.speed * self.interval * 3.0 + 10.0
        near = np.flatnonzero((track.cum >= self.s - 10.0) & (track.cum <= self.s + reach))
        if near.size == 0:
            near = np.arange(track.cum.size)
        d = np.hypot(*(track.poses[near, :2] - pose[:2]).T)
        return float(track.cum[near[int(np.argmin(d))]])

    def decide(self, tracker: LiveTracker) -> Decision | None:
        """The decision now (module docstring); None before the USV's first GNSS fix."""
        pose = self.usv_pose(tracker)
        now = tracker.data_time()
        if pose is None or tracker.origin is None:
            return None
        self.last_time = now
        fresh = [n for n, tr in sorted(tracker.tracks.items()) if now - tr.time <= self.stale]
        if not fresh:
            reason = "no target yet" if not tracker.tracks else "stale belief"
            return self._decision(tracker, now, "hold", pose[:2], reason, None, {})
        if tuple(sorted(tracker.tracks)) != self.targets:  # a new target: a new plan
            self.targets = tuple(sorted(tracker.tracks))
            self.leg, self.start_rows = None, None
        plan, belief = self._plan(tracker, pose)
        if self.leg is None:
            plan = FormationPlan(plan.task_point[self.step :], plan.min_spacing, pose, plan.depth)
            self.start_rows, self.start_pose = plan.task_point[0].copy(), pose.copy()
            self.leg, self.s = self.policy.start(plan), 0.0
            step = 0
        else:
            self.s = self._progress(pose)
            step = self.step
            epoch = Epoch(step=step, arclength=self.s, leg=self.leg, formation=plan, belief=belief)
            new = self.policy.decide(epoch)
            if new is not None:
                self.s = min(max(self.s - self.leg.track.length, 0.0), new.track.length)
                self.leg = new
        ahead = min(self.s + self.setup.usv.speed * self.interval, self.leg.track.length)
        goal = self.leg.track.pose(ahead)[:2]
        inputs = {
            "step": step,
            "arclength_m": self.s,
            "usv_pose": pose.tolist(),
            "targets": list(self.targets),
            "belief_x": belief.x.tolist(),
            "task_point_now": plan.task_point[step].tolist(),
            "velocity": [self._velocity(tracker, n).tolist() for n in self.targets],
            "depth_m": np.asarray(plan.depth).tolist(),
            "min_spacing_m": plan.min_spacing.tolist(),
        }
        return self._decision(tracker, now, "goal", goal, "policy", self.leg, inputs)

    def _decision(
        self, tracker: LiveTracker, now: float, kind: str, goal: FloatArray, reason: str,
        leg: Leg | None, inputs: dict[str, Any],
    ) -> Decision:  # fmt: skip
        assert tracker.origin is not None
        lat, lon = geodesy.geodetic_from_local(np.asarray(goal)[None, :2], origin=tracker.origin)[
            0, :2
        ]
        return Decision(now, kind, np.asarray(goal, dtype=float), float(lat), float(lon),
                        self.name, reason, leg, inputs)  # fmt: skip


def mavlink_address(url: str) -> tuple[str, str]:
    """pymavlink's connection string of ``udp://HOST:PORT`` (send to), ``tcp://HOST:PORT``
    or ``serial:///dev/X?baud=B``, and the host ("" for serial); one-line ValueError."""
    from urllib.parse import parse_qs, urlsplit

    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme in ("udp", "tcp"):
        try:
            port = parts.port
        except ValueError:
            port = None
        if not parts.hostname or port is None:
            raise ValueError(f"--mavlink {url!r}: give {scheme}://HOST:PORT")
        kind = "udpout" if scheme == "udp" else "tcp"
        return f"{kind}:{parts.hostname}:{port}", parts.hostname
    if scheme == "serial" and (parts.netloc + parts.path):
        baud = parse_qs(parts.query).get("baud", ["57600"])[-1]
        if not baud.isdigit():
            raise ValueError(f"--mavlink {url!r}: baud must be an integer; got {baud!r}")
        return f"{parts.netloc + parts.path},{baud}", ""
    raise ValueError(
        f"--mavlink {url!r}: give udp://HOST:PORT, tcp://HOST:PORT or serial:///dev/X?baud=B"
    )


class Autopilot:
    """MAVLink to the autopilot: heartbeats, goals, rate limits (module docstring).

    Parameters
    ----------
    address : str or None
        pymavlink connection string (:func:`mavlink_address`); None with ``dry_run``.
    log : callable
        ``log(record)``: every message built (sent or, in a dry run, not), as a dict.
    dry_run : bool
        Build and log the messages; open nothing, send nothing.
    mode : {"position", "mission"}
        SET_POSITION_TARGET_GLOBAL_INT per goal, or the next leg as a mission upload.
    rate : float
        Most goal messages per second.
    resend : float
        Repeat the last position target after this long [s].
    speed : float
        USV speed of the mission upload [m/s].
    """

    def __init__(
        self, address: str | None, *, log: Callable[[dict[str, Any]], None], dry_run: bool = False,
        mode: str = "position", rate: float = 1.0, resend: float = 5.0, speed: float = 2.0,
    ) -> None:  # fmt: skip
        from pymavlink.dialects.v20 import common

        self.common = common
        self.mav = common.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.log, self.dry_run, self.mode = log, dry_run, mode
        self.rate, self.resend, self.speed = rate, resend, speed
        self.conn: Any = None
        if not dry_run:
            if address is None:
                raise ValueError("--mavlink is needed to send the guidance (or give --dry-run)")
            from pymavlink import mavutil

            self.conn = mavutil.mavlink_connection(
                address, source_system=GCS_SYSTEM, source_component=GCS_COMPONENT,
                dialect="common", autoreconnect=True,
            )  # fmt: skip
        self.target = (1, 1)
        self.autopilot_seen = False
        self.autopilot_mode: int | None = None
        self.started = time.monotonic()
        self.last_heartbeat = -math.inf
        self.last_sent = -math.inf
        self.last_goal: Decision | None = None
        self.pending: Decision | None = None
        self.sent = 0
        self.upload: dict[str, Any] | None = None

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self.started) * 1000) & 0xFFFFFFFF

    def _send(self, msg: Any, wall: float) -> None:
        record = {"wall_time_s": wall, "dry_run": self.dry_run, **msg.to_dict()}
        self.log(record)
        if self.conn is not None:
            self.conn.mav.send(msg)
        self.sent += 1

    def position_target(self, decision: Decision) -> Any:
        """The SET_POSITION_TARGET_GLOBAL_INT of a decision."""
        return self.common.MAVLink_set_position_target_global_int_message(
            self._boot_ms(), self.target[0], self.target[1], MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            TYPE_MASK_POSITION, int(round(math.degrees(decision.latitude) * 1e7)),
            int(round(math.degrees(decision.longitude) * 1e7)), 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        )  # fmt: skip

    def leg_waypoints(self, decision: Decision, tracker: LiveTracker) -> FloatArray:
        """(N, 2) latitude, longitude [rad] of the next leg: the USV, then points along the leg
        every max(5 m, length / 20) from the progress on, and the leg's end (a hold: the USV)."""
        assert tracker.origin is not None
        usv = tracker.usv_east_north()
        start = decision.goal if usv is None else usv
        pts = [np.asarray(start, dtype=float)]
        if decision.leg is None:
            pts.append(np.asarray(decision.goal, dtype=float))
        else:
            track = decision.leg.track
            s0 = float(decision.inputs.get("arclength_m", 0.0))
            step = max(5.0, track.length / 20.0)
            for s in np.append(np.arange(s0 + step, track.length, step), track.length):
                pts.append(track.pose(float(s))[:2])
        en = np.array(pts)
        return np.asarray(geodesy.geodetic_from_local(en, origin=tracker.origin)[:, :2])

    def goal(self, decision: Decision, tracker: LiveTracker, wall: float) -> None:
        """Send a new decision (now, or when the rate allows)."""
        self.pending = decision
        if self.mode == "mission":
            from usblkit.formats import mavlink

            items = mavlink.mission_items(self.leg_waypoints(decision, tracker), speed=self.speed)
            self.upload = {
                "items": items,
                "sent_count": -math.inf,
                "tries": 0,
                "decision": decision,
            }
        self.tick(wall)

    def tick(self, wall: float) -> None:
        """Heartbeat, incoming messages, a due goal or repeat (call often)."""
        if wall - self.last_heartbeat >= 1.0:
            self.last_heartbeat = wall
            hb = self.common.MAVLink_heartbeat_message(
                MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE, 3
            )
            if self.conn is not None:
                self.conn.mav.send(hb)
        self._receive(wall)
        if self.mode == "mission":
            self._mission(wall)
            return
        due = wall - self.last_sent >= 1.0 / self.rate
        if self.pending is not None and due:
            self._send(self.position_target(self.pending), wall)
            self.last_goal, self.pending, self.last_sent = self.pending, None, wall
        elif self.last_goal is not None and wall - self.last_sent >= self.resend:
            self._send(self.position_target(self.last_goal), wall)
            self.last_sent = wall

    def _receive(self, wall: float) -> None:
        if self.conn is None:
            return
        for _ in range(50):
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcSystem() != GCS_SYSTEM:
                if msg.type != MAV_TYPE_GCS:
                    self.target = (msg.get_srcSystem(), msg.get_srcComponent())
                    self.autopilot_seen = True
                    self.autopilot_mode = int(msg.custom_mode)
            elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and self.upload is not None:
                seq = int(msg.seq)
                items = self.upload["items"]
                self.upload["sent_count"] = wall  # the vehicle is answering: no re-send yet
                if 0 <= seq < len(items):
                    cmd, frame, p = items[seq]
                    item = self.common.MAVLink_mission_item_int_message(
                        self.target[0], self.target[1], seq, frame, cmd, int(seq == 1), 1,
                        p[0], p[1], p[2], p[3], int(round(p[4] * 1e7)), int(round(p[5] * 1e7)),
                        p[6], 0,
                    )  # fmt: skip
                    self._send(item, wall)
            elif kind == "MISSION_ACK" and self.upload is not None:
                self.log({"wall_time_s": wall, "mission_ack": int(msg.type)})
                self.last_goal, self.upload = self.upload["decision"], None

    def _mission(self, wall: float) -> None:
        up = self.upload
        if up is None or wall - up["sent_count"] < 2.0:
            return
        if up["tries"] >= 3:
            self.log({"wall_time_s": wall, "mission_upload": "no answer after 3 tries"})
            self.upload = None
            return
        up["tries"] += 1
        up["sent_count"] = wall
        count = self.common.MAVLink_mission_count_message(
            self.target[0], self.target[1], len(up["items"]), 0
        )
        self._send(count, wall)
        if self.dry_run:  # nobody asks for the items: log them as they would go
            for seq, (cmd, frame, p) in enumerate(up["items"]):
                self._send(
                    self.common.MAVLink_mission_item_int_message(
                        self.target[0],
                        self.target[1],
                        seq,
                        frame,
                        cmd,
                        int(seq == 1),
                        1,
                        p[0],
                        p[1],
                        p[2],
                        p[3],
                        int(round(p[4] * 1e7)),
                        int(round(p[5] * 1e7)),
                        p[6],
                        0,
                    ),  # fmt: skip
                    wall,
                )
            self.last_goal, self.upload = up["decision"], None

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
