"""The scenario presets shipped with the package (``usblkit/presets/*.toml``): names, text and
description, read without building a scenario (the standard library only, so that ``usblkit
scenario list`` imports neither NumPy nor the models)."""

from __future__ import annotations

import tomllib
from importlib import resources

from usblkit.scenario.rules import ScenarioError

__all__ = ["list_presets", "preset_description", "preset_text"]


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


def preset_description(name: str) -> str:
    """The ``description`` of a preset (its ``Scenario.description``, read from the TOML alone)."""
    description = tomllib.loads(preset_text(name)).get("description", "")
    return str(description)
