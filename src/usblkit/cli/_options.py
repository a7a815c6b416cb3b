"""One grammar for the CLI: every scenario knob has one flag, one help text, one range.

The same quantity has the same flag in every command (``--depth-m``, ``--horizontal-distance-m``,
``--phase-noise-rad`` ...): the flag is the scenario key with its unit suffix. Each help text
shows the unit, the allowed range and the default (the scenario's value; the ``paper`` preset's
is quoted). The ranges are the scenario's own rules (:func:`usblkit.scenario.field_rule`),
which validate the value; ``tests/test_cli_grammar.py`` checks that the two agree. A command
declares each knob once, as a parameter annotated with :func:`opt`; :func:`given` reads the
overrides of a call off those annotations.

Enumerations are the ``Literal`` types of :mod:`usblkit.vocab`, which Typer turns into choices;
the open ones (estimators, guidance and formation policies) are built from their registries'
names when a command is built (:data:`_OPEN_CHOICES`).

Standard library and Typer only: imported at start-up.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Annotated, Any, Literal, get_type_hints

import typer

from usblkit.policy_registry import FORMATION_POLICY_REGISTRY, GUIDANCE_REGISTRY
from usblkit.vocab import (
    ESTIMATOR_MODELS,
    ESTIMATORS,
    FORMATION_POLICIES,
    GUIDANCES,
    PlannerMode,
    RayModel,
    RmPolicy,
    profile_help,
)

__all__ = [
    "KNOBS",
    "ArrayDepthOpt",
    "Knob",
    "bounded",
    "check_number",
    "flag_for_key",
    "given",
    "number",
    "overrides",
]


@dataclass(frozen=True)
class Knob:
    """A CLI flag that overrides one scenario key."""

    flag: str
    key: str  # "section.key" of the scenario
    text: str
    unit: str = ""
    range: str = ""  # as the scenario rule prints it, e.g. "(0, 1000]"
    paper: str = ""  # the paper preset's value, for the help text

    def help(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        rng = f", in {self.range}" if self.range else ""
        return (
            f"{self.text}{unit}{rng}. Default: the scenario's [{self.key}] (paper: {self.paper})."
        )


KNOBS: dict[str, Knob] = {
    k.flag + "@" + k.key: k
    for k in (
        Knob("--m", "formation.m", "Number of AUVs m", "", "[1, 64]", "3"),
        Knob("--alpha-deg", "formation.azimuth_step_deg", "Bearing step α: AUV k at k·α", "deg",
             "(0, 360]", "optimal bearings"),
        Knob("--max-distance-m", "formation.map_max_distance_m", "Largest horizontal distance p",
             "m", "(0, 1e+06]", "3000"),
        Knob("--max-depth-m", "formation.map_max_depth_m", "Largest depth z", "m", "(0, 12000]",
             "1000"),
        Knob("--points", "formation.map_points", "Grid points per axis", "", "[3, 10001]", "301"),
        Knob("--depth-m", "formation.depth_m", "AUV depth z", "m", "[0, 12000]", "800"),
        Knob("--horizontal-distance-m", "formation.horizontal_distance_m",
             "USV-AUV horizontal distance p", "m", "[0, 1e+06]", "500"),
        Knob("--phase-noise-rad", "usbl.phase_noise_rad", "Phase noise σ", "rad",
             "(0, 3.14159]", "0.01"),
        Knob("--spacing-m", "usbl.spacing_m", "Array spacing d (below half a wavelength)", "m",
             "(0, 10]", "0.04"),
        Knob("--m", "montecarlo.m_values", "Formation size m (repeat for several)", "",
             "[1, 64]", "1 2 3 4"),
        Knob("--depth-m", "montecarlo.depth_m", "AUV depth z", "m", "(0, 12000]", "800"),
        Knob("--horizontal-distance-m", "montecarlo.horizontal_distances_m",
             "USV-AUV horizontal distance p (repeat for several)", "m", "[0, 1e+06]",
             "0, 250, ..., 3000"),
        Knob("--samples", "montecarlo.samples", "Monte Carlo samples per point", "",
             "[2, 1e+10]", "500"),
        Knob("--estimator", "montecarlo.estimator", "Position estimator (its bound)", "", "",
             "shared-offset"),
        Knob("--mode", "planner.mode", "avoid: never enter a circle; touch: touch each", "", "",
             "avoid"),
        Knob("--angle-samples", "planner.angle_samples", "Contact angles per circle", "",
             "[4, 7200]", "72"),
        Knob("--r-m-policy", "planner.r_m_policy", "Choice of r_m (argmax gives r_m = 0)", "",
             "", "argmax"),
        Knob("--duration-s", "mission.duration_s", "Mission length", "s", "(0, 1e+07]", "7200"),
        Knob("--source-level-db", "sonar.source_level_db", "Source level SL",
             "dB re 1 µPa at 1 m", "[0, 1000]", "500"),
        Knob("--frequency-khz", "sonar.frequency_khz", "Centre frequency f", "kHz",
             "[0.1, 1000]", "10"),
        Knob("--bandwidth-hz", "sonar.bandwidth_hz", "Noise bandwidth B", "Hz", "(0, 1e+07]",
             "1"),
        Knob("--spreading", "sonar.spreading", "Spreading factor k (2: spherical)", "",
             "(0, 4]", "2"),
        Knob("--wind-speed-m-s", "environment.wind_speed_m_s", "Wind speed w", "m/s",
             "[0, 60]", "0.2"),
        Knob("--shipping", "environment.shipping", "Shipping activity ζ", "", "[0, 1]", "0.5"),
        Knob("--sound-speed-profile", "environment.sound_speed_profile",
             f"Water at sea: {profile_help()}", "", "",
             "isovelocity at [environment].sound_speed_m_s"),
        Knob("--ekf-ray-model", "mission.ekf_ray_model",
             "The EKF's rays at sea: ray-traced, or straight (the paper's)", "", "", "ray-traced"),
        Knob("--guidance", "mission.guidance",
             "USV guidance: " + GUIDANCE_REGISTRY.describe(), "", "", "tour"),
        Knob("--formation-policy", "mission.formation_policy",
             "Formation: " + FORMATION_POLICY_REGISTRY.describe(), "", "", "fixed"),
        Knob("--timing-noise-s", "usbl.timing_noise_s", "Round-trip time σ", "s", "[0, 1]", "0"),
        Knob("--heading-noise-deg", "usbl.heading_noise_deg", "Heading σ", "deg", "[0, 180]",
             "0"),
        Knob("--roll-pitch-noise-deg", "usv.roll_pitch_noise_deg", "Roll and pitch σ", "deg",
             "[0, 45]", "0"),
        Knob("--misalignment-residual-deg", "usbl.misalignment_residual_deg",
             "Misalignment σ per axis", "deg", "[0, 45]", "0"),
        Knob("--sound-speed-uncertainty-m-s", "environment.sound_speed_uncertainty_m_s",
             "Sound-speed profile offset σ", "m/s", "[0, 100]", "0"),
    )
}  # fmt: skip


def _knob(flag: str, key: str) -> Knob:
    return KNOBS[flag + "@" + key]


def opt(flag: str, key: str, **kw: Any) -> Any:
    """The ``typer.Option`` of a knob (its flag, help text with unit, range and default).

    The option carries its scenario key (``scenario_key``), which :func:`given` reads.
    """
    option = typer.Option(flag, help=_knob(flag, key).help(), show_default=False, **kw)
    option.scenario_key = key
    return option


def given(command: Callable[..., Any], arguments: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario overrides of a call of ``command``: ``{"section.key": value}``.

    The knobs are the parameters of ``command`` annotated with :func:`opt`, so that each is
    declared once, in the signature; ``arguments`` are the call's (a command passes its
    ``locals()`` before it assigns any). The knobs the user did not give are dropped.
    """
    values = {}
    for name, hint in get_type_hints(command, include_extras=True).items():
        for meta in getattr(hint, "__metadata__", ()):
            key = getattr(meta, "scenario_key", None)
            if key is not None and name in arguments:
                values[key] = arguments[name]
    return overrides(values)


