"""The mission pipeline: truth -> guidance -> link budget -> TDMA cycle with the filter bank.

:func:`run_mission` names the stages (like pvlib's ``ModelChain.run_model``); each stage is a
component of its own module, unit-tested alone, and the guidance policy is injectable.
:func:`simulate_scenario` builds the :class:`~usblkit.mission.config.MissionSetup` of a
validated scenario (:meth:`~usblkit.mission.config.MissionSetup.from_scenario`) and runs it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.mission.closed_loop import (
    AdaptiveFormation,
    ClosedLoop,
    FormationResponse,
    needs_closed_loop,
)
from usblkit.mission.config import MissionSetup
from usblkit.mission.estimation import FilterBank
from usblkit.mission.guidance import FormationPlan, Guidance, TourPlanner, UsvTrack, fly
from usblkit.mission.measurement import FixSensor, LinkGeometry, Sensor
from usblkit.mission.policies import CachedLink, FixPredictor, InfoSeeker, StationKeeper
from usblkit.mission.result import MissionResult
from usblkit.mission.sea import SeaFixSensor, mission_link_geometry
from usblkit.mission.tdma import FIX, SLOT_BUSY, Channel, Slot, SlotTable, Tdma
from usblkit.mission.truth import Truth, simulate_truth
from usblkit.policy_registry import FORMATION_POLICY_REGISTRY, GUIDANCE_REGISTRY

__all__ = [
    "InterrogationCycle",
    "Tracking",
    "formation_policy_for",
    "guidance_for",
    "run_mission",
    "simulate_scenario",
]


def run_mission(
    setup: MissionSetup,
    rng: np.random.Generator,
    *,
    guidance: Guidance | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MissionResult:
    """Run the stages of a mission simulation on a validated setup.

    ``rng`` spawns two independent streams: dead reckoning; fading and measurement noise.
    ``guidance`` defaults to the policy of ``[mission] guidance`` (:func:`guidance_for`; the
    :class:`~usblkit.mission.guidance.TourPlanner` by default), the formation's response to
    that of ``[mission] formation_policy`` (:func:`formation_policy_for`). A policy that reads
    the filter (``reads_estimate``) or a formation that responds to the USV runs step-wise
    (:mod:`.closed_loop`); the others fly the whole mission before the filter pass.
    ``progress(done, total)`` is called with the steps served (about a hundred times per
    mission).
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    rng_truth, rng_link = rng.spawn(2)
    times = setup.times
    # 1. truth: formation motion and the AUVs' dead reckoning (all steps at once)
    truth = simulate_truth(setup, times, rng_truth)
    # 2. guidance: the USV flies the legs its policy chooses (the formation plan is known)
    policy = guidance_for(setup) if guidance is None else guidance
    response = formation_policy_for(setup)
    formation = FormationPlan(
        truth.task_point, setup.fleet.min_spacing, setup.usv.start, setup.fleet.xyz[:, 2].copy()
    )
    r_c = setup.communication_range
    if needs_closed_loop(policy, response):
        # 2'-3'. step-wise: guidance reads the filter / the formation adapts (closed_loop.py)
        loop = closed_loop(setup, truth, policy, formation, response)
        truth, poses, link, hook = loop.truth, loop.poses, loop.link, loop.before_step
    else:
        step_length = setup.usv.speed * setup.config.time_step
        usv = fly(policy, formation, n_steps=times.size - 1, step_length=step_length)
        # 3. link budget and true-state measurement model of every (step, AUV)
        loop, poses, link, hook = None, usv.poses, link_budget(setup, truth, usv), None
    # 4. TDMA cycle: slots in time order, each reply updating the filter bank
    cycle = InterrogationCycle(times, truth, poses, link, tdma(setup, r_c), setup.fix.sigma_model)
    tracking = cycle.run(
        filter_bank(setup, truth), rng_link, before_step=_with_progress(hook, times.size, progress)
    )
    if loop is not None:
        usv = loop.track()
    # 5. result
    return _result(setup, times, truth, usv, tracking, r_c)


def fix_predictor(setup: MissionSetup) -> FixPredictor:
    """The link budget's expected fix information of a setup (the station and info policies)."""
    cfg = setup.config
    return FixPredictor(
        link=CachedLink.of(setup.link),
        noise=setup.noise,
        fix=setup.fix,
        range_noise=setup.range_noise,
        communication_range=setup.communication_range,
        fading=cfg.fading,
        array=setup.array,
    )


