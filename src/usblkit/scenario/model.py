"""The scenario in SI units: frozen dataclasses whose fields carry their TOML key and rule.

Every field is declared with a helper of :mod:`usblkit.scenario.fields` that names the key in
the file (edge units in the name: ``frequency_khz``), its :class:`~usblkit.scenario.rules.
FieldRule` (type, default, range, unit) and the conversion to SI (``si=``). The attribute drops
the unit (``Sonar.frequency`` in Hz). This is the whole field table: the loader, the error
messages, :func:`field_rule` and the sweep axes read it from here.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.ocean import SoundSpeedProfile
from usblkit.scenario.fields import (
    Alternative,
    key,
    keys,
    one_of,
    section,
    specs,
    table,
    tables,
)
from usblkit.scenario.rules import REQUIRED, FieldRule, ScenarioError
from usblkit.usbl import Installation, MeasurementNoise, UsblArray
from usblkit.vocab import (
    ARRIVALS,
    ESTIMATORS,
    FORMATION_POLICIES,
    GUIDANCES,
    PLANNER_MODES,
    RAY_MODELS,
    RM_POLICIES,
    SIGMA_MODELS,
)

__all__ = [
    "POSITION",
    "SECTIONS",
    "Auv",
    "Environment",
    "Formation",
    "Mission",
    "MonteCarlo",
    "Origin",
    "Planner",
    "Pose",
    "Scenario",
    "Sonar",
    "Usbl",
    "Usv",
    "field_rule",
]

_F = FieldRule


def _khz_to_hz(v: float) -> float:
    return v * 1e3


def _radians_or_none(v: float | None) -> float | None:
    return None if v is None else math.radians(v)


_MIS_DEG = _F("float", 0.0, -45.0, 45.0, unit="deg")
_LEVER_M = _F("float", 0.0, -100.0, 100.0, unit="m")


def _radians3(a: float, b: float, c: float) -> tuple[float, float, float]:
    return (math.radians(a), math.radians(b), math.radians(c))


def _course_to_heading(course_deg: float) -> float:
    """Compass course (clockwise from north) [deg] -> math heading (ccw from +x) [rad]."""
    return math.pi / 2.0 - math.radians(course_deg)


@dataclass(frozen=True, kw_only=True)
class Environment:
    """Water and weather. sound_speed [m/s], wind_speed [m/s], shipping activity [0, 1]."""

    sound_speed: float = key("sound_speed_m_s", _F("float", 1500.0, 1300.0, 1800.0, unit="m/s"))
    wind_speed: float = key("wind_speed_m_s", _F("float", 0.2, 0.0, 60.0, unit="m/s"))
    shipping: float = key("shipping", _F("float", 0.5, 0.0, 1.0))
    #: "" (isovelocity at sound_speed), a named profile (munk, baltic-ctd, isovelocity-<c>) or
    #: a CSV file (a depth_m,speed_m_s table or a CTD cast; see usblkit.profiles)
    sound_speed_profile: str = key("sound_speed_profile", _F("str", ""))
    #: 1σ of a uniform error of the profile, for the error budget and the at-sea bound
    sound_speed_uncertainty: float = key(
        "sound_speed_uncertainty_m_s", _F("float", 0.0, 0.0, 100.0, unit="m/s")
    )
    #: the arrival a USBL detector locks onto: the earliest eigenray (direct, turned or
    #: reflected) or the direct ray only (usblkit.vocab.ARRIVALS)
    arrival: str = key("arrival", _F("str", "first", choices=ARRIVALS.view()))
    #: depth of a flat, reflecting seabed (0: none; rays leaving the profile are lost)
    bottom_depth: float = key("bottom_depth_m", _F("float", 0.0, 0.0, 12000.0, unit="m"))


@dataclass(frozen=True, kw_only=True)
class Sonar:
    """Active sonar of Eq. (1). Levels [dB], frequency [Hz], bandwidth [Hz]."""

    source_level: float = key(
        "source_level_db", _F("float", 190.0, 0.0, 1000.0, unit="dB re 1 uPa at 1 m")
    )
    target_strength: float = key("target_strength_db", _F("float", 3.0, -100.0, 100.0, unit="dB"))
    detection_threshold: float = key(
        "detection_threshold_db", _F("float", 10.0, -100.0, 100.0, unit="dB")
    )
    # from 100 Hz: below it Thorp's absorption and the Wenz noise terms are outside the ranges
    # they were fitted to, and no USBL works there (a wavelength of more than 15 m)
    frequency: float = key(
        "frequency_khz",
        _F("float", 10.0, 0.1, 1000.0, unit="kHz"),
        si=_khz_to_hz,
    )
    n_transducers: int = key("n_transducers", _F("int", 5, 1, 10000))
    bandwidth: float = key("bandwidth_hz", _F("float", 1.0, 0.0, 1e7, lo_open=True, unit="Hz"))
    spreading: float = key("spreading", _F("float", 2.0, 0.0, 4.0, lo_open=True))


@dataclass(frozen=True, kw_only=True)
class Usbl:
    """Orthogonal five-element USBL array and its noise (SPEC §2). SI units, radians."""

    spacing: float = key("spacing_m", _F("float", 0.04, 0.0, 10.0, lo_open=True, unit="m"))
    phase_noise: float = key(
        "phase_noise_rad", _F("float", 0.01, 0.0, math.pi, lo_open=True, unit="rad")
    )
    sigma_model: str = key("sigma_model", _F("str", "constant", choices=SIGMA_MODELS))
    snr_samples: int = key("snr_samples", _F("int", 100, 1, 10**9))
    timing_noise: float = key("timing_noise_s", _F("float", 0.0, 0.0, 1.0, unit="s"))
    depth_noise: float = key("depth_noise_m", _F("float", 0.0, 0.0, 1000.0, unit="m"))
    gps_noise: float = key("gps_noise_m", _F("float", 0.0, 0.0, 1000.0, unit="m"))
    heading_noise: float = key(
        "heading_noise_deg", _F("float", 0.0, 0.0, 180.0, unit="deg"), si=math.radians
    )
    sound_speed_error: float = key(
        "sound_speed_error_m_s", _F("float", 0.0, -300.0, 300.0, unit="m/s")
    )
    turnaround_delay: float = key("turnaround_delay_s", _F("float", 0.0, 0.0, 100.0, unit="s"))
    #: mounting misalignment (roll, pitch, yaw) of the array in the body frame [rad]
    misalignment: tuple[float, float, float] = keys(
        ("misalignment_roll_deg", _MIS_DEG),
        ("misalignment_pitch_deg", _MIS_DEG),
        ("misalignment_yaw_deg", _MIS_DEG),
        si=_radians3,
    )
    #: lever arm GNSS antenna -> array in the body frame (forward, port, up) [m]
    lever_arm: tuple[float, float, float] = keys(
        ("lever_arm_forward_m", _LEVER_M),
        ("lever_arm_port_m", _LEVER_M),
        ("lever_arm_up_m", _LEVER_M),
        si=lambda f, p, u: (f, p, u),
    )
    #: 1σ per axis of the misalignment left after calibration [rad]
    misalignment_residual: float = key(
        "misalignment_residual_deg", _F("float", 0.0, 0.0, 45.0, unit="deg"), si=math.radians
    )


_ANGLE_DEG = _F("float", None, -360.0, 360.0, unit="deg", optional=True)
#: Largest |x|, |y| of a pose or an AUV [m]: 1000 km, far beyond any acoustic link (the mission
#: waypoints have the same bound); larger values only overflow the planner's geometry.
MAX_COORDINATE = 1e6
_OPT_M = _F("float", None, -MAX_COORDINATE, MAX_COORDINATE, unit="m", optional=True)
_OPT_LAT = _F("float", None, -90.0, 90.0, unit="deg", optional=True)
_OPT_LON = _F("float", None, -180.0, 180.0, unit="deg", optional=True)


def _xy(x: float, y: float) -> tuple[float, float]:
    return (float(x), float(y))


def _resolved_by_the_loader(lat: float, lon: float) -> tuple[float, float]:
    raise AssertionError(  # pragma: no cover - load.resolve_positions rewrites lat/lon first
        "lat_deg/lon_deg reached the conversion unresolved"
    )


#: A horizontal position, in one of two forms: local metres, or WGS-84 degrees that the loader
#: turns into local metres in the frame of ``[origin]`` (:func:`usblkit.scenario.load.
#: resolve_positions`, through :mod:`usblkit.geodesy`).
POSITION = (
    Alternative((("x_m", _OPT_M), ("y_m", _OPT_M)), _xy, "local metres east, north of [origin]"),
    Alternative(
        (("lat_deg", _OPT_LAT), ("lon_deg", _OPT_LON)), _resolved_by_the_loader, "WGS-84 degrees"
    ),
)


@dataclass(frozen=True, kw_only=True)
class Origin:
    """``[origin]``: the WGS-84 point where the local east-north-up frame starts (optional).

    latitude, longitude [rad] (None without an ``[origin]``), height [m] above the ellipsoid of
    the frame's origin (the sea surface there).
    """

    latitude: float | None = key("latitude_deg", _OPT_LAT, si=_radians_or_none)
    longitude: float | None = key("longitude_deg", _OPT_LON, si=_radians_or_none)
    height: float = key("height_m", _F("float", 0.0, -1e4, 1e5, unit="m"))

    def geodetic(self) -> Any:
        """The :class:`usblkit.geodesy.GeodeticOrigin`, or None without an ``[origin]``."""
        if self.latitude is None or self.longitude is None:
            return None
        from usblkit.geodesy import GeodeticOrigin

        return GeodeticOrigin(self.latitude, self.longitude, self.height)


class _Located:
    """``x`` and ``y`` of the ``position`` (x, y) [m] of a :data:`POSITION` table."""

    position: tuple[float, float]

    @property
    def x(self) -> float:
        """East [m]."""
        return self.position[0]

    @property
    def y(self) -> float:
        """North [m]."""
        return self.position[1]


@dataclass(frozen=True, kw_only=True)
class Pose(_Located):
    """A planar pose: position (x, y) [m], heading [rad] counter-clockwise from +x (math yaw).

    The position is given as ``x_m, y_m`` or as ``lat_deg, lon_deg`` (:data:`POSITION`).
    """

    position: tuple[float, float] = one_of(*POSITION)
    heading: float = one_of(
        Alternative((("heading_deg", _ANGLE_DEG),), math.radians, "counter-clockwise from +x"),
        Alternative(
            (("course_deg", _ANGLE_DEG),), _course_to_heading, "compass, clockwise from north"
        ),
    )

    def as_array(self) -> FloatArray:
        """(3,) array (x, y, heading)."""
        return np.array([self.x, self.y, self.heading])


@dataclass(frozen=True, kw_only=True)
class Usv:
    """The surface vehicle: turning radius r_s [m], speed [m/s], start and goal poses."""

    turning_radius: float = key(
        "turning_radius_m", _F("float", 3.0, 0.0, 1e5, lo_open=True, unit="m")
    )
    speed: float = key("speed_m_s", _F("float", 2.0, 0.0, 100.0, lo_open=True, unit="m/s"))
    start: Pose | None = table("start", Pose)
    goal: Pose | None = table("goal", Pose)
    #: AHRS: 1σ of the reported roll and pitch [rad] (heading: [usbl].heading_noise_deg)
    roll_pitch_noise: float = key(
        "roll_pitch_noise_deg", _F("float", 0.0, 0.0, 45.0, unit="deg"), si=math.radians
    )
    #: vessel motion: roll and pitch amplitudes [rad]; at each ping the true angle is
    #: A sin(U), U uniform (a periodic motion sampled at pings not synchronised with it)
    roll_amplitude: float = key(
        "roll_amplitude_deg", _F("float", 0.0, 0.0, 45.0, unit="deg"), si=math.radians
    )
    pitch_amplitude: float = key(
        "pitch_amplitude_deg", _F("float", 0.0, 0.0, 45.0, unit="deg"), si=math.radians
    )


@dataclass(frozen=True, kw_only=True)
class Auv(_Located):
    """One AUV: position (x, y) [m] (``x_m, y_m`` or ``lat_deg, lon_deg``), depth [m] (positive
    down), mission minimum spacing r̂ [m]."""

    name: str = key("name", _F("str", "", optional=True), si=lambda v: v or "")
    position: tuple[float, float] = one_of(*POSITION)
    depth: float = key("depth_m", _F("float", REQUIRED, 0.0, 12000.0, unit="m"))
    min_spacing: float = key("min_spacing_m", _F("float", 0.0, 0.0, 1e5, unit="m"))


@dataclass(frozen=True, kw_only=True)
class Formation:
    """Ring formation used by the Fisher-information maps (§3.3, §4.1).

    ``azimuth_step`` [rad] is None for the optimal formation of SPEC §4.
    """

    m: int = key("m", _F("int", 3, 1, 64))
    azimuth_step: float | None = key(
        "azimuth_step_deg",
        _F("float", None, 0.0, 360.0, lo_open=True, unit="deg", optional=True),
        si=_radians_or_none,
    )
    depth: float = key("depth_m", _F("float", 800.0, 0.0, 12000.0, unit="m"))
    horizontal_distance: float = key(
        "horizontal_distance_m", _F("float", 500.0, 0.0, 1e6, unit="m")
    )
    map_max_distance: float = key(
        "map_max_distance_m", _F("float", 3000.0, 0.0, 1e6, lo_open=True, unit="m")
    )
    map_max_depth: float = key(
        "map_max_depth_m", _F("float", 1000.0, 0.0, 12000.0, lo_open=True, unit="m")
    )
    map_points: int = key("map_points", _F("int", 301, 3, 10001))


@dataclass(frozen=True, kw_only=True)
class Planner:
    """Route planner settings (SPEC §6)."""

    mode: str = key("mode", _F("str", "avoid", choices=PLANNER_MODES))
    angle_samples: int = key("angle_samples", _F("int", 72, 4, 7200))
    r_m_policy: str = key("r_m_policy", _F("str", "argmax", choices=RM_POLICIES))
    det_fraction: float = key(
        "det_fraction", _F("float", 0.5, 0.0, 1.0, lo_open=True, hi_open=True)
    )
    crlb_limit: float = key("crlb_limit_m", _F("float", 10.0, 0.0, 1e6, lo_open=True, unit="m"))
    sample_step: float = key("sample_step_m", _F("float", 0.1, 0.0, 1e4, lo_open=True, unit="m"))


@dataclass(frozen=True, kw_only=True)
class MonteCarlo:
    """Monte Carlo settings (SPEC §7)."""

    samples: int = key("samples", _F("int", 500, 2, 10**10))
    estimator: str = key("estimator", _F("str", "known-depth", choices=ESTIMATORS))
    m_values: tuple[int, ...] = key("m_values", _F("int_list", [1, 2, 3, 4], 1, 64), si=tuple)
    depth: float = key("depth_m", _F("float", 800.0, 0.0, 12000.0, lo_open=True, unit="m"))
    horizontal_distances: tuple[float, ...] = key(
        "horizontal_distances_m",
        _F("float_list", [float(p) for p in range(0, 3001, 250)], 0.0, 1e6, unit="m"),
        si=tuple,
    )
    seed: int = key("seed", _F("int", 0, 0, 2**63 - 1))
    chunk_samples: int = key("chunk_samples", _F("int", 1_000_000, 1000, 10**9))


def _waypoints(east: list[float], north: list[float]) -> tuple[tuple[float, float], ...]:
    return tuple(zip(east, north, strict=True))


@dataclass(frozen=True, kw_only=True)
class Mission:
    """Time-stepped mission of :mod:`usblkit.mission` (SI units; see docs/mission.md).

    ``waypoints`` (n, 2) [m] are offsets (east, north) of the formation from the scenario's AUV
    positions, followed at ``formation_speed`` [m/s]; each AUV circles its moving task point at
    ``circle_radius`` [m] with ``circle_speed`` [m/s]. Dead reckoning: position random walk
    ``dr_random_walk`` [m/√s], DVL velocity bias of initial σ ``dvl_bias`` [m/s] drifting as a
    random walk ``dvl_bias_walk`` [m/s/√s]. TDMA: ``guard_time`` [s] after each reply or
    timeout; per-reply log-normal fading σ ``fading`` [dB]; ``communication_range`` [m] (None:
    the link budget's r_c). The USV re-plans when the formation moved ``replan_distance`` [m].
    """

    duration: float = key("duration_s", _F("float", 7200.0, 0.0, 1e7, lo_open=True, unit="s"))
    time_step: float = key("time_step_s", _F("float", 1.0, 0.0, 3600.0, lo_open=True, unit="s"))
    formation_speed: float = key("formation_speed_m_s", _F("float", 0.5, 0.0, 20.0, unit="m/s"))
    waypoints: tuple[tuple[float, float], ...] = keys(
        ("waypoints_east_m", _F("float_list", [0.0], -1e6, 1e6, unit="m")),
        ("waypoints_north_m", _F("float_list", [0.0], -1e6, 1e6, unit="m")),
        si=_waypoints,
    )
    circle_radius: float = key("circle_radius_m", _F("float", 5.0, 0.0, 1e4, unit="m"))
    circle_speed: float = key("circle_speed_m_s", _F("float", 1.0, 0.0, 20.0, unit="m/s"))
    dr_random_walk: float = key(
        "dr_random_walk_m_per_sqrt_s", _F("float", 0.02, 0.0, 10.0, unit="m/sqrt(s)")
    )
    dvl_bias: float = key("dvl_bias_m_s", _F("float", 0.01, 0.0, 10.0, unit="m/s"))
    dvl_bias_walk: float = key(
        "dvl_bias_walk_m_s_per_sqrt_s", _F("float", 1e-4, 0.0, 1.0, unit="m/s/sqrt(s)")
    )
    initial_position_sigma: float = key(
        "initial_position_sigma_m", _F("float", 5.0, 0.0, 1e5, lo_open=True, unit="m")
    )
    guard_time: float = key("guard_time_s", _F("float", 0.2, 0.0, 3600.0, lo_open=True, unit="s"))
    fading: float = key("fading_db", _F("float", 3.0, 0.0, 100.0, unit="dB"))
    communication_range: float | None = key(
        "communication_range_m",
        _F("float", None, 0.0, 1e8, lo_open=True, unit="m", optional=True),
    )
    replan_distance: float = key(
        "replan_distance_m", _F("float", 100.0, 0.0, 1e6, lo_open=True, unit="m")
    )
    plan_angle_samples: int = key("plan_angle_samples", _F("int", 12, 4, 7200))
    standoff: float = key("standoff_m", _F("float", 0.0, 0.0, 1e5, unit="m"))
    seed: int = key("seed", _F("int", 0, 0, 2**63 - 1))
    # guidance beyond the paper (docs/guidance.md)
    guidance: str = key("guidance", _F("str", "tour", choices=GUIDANCES))
    formation_policy: str = key("formation_policy", _F("str", "fixed", choices=FORMATION_POLICIES))
    decision_interval: float = key(
        "decision_interval_s", _F("float", 10.0, 0.0, 3600.0, lo_open=True, unit="s")
    )
    horizon: float = key("horizon_s", _F("float", 60.0, 0.0, 3600.0, lo_open=True, unit="s"))
    rearrangement_rate: float = key(
        "rearrangement_rate_deg_s",
        _F("float", 0.5, 0.0, 360.0, unit="deg/s"),
        si=math.radians,
    )
    #: the EKF's measurement model at sea: rays traced through the profile, or straight
    ekf_ray_model: str = key("ekf_ray_model", _F("str", "ray-traced", choices=RAY_MODELS))


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A validated scenario in SI units. ``data`` is the validated TOML content (edge units)."""

    name: str = key("name", _F("str", ""))
    description: str = key("description", _F("str", ""))
    origin: Origin = section("origin", Origin)
    environment: Environment = section("environment", Environment)
    sonar: Sonar = section("sonar", Sonar)
    usbl: Usbl = section("usbl", Usbl)
    usv: Usv = section("usv", Usv)
    formation: Formation = section("formation", Formation)
    planner: Planner = section("planner", Planner)
    montecarlo: MonteCarlo = section("montecarlo", MonteCarlo)
    mission: Mission = section("mission", Mission)
    auvs: tuple[Auv, ...] = tables("auv", Auv, "AUV")
    source: str
    data: Mapping[str, Any] = field(repr=False, compare=False)

    # -- convenience views for the model functions ------------------------------------------
    @property
    def geodetic_origin(self) -> Any:
        """The local frame's :class:`usblkit.geodesy.GeodeticOrigin`, None without [origin]."""
        return self.origin.geodetic()

    def link_budget(self) -> LinkBudget:
        """The sonar equation's inputs: ``[sonar]`` and the ``[environment]`` noise."""
        s, e = self.sonar, self.environment
        return LinkBudget(
            source_level=s.source_level, target_strength=s.target_strength,
            n_transducers=s.n_transducers, detection_threshold=s.detection_threshold,
            frequency=s.frequency, wind_speed=e.wind_speed, shipping=e.shipping,
            bandwidth=s.bandwidth, spreading=s.spreading,
        )  # fmt: skip

    def array(self) -> UsblArray:
        """The USBL array: [sonar] frequency, [usbl] spacing, [environment] sound_speed."""
        return UsblArray(
            frequency=self.sonar.frequency,
            spacing=self.usbl.spacing,
            sound_speed=self.environment.sound_speed,
        )

    def sound_speed_profile(self) -> SoundSpeedProfile:
        """The water: ``[environment].sound_speed_profile``, or isovelocity at sound_speed."""
        from usblkit.profiles import load_profile

        env = self.environment
        spec = env.sound_speed_profile
        water = load_profile(spec) if spec else SoundSpeedProfile.isovelocity(env.sound_speed)
        try:
            return replace(water, arrival=env.arrival, bottom_depth=env.bottom_depth or None)
        except ValueError as exc:
            raise ScenarioError(f"[environment] bottom_depth_m: {exc}") from None

    def installation(self) -> Installation:
        """The array's mounting: ``[usbl]`` misalignment and lever arm."""
        return Installation(misalignment=self.usbl.misalignment, lever_arm=self.usbl.lever_arm)

    def noise(self) -> MeasurementNoise:
        """The measurement noise, paper and at sea: ``[usbl]`` phase, timing, depth, GPS,
        heading and sound-speed bias, ``[usv]`` roll/pitch, ``[usbl]`` misalignment residual and
        ``[environment]`` profile offset σ."""
        u = self.usbl
        return MeasurementNoise(
            phase=u.phase_noise,
            timing=u.timing_noise,
            depth=u.depth_noise,
            gps=u.gps_noise,
            heading=u.heading_noise,
            sound_speed_error=u.sound_speed_error,
            roll_pitch=self.usv.roll_pitch_noise,
            misalignment=u.misalignment_residual,
            sound_speed=self.environment.sound_speed_uncertainty,
        )

    @property
    def at_sea(self) -> bool:
        """True when anything beyond the paper's water and array is switched on."""
        u, v = self.usbl, self.usv
        return bool(
            self.environment.sound_speed_profile
            or any(u.misalignment)
            or any(u.lever_arm)
            or v.roll_pitch_noise
            or v.roll_amplitude
            or v.pitch_amplitude
        )

    def circles(self) -> FloatArray:
        """(k, 3) array of AUV (x, y, r̂_k) [m] for the route planner."""
        return np.array([[a.x, a.y, a.min_spacing] for a in self.auvs], dtype=float).reshape(-1, 3)

    def to_dict(self) -> dict[str, Any]:
        """The validated scenario content, in the file's edge units (for provenance)."""
        return copy.deepcopy(dict(self.data))

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with ``{"section.key": value}`` overrides applied and re-validated.

        ``None`` values are ignored, so CLI options that were not given can be passed as is.
        Every key is re-validated; the checks of the whole file (AUVs within the detection
        range, :data:`usblkit.scenario.load.SCENARIO_CHECKS`) are not repeated, so that
        ``link-budget`` can explore a weaker link than the file's AUVs need.
        """
        from usblkit.scenario.load import build

        data = self.to_dict()
        for dotted, value in overrides.items():
            if value is None:
                continue
            section_name, _, key_name = dotted.partition(".")
            if section_name not in SECTIONS or not key_name or section_name == "auv":
                # [[auv]] is an array of tables: no "auv.key" names one value
                raise ScenarioError(f"unknown override {dotted!r}")
            data.setdefault(section_name, {})[key_name] = value
        return build(data, source=self.source, whole_file_checks=False)


def _rules_of(cls: type) -> dict[str, FieldRule]:
    return {k: rule for _, spec in specs(cls) for k, rule in spec.rules}


#: Rules of every key, per table (edge units), read off the dataclass fields above.
SECTIONS: dict[str, dict[str, FieldRule]] = {
    **{
        spec.name: _rules_of(spec.cls)
        for _, spec in specs(Scenario)
        if spec.kind == "section" and spec.cls is not None
    },
    "pose": _rules_of(Pose),
    "auv": _rules_of(Auv),
}


def field_rule(section: str, key: str) -> FieldRule:
    """The rule of ``[section].key`` (edge units), e.g. ``field_rule("formation", "m")``."""
    try:
        return SECTIONS[section][key]
    except KeyError:
        raise KeyError(f"no scenario key [{section}].{key}") from None