def flag_for_key(key: str) -> str | None:
    """The flag that sets scenario key ``section.key`` (``None`` if no flag does)."""
    for k in KNOBS.values():
        if k.key == key:
            return k.flag
    return None


def overrides(values: Mapping[str, Any]) -> dict[str, Any]:
    """Drop the knobs the user did not give (``None`` or empty lists)."""
    return {k: v for k, v in values.items() if v is not None and v != []}


# Annotated option types shared by the commands --------------------------------------------
MOpt = Annotated[int | None, opt("--m", "formation.m")]


def number(
    text: str,
    lo: float,
    hi: float,
    unit: str,
    default: float | str | None,
    *,
    lo_open: bool = False,
) -> Any:
    """A command's own numeric option (not a scenario knob), its range stated once: the help
    shows the unit, the range ``lo..hi`` (``lo`` excluded with ``lo_open``) and the default (a
    number, a phrase, or ``None``), and the option's callback checks the value against the same
    range (:func:`check_number`: one line naming the flag, the range and the value)."""
    shown = "none" if default is None else default if isinstance(default, str) else f"{default:g}"
    excluded = f", {lo:g} excluded" if lo_open else ""

    def check(ctx: Any, param: Any, value: float | None) -> float | None:
        error = None if value is None else _range_error(value, lo, hi, unit, lo_open)
        if error is not None:  # shown as "Invalid value for '--flag': must be in ...; got ..."
            raise typer.BadParameter(error)
        return value

    return typer.Option(help=f"{text} [{unit}], {lo:g}..{hi:g}{excluded} (default {shown}).",
                        show_default=False, callback=check)  # fmt: skip


