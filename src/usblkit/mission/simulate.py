"""The mission pipeline: truth -> guidance -> link budget -> TDMA cycle with the filter bank.

:func:`run_mission` names the stages (like pvlib's ``ModelChain.run_model``); each stage is a
component of its own module, unit-tested alone, and the guidance policy is injectable.
:func:`simulate_mission` (keyword inputs) and :func:`simulate_scenario` (a validated scenario)
build the :class:`~usblkit.mission.config.MissionSetup` and run it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from usblkit import usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.mission.closed_loop import AdaptiveFormation, ClosedLoop, needs_closed_loop
from usblkit.mission.config import MissionSetup, SeaConditions
from usblkit.mission.estimation import FilterBank
from usblkit.mission.guidance import FormationPlan, Guidance, TourPlanner, UsvTrack, fly
from usblkit.mission.measurement import FixSensor, LinkGeometry, Sensor, link_geometry
from usblkit.mission.policies import CachedLink, FixPredictor, InfoSeeker, StationKeeper
from usblkit.mission.result import MissionResult
from usblkit.mission.sea import SeaFixSensor, sea_link_information
from usblkit.mission.tdma import FIX, SLOT_BUSY, Channel, Slot, SlotTable, Tdma
from usblkit.mission.truth import Truth, simulate_truth
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES, PlannerMode, check_choice

__all__ = [
    "InterrogationCycle",
    "Tracking",
    "run_mission",
    "simulate_mission",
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
    :class:`~usblkit.mission.guidance.TourPlanner` by default). A policy that reads the filter
    (``reads_estimate``) or an adaptive formation runs step-wise (:mod:`.closed_loop`); the
    others fly the whole mission before the filter pass. ``progress(done, total)`` is called
    with the steps served (about a hundred times per mission).
    """
    rng_truth, rng_link = rng.spawn(2)
    times = setup.times
    # 1. truth: formation motion and the AUVs' dead reckoning (all steps at once)
    truth = simulate_truth(setup, times, rng_truth)
    # 2. guidance: the USV flies the legs its policy chooses (the formation plan is known)
    policy = guidance_for(setup) if guidance is None else guidance
    formation = FormationPlan(
        truth.task_point, setup.min_spacing, setup.usv_start, setup.auv_xyz[:, 2].copy()
    )
    r_c = setup.communication_range
    if needs_closed_loop(policy, setup):
        # 2'-3'. step-wise: guidance reads the filter / the formation adapts (closed_loop.py)
        loop = closed_loop(setup, truth, policy, formation)
        truth, poses, link, hook = loop.truth, loop.poses, loop.link, loop.before_step
    else:
        step_length = setup.usv_speed * setup.config.time_step
        usv = fly(policy, formation, n_steps=times.size - 1, step_length=step_length)
        # 3. link budget and true-state measurement model of every (step, AUV)
        loop, poses, link, hook = None, usv.poses, link_budget(setup, truth, usv), None
    # 4. TDMA cycle: slots in time order, each reply updating the filter bank
    cycle = InterrogationCycle(times, truth, poses, link, tdma(setup, r_c), setup.sigma_model)
    tracking = cycle.run(
        filter_bank(setup, truth), rng_link, before_step=_with_progress(hook, times.size, progress)
    )
    if loop is not None:
        usv = loop.track()
    # 5. result
    return _result(setup, times, truth, usv, tracking, r_c)


# -- guidance beyond the paper (issue 18): the policy of [mission] guidance, the closed loop --
def fix_predictor(setup: MissionSetup) -> FixPredictor:
    """The link budget's expected fix information of a setup (the station and info policies)."""
    cfg = setup.config
    return FixPredictor(
        link=CachedLink.of(setup.link),
        noise=setup.noise,
        sigma_model=setup.sigma_model,
        snr_samples=setup.snr_samples,
        range_noise=setup.range_noise,
        communication_range=setup.communication_range,
        fading=cfg.fading,
        **setup.array,
    )


