r"""The step-wise mission path: guidance that reads the filter, a formation that reacts to the USV.

The default path of :func:`usblkit.mission.run_mission` flies the USV over the whole mission
before the filter pass (the link budget is then one vectorized call, and ``tour`` results stay
bit-identical). A policy that reads the filter's estimate (``reads_estimate``, e.g.
:class:`~usblkit.mission.policies.InfoSeeker`) or an ``adaptive`` formation needs the loop
closed: :class:`ClosedLoop` fills the USV pose, the formation's rotation and the link budget
of step n just before the TDMA pass serves step n (:meth:`ClosedLoop.before_step`, the hook of
:meth:`usblkit.mission.simulate.InterrogationCycle.run`), so a decision at step n sees the
filter bank after the fixes of step n - 1. Both paths draw the same random numbers in the same
order (the truth is drawn before, the fading and fix noises in the TDMA pass).

:class:`AdaptiveFormation` (``formation_policy = "adaptive"``, §2 of [1]: "the AUV formation
should adopt the optimal formation according to its position relative to the USV"): every
decision interval the formation computes the rotation φ* of its task points about their centre
that maximises log det Σ_k J̄_k at the USV's position (the expected summed FIM of
:class:`~usblkit.mission.policies.FixPredictor`, on a grid of rotations), and turns toward it
at most ``rate`` [rad/s]. A rigid rotation keeps every pairwise distance of the formation
(its survey spacing) exactly. The AUVs report the new arrangement: the formation plan ahead
holds the current rotation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from usblkit._types import FloatArray
from usblkit.mission.config import MissionSetup
from usblkit.mission.estimation import FilterBank
from usblkit.mission.guidance import Belief, FormationPlan, Guidance, Pilot, UsvTrack
from usblkit.mission.measurement import LinkGeometry
from usblkit.mission.policies import CachedLink, FixPredictor
from usblkit.mission.sea import SeaFixSensor, mission_link_geometry
from usblkit.mission.truth import Truth

__all__ = ["AdaptiveFormation", "ClosedLoop", "FormationResponse", "needs_closed_loop"]


class FormationResponse(Protocol):
    """What the closed loop needs of a formation policy that reacts to the USV.

    A formation-policy factory (:data:`usblkit.policy_registry.FORMATION_POLICY_REGISTRY`)
    returns one of these, or None for fixed bearings.
    """

    def best_rotation(
        self, usv_xy: FloatArray, centre: FloatArray, shape: FloatArray, depth: FloatArray
    ) -> float:
        """φ* [rad] of the shape (m, 2) about ``centre`` for the USV at ``usv_xy`` (NaN: keep)."""
        ...

    def turn(self, phi: float, target: float) -> float:
        """φ moved toward ``target`` [rad] by one step of the policy's rate."""
        ...


def needs_closed_loop(guidance: Guidance, formation: FormationResponse | None) -> bool:
    """Whether the mission must run step-wise (the policy reads the filter, or the formation
    responds to the USV)."""
    return bool(getattr(guidance, "reads_estimate", False)) or formation is not None


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class AdaptiveFormation:
    """Rotate the formation toward the best arrangement for the USV's position.

    Attributes
    ----------
    predictor : FixPredictor
        Expected information of a fix.
    rate : float
        Maximum rotation rate of the task points about the centre [rad/s].
    time_step : float
        Δt [s].
    n_angles : int
        Rotations tried in [-π, π) by :meth:`best_rotation`.
    """

    predictor: FixPredictor
    rate: float
    time_step: float
    n_angles: int = 72

    def best_rotation(
        self, usv_xy: FloatArray, centre: FloatArray, shape: FloatArray, depth: FloatArray
    ) -> float:
        """φ* [rad] maximising log det Σ_k J̄_k(usv) of the shape (m, 2) rotated about centre."""
        phi = np.linspace(-math.pi, math.pi, self.n_angles, endpoint=False)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        rot = np.stack([c * shape[:, 0] - s * shape[:, 1], s * shape[:, 0] + c * shape[:, 1]], -1)
        J = self.predictor.information(usv_xy, np.zeros(rot.shape[:-1]), centre + rot, depth).sum(
            axis=-3
        )
        sign, logdet = np.linalg.slogdet(J)
        score = np.where(sign > 0.0, logdet, -np.inf)
        # no information anywhere: keep the current arrangement (phi = 0 relative)
        return float(phi[int(np.argmax(score))]) if np.isfinite(score.max()) else math.nan

    def turn(self, phi: float, target: float) -> float:
        """φ moved toward ``target`` by at most rate·Δt [rad] (NaN target: unchanged)."""
        if math.isnan(target):
            return phi
        limit = self.rate * self.time_step
        return phi + min(max(_wrap(target - phi), -limit), limit)


