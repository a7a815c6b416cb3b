"""Loading a scenario: TOML -> validate every table -> cross-checks -> geodetic positions to
local metres -> SI dataclasses.

The stages read the field table off the dataclasses of :mod:`usblkit.scenario.model`
(:func:`usblkit.scenario.fields.specs`), so none of them names a section or a key, except the
cross-checks between keys (:data:`CHECKS`), which are plain functions of the validated data.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from usblkit.scenario.fields import Alternative, Spec, specs
from usblkit.scenario.model import MAX_COORDINATE, Scenario
from usblkit.scenario.presets import list_presets, preset_text
from usblkit.scenario.rules import FieldRule, ScenarioError, check_value, validate_keys

__all__ = [
    "CHECKS",
    "build",
    "list_presets",
    "load_scenario",
    "loads",
    "preset_text",
    "read_text_file",
    "resolve_positions",
]


# -- stage 1: validate (edge units) ------------------------------------------------------------
def _key_rules(cls: type) -> dict[str, FieldRule]:
    return {k: rule for _, spec in specs(cls) for k, rule in spec.rules}


def _given(alt: Alternative, values: Mapping[str, Any]) -> bool:
    return any(values[k] is not None for k, _ in alt.keys)


def _check_one_of(where: str, spec: Spec, values: Mapping[str, Any]) -> None:
    """Exactly one alternative of an either/or field is given, and all of its keys."""
    given = [alt for alt in spec.alternatives if _given(alt, values)]
    if len(given) != 1:
        forms = " or ".join(
            ", ".join(k for k, _ in alt.keys) + (f" ({alt.meaning})" if alt.meaning else "")
            for alt in spec.alternatives
        )
        raise ScenarioError(f"{where} needs exactly one of {forms}")
    missing = [k for k, _ in given[0].keys if values[k] is None]
    if missing:
        names = ", ".join(k for k, _ in given[0].keys)
        raise ScenarioError(f"{where}.{missing[0]} is required with {names}")


def validate_table(cls: type, table: Any, where: str) -> dict[str, Any]:
    """Validated content (edge units) of a table that builds ``cls``; unset optionals left out."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table; got {table!r}")
    own = dict(table)
    nested = {
        spec.name: (spec, own.pop(spec.name))
        for _, spec in specs(cls)
        if spec.kind == "table" and spec.name in own
    }
    rules = _key_rules(cls)
    values = validate_keys(where, own, rules)
    for _, spec in specs(cls):
        if spec.kind == "one_of":
            _check_one_of(where, spec, values)
    out = {k: v for k, v in values.items() if not (rules[k].optional and v in (None, ""))}
    for name, (spec, sub) in nested.items():
        assert spec.cls is not None
        out[name] = validate_table(spec.cls, sub, f"{where[:-1]}.{name}]")
    return out


def _validate_tables(spec: Spec, items: Any) -> list[dict[str, Any]]:
    if not isinstance(items, list):
        raise ScenarioError(
            f"[[{spec.name}]] must be an array of tables (write each {spec.label} as "
            f"[[{spec.name}]])"
        )
    assert spec.cls is not None
    return [validate_table(spec.cls, t, f"[[{spec.name}]] #{i + 1}") for i, t in enumerate(items)]