def cycle_time(setup: MissionSetup) -> float:
    """One TDMA cycle [s], m (2 S̄/c + τ + guard) with S̄ = 1.25 × the mean AUV depth."""
    S = 1.25 * float(np.mean(setup.fleet.xyz[:, 2]))
    tau, guard = setup.fix.turnaround_delay, setup.config.guard_time
    return setup.fleet.size * (2.0 * S / setup.array.sound_speed + tau + guard)


def guidance_for(setup: MissionSetup) -> Guidance:
    """The policy named by ``[mission] guidance``: its registered factory of the setup.

    :data:`usblkit.policy_registry.GUIDANCE_REGISTRY` ("tour": :func:`tour_planner`,
    "station": :func:`station_keeper`, "info": :func:`info_seeker`, and any registered since).
    """
    factory = GUIDANCE_REGISTRY.get(setup.config.guidance)
    policy: Guidance = factory(setup)
    return policy


def formation_policy_for(setup: MissionSetup) -> FormationResponse | None:
    """The formation's response named by ``[mission] formation_policy`` (None: fixed).

    :data:`usblkit.policy_registry.FORMATION_POLICY_REGISTRY` ("fixed":
    :func:`fixed_formation`, "adaptive": :func:`adaptive_formation`).
    """
    factory = FORMATION_POLICY_REGISTRY.get(setup.config.formation_policy)
    response: FormationResponse | None = factory(setup)
    return response


def _scored_policy_inputs(setup: MissionSetup) -> dict[str, Any]:
    """What every scored Dubins policy takes from the setup: its fix predictor, the USV's
    turning radius and speed, the time step and the decision interval."""
    return {
        "predictor": fix_predictor(setup),
        "turning_radius": setup.usv.turning_radius,
        "usv_speed": setup.usv.speed,
        "time_step": setup.config.time_step,
        "decision_interval": setup.config.decision_interval,
    }


def station_keeper(setup: MissionSetup) -> StationKeeper:
    """``guidance = "station"``: hold the summed-FIM optimum relative to the formation."""
    return StationKeeper(**_scored_policy_inputs(setup))


def info_seeker(setup: MissionSetup) -> InfoSeeker:
    """``guidance = "info"``: receding-horizon information seeking over Dubins primitives."""
    cfg = setup.config
    return InfoSeeker(
        **_scored_policy_inputs(setup),
        cycle_time=cycle_time(setup),
        random_walk=cfg.dr_random_walk,
        bias_walk=cfg.dvl_bias_walk,
        horizon=cfg.horizon,
    )


def fixed_formation(setup: MissionSetup) -> None:
    """``formation_policy = "fixed"``: the task points keep their bearings (no response)."""
    return None


def adaptive_formation(setup: MissionSetup) -> AdaptiveFormation:
    """``formation_policy = "adaptive"``: turn toward the best formation for the USV."""
    cfg = setup.config
    return AdaptiveFormation(fix_predictor(setup), cfg.rearrangement_rate, cfg.time_step)


def closed_loop(
    setup: MissionSetup,
    truth: Truth,
    policy: Guidance,
    formation: FormationPlan,
    response: FormationResponse | None,
) -> ClosedLoop:
    """The step-wise path, with the formation's ``response`` (None: fixed bearings)."""
    sea = None if setup.sea is None else sea_sensor(setup)
    decision = setup.config.decision_interval
    return ClosedLoop(setup, truth, policy, formation, response, decision, sea)