class ClosedLoop:
    """Fills step n of the USV pose, the formation and the link budget just before it is served.

    Parameters
    ----------
    setup : MissionSetup
    truth : Truth
        The truth drawn for the fixed formation; copied (rows change when the formation adapts).
    guidance : Guidance
    formation : FormationPlan
        The plan the USV knows (its task points are updated when the formation adapts).
    adaptive : FormationResponse or None
        The formation's policy (e.g. :class:`AdaptiveFormation`; None: fixed bearings).
    decision_interval : float
        How often the formation recomputes its target rotation [s].
    sea : SeaFixSensor or None
        At sea: the true-state Jacobian and nuisance noise of each step's link are the at-sea
        model's (:func:`usblkit.mission.sea.sea_link_information`), as on the default path.
    """

    def __init__(
        self,
        setup: MissionSetup,
        truth: Truth,
        guidance: Guidance,
        formation: FormationPlan,
        adaptive: FormationResponse | None,
        decision_interval: float,
        sea: SeaFixSensor | None = None,
    ) -> None:
        T, m = truth.position.shape[:2]
        dr = truth.dead_reckoning
        self.base = truth
        self.truth = replace(
            truth,
            position=truth.position.copy(),
            task_point=truth.task_point.copy(),
            dead_reckoning=replace(
                dr, increments=dr.increments.copy(), positions=dr.positions.copy()
            ),
        )
        self.formation = replace(formation, task_point=self.truth.task_point)
        self.setup, self.adaptive, self.sea = setup, adaptive, sea
        self.link_budget = CachedLink.of(setup.link)
        self.every = max(1, int(round(decision_interval / setup.config.time_step)))
        self.pilot = Pilot(guidance, self.formation, setup.usv.speed * setup.config.time_step)
        self.reads = bool(getattr(guidance, "reads_estimate", False))
        self.poses = np.empty((T, 3))
        p = 3 if setup.range_noise is not None else 2
        self.link = LinkGeometry(
            slant_range=np.empty((T, m)),
            echo_margin=np.empty((T, m)),
            sigma=np.empty((T, m)),
            jacobian=np.empty((T, m, p, 2)),
            noise=np.empty((T, m, p, p)),
        )
        self.phi = np.zeros(T)
        self.target = 0.0

    def before_step(self, n: int, bank: FilterBank) -> None:
        """Step n: the formation turns, the USV moves (reading the bank), the link of step n."""
        if n > 0 and self.adaptive is not None:
            self._adapt(n)
        if n == 0:
            self.poses[0] = self.pilot.pose()
        else:
            belief = Belief(bank.x.copy(), bank.P.copy()) if self.reads else None
            self.poses[n] = self.pilot.advance(n, belief)
        self._link(n)

    def _link(self, n: int) -> None:
        row = mission_link_geometry(
            self.setup,
            self.truth.position[n : n + 1],
            self.poses[n : n + 1],
            link=self.link_budget,
            sea=self.sea,
        )
        for name in ("slant_range", "echo_margin", "sigma", "jacobian", "noise"):
            getattr(self.link, name)[n] = getattr(row, name)[0]

    def _adapt(self, n: int) -> None:
        """Rotate the task points of step n (and the plan ahead) by φ_n; redo the truth row."""
        assert self.adaptive is not None
        base, tr = self.base, self.truth
        if (n - 1) % self.every == 0:
            centre = base.task_point[n - 1].mean(axis=0)
            self.target = self.adaptive.best_rotation(
                self.poses[n - 1, :2],
                centre,
                base.task_point[n - 1] - centre,
                self.setup.fleet.xyz[:, 2],
            )
        phi = self.adaptive.turn(float(self.phi[n - 1]), self.target)
        self.phi[n] = phi
        c, s = math.cos(phi), math.sin(phi)
        centre = base.task_point[n:].mean(axis=1, keepdims=True)
        d = base.task_point[n:] - centre
        tr.task_point[n:, :, 0] = centre[..., 0] + c * d[..., 0] - s * d[..., 1]
        tr.task_point[n:, :, 1] = centre[..., 1] + s * d[..., 0] + c * d[..., 1]
        circle = base.position[n, :, :2] - base.task_point[n]
        tr.position[n, :, :2] = tr.task_point[n] + circle
        # dead reckoning: the same noise, on the rotated true displacement
        inc = tr.dead_reckoning.increments
        true_step = base.position[n, :, :2] - base.position[n - 1, :, :2]
        inc[n - 1] += (tr.position[n, :, :2] - tr.position[n - 1, :, :2]) - true_step
        pos = tr.dead_reckoning.positions
        pos[n] = pos[n - 1] + inc[n - 1]

    def track(self) -> UsvTrack:
        """The USV over the mission (after the TDMA pass)."""
        return UsvTrack(self.poses, tuple(self.pilot.steps), tuple(self.pilot.kinds))