def validate(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a whole scenario file's content; return it in edge units with defaults filled."""
    root = list(specs(Scenario))
    allowed = {k for _, s in root for k, _ in s.rules} | {s.name for _, s in root if s.name}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ScenarioError(
            f"unknown section or key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}"
        )
    data: dict[str, Any] = {}
    for _, spec in root:
        if spec.kind == "keys":
            for k, rule in spec.keys:
                data[k] = check_value(k, raw.get(k, rule.default), rule)
        elif spec.kind == "section":
            assert spec.cls is not None
            data[spec.name] = validate_table(spec.cls, raw.get(spec.name, {}), f"[{spec.name}]")
        elif spec.kind == "tables":
            data[spec.name] = _validate_tables(spec, raw.get(spec.name, []))
    return data


# -- stage 2: checks between keys --------------------------------------------------------------
def _spacing_below_half_wavelength(data: Mapping[str, Any]) -> None:
    e, s, u = data["environment"], data["sonar"], data["usbl"]
    wavelength = e["sound_speed_m_s"] / (s["frequency_khz"] * 1e3)
    if u["spacing_m"] >= wavelength / 2.0:
        raise ScenarioError(
            f"[usbl].spacing_m = {u['spacing_m']!r} is invalid: expected a number in "
            f"(0, {wavelength / 2.0:g}) m, i.e. below half a wavelength c/(2f) at "
            f"{s['frequency_khz']:g} kHz, or the phase differences are ambiguous"
        )


def _waypoint_lists_of_equal_length(data: Mapping[str, Any]) -> None:
    ms = data["mission"]
    if len(ms["waypoints_east_m"]) != len(ms["waypoints_north_m"]):
        raise ScenarioError(
            f"[mission].waypoints_north_m has {len(ms['waypoints_north_m'])} entries but "
            f"waypoints_east_m has {len(ms['waypoints_east_m'])}: expected lists of equal length"
        )


def _positions(data: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(where, table) of every table holding a :data:`~usblkit.scenario.model.POSITION`."""
    out = [
        (f"[usv.{name}]", data["usv"][name]) for name in ("start", "goal") if name in data["usv"]
    ]
    return out + [(f"[[auv]] #{i + 1}", a) for i, a in enumerate(data["auv"])]


def _origin_complete(data: Mapping[str, Any]) -> None:
    o = data["origin"]
    given = [k for k in ("latitude_deg", "longitude_deg") if o.get(k) is not None]
    if len(given) == 1:
        other = "longitude_deg" if given[0] == "latitude_deg" else "latitude_deg"
        raise ScenarioError(f"[origin].{other} is required with [origin].{given[0]}")


def _geodetic_positions_need_an_origin(data: Mapping[str, Any]) -> None:
    if data["origin"].get("latitude_deg") is not None:
        return
    for where, table in _positions(data):
        if table.get("lat_deg") is not None:
            raise ScenarioError(
                f"{where}.lat_deg needs the local frame's origin: give [origin] latitude_deg "
                "and longitude_deg, or the position as x_m, y_m"
            )


def _sound_speed_profile_is_readable(data: Mapping[str, Any]) -> None:
    spec = data["environment"]["sound_speed_profile"]
    if not spec:
        return
    from usblkit.profiles import load_profile

    try:
        load_profile(spec)
    except (ValueError, OSError) as exc:
        raise ScenarioError(
            f"[environment].sound_speed_profile = {spec!r} is invalid: {exc}"
        ) from None


#: Checks between keys, run in order on the validated data (edge units) before conversion.
CHECKS: tuple[Callable[[Mapping[str, Any]], None], ...] = (
    _spacing_below_half_wavelength,
    _waypoint_lists_of_equal_length,
    _origin_complete,
    _geodetic_positions_need_an_origin,
    _sound_speed_profile_is_readable,
)


def resolve_positions(data: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` with every ``lat_deg, lon_deg`` position replaced by ``x_m, y_m``.

    The local metres are the east and north of the point in the east-north-up frame of
    ``[origin]`` (:func:`usblkit.geodesy.enu_from_geodetic` at the origin's height).
    ``data`` itself (the scenario's provenance and the base of its overrides) keeps the form
    the file used.
    """
    out = copy.deepcopy(dict(data))
    geo = [(w, t) for w, t in _positions(out) if t.get("lat_deg") is not None]
    if not geo:
        return out
    from usblkit.geodesy import GeodeticOrigin, enu_from_geodetic

    o = out["origin"]
    origin = GeodeticOrigin.from_degrees(o["latitude_deg"], o["longitude_deg"], o["height_m"])
    for where, table in geo:
        lat_deg, lon_deg = table.pop("lat_deg"), table.pop("lon_deg")
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        e, n, _ = enu_from_geodetic(lat, lon, origin.height, origin=origin)
        if max(abs(float(e)), abs(float(n))) > MAX_COORDINATE:
            raise ScenarioError(
                f"{where}.lat_deg/lon_deg = {lat_deg}, {lon_deg} lies {max(abs(e), abs(n)):.3g} m"
                f" from [origin]; allowed: within {MAX_COORDINATE:.0e} m east and north of it"
            )
        table["x_m"], table["y_m"] = float(e), float(n)
    return out


# -- stage 3: convert to the SI dataclasses ----------------------------------------------------
def _convert_field(spec: Spec, data: Mapping[str, Any]) -> Any:
    if spec.kind == "keys":
        return spec.si(*(data.get(k, rule.default) for k, rule in spec.keys))
    if spec.kind == "one_of":
        alt = next(a for a in spec.alternatives if _given(a, {**_nones(spec), **data}))
        return alt.si(*(data[k] for k, _ in alt.keys))
    assert spec.cls is not None
    if spec.kind == "table":
        return convert(spec.cls, data[spec.name]) if spec.name in data else None
    if spec.kind == "tables":
        return tuple(convert(spec.cls, d) for d in data[spec.name])
    return convert(spec.cls, data[spec.name])  # section


def _nones(spec: Spec) -> dict[str, Any]:
    return dict.fromkeys((k for k, _ in spec.rules), None)


def convert(cls: type, table: Mapping[str, Any], **extra: Any) -> Any:
    """Build ``cls`` from its validated table (edge units), converting each field to SI."""
    return cls(**{attr: _convert_field(spec, table) for attr, spec in specs(cls)}, **extra)


# -- stage 4: checks of the converted scenario (SI) -------------------------------------------
def _auvs_within_detection_range(sc: Scenario) -> None:
    """Every AUV must be within the link's detection range r_c from its own circle.

    The USV fixes AUV k from its circle of horizontal radius r_k >= max(r̂_k, r_s), i.e. at a
    slant range of at least sqrt(r_k² + z_k²); beyond r_c (Eq. 9: echo margin < 0) no fix
    can ever succeed, so such a scenario is an input error, not a long silent run.
    """
    if not sc.auvs:
        return
    link = sc.link_budget()
    for i, a in enumerate(sc.auvs):
        r = max(a.min_spacing, sc.usv.turning_radius)
        slant = math.hypot(r, a.depth)
        if float(link.echo_margin(slant)) >= 0.0:
            continue
        r_c = link.detection_range()
        deepest = math.sqrt(max(r_c * r_c - r * r, 0.0))
        raise ScenarioError(
            f"[[auv]] #{i + 1}.depth_m = {a.depth!r} is invalid: expected a number in "
            f"[0, {deepest:.6g}] m, i.e. a slant range from its circle (r = {r:g} m) within "
            f"the detection range r_c = {r_c:.6g} m of [sonar] and [environment]"
        )


#: Checks of the converted scenario, run in order after conversion.
SCENARIO_CHECKS: tuple[Callable[[Scenario], None], ...] = (_auvs_within_detection_range,)


# -- the pipeline ------------------------------------------------------------------------------
def _relative_to(raw: Mapping[str, Any], base_dir: Path | None) -> Mapping[str, Any]:
    """``raw`` with the files it names made relative to ``base_dir`` (the scenario file's
    folder): ``[environment].sound_speed_profile`` when it is a relative CSV path."""
    env = raw.get("environment")
    spec = env.get("sound_speed_profile") if isinstance(env, Mapping) else None
    if base_dir is None or not isinstance(spec, str) or not spec.strip():
        return raw
    from usblkit.profiles import resolve_profile_path

    resolved = resolve_profile_path(spec, base_dir)
    if resolved == spec:
        return raw
    assert isinstance(env, Mapping)
    return {**raw, "environment": {**env, "sound_speed_profile": resolved}}


def build(
    raw: Mapping[str, Any],
    *,
    source: str,
    whole_file_checks: bool = True,
    base_dir: Path | None = None,
) -> Scenario:
    """Validate ``raw`` (parsed TOML), run :data:`CHECKS`, convert, run :data:`SCENARIO_CHECKS`.

    ``whole_file_checks=False`` (overrides of a loaded scenario) skips the last stage. A file
    the scenario names by a relative path is relative to ``base_dir`` (the scenario file's
    folder; None: the current folder).
    """
    data = validate(_relative_to(raw, base_dir))
    for check in CHECKS:
        check(data)
    scenario: Scenario = convert(Scenario, resolve_positions(data), source=source, data=data)
    for final_check in SCENARIO_CHECKS if whole_file_checks else ():
        final_check(scenario)
    return scenario


def loads(text: str, *, source: str = "<string>", base_dir: Path | None = None) -> Scenario:
    """Parse and validate a scenario from TOML text (relative file paths in it are relative to
    ``base_dir``, by default the current folder)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source} is not valid TOML: {exc}") from None
    return build(raw, source=source, base_dir=base_dir)


def read_text_file(path: Path, *, kind: str, error: type[ValueError] = ScenarioError) -> str:
    """The UTF-8 text of the ``kind`` file at ``path`` (``kind``: "scenario", "sweep", ...).

    Raises ``error`` (a :class:`ValueError`) naming the file when it does not exist or cannot
    be read.
    """
    if not path.is_file():
        raise error(f"{kind} file {str(path)!r} does not exist")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read {kind} file {str(path)!r}: {exc}") from None


def load_scenario(name_or_path: str | Path = "paper") -> Scenario:
    """Load a preset by name, or a TOML file by path, and validate it.

    A file that the scenario file names by a relative path (a sound-speed profile CSV) is
    relative to the scenario file's folder, as a sweep spec's scenario path is to the spec's.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        text = read_text_file(path, kind="scenario")
        return loads(text, source=str(path), base_dir=path.parent)
    name = str(name_or_path)
    return loads(preset_text(name), source=f"preset:{name}")
