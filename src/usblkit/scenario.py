"""Scenario files: TOML -> validated, frozen dataclasses in SI units.

This is the one place where the edge units of a scenario file (degrees, kHz, ...) become the SI
units and radians of the API. Every key carries its unit in its name (``frequency_khz``,
``heading_deg``); the dataclass attribute drops it (``Sonar.frequency`` in Hz).

Validation happens on load: an unknown section or key, a value of the wrong type or a value out
of its allowed range raises :class:`ScenarioError` whose message names the key, the value and the
allowed range. The declarative field tables below are the single source of those rules; the CLI
applies its flags through :meth:`Scenario.with_overrides`, which re-validates.

Presets ship as package data in ``usblkit/presets/*.toml``.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.vocab import ESTIMATORS, PLANNER_MODES, RM_POLICIES, SIGMA_MODELS

__all__ = [
    "Auv",
    "Environment",
    "FieldRule",
    "Formation",
    "Mission",
    "MonteCarlo",
    "Planner",
    "Pose",
    "Scenario",
    "ScenarioError",
    "Sonar",
    "Usbl",
    "Usv",
    "field_rule",
    "list_presets",
    "load_scenario",
    "loads",
]


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the key and allowed range."""


# --------------------------------------------------------------------------------------------
# Declarative field rules
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Field:
    kind: str  # "float" | "int" | "str" | "float_list" | "int_list"
    default: Any = None  # None: required
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    unit: str = ""
    optional: bool = False  # may be absent with no default (None)

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        left = "(" if self.lo_open or math.isinf(self.lo) else "["
        right = ")" if self.hi_open or math.isinf(self.hi) else "]"
        what = {"int": "an integer", "int_list": "a list of integers"}.get(self.kind, "a number")
        if self.kind == "float_list":
            what = "a list of numbers"
        unit = f" {self.unit}" if self.unit else ""
        return f"{what} in {left}{self.lo:g}, {self.hi:g}{right}{unit}"

    def check(self, where: str, value: Any) -> Any:
        """Validate ``value`` (reported as ``where``); return it as int, float, str or list."""
        return _check_value(where, value, self)


FieldRule = _Field
"""The validation rule of one scenario key (public name, for other spec files to reuse)."""

_REQUIRED = object()