def bounded(
    flag: str, text: str, lo: float, hi: float, unit: str = "", note: str = "", **kw: Any
) -> Any:
    """A numeric option that Typer checks against ``[lo, hi]`` (``min``/``max``), with the same
    range in its help: ``"{text} [{unit}], {lo}..{hi} ({note})."``; ``kw`` go to
    ``typer.Option`` (``show_default`` is on unless given)."""
    shown_unit = f" [{unit}]" if unit else ""
    shown_note = f" ({note})" if note else ""
    return typer.Option(
        flag, min=float(lo), max=float(hi), help=f"{text}{shown_unit}, {lo:g}..{hi:g}{shown_note}.",
        **{"show_default": True, **kw},
    )  # fmt: skip


def _range_error(value: float, lo: float, hi: float, unit: str, lo_open: bool) -> str | None:
    """ "must be in (lo, hi] unit; got value" unless ``value`` is finite and in the range."""
    if math.isfinite(value) and value <= hi and (value > lo if lo_open else value >= lo):
        return None
    left = "(" if lo_open else "["
    unit = f" {unit}" if unit and unit != "1" else ""
    return f"must be in {left}{lo:g}, {hi:g}]{unit}; got {value:g}"


def check_number(
    flag: str, value: float | None, lo: float, hi: float, unit: str, *, lo_open: bool = False
) -> None:
    """Raise ``ValueError`` (one line: flag, range, unit, value) unless ``value`` is finite and
    in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``); ``None`` (not given) passes."""
    error = None if value is None else _range_error(value, lo, hi, unit, lo_open)
    if error is not None:
        raise ValueError(f"{flag} {error}")