def cycle_time(setup: MissionSetup) -> float:
    """One TDMA cycle [s], m (2 S̄/c + τ + guard) with S̄ = 1.25 × the mean AUV depth."""
    S = 1.25 * float(np.mean(setup.auv_xyz[:, 2]))
    m = setup.auv_xyz.shape[0]
    return m * (2.0 * S / setup.sound_speed + setup.turnaround_delay + setup.config.guard_time)


def guidance_for(setup: MissionSetup) -> Guidance:
    """The policy named by ``[mission] guidance``: "tour", "station" or "info"."""
    cfg = setup.config
    check_choice("guidance", cfg.guidance, GUIDANCES)
    if cfg.guidance == "tour":
        return tour_planner(setup)
    predictor = fix_predictor(setup)
    if cfg.guidance == "station":
        return StationKeeper(
            predictor,
            turning_radius=setup.turning_radius,
            usv_speed=setup.usv_speed,
            time_step=cfg.time_step,
            decision_interval=cfg.decision_interval,
        )
    return InfoSeeker(
        predictor,
        turning_radius=setup.turning_radius,
        usv_speed=setup.usv_speed,
        time_step=cfg.time_step,
        cycle_time=cycle_time(setup),
        random_walk=cfg.dr_random_walk,
        bias_walk=cfg.dvl_bias_walk,
        horizon=cfg.horizon,
        decision_interval=cfg.decision_interval,
    )


def closed_loop(
    setup: MissionSetup, truth: Truth, policy: Guidance, formation: FormationPlan
) -> ClosedLoop:
    """The step-wise path, with the formation policy of ``[mission] formation_policy``."""
    cfg = setup.config
    check_choice("formation_policy", cfg.formation_policy, FORMATION_POLICIES)
    adaptive = (
        AdaptiveFormation(fix_predictor(setup), cfg.rearrangement_rate, cfg.time_step)
        if cfg.formation_policy == "adaptive"
        else None
    )
    sea = None if setup.sea is None else sea_sensor(setup)
    return ClosedLoop(setup, truth, policy, formation, adaptive, cfg.decision_interval, sea)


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


# -- end of the issue-18 block --


def link_budget(setup: MissionSetup, truth: Truth, usv: UsvTrack) -> LinkGeometry:
    """:func:`~usblkit.mission.measurement.link_geometry` of the setup along the tracks.

    At sea the true-state Jacobian and nuisance noise (for the PCRLB) are the at-sea model's
    (:func:`usblkit.mission.sea.sea_link_information`).
    """
    link = link_geometry(
        truth.position,
        usv.poses,
        link=setup.link,
        noise=setup.noise,
        sigma_model=setup.sigma_model,
        snr_samples=setup.snr_samples,
        range_noise=setup.range_noise,
        **setup.array,
    )
    if setup.sea is None:
        return link
    H, R = sea_link_information(truth.position, usv.poses, sea_sensor(setup))
    return replace(link, jacobian=H, noise=R)


def sea_sensor(setup: MissionSetup) -> SeaFixSensor:
    """The fix sensor of a setup at sea (attitude, installation, refraction)."""
    assert setup.sea is not None
    return SeaFixSensor(
        setup.noise,
        setup.noise.timing > 0.0,
        setup.turnaround_delay,
        setup.frequency,
        setup.spacing,
        setup.sea,
    )


def tour_planner(setup: MissionSetup) -> TourPlanner:
    """The default guidance of a setup: closed tours in the setup's planner mode."""
    cfg = setup.config
    return TourPlanner(
        turning_radius=setup.turning_radius,
        usv_speed=setup.usv_speed,
        time_step=cfg.time_step,
        mode=setup.planner_mode,
        standoff=cfg.standoff,
        angle_samples=cfg.plan_angle_samples,
        replan_distance=cfg.replan_distance,
    )


