"""The inputs of a mission simulation as frozen SI values (no :mod:`usblkit.scenario` import).

:class:`MissionConfig` is the ``[mission]`` section (time step, formation motion, dead
reckoning, TDMA, re-planning); :class:`MissionSetup` is everything :func:`simulate_mission`
takes, validated once, so the stages downstream receive checked SI values and never a scenario.
The scenario edge converts a :class:`usblkit.scenario.Scenario` into these
(``Scenario.mission_kwargs``); any object with the same attribute names (for instance
``scenario.mission``) is accepted by :meth:`MissionConfig.from_attributes`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit import ocean, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_nonnegative, check_positive
from usblkit.acoustics import LinkBudget
from usblkit.vocab import (
    PLANNER_MODES,
    RAY_MODELS,
    SIGMA_MODELS,
    PlannerMode,
    RayModel,
    check_choice,
)

__all__ = ["MissionConfig", "MissionSetup", "SeaConditions"]


@dataclass(frozen=True)
class MissionConfig:
    """The ``[mission]`` parameters (SI units; see docs/mission.md).

    ``waypoints`` (n, 2) [m] are offsets (east, north) of the formation from the AUVs' start
    positions, followed at ``formation_speed`` [m/s]; each AUV circles its moving task point at
    ``circle_radius`` [m] with ``circle_speed`` [m/s]. Dead reckoning: position random walk
    ``dr_random_walk`` [m/√s], DVL velocity bias of initial σ ``dvl_bias`` [m/s] drifting as a
    random walk ``dvl_bias_walk`` [m/s/√s], initial position σ ``initial_position_sigma`` [m].
    TDMA: ``guard_time`` [s] after each reply or timeout; per-reply log-normal fading σ
    ``fading`` [dB]; ``communication_range`` [m] (None: the link budget's r_c). The USV
    re-plans when the formation moved ``replan_distance`` [m]; the planner uses
    ``plan_angle_samples`` contact angles and the standoff ``standoff`` [m].

    Guidance (docs/guidance.md): ``guidance`` is "tour", "station" or "info"; the station and
    info policies decide every ``decision_interval`` [s], info over a ``horizon`` [s];
    ``formation_policy`` "adaptive" rotates the formation about its centre toward the optimal
    formation for the USV's position at most ``rearrangement_rate`` [rad/s].
    """

    duration: float
    time_step: float
    formation_speed: float
    waypoints: tuple[tuple[float, float], ...]
    circle_radius: float
    circle_speed: float
    dr_random_walk: float
    dvl_bias: float
    dvl_bias_walk: float
    initial_position_sigma: float
    guard_time: float
    fading: float
    communication_range: float | None
    replan_distance: float
    plan_angle_samples: int
    standoff: float
    # -- guidance beyond the paper (issue 18; docs/guidance.md) --
    guidance: str = "tour"
    formation_policy: str = "fixed"
    decision_interval: float = 10.0
    horizon: float = 60.0
    rearrangement_rate: float = math.radians(0.5)

    @classmethod
    def from_attributes(cls, obj: Any) -> MissionConfig:
        """The config read by attribute name from ``obj`` (e.g. a scenario's ``mission``)."""
        if isinstance(obj, cls):
            return obj
        fields = dataclasses.fields(cls)
        names = [f.name for f in fields]
        optional = {f.name for f in fields if f.default is not dataclasses.MISSING}
        missing = [n for n in names if not hasattr(obj, n) and n not in optional]
        if missing:
            raise ValueError(
                f"mission must be a MissionConfig (or have its attributes); "
                f"{type(obj).__name__} lacks {', '.join(missing)}"
            )
        return cls(**{n: getattr(obj, n) for n in names if hasattr(obj, n)})


@dataclass(frozen=True)
class SeaConditions:
    """The mission at sea (issue 15): the water, the array's mounting, the vessel's motion.

    Attributes
    ----------
    profile : usblkit.ocean.SoundSpeedProfile
        The true water (the truth is ray-traced through it).
    installation : usblkit.usbl.Installation
        Misalignment and lever arm (known to the processor).
    roll_pitch_noise : float
        1σ of the AHRS roll and pitch [rad] (the heading's is ``MeasurementNoise.heading``).
    roll_amplitude, pitch_amplitude : float
        Vessel motion [rad]: at each ping the true roll is A sin(U), U uniform in [0, 2 pi)
        (the phase of a periodic motion at a ping time that is not synchronised with it).
    ray_model : {"ray-traced", "straight"}
        The EKF's model: rays through ``profile``, or straight rays at the sound speed of the
        array (the paper's model).
    """

    profile: ocean.SoundSpeedProfile
    installation: usbl.Installation = dataclasses.field(default_factory=usbl.Installation)
    roll_pitch_noise: float = 0.0
    roll_amplitude: float = 0.0
    pitch_amplitude: float = 0.0
    ray_model: RayModel = "ray-traced"

    def __post_init__(self) -> None:
        check_choice("ray_model", self.ray_model, RAY_MODELS)
        for name in ("roll_pitch_noise", "roll_amplitude", "pitch_amplitude"):
            check_nonnegative(name, getattr(self, name), unit="rad")


@dataclass(frozen=True)
class MissionSetup:
    """Every input of one mission simulation, validated (SI units, radians).

    Build it with :meth:`validated`; the attributes mirror the parameters of
    :func:`usblkit.mission.simulate_mission`. ``duration`` is the simulated time [s] (the
    config's unless overridden).
    """

    auv_xyz: FloatArray
    min_spacing: FloatArray
    usv_start: FloatArray
    config: MissionConfig
    link: LinkBudget
    frequency: float
    spacing: float
    sound_speed: float
    noise: usbl.MeasurementNoise
    sigma_model: str
    snr_samples: int
    turnaround_delay: float
    turning_radius: float
    usv_speed: float
    planner_mode: PlannerMode
    names: tuple[str, ...]
    duration: float
    sea: SeaConditions | None = None

    @classmethod
    def validated(
        cls,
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
        names: Sequence[str] | None = None,
        duration: float | None = None,
        sea: SeaConditions | None = None,
    ) -> MissionSetup:
        """Check every input (ValueError naming the argument) and convert it to SI floats."""
        config = MissionConfig.from_attributes(mission)
        check_choice("sigma_model", sigma_model, SIGMA_MODELS)
        check_choice("planner_mode", planner_mode, PLANNER_MODES)
        auv = check_last_axis("auv_xyz", as_float_array("auv_xyz", auv_xyz), 3)
        if auv.ndim != 2 or auv.shape[0] < 1:
            raise ValueError(f"auv_xyz must have shape (m, 3) with m >= 1; got {auv.shape}")
        check_positive("auv_xyz depth (z)", auv[:, 2], unit="m")
        m = auv.shape[0]
        r_hat = check_nonnegative("min_spacing", min_spacing, unit="m").reshape(-1)
        if r_hat.shape != (m,):
            raise ValueError(f"min_spacing must have shape ({m},); got {r_hat.shape}")
        start = check_last_axis("usv_start", as_float_array("usv_start", usv_start), 3)
        c = float(check_positive("sound_speed", sound_speed, unit="m/s"))
        usbl.UsblArray(frequency, spacing, c)  # validates d < lambda/2
        total = float(config.duration if duration is None else duration)
        check_positive("duration", total, unit="s")
        return cls(
            auv_xyz=auv,
            min_spacing=r_hat,
            usv_start=start.reshape(3),
            config=config,
            link=link if isinstance(link, LinkBudget) else LinkBudget(**link),
            frequency=frequency,
            spacing=spacing,
            sound_speed=c,
            noise=noise,
            sigma_model=sigma_model,
            snr_samples=snr_samples,
            turnaround_delay=float(
                check_nonnegative("turnaround_delay", turnaround_delay, unit="s")
            ),
            turning_radius=float(check_positive("turning_radius", turning_radius, unit="m")),
            usv_speed=float(check_positive("usv_speed", usv_speed, unit="m/s")),
            planner_mode=planner_mode,
            names=tuple(names) if names is not None else tuple(f"AUV {k + 1}" for k in range(m)),
            duration=total,
            sea=sea,
        )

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
    def array(self) -> dict[str, float]:
        """``frequency``, ``spacing``, ``sound_speed`` for the USBL functions."""
        return {
            "frequency": self.frequency,
            "spacing": self.spacing,
            "sound_speed": self.sound_speed,
        }

    @property
    def range_noise(self) -> float | None:
        """σ_S = c σ_t / 2 [m] of the slant range, None when the timing noise is off."""
        return 0.5 * self.sound_speed * self.noise.timing if self.noise.timing > 0.0 else None

    def parameters(self, duration: float, communication_range: float) -> dict[str, Any]:
        """The inputs recorded in :attr:`MissionResult.parameters` (provenance)."""
        return {
            "auv_xyz": self.auv_xyz.tolist(),
            "min_spacing": self.min_spacing.tolist(),
            "usv_start": self.usv_start.tolist(),
            "communication_range_m": communication_range,
            "sigma_model": self.sigma_model,
            "turning_radius_m": self.turning_radius,
            "usv_speed_m_s": self.usv_speed,
            "planner_mode": self.planner_mode,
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