PhaseNoiseOpt = Annotated[float | None, opt("--phase-noise-rad", "usbl.phase_noise_rad")]
#: the array's depth in the at-sea commands (rays, error-budget); each also checks it against
#: its profile's depths
ArrayDepthOpt = Annotated[
    float | None, number("Array depth", 0, 12000, "m", "from the scenario's lever arm")
]
SpacingOpt = Annotated[float | None, opt("--spacing-m", "usbl.spacing_m")]
ModeOpt = Annotated[PlannerMode | None, opt("--mode", "planner.mode")]
RmPolicyOpt = Annotated[RmPolicy | None, opt("--r-m-policy", "planner.r_m_policy")]
ProfileOpt = Annotated[str | None, opt("--sound-speed-profile", "environment.sound_speed_profile")]
RayModelOpt = Annotated[RayModel | None, opt("--ekf-ray-model", "mission.ekf_ray_model")]


def _choices(names: Sequence[str]) -> Any:
    """``Literal[...]`` of a registry's names as they are now (Typer turns it into choices)."""
    return Literal[tuple(names)]


def _choice_enum(kind: str, names: Sequence[str]) -> Any:
    """A ``StrEnum`` of a registry's names as they are now (a repeatable option's choices:
    Typer takes ``list`` of an enum, not of a ``Literal``); its members equal the names."""
    return StrEnum(kind, {name: name for name in names})


def _estimator_option() -> Any:
    """The ``--estimator`` knob, its help naming the registered estimators and what each is."""
    knob = _knob("--estimator", "montecarlo.estimator")
    text = f"{knob.text}: {ESTIMATOR_MODELS.describe(ESTIMATORS)}"
    option = typer.Option(
        knob.flag, help=dataclasses.replace(knob, text=text).help(), show_default=False
    )
    option.scenario_key = knob.key
    return option


#: The option types whose choices are a registry's names (estimators, guidance and formation
#: policies): built when a command reads them (PEP 562 ``__getattr__``; Typer reads a
#: command's annotations each time it builds the command), so an entry registered after
#: start-up is a valid choice and shows in ``--help``. A command annotates with
#: ``_options.GuidanceOpt`` (attribute access, so that the lookup reaches this module).
_OPEN_CHOICES: dict[str, Callable[[], Any]] = {
    "EstimatorOpt": lambda: Annotated[_choices(ESTIMATORS) | None, _estimator_option()],
    "GuidanceOpt": lambda: Annotated[
        _choices(GUIDANCES) | None, opt("--guidance", "mission.guidance")
    ],
    "FormationPolicyOpt": lambda: Annotated[
        _choices(FORMATION_POLICIES) | None,
        opt("--formation-policy", "mission.formation_policy"),
    ],
    "GuidancesOpt": lambda: Annotated[
        list[_choice_enum("Guidance", GUIDANCES)] | None,  # type: ignore[misc]
        typer.Option(
            "--guidance",
            help="Guidance policies compared (repeatable; default: every registered one: "
            + GUIDANCE_REGISTRY.describe()
            + ").",
            show_default=False,
        ),
    ],
    "FormationPoliciesOpt": lambda: Annotated[
        list[_choice_enum("FormationPolicy", FORMATION_POLICIES)] | None,  # type: ignore[misc]
        typer.Option(
            "--formation-policy",
            help="Formation policies (repeatable; default: every registered one on the first "
            "scenario, fixed on the others): " + FORMATION_POLICY_REGISTRY.describe() + ".",
            show_default=False,
        ),
    ],
}

if TYPE_CHECKING:
    EstimatorOpt = Annotated[str | None, typer.Option()]
    GuidanceOpt = Annotated[str | None, typer.Option()]
    FormationPolicyOpt = Annotated[str | None, typer.Option()]
    GuidancesOpt = Annotated[list[str] | None, typer.Option()]
    FormationPoliciesOpt = Annotated[list[str] | None, typer.Option()]


def __getattr__(name: str) -> Any:
    """The option types of :data:`_OPEN_CHOICES`, with the registries' names of now."""
    try:
        return _OPEN_CHOICES[name]()
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