def tdma(setup: MissionSetup, communication_range: float) -> Tdma:
    """The TDMA timing and link decision of a setup."""
    return Tdma(
        n_auv=setup.auv_xyz.shape[0],
        sound_speed=setup.sound_speed,
        turnaround_delay=setup.turnaround_delay,
        guard_time=setup.config.guard_time,
        communication_range=communication_range,
        fading=setup.config.fading,
    )


def filter_bank(setup: MissionSetup, truth: Truth) -> FilterBank:
    """One filter per AUV, started at the AUVs' own dead-reckoned positions."""
    cfg = setup.config
    sensor: Sensor = (
        FixSensor(setup.noise, setup.range_noise, setup.turnaround_delay, **setup.array)
        if setup.sea is None
        else sea_sensor(setup)
    )
    return FilterBank(
        truth.dead_reckoning.positions[0],
        initial_position_sigma=cfg.initial_position_sigma,
        initial_bias_sigma=cfg.dvl_bias,
        time_step=cfg.time_step,
        random_walk=cfg.dr_random_walk,
        bias_walk=cfg.dvl_bias_walk,
        sensor=sensor,
        wavenumber_spacing=usbl.UsblArray(**setup.array).wavenumber_spacing,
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
        names=setup.names,
        parameters=setup.parameters(float(times[-1]), communication_range),
    )