def _with_progress(
    hook: Callable[[int, FilterBank], None] | None,
    total: int,
    progress: Callable[[int, int], None] | None,
) -> Callable[[int, FilterBank], None] | None:
    """``hook`` that also reports ``progress(n, total)`` every ~1 % of the steps."""
    if progress is None:
        return hook
    every = max(1, total // 100)

    def step(n: int, bank: FilterBank) -> None:
        if hook is not None:
            hook(n, bank)
        if n % every == 0 or n == total - 1:
            progress(n + 1, total)

    return step


def link_budget(setup: MissionSetup, truth: Truth, usv: UsvTrack) -> LinkGeometry:
    """:func:`~usblkit.mission.sea.mission_link_geometry` of the setup along the tracks."""
    sea = None if setup.sea is None else sea_sensor(setup)
    return mission_link_geometry(setup, truth.position, usv.poses, link=setup.link, sea=sea)


def sea_sensor(setup: MissionSetup) -> SeaFixSensor:
    """The fix sensor of a setup at sea (attitude, installation, refraction)."""
    assert setup.sea is not None
    return SeaFixSensor(
        setup.noise, setup.noise.timing > 0.0, setup.fix.turnaround_delay, setup.array, setup.sea
    )


def tour_planner(setup: MissionSetup) -> TourPlanner:
    """``guidance = "tour"`` (the default): closed tours in the setup's planner mode."""
    cfg = setup.config
    return TourPlanner(
        turning_radius=setup.usv.turning_radius,
        usv_speed=setup.usv.speed,
        time_step=cfg.time_step,
        mode=setup.usv.planner_mode,
        standoff=cfg.standoff,
        angle_samples=cfg.plan_angle_samples,
        replan_distance=cfg.replan_distance,
    )


def tdma(setup: MissionSetup, communication_range: float) -> Tdma:
    """The TDMA timing and link decision of a setup."""
    return Tdma(
        n_auv=setup.fleet.size,
        sound_speed=setup.array.sound_speed,
        turnaround_delay=setup.fix.turnaround_delay,
        guard_time=setup.config.guard_time,
        communication_range=communication_range,
        fading=setup.config.fading,
    )


def filter_bank(setup: MissionSetup, truth: Truth) -> FilterBank:
    """One filter per AUV, started at the AUVs' own dead-reckoned positions."""
    sensor: Sensor = (
        FixSensor(setup.noise, setup.range_noise, setup.fix.turnaround_delay, setup.array)
        if setup.sea is None
        else sea_sensor(setup)
    )
    return FilterBank(
        truth.dead_reckoning.positions[0],
        model=setup.dead_reckoning,
        sensor=sensor,
        wavenumber_spacing=setup.array.wavenumber_spacing,
    )


@dataclass(frozen=True)
class Tracking:
    """What the interrogation cycle produced: the filters over time and the slot log.

    Attributes
    ----------
    estimate : ndarray, shape (T, m, 4)
        EKF states after each step's fixes.
    covariance, pcrlb : ndarray, shape (T, m, 4, 4)
        EKF covariances and posterior CRLBs.
    status : ndarray, shape (T, m), int8
        FIX / OUT_OF_RANGE / NEGATIVE_MARGIN / SLOT_BUSY per step and AUV.
    slots : SlotTable
        Every slot in time order.
    """

    estimate: FloatArray
    covariance: FloatArray
    pcrlb: FloatArray
    status: np.ndarray
    slots: SlotTable


@dataclass(frozen=True)
class InterrogationCycle:
    """The sequential pass: TDMA slots in time order, each fix updating the filter bank.

    Every slot that starts by a step uses that step's geometry; the bank is predicted once per
    step, before the step's slots. One standard normal (fading) is drawn per slot, then the
    fix's noises (:meth:`usblkit.mission.measurement.FixSensor.measure`) when it replies.
    """

    times: FloatArray
    truth: Truth
    usv_pose: FloatArray
    link: LinkGeometry
    tdma: Tdma
    sigma_model: str

    def run(
        self,
        bank: FilterBank,
        rng: np.random.Generator,
        before_step: Callable[[int, FilterBank], None] | None = None,
    ) -> Tracking:
        """Every step: predict the bank, then serve the slots that start by the step's time.

        ``before_step(n, bank)``, when given, runs first at each step (the closed loop fills
        the USV pose and link budget of step n there, reading the bank after step n - 1).
        """
        T, m = self.truth.position.shape[:2]
        est, cov, bound = np.empty((T, m, 4)), np.empty((T, m, 4, 4)), np.empty((T, m, 4, 4))
        status = np.full((T, m), SLOT_BUSY, dtype=np.int8)
        slots: list[Slot] = []
        channel = Channel()
        for n in range(T):
            if before_step is not None:
                before_step(n, bank)
            if n > 0:
                bank.predict(self.truth.dead_reckoning.increments[n - 1])
            while channel.is_free(float(self.times[n])):
                slot = self.serve(n, channel.turn, channel.free_at, bank, rng)
                if slot.outcome == FIX or status[n, slot.auv] != FIX:
                    status[n, slot.auv] = slot.outcome
                slots.append(slot)
                channel = channel.after(slot.end, m)
            est[n], cov[n], bound[n] = bank.x, bank.P, bank.bound
        return Tracking(est, cov, bound, status, SlotTable.from_slots(slots))

    def serve(
        self, n: int, k: int, start: float, bank: FilterBank, rng: np.random.Generator
    ) -> Slot:
        """Interrogate AUV k at ``start`` [s] in step n; a reply updates its filter."""
        S = float(self.link.slant_range[n, k])
        rx = self.tdma.receive(S, float(self.link.echo_margin[n, k]), rng)
        if rx.outcome != FIX:
            # the USV listens for the two-way time of the predicted range, then gives up
            z = float(self.truth.position[n, k, 2])
            end = self.tdma.timeout_end(start, bank.predicted_range(k, self.usv_pose[n, :2], z))
            return Slot(k, n, start, math.nan, end, rx.outcome, S, rx.echo_margin, math.nan)
        # phase_noise_from_snr scales as 10^(-SNR/20): the fade multiplies sigma
        fading = 10.0 ** (-rx.fade / 20.0) if self.sigma_model == "snr" else 1.0
        sigma = float(self.link.sigma[n, k]) * fading
        reply = self.tdma.reply_time(start, S)
        fix = bank.sensor.measure(self.usv_pose[n], self.truth.position[n, k], sigma, rng)
        bank.update(k, fix, slant_range=S, true_information=self.link.fix_information(n, k, sigma))
        return Slot(k, n, start, reply, self.tdma.reply_end(reply), FIX, S, rx.echo_margin, sigma)


def _result(
    setup: MissionSetup,
    times: FloatArray,
    truth: Truth,
    usv: UsvTrack,
    tracking: Tracking,
    communication_range: float,
) -> MissionResult:
    table = tracking.slots
    return MissionResult(
        times=times,
        true_position=truth.position,
        task_point=truth.task_point,
        dr_position=truth.dead_reckoning.positions,
        true_bias=truth.dead_reckoning.bias,
        estimate=tracking.estimate,
        covariance=tracking.covariance,
        pcrlb=tracking.pcrlb,
        status=tracking.status,
        usv_pose=usv.poses,
        slot_auv=table.auv,
        slot_step=table.step,
        slot_start=table.start,
        slot_reply=table.reply,
        slot_end=table.end,
        slot_outcome=table.outcome,
        slot_range=table.slant_range,
        slot_echo_margin=table.echo_margin,
        slot_sigma=table.sigma,
        replan_times=times[list(usv.replan_steps)].astype(float),
        replan_kind=usv.replan_kinds,
        names=setup.fleet.names,
        parameters=setup.parameters(float(times[-1]), communication_range),
    )


def simulate_scenario(
    scenario: Any,
    *,
    seed: int | np.random.SeedSequence | None = None,
    duration: float | None = None,
    guidance: Guidance | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MissionResult:
    """Simulate a USV tracking an AUV formation with TDMA USBL fixes and per-AUV EKFs.

    Every input is taken from a validated scenario (:meth:`MissionSetup.from_scenario`, read
    by attribute: this package never imports :mod:`usblkit.scenario`, the import-linter
    contract "models never import config"); see the package docstring and docs/mission.md for
    the models.

    Parameters
    ----------
    scenario : usblkit.scenario.Scenario
        Needs at least one ``[[auv]]`` with depth > 0; the USV starts at ``[usv.start]`` (or,
        without one, 50 m south of the formation's centroid heading east).
    seed : int or numpy.random.SeedSequence, optional
        Seed of the run (default ``[mission].seed``).
    duration : float, optional
        Override ``[mission].duration_s`` [s].
    guidance : Guidance, optional
        USV guidance policy (default: ``[mission].guidance``; "tour": closed tours in
        ``[planner].mode``).
    progress : callable, optional
        ``progress(done, total)`` in steps.

    Returns
    -------
    MissionResult
    """
    ss = (
        seed
        if isinstance(seed, np.random.SeedSequence)
        else np.random.SeedSequence(scenario.mission.seed if seed is None else int(seed))
    )
    setup = MissionSetup.from_scenario(scenario, duration=duration)
    return run_mission(setup, np.random.default_rng(ss), guidance=guidance, progress=progress)