_SECTIONS: dict[str, dict[str, _Field]] = {
    "environment": {
        "sound_speed_m_s": _Field("float", 1500.0, 1300.0, 1800.0, unit="m/s"),
        "wind_speed_m_s": _Field("float", 0.2, 0.0, 60.0, unit="m/s"),
        "shipping": _Field("float", 0.5, 0.0, 1.0),
    },
    "sonar": {
        "source_level_db": _Field("float", 190.0, 0.0, 1000.0, unit="dB re 1 uPa at 1 m"),
        "target_strength_db": _Field("float", 3.0, -100.0, 100.0, unit="dB"),
        "detection_threshold_db": _Field("float", 10.0, -100.0, 100.0, unit="dB"),
        "frequency_khz": _Field("float", 10.0, 0.0, 1000.0, lo_open=True, unit="kHz"),
        "n_transducers": _Field("int", 5, 1, 10000),
        "bandwidth_hz": _Field("float", 1.0, 0.0, 1e7, lo_open=True, unit="Hz"),
        "spreading": _Field("float", 2.0, 0.0, 4.0, lo_open=True),
    },
    "usbl": {
        "spacing_m": _Field("float", 0.04, 0.0, 10.0, lo_open=True, unit="m"),
        "phase_noise_rad": _Field("float", 0.01, 0.0, math.pi, lo_open=True, unit="rad"),
        "sigma_model": _Field("str", "constant", choices=SIGMA_MODELS),
        "snr_samples": _Field("int", 100, 1, 10**9),
        "timing_noise_s": _Field("float", 0.0, 0.0, 1.0, unit="s"),
        "depth_noise_m": _Field("float", 0.0, 0.0, 1000.0, unit="m"),
        "gps_noise_m": _Field("float", 0.0, 0.0, 1000.0, unit="m"),
        "heading_noise_deg": _Field("float", 0.0, 0.0, 180.0, unit="deg"),
        "sound_speed_error_m_s": _Field("float", 0.0, -300.0, 300.0, unit="m/s"),
        "turnaround_delay_s": _Field("float", 0.0, 0.0, 100.0, unit="s"),
    },
    "usv": {
        "turning_radius_m": _Field("float", 3.0, 0.0, 1e5, lo_open=True, unit="m"),
        "speed_m_s": _Field("float", 2.0, 0.0, 100.0, lo_open=True, unit="m/s"),
    },
    "pose": {
        "x_m": _Field("float", _REQUIRED, unit="m"),
        "y_m": _Field("float", _REQUIRED, unit="m"),
        "heading_deg": _Field("float", None, -360.0, 360.0, unit="deg", optional=True),
        "course_deg": _Field("float", None, -360.0, 360.0, unit="deg", optional=True),
    },
    "auv": {
        "name": _Field("str", "", optional=True),
        "x_m": _Field("float", _REQUIRED, unit="m"),
        "y_m": _Field("float", _REQUIRED, unit="m"),
        "depth_m": _Field("float", _REQUIRED, 0.0, 12000.0, unit="m"),
        "min_spacing_m": _Field("float", 0.0, 0.0, 1e5, unit="m"),
    },
    "formation": {
        "m": _Field("int", 3, 1, 64),
        "azimuth_step_deg": _Field(
            "float", None, 0.0, 360.0, lo_open=True, unit="deg", optional=True
        ),
        "depth_m": _Field("float", 800.0, 0.0, 12000.0, unit="m"),
        "horizontal_distance_m": _Field("float", 500.0, 0.0, 1e6, unit="m"),
        "map_max_distance_m": _Field("float", 3000.0, 0.0, 1e6, lo_open=True, unit="m"),
        "map_max_depth_m": _Field("float", 1000.0, 0.0, 12000.0, lo_open=True, unit="m"),
        "map_points": _Field("int", 301, 3, 10001),
    },
    "planner": {
        "mode": _Field("str", "avoid", choices=PLANNER_MODES),
        "angle_samples": _Field("int", 72, 4, 7200),
        "r_m_policy": _Field("str", "argmax", choices=RM_POLICIES),
        "det_fraction": _Field("float", 0.5, 0.0, 1.0, lo_open=True, hi_open=True),
        "crlb_limit_m": _Field("float", 10.0, 0.0, 1e6, lo_open=True, unit="m"),
        "sample_step_m": _Field("float", 0.1, 0.0, 1e4, lo_open=True, unit="m"),
    },
    "montecarlo": {
        "samples": _Field("int", 500, 2, 10**10),
        "estimator": _Field("str", "known-depth", choices=ESTIMATORS),
        "m_values": _Field("int_list", [1, 2, 3, 4], 1, 64),
        "depth_m": _Field("float", 800.0, 0.0, 12000.0, lo_open=True, unit="m"),
        "horizontal_distances_m": _Field(
            "float_list", [float(p) for p in range(0, 3001, 250)], 0.0, 1e6, unit="m"
        ),
        "seed": _Field("int", 0, 0, 2**63 - 1),
        "chunk_samples": _Field("int", 1_000_000, 1000, 10**9),
    },
    "mission": {  # usblkit.mission: time-stepped USV-AUV mission (docs/mission.md)
        "duration_s": _Field("float", 7200.0, 0.0, 1e7, lo_open=True, unit="s"),
        "time_step_s": _Field("float", 1.0, 0.0, 3600.0, lo_open=True, unit="s"),
        "formation_speed_m_s": _Field("float", 0.5, 0.0, 20.0, unit="m/s"),
        "waypoints_east_m": _Field("float_list", [0.0], -1e6, 1e6, unit="m"),
        "waypoints_north_m": _Field("float_list", [0.0], -1e6, 1e6, unit="m"),
        "circle_radius_m": _Field("float", 5.0, 0.0, 1e4, unit="m"),
        "circle_speed_m_s": _Field("float", 1.0, 0.0, 20.0, unit="m/s"),
        "dr_random_walk_m_per_sqrt_s": _Field("float", 0.02, 0.0, 10.0, unit="m/sqrt(s)"),
        "dvl_bias_m_s": _Field("float", 0.01, 0.0, 10.0, unit="m/s"),
        "dvl_bias_walk_m_s_per_sqrt_s": _Field("float", 1e-4, 0.0, 1.0, unit="m/s/sqrt(s)"),
        "initial_position_sigma_m": _Field("float", 5.0, 0.0, 1e5, lo_open=True, unit="m"),
        "guard_time_s": _Field("float", 0.2, 0.0, 3600.0, lo_open=True, unit="s"),
        "fading_db": _Field("float", 3.0, 0.0, 100.0, unit="dB"),
        "communication_range_m": _Field(
            "float", None, 0.0, 1e8, lo_open=True, unit="m", optional=True
        ),
        "replan_distance_m": _Field("float", 100.0, 0.0, 1e6, lo_open=True, unit="m"),
        "plan_angle_samples": _Field("int", 12, 4, 7200),
        "standoff_m": _Field("float", 0.0, 0.0, 1e5, unit="m"),
        "seed": _Field("int", 0, 0, 2**63 - 1),
    },
}