# simulate_mission is over 80 lines only by its signature and docstring: 18 documented keyword
# parameters (the public API of before the split) forwarded to MissionSetup.validated; no logic.
def simulate_mission(
    auv_xyz: ArrayLike,
    *,
    min_spacing: ArrayLike,
    usv_start: ArrayLike,
    mission: Any,
    link: LinkBudget | Mapping[str, Any],
    frequency: float,
    spacing: float,
    sound_speed: float,
    noise: usbl.MeasurementNoise,
    sigma_model: str = "constant",
    snr_samples: int = 100,
    turnaround_delay: float = 0.0,
    turning_radius: float,
    usv_speed: float,
    planner_mode: PlannerMode = "avoid",
    rng: np.random.Generator,
    names: Sequence[str] | None = None,
    duration: float | None = None,
    guidance: Guidance | None = None,
    progress: Callable[[int, int], None] | None = None,
    sea: SeaConditions | None = None,
) -> MissionResult:
    """Simulate a USV tracking an AUV formation with TDMA USBL fixes and per-AUV EKFs.

    See the package docstring and docs/mission.md for the models.

    Parameters
    ----------
    auv_xyz : array_like, shape (m, 3)
        Task-point centres and depths of the AUVs at the start [m] (depth > 0).
    min_spacing : array_like, shape (m,)
        Mission minimum horizontal spacing r̂_k [m] (planner circles, SPEC §6).
    usv_start : array_like, shape (3,)
        Start pose of the USV (x [m], y [m], heading [rad]).
    mission : MissionConfig
        Mission parameters (SI); any object with its attributes (``scenario.mission``).
    link : usblkit.acoustics.LinkBudget or mapping
        The sonar equation's inputs (a mapping: keyword arguments of
        :func:`usblkit.acoustics.echo_margin`, ``Scenario.link_budget()``).
    frequency, spacing, sound_speed : float
        USBL array [Hz], [m], [m/s].
    noise : usblkit.usbl.MeasurementNoise
        Measurement noise; ``noise.phase`` is the constant σ of ``sigma_model="constant"``.
    sigma_model : {"constant", "snr"}
        Phase σ: constant, or :func:`usblkit.acoustics.phase_noise_from_snr` of the received
        SNR (EM + DT, with the fading draw) and ``snr_samples``.
    snr_samples : int
        N of :func:`usblkit.acoustics.phase_noise_from_snr`.
    turnaround_delay : float
        Transponder turnaround delay τ [s].
    turning_radius, usv_speed : float
        USV Dubins radius r_s [m] and speed [m/s].
    planner_mode : {"avoid", "touch"}
        Mode of :func:`usblkit.planning.plan_route`.
    rng : numpy.random.Generator
        Source of randomness; two independent child streams are spawned (dead reckoning;
        fading and measurement noise).
    names : sequence of str, optional
        AUV names.
    duration : float, optional
        Override ``mission.duration`` [s].
    guidance : Guidance, optional
        USV guidance policy (default: the policy of ``mission.guidance``, :func:`guidance_for`).
    progress : callable, optional
        ``progress(done, total)`` in steps (:func:`run_mission`).
    sea : SeaConditions, optional
        At sea (beyond the paper): the truth through a sound-speed profile with the vessel's
        attitude and the array's mounting, and the EKF's ray model
        (:mod:`usblkit.mission.sea`). None: the paper's water and array.

    Returns
    -------
    MissionResult
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    setup = MissionSetup.validated(
        auv_xyz,
        min_spacing=min_spacing,
        usv_start=usv_start,
        mission=mission,
        link=link,
        frequency=frequency,
        spacing=spacing,
        sound_speed=sound_speed,
        noise=noise,
        sigma_model=sigma_model,
        snr_samples=snr_samples,
        turnaround_delay=turnaround_delay,
        turning_radius=turning_radius,
        usv_speed=usv_speed,
        planner_mode=planner_mode,
        names=names,
        duration=duration,
        sea=sea,
    )
    return run_mission(setup, rng, guidance=guidance, progress=progress)


def simulate_scenario(
    scenario: Any,
    *,
    seed: int | np.random.SeedSequence | None = None,
    duration: float | None = None,
    guidance: Guidance | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MissionResult:
    """:func:`simulate_mission` with every input taken from a validated scenario.

    The scenario is read by attribute (duck typing): this package never imports
    :mod:`usblkit.scenario` (the import-linter contract "models never import config").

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
    if not scenario.auvs:
        raise ValueError("the scenario has no [[auv]]: a mission needs at least one AUV")
    auv = np.array([[a.x, a.y, a.depth] for a in scenario.auvs])
    if np.any(auv[:, 2] <= 0.0):
        raise ValueError("every [[auv]].depth_m must be > 0 for a USBL mission")
    u = scenario.usbl
    start = scenario.usv.start
    if start is not None:
        start_pose = start.as_array()
    else:
        cx, cy = auv[:, :2].mean(axis=0)
        start_pose = np.array([cx, cy - 50.0, 0.0])
    ss = (
        seed
        if isinstance(seed, np.random.SeedSequence)
        else np.random.SeedSequence(scenario.mission.seed if seed is None else int(seed))
    )
    return simulate_mission(
        auv,
        min_spacing=[a.min_spacing for a in scenario.auvs],
        usv_start=start_pose,
        mission=scenario.mission,
        link=scenario.link_budget(),
        noise=usbl.MeasurementNoise(
            phase=u.phase_noise,
            timing=u.timing_noise,
            depth=u.depth_noise,
            gps=u.gps_noise,
            heading=u.heading_noise,
            sound_speed_error=u.sound_speed_error,
        ),
        sigma_model=u.sigma_model,
        snr_samples=u.snr_samples,
        turnaround_delay=u.turnaround_delay,
        turning_radius=scenario.usv.turning_radius,
        usv_speed=scenario.usv.speed,
        planner_mode=scenario.planner.mode,
        rng=np.random.default_rng(ss),
        names=[a.name or f"AUV {k + 1}" for k, a in enumerate(scenario.auvs)],
        duration=duration,
        guidance=guidance,
        progress=progress,
        sea=_sea_conditions(scenario),
        **asdict(scenario.array()),
    )


def _sea_conditions(scenario: Any) -> SeaConditions | None:
    """The scenario's sea conditions, or None when it is the paper's water and array."""
    if not getattr(scenario, "at_sea", False):
        return None
    v = scenario.usv
    return SeaConditions(
        profile=scenario.sound_speed_profile(),
        installation=scenario.installation(),
        roll_pitch_noise=v.roll_pitch_noise,
        roll_amplitude=v.roll_amplitude,
        pitch_amplitude=v.pitch_amplitude,
        ray_model=scenario.mission.ekf_ray_model,
    )
