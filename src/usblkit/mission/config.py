"""The inputs of a mission simulation as frozen SI objects (no :mod:`usblkit.scenario` import).

:class:`MissionSetup` is everything :func:`~usblkit.mission.simulate.run_mission` takes, built
once from a scenario (:meth:`MissionSetup.from_scenario`) and validated on construction, so the
stages downstream receive checked SI values and never a scenario. It groups its inputs into
objects: the ``[mission]`` section itself (``config``, read by attribute: a key added to
``usblkit.scenario.Mission`` reaches the mission with no second list to edit), the AUVs
(:class:`Fleet`), the USV (:class:`Vessel`), the array (:class:`usblkit.usbl.UsblArray`), the
sonar equation (:class:`usblkit.acoustics.LinkBudget`), the noise
(:class:`usblkit.usbl.MeasurementNoise`), the phase-σ model (:class:`FixModel`) and, at sea,
the water and mounting (:class:`SeaConditions`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import acoustics, ocean, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.acoustics import LinkBudget
from usblkit.vocab import (
    PLANNER_MODES,
    RAY_MODELS,
    SIGMA_MODELS,
    PlannerMode,
    RayModel,
    SigmaModel,
    check_choice,
)

__all__ = ["DeadReckoningModel", "FixModel", "Fleet", "MissionSetup", "SeaConditions", "Vessel"]


@dataclass(frozen=True)
class DeadReckoningModel:
    """The AUVs' DVL/INS dead reckoning: the truth draws it, the filters assume it.

    Attributes
    ----------
    time_step : float
        Δt [s], > 0.
    random_walk : float
        q, position random-walk coefficient [m/√s], >= 0.
    bias : float
        σ_b, standard deviation of the initial velocity bias [m/s], >= 0 (the filters' prior
        σ of the drift).
    bias_walk : float
        q_b, bias random-walk coefficient [m/s/√s], >= 0.
    initial_sigma : float
        σ_0, initial position error [m], >= 0 (the filters' prior σ of the position).
    """

    time_step: float
    random_walk: float
    bias: float
    bias_walk: float
    initial_sigma: float

    def __post_init__(self) -> None:
        checked = (
            ("time_step", check_positive, "s"), ("random_walk", check_nonnegative, "m/sqrt(s)"),
            ("bias", check_nonnegative, "m/s"), ("bias_walk", check_nonnegative, "m/s/sqrt(s)"),
            ("initial_sigma", check_nonnegative, "m"),
        )  # fmt: skip
        for name, check, unit in checked:
            object.__setattr__(self, name, float(check(name, getattr(self, name), unit=unit)))

    @classmethod
    def from_config(cls, cfg: Any) -> DeadReckoningModel:
        """The model of a ``[mission]`` config: ``time_step``, ``dr_random_walk``, ``dvl_bias``,
        ``dvl_bias_walk``, ``initial_position_sigma``."""
        return cls(
            time_step=cfg.time_step,
            random_walk=cfg.dr_random_walk,
            bias=cfg.dvl_bias,
            bias_walk=cfg.dvl_bias_walk,
            initial_sigma=cfg.initial_position_sigma,
        )


@dataclass(frozen=True)
class Fleet:
    """The AUVs at the start of a mission.

    Attributes
    ----------
    xyz : array_like, shape (m, 3)
        Task-point centres and depths [m] (depth > 0), m >= 1.
    min_spacing : array_like, shape (m,)
        Mission minimum horizontal spacing r̂_k [m] (planner circles, SPEC §6).
    names : sequence of str, optional
        AUV names (default "AUV 1", "AUV 2", ...).
    """

    xyz: FloatArray
    min_spacing: FloatArray
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", self.xyz), 3)
        if auv.ndim != 2 or auv.shape[0] < 1:
            raise ValueError(f"auv_xyz must have shape (m, 3) with m >= 1; got {auv.shape}")
        check_positive("auv_xyz depth (z)", auv[:, 2], unit="m")
        m = auv.shape[0]
        r_hat = check_nonnegative("min_spacing", self.min_spacing, unit="m").reshape(-1)
        if r_hat.shape != (m,):
            raise ValueError(f"min_spacing must have shape ({m},); got {r_hat.shape}")
        names = tuple(self.names) or tuple(f"AUV {k + 1}" for k in range(m))
        if len(names) != m:
            raise ValueError(f"names must have {m} entries; got {len(names)}")
        object.__setattr__(self, "xyz", auv)
        object.__setattr__(self, "min_spacing", np.asarray(r_hat, dtype=float))
        object.__setattr__(self, "names", names)

    @property
    def size(self) -> int:
        """m, the number of AUVs."""
        return int(self.xyz.shape[0])


@dataclass(frozen=True)
class Vessel:
    """The USV: start pose, Dubins car and the route planner's mode.

    Attributes
    ----------
    start : array_like, shape (3,)
        Start pose (x [m], y [m], heading [rad]).
    turning_radius : float
        Dubins radius r_s [m], > 0.
    speed : float
        Speed [m/s], > 0.
    planner_mode : {"avoid", "touch"}
        Mode of :func:`usblkit.planning.plan_route`.
    """

    start: FloatArray
    turning_radius: float
    speed: float
    planner_mode: PlannerMode = "avoid"

    def __post_init__(self) -> None:
        check_choice("planner_mode", self.planner_mode, PLANNER_MODES)
        start = check_last_axis("usv_start", as_float_array("usv_start", self.start), 3)
        object.__setattr__(self, "start", start.reshape(3))
        r_s = float(check_positive("turning_radius", self.turning_radius, unit="m"))
        object.__setattr__(self, "turning_radius", r_s)
        object.__setattr__(
            self, "speed", float(check_positive("usv_speed", self.speed, unit="m/s"))
        )


@dataclass(frozen=True)
class FixModel:
    """How a fix's phase σ is drawn and when the transponder answers.

    Attributes
    ----------
    sigma_model : {"constant", "snr"}
        Phase σ: ``noise.phase``, or :func:`usblkit.acoustics.phase_noise_from_snr` of the
        received SNR (EM + DT, with the fading draw) and ``snr_samples``.
    snr_samples : int
        N of :func:`usblkit.acoustics.phase_noise_from_snr`.
    turnaround_delay : float
        Transponder turnaround delay τ [s], >= 0.
    """

    sigma_model: SigmaModel = "constant"
    snr_samples: int = 100
    turnaround_delay: float = 0.0

    def __post_init__(self) -> None:
        check_choice("sigma_model", self.sigma_model, SIGMA_MODELS)
        tau = float(check_nonnegative("turnaround_delay", self.turnaround_delay, unit="s"))
        object.__setattr__(self, "turnaround_delay", tau)

    def phase_sigma(
        self, slant_range: ArrayLike, *, link: LinkBudget, noise: usbl.MeasurementNoise
    ) -> FloatArray:
        """Phase σ [rad] of fixes at slant ranges S [m], without fading (same shape as S).

        ``noise.phase``, or with ``sigma_model="snr"``
        :func:`usblkit.acoustics.phase_noise_from_snr` of SNR = EM(S) + DT (Eq. 1) and
        ``snr_samples``.
        """
        S = np.asarray(slant_range, dtype=float)
        if self.sigma_model != "snr":
            return np.full(S.shape, noise.phase)
        # phase_noise_from_snr accepts SNR in [-300, 300] dB; the paper's SL = 500 dB gives
        # ~360 dB at 800 m, where sigma ~ 1e-18 rad either way, and a silent AUV needs no sigma
        snr = link.echo_margin(S) + float(link.detection_threshold)
        sigma: FloatArray = acoustics.phase_noise_from_snr(
            np.clip(snr, -300.0, 300.0), n_samples=self.snr_samples
        )
        return sigma


@dataclass(frozen=True)
class SeaConditions:
    """The mission at sea: the water, the array's mounting, the vessel's motion.

    Attributes
    ----------
    profile : usblkit.ocean.SoundSpeedProfile
        The true water (the truth is ray-traced through it).
    installation : usblkit.usbl.Installation
        Misalignment and lever arm (known to the processor).
    roll_amplitude, pitch_amplitude : float
        Vessel motion [rad]: at each ping the true roll is A sin(U), U uniform in [0, 2 pi)
        (the phase of a periodic motion at a ping time that is not synchronised with it).
    ray_model : {"ray-traced", "straight"}
        The EKF's model: rays through ``profile``, or straight rays at the sound speed of the
        array (the paper's model).
    """

    profile: ocean.SoundSpeedProfile
    installation: usbl.Installation = dataclasses.field(default_factory=usbl.Installation)
    roll_amplitude: float = 0.0
    pitch_amplitude: float = 0.0
    ray_model: RayModel = "ray-traced"

    def __post_init__(self) -> None:
        check_choice("ray_model", self.ray_model, RAY_MODELS)
        for name in ("roll_amplitude", "pitch_amplitude"):
            check_nonnegative(name, getattr(self, name), unit="rad")

    @classmethod
    def from_scenario(cls, scenario: Any) -> SeaConditions | None:
        """The scenario's sea conditions, or None when it is the paper's water and array."""
        if not getattr(scenario, "at_sea", False):
            return None
        v = scenario.usv
        return cls(
            profile=scenario.sound_speed_profile(),
            installation=scenario.installation(),
            roll_amplitude=v.roll_amplitude,
            pitch_amplitude=v.pitch_amplitude,
            ray_model=scenario.mission.ekf_ray_model,
        )


@dataclass(frozen=True)
class MissionSetup:
    """Every input of one mission simulation, validated (SI units, radians).

    Build it from a scenario with :meth:`from_scenario`; every part is an object validated on
    construction (a part built by hand is checked the same way).

    Attributes
    ----------
    config : usblkit.scenario.Mission
        The ``[mission]`` section (time step, formation motion, dead reckoning, TDMA,
        re-planning, guidance; docs/mission.md), read by attribute name: any object with the
        attributes of ``usblkit.scenario.Mission`` (the package never imports the scenario).
    fleet : Fleet
        The AUVs at the start.
    usv : Vessel
        The USV.
    array : usblkit.usbl.UsblArray
        The USBL array (f [Hz], d [m], c [m/s]).
    link : usblkit.acoustics.LinkBudget
        The sonar equation's inputs (Eq. 1).
    noise : usblkit.usbl.MeasurementNoise
        Measurement noise; ``noise.phase`` is σ of ``sigma_model="constant"``.
    duration : float
        Simulated time [s] (``from_scenario``: the config's unless overridden).
    fix : FixModel
        Phase-σ model and turnaround delay.
    sea : SeaConditions, optional
        At sea (beyond the paper): the truth through a sound-speed profile with the vessel's
        attitude and the array's mounting, and the EKF's ray model (:mod:`usblkit.mission.sea`).
        None: the paper's water and array.
    """

    config: Any
    fleet: Fleet
    usv: Vessel
    array: usbl.UsblArray
    link: LinkBudget
    noise: usbl.MeasurementNoise
    duration: float
    fix: FixModel = dataclasses.field(default_factory=FixModel)
    sea: SeaConditions | None = None

    def __post_init__(self) -> None:
        for name, kind in (
            ("fleet", Fleet),
            ("usv", Vessel),
            ("array", usbl.UsblArray),
            ("link", LinkBudget),
            ("noise", usbl.MeasurementNoise),
            ("fix", FixModel),
        ):
            if not isinstance(getattr(self, name), kind):
                got = type(getattr(self, name)).__name__
                raise ValueError(f"{name} must be a {kind.__name__}; got {got}")
        total = float(check_positive("duration", self.duration, unit="s"))
        object.__setattr__(self, "duration", total)

    @classmethod
    def from_scenario(cls, scenario: Any, *, duration: float | None = None) -> MissionSetup:
        """The setup of a validated scenario, read by attribute (duck typing).

        Needs at least one ``[[auv]]`` with depth > 0; the USV starts at ``[usv.start]`` (or,
        without one, 50 m south of the formation's centroid heading east). ``duration`` [s]
        overrides ``[mission].duration_s``.
        """
        if not scenario.auvs:
            raise ValueError("the scenario has no [[auv]]: a mission needs at least one AUV")
        auv = np.array([[a.x, a.y, a.depth] for a in scenario.auvs])
        if np.any(auv[:, 2] <= 0.0):
            raise ValueError("every [[auv]].depth_m must be > 0 for a USBL mission")
        u, v = scenario.usbl, scenario.usv
        if v.start is not None:
            start = v.start.as_array()
        else:
            cx, cy = auv[:, :2].mean(axis=0)
            start = np.array([cx, cy - 50.0, 0.0])
        return cls(
            config=scenario.mission,
            fleet=Fleet(
                auv,
                np.array([a.min_spacing for a in scenario.auvs], dtype=float),
                tuple(a.name or f"AUV {k + 1}" for k, a in enumerate(scenario.auvs)),
            ),
            usv=Vessel(start, v.turning_radius, v.speed, scenario.planner.mode),
            array=scenario.array(),
            link=scenario.link_budget(),
            noise=scenario.noise(),
            duration=scenario.mission.duration if duration is None else duration,
            fix=FixModel(u.sigma_model, u.snr_samples, u.turnaround_delay),
            sea=SeaConditions.from_scenario(scenario),
        )

    @property
    def dead_reckoning(self) -> DeadReckoningModel:
        """The config's dead-reckoning model (the truth's and the filters')."""
        return DeadReckoningModel.from_config(self.config)

    @property
    def times(self) -> FloatArray:
        """(T,) step times [s]: T = round(duration / Δt) + 1 (at least 2)."""
        n_steps = max(1, int(round(self.duration / self.config.time_step)))
        return np.arange(n_steps + 1, dtype=float) * self.config.time_step

    @property
    def communication_range(self) -> float:
        """r_c [m]: the config's, else the link budget's detection range (Eq. 9)."""
        r_c = self.config.communication_range
        return self.link.detection_range() if r_c is None else float(r_c)

    @property
    def range_noise(self) -> float | None:
        """σ_S = c σ_t / 2 [m] of the slant range, None when the timing noise is off."""
        c = self.array.sound_speed
        return 0.5 * c * self.noise.timing if self.noise.timing > 0.0 else None

    def parameters(self, duration: float, communication_range: float) -> dict[str, Any]:
        """The inputs recorded in :attr:`MissionResult.parameters` (provenance)."""
        return {
            "auv_xyz": self.fleet.xyz.tolist(),
            "min_spacing": self.fleet.min_spacing.tolist(),
            "usv_start": self.usv.start.tolist(),
            "communication_range_m": communication_range,
            "sigma_model": self.fix.sigma_model,
            "turning_radius_m": self.usv.turning_radius,
            "usv_speed_m_s": self.usv.speed,
            "planner_mode": self.usv.planner_mode,
            "duration_s": duration,
            "guidance": self.config.guidance,
            "formation_policy": self.config.formation_policy,
            **(
                {}
                if self.sea is None
                else {
                    "sound_speed_profile": self.sea.profile.name,
                    "ekf_ray_model": self.sea.ray_model,
                    "misalignment_rad": list(self.sea.installation.misalignment),
                    "lever_arm_m": list(self.sea.installation.lever_arm),
                }
            ),
        }
