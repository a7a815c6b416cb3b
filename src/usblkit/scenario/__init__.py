"""Scenario files: TOML -> validated, frozen dataclasses in SI units.

This is the one place where the edge units of a scenario file (degrees, kHz, ...) become the SI
units and radians of the API. Every key carries its unit in its name (``frequency_khz``,
``heading_deg``); the dataclass attribute drops it (``Sonar.frequency`` in Hz).

Validation happens on load: an unknown section or key, a value of the wrong type or a value out
of its allowed range raises :class:`ScenarioError` whose message names the key, the value and the
allowed range. The CLI applies its flags through :meth:`Scenario.with_overrides`, which
re-validates. Presets ship as package data in ``usblkit/presets/*.toml``.

Layout
------
- ``rules``: :class:`FieldRule` (kind, default, range, choices, unit) and the checks applying it.
- ``fields``: how a dataclass field names its key(s): ``key``, ``keys``, ``one_of``, ``table``,
  ``tables``, ``section``.
- ``model``: the frozen SI dataclasses; their fields *are* the field table.
- ``load``: validate -> cross-checks (:data:`~usblkit.scenario.load.CHECKS`) -> convert.

Adding a key
------------
One edit: a field on the dataclass of its section, in file order. The loader, the error
messages, ``field_rule`` and ``usblkit scenario show`` follow. For example a sound-speed
gradient in ``[environment]`` and a guidance policy in ``[mission]``::

    sound_speed_gradient: float = key(
        "sound_speed_gradient_per_s", FieldRule("float", 0.0, -1.0, 1.0, unit="1/s")
    )
    guidance: str = key("guidance", FieldRule("str", "tour", choices=GUIDANCE_POLICIES))

A converted key names its conversion: ``key("misalignment_deg", rule, si=math.radians)``.
Several keys that make one attribute: ``keys(("lever_arm_x_m", r), ("lever_arm_y_m", r),
si=lambda x, y: (x, y))``. Either/or forms (each alternative may be several keys, all of whose
rules are ``optional=True``; exactly one alternative must be given)::

    position: tuple[float, float] = one_of(
        Alternative((("x_m", OPT_M), ("y_m", OPT_M)), lambda x, y: (x, y), "local metres"),
        Alternative((("lat_deg", OPT_LAT), ("lon_deg", OPT_LON)), to_latlon, "WGS-84"),
    )

A new section (``[origin]`` with ``latitude_deg``/``longitude_deg``): a dataclass of ``key``
fields plus one ``origin: Origin = section("origin", Origin)`` field on :class:`Scenario`
(``tables(...)`` for an array ``[[...]]``, ``table(...)`` for a nested ``[a.b]``). A rule that
relates keys (of one section or several, e.g. lat/lon positions needing ``[origin]``) is a
function of the validated data appended to :data:`~usblkit.scenario.load.CHECKS`; a conversion
that needs another section is best done as a property or method of :class:`Scenario`.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usblkit.scenario.fields import Alternative, key, keys, one_of, section, table, tables
    from usblkit.scenario.load import build, load_scenario, loads, read_text_file
    from usblkit.scenario.model import (
        SECTIONS,
        Auv,
        Environment,
        Formation,
        Mission,
        MonteCarlo,
        Planner,
        Pose,
        Scenario,
        Sonar,
        Usbl,
        Usv,
        field_rule,
    )
    from usblkit.scenario.presets import list_presets, preset_description, preset_text
    from usblkit.scenario.rules import FieldRule, ScenarioError

#: Where each public name lives: imported on first use (PEP 562), so that importing a light
#: part (``usblkit.scenario.presets``: the preset names and descriptions) does not import the
#: models and NumPy.
_HOME = {
    **dict.fromkeys(["Alternative", "key", "keys", "one_of", "section", "table", "tables"],
                    "fields"),
    **dict.fromkeys(["build", "load_scenario", "loads", "read_text_file"], "load"),
    **dict.fromkeys(
        ["SECTIONS", "Auv", "Environment", "Formation", "Mission", "MonteCarlo", "Planner",
         "Pose", "Scenario", "Sonar", "Usbl", "Usv", "field_rule"],
        "model",
    ),
    **dict.fromkeys(["list_presets", "preset_description", "preset_text"], "presets"),
    **dict.fromkeys(["FieldRule", "ScenarioError"], "rules"),
}  # fmt: skip


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


__all__ = [
    "SECTIONS",
    "Alternative",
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
    "build",
    "field_rule",
    "key",
    "keys",
    "list_presets",
    "load_scenario",
    "loads",
    "one_of",
    "preset_description",
    "preset_text",
    "read_text_file",
    "section",
    "table",
    "tables",
]