_TOP_LEVEL = {"name": "str", "description": "str"}
_TABLE_SECTIONS = (
    "environment",
    "sonar",
    "usbl",
    "usv",
    "formation",
    "planner",
    "montecarlo",
    "mission",
)


def field_rule(section: str, key: str) -> FieldRule:
    """The rule of ``[section].key`` (edge units), e.g. ``field_rule("formation", "m")``."""
    try:
        return _SECTIONS[section][key]
    except KeyError:
        raise KeyError(f"no scenario key [{section}].{key}") from None


def _fail(where: str, value: Any, rule: _Field | str) -> ScenarioError:
    allowed = rule if isinstance(rule, str) else rule.describe()
    return ScenarioError(f"{where} = {value!r} is invalid: expected {allowed}")


def _check_number(where: str, value: Any, rule: _Field, integer: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(where, value, rule)
    if integer and not isinstance(value, int):
        raise _fail(where, value, rule)
    if isinstance(value, float) and not math.isfinite(value):
        raise _fail(where, value, rule)
    lo_bad = value <= rule.lo if rule.lo_open else value < rule.lo
    hi_bad = value >= rule.hi if rule.hi_open else value > rule.hi
    if lo_bad or hi_bad:
        raise _fail(where, value, rule)
    return value


def _check_value(where: str, value: Any, rule: _Field) -> Any:
    if rule.kind == "str":
        if not isinstance(value, str):
            raise _fail(where, value, "a string" if not rule.choices else rule)
        if rule.choices and value not in rule.choices:
            raise _fail(where, value, rule)
        return value
    if rule.kind in ("float", "int"):
        v = _check_number(where, value, rule, integer=rule.kind == "int")
        return float(v) if rule.kind == "float" else int(v)
    if rule.kind in ("float_list", "int_list"):
        if not isinstance(value, list) or not value:
            raise _fail(where, value, rule)
        integer = rule.kind == "int_list"
        out = [_check_number(f"{where}[{i}]", v, rule, integer) for i, v in enumerate(value)]
        return [int(v) for v in out] if integer else [float(v) for v in out]
    raise AssertionError(rule.kind)  # pragma: no cover


def _validate_table(where: str, table: Any, rules: Mapping[str, _Field]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table; got {table!r}")
    unknown = sorted(set(table) - set(rules))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key {unknown[0]!r}; allowed keys: {', '.join(sorted(rules))}"
        )
    out: dict[str, Any] = {}
    for key, rule in rules.items():
        if key in table:
            out[key] = _check_value(f"{where}.{key}", table[key], rule)
        elif rule.default is _REQUIRED:
            raise ScenarioError(f"{where}.{key} is required ({rule.describe()})")
        else:
            out[key] = copy.deepcopy(rule.default)
    return out


# --------------------------------------------------------------------------------------------
# Frozen SI dataclasses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Environment:
    """Water and weather. sound_speed [m/s], wind_speed [m/s], shipping activity [0, 1]."""

    sound_speed: float
    wind_speed: float
    shipping: float


@dataclass(frozen=True)
class Sonar:
    """Active sonar of Eq. (1). Levels [dB], frequency [Hz], bandwidth [Hz]."""

    source_level: float
    target_strength: float
    detection_threshold: float
    frequency: float
    n_transducers: int
    bandwidth: float
    spreading: float


@dataclass(frozen=True)
class Usbl:
    """Orthogonal five-element USBL array and its noise (SPEC §2). SI units, radians."""

    spacing: float
    phase_noise: float
    sigma_model: str
    snr_samples: int
    timing_noise: float
    depth_noise: float
    gps_noise: float
    heading_noise: float
    sound_speed_error: float
    turnaround_delay: float


@dataclass(frozen=True)
class Pose:
    """A planar pose: x, y [m], heading [rad] counter-clockwise from +x (math yaw)."""

    x: float
    y: float
    heading: float

    def as_array(self) -> FloatArray:
        """(3,) array (x, y, heading)."""
        return np.array([self.x, self.y, self.heading])


@dataclass(frozen=True)
class Usv:
    """The surface vehicle: turning radius r_s [m], speed [m/s], start and goal poses."""

    turning_radius: float
    speed: float
    start: Pose | None
    goal: Pose | None


@dataclass(frozen=True)
class Auv:
    """One AUV: position x, y [m], depth [m] (positive down), mission minimum spacing r̂ [m]."""

    x: float
    y: float
    depth: float
    min_spacing: float
    name: str = ""


@dataclass(frozen=True)
class Formation:
    """Ring formation used by the Fisher-information maps (§3.3, §4.1).

    ``azimuth_step`` [rad] is None for the optimal formation of SPEC §4.
    """

    m: int
    azimuth_step: float | None
    depth: float
    horizontal_distance: float
    map_max_distance: float
    map_max_depth: float
    map_points: int


@dataclass(frozen=True)
class Planner:
    """Route planner settings (SPEC §6)."""

    mode: str
    angle_samples: int
    r_m_policy: str
    det_fraction: float
    crlb_limit: float
    sample_step: float


@dataclass(frozen=True)
class MonteCarlo:
    """Monte Carlo settings (SPEC §7)."""

    samples: int
    estimator: str
    m_values: tuple[int, ...]
    depth: float
    horizontal_distances: tuple[float, ...]
    seed: int
    chunk_samples: int


@dataclass(frozen=True)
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
    seed: int


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units. ``data`` is the validated TOML content (edge units)."""

    name: str
    description: str
    environment: Environment
    sonar: Sonar
    usbl: Usbl
    usv: Usv
    auvs: tuple[Auv, ...]
    formation: Formation
    planner: Planner
    montecarlo: MonteCarlo
    mission: Mission
    source: str
    data: Mapping[str, Any] = field(repr=False, compare=False)

    # -- convenience views for the model functions ------------------------------------------
    def link_budget_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :func:`usblkit.acoustics.echo_margin` and friends."""
        s, e = self.sonar, self.environment
        return {
            "source_level": s.source_level,
            "target_strength": s.target_strength,
            "n_transducers": s.n_transducers,
            "detection_threshold": s.detection_threshold,
            "frequency": s.frequency,
            "wind_speed": e.wind_speed,
            "shipping": e.shipping,
            "bandwidth": s.bandwidth,
            "spreading": s.spreading,
        }

    def array_kwargs(self) -> dict[str, float]:
        """``frequency``, ``spacing``, ``sound_speed`` for the USBL and Fisher functions."""
        return {
            "frequency": self.sonar.frequency,
            "spacing": self.usbl.spacing,
            "sound_speed": self.environment.sound_speed,
        }

    def circles(self) -> FloatArray:
        """(k, 3) array of AUV (x, y, r̂_k) [m] for the route planner."""
        return np.array([[a.x, a.y, a.min_spacing] for a in self.auvs], dtype=float).reshape(-1, 3)

    def to_dict(self) -> dict[str, Any]:
        """The validated scenario content, in the file's edge units (for provenance)."""
        return copy.deepcopy(dict(self.data))

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with ``{"section.key": value}`` overrides applied and re-validated.

        ``None`` values are ignored, so CLI options that were not given can be passed as is.
        """
        data = self.to_dict()
        for dotted, value in overrides.items():
            if value is None:
                continue
            section, _, key = dotted.partition(".")
            if section not in _SECTIONS or not key:
                raise ScenarioError(f"unknown override {dotted!r}")
            data.setdefault(section, {})[key] = value
        return _build(data, source=self.source)


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------


def _pose(where: str, table: Any) -> tuple[Pose, dict[str, Any]]:
    v = _validate_table(where, table, _SECTIONS["pose"])
    has_h, has_c = v["heading_deg"] is not None, v["course_deg"] is not None
    if has_h == has_c:
        raise ScenarioError(
            f"{where} needs exactly one of heading_deg (counter-clockwise from +x) or "
            "course_deg (compass, clockwise from north)"
        )
    heading = (
        math.radians(v["heading_deg"]) if has_h else math.pi / 2.0 - math.radians(v["course_deg"])
    )
    clean = {k: val for k, val in v.items() if val is not None}
    return Pose(v["x_m"], v["y_m"], heading), clean


def _build(raw: Mapping[str, Any], *, source: str) -> Scenario:
    allowed = set(_TABLE_SECTIONS) | {"auv"} | set(_TOP_LEVEL)
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ScenarioError(
            f"unknown section or key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )
    data: dict[str, Any] = {}
    for key in _TOP_LEVEL:
        value = raw.get(key, "")
        if not isinstance(value, str):
            raise _fail(key, value, "a string")
        data[key] = value
    v: dict[str, dict[str, Any]] = {}
    for section in _TABLE_SECTIONS:
        table = dict(raw.get(section, {})) if isinstance(raw.get(section, {}), dict) else None
        if table is None:
            raise ScenarioError(f"[{section}] must be a table; got {raw[section]!r}")
        poses: dict[str, Any] = {}
        if section == "usv":
            for which in ("start", "goal"):
                if which in table:
                    poses[which] = table.pop(which)
        v[section] = _validate_table(f"[{section}]", table, _SECTIONS[section])
        data[section] = dict(v[section])
        if section == "usv":
            for which, pt in poses.items():
                pose, clean = _pose(f"[usv.{which}]", pt)
                poses[which] = pose
                data["usv"][which] = clean
        if section == "formation" and v[section]["azimuth_step_deg"] is None:
            data[section].pop("azimuth_step_deg")
        if section == "usv":
            v[section]["_poses"] = poses
        if section == "mission" and v[section]["communication_range_m"] is None:
            data[section].pop("communication_range_m")

    auv_tables = raw.get("auv", [])
    if not isinstance(auv_tables, list):
        raise ScenarioError("[[auv]] must be an array of tables (write each AUV as [[auv]])")
    auvs = []
    data["auv"] = []
    for i, t in enumerate(auv_tables):
        a = _validate_table(f"[[auv]] #{i + 1}", t, _SECTIONS["auv"])
        auvs.append(Auv(a["x_m"], a["y_m"], a["depth_m"], a["min_spacing_m"], a["name"] or ""))
        data["auv"].append({k: val for k, val in a.items() if not (k == "name" and not val)})

    e, s, u, usv = v["environment"], v["sonar"], v["usbl"], v["usv"]
    f, p, mc = v["formation"], v["planner"], v["montecarlo"]
    frequency = s["frequency_khz"] * 1e3
    wavelength = e["sound_speed_m_s"] / frequency
    if u["spacing_m"] >= wavelength / 2.0:
        raise ScenarioError(
            f"[usbl].spacing_m = {u['spacing_m']!r} is invalid: expected a number in "
            f"(0, {wavelength / 2.0:g}) m, i.e. below half a wavelength c/(2f) at "
            f"{s['frequency_khz']:g} kHz, or the phase differences are ambiguous"
        )
    step = f["azimuth_step_deg"]
    ms = v["mission"]
    if len(ms["waypoints_east_m"]) != len(ms["waypoints_north_m"]):
        raise ScenarioError(
            f"[mission].waypoints_north_m has {len(ms['waypoints_north_m'])} entries but "
            f"waypoints_east_m has {len(ms['waypoints_east_m'])}: expected lists of equal length"
        )
    return Scenario(
        name=data["name"],
        description=data["description"],
        environment=Environment(e["sound_speed_m_s"], e["wind_speed_m_s"], e["shipping"]),
        sonar=Sonar(
            s["source_level_db"],
            s["target_strength_db"],
            s["detection_threshold_db"],
            frequency,
            s["n_transducers"],
            s["bandwidth_hz"],
            s["spreading"],
        ),
        usbl=Usbl(
            u["spacing_m"],
            u["phase_noise_rad"],
            u["sigma_model"],
            u["snr_samples"],
            u["timing_noise_s"],
            u["depth_noise_m"],
            u["gps_noise_m"],
            math.radians(u["heading_noise_deg"]),
            u["sound_speed_error_m_s"],
            u["turnaround_delay_s"],
        ),
        usv=Usv(
            usv["turning_radius_m"],
            usv["speed_m_s"],
            usv["_poses"].get("start"),
            usv["_poses"].get("goal"),
        ),
        auvs=tuple(auvs),
        formation=Formation(
            f["m"],
            None if step is None else math.radians(step),
            f["depth_m"],
            f["horizontal_distance_m"],
            f["map_max_distance_m"],
            f["map_max_depth_m"],
            f["map_points"],
        ),
        planner=Planner(
            p["mode"],
            p["angle_samples"],
            p["r_m_policy"],
            p["det_fraction"],
            p["crlb_limit_m"],
            p["sample_step_m"],
        ),
        montecarlo=MonteCarlo(
            mc["samples"],
            mc["estimator"],
            tuple(mc["m_values"]),
            mc["depth_m"],
            tuple(mc["horizontal_distances_m"]),
            mc["seed"],
            mc["chunk_samples"],
        ),
        mission=Mission(
            ms["duration_s"],
            ms["time_step_s"],
            ms["formation_speed_m_s"],
            tuple(zip(ms["waypoints_east_m"], ms["waypoints_north_m"], strict=True)),
            ms["circle_radius_m"],
            ms["circle_speed_m_s"],
            ms["dr_random_walk_m_per_sqrt_s"],
            ms["dvl_bias_m_s"],
            ms["dvl_bias_walk_m_s_per_sqrt_s"],
            ms["initial_position_sigma_m"],
            ms["guard_time_s"],
            ms["fading_db"],
            ms["communication_range_m"],
            ms["replan_distance_m"],
            ms["plan_angle_samples"],
            ms["standoff_m"],
            ms["seed"],
        ),
        source=source,
        data=data,
    )


def loads(text: str, *, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from TOML text."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source} is not valid TOML: {exc}") from None
    return _build(raw, source=source)


def list_presets() -> list[str]:
    """Names of the scenario presets shipped with the package."""
    root = resources.files("usblkit") / "presets"
    return sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml"))


def preset_text(name: str) -> str:
    """The TOML text of a preset (with its comments)."""
    if name not in list_presets():
        raise ScenarioError(
            f"unknown scenario {name!r}: not a file and not a preset; presets: "
            + ", ".join(list_presets())
        )
    return (resources.files("usblkit") / "presets" / f"{name}.toml").read_text(encoding="utf-8")


def load_scenario(name_or_path: str | Path = "paper") -> Scenario:
    """Load a preset by name, or a TOML file by path, and validate it."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario file {str(path)!r} does not exist")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"cannot read scenario file {str(path)!r}: {exc}") from None
        return loads(text, source=str(path))
    name = str(name_or_path)
    return loads(preset_text(name), source=f"preset:{name}")
