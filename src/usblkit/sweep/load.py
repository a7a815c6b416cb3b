"""The sweep file: TOML -> :class:`~usblkit.sweep.spec.SweepSpec`.

``loads_sweep`` reads as its stages: parse the TOML, check the top-level keys, load the
scenario (with overrides), the axes, the ``[run]`` settings, then the spec.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from usblkit.scenario import Scenario, load_scenario, read_text_file
from usblkit.sweep.spec import (
    AXES,
    MAX_AXIS_VALUES,
    MAX_CELLS,
    Axis,
    SweepSpec,
    SweepSpecError,
    check_int,
    fail,
)

__all__ = ["auto_cells_per_task", "load_sweep", "loads_sweep"]

_TOP_KEYS = ("scenario", "name", "description", "axes", "run", "overrides")
_RUN_KEYS = ("monte_carlo", "samples", "seed", "cells_per_task")
_LINSPACE_KEYS = ("start", "stop", "num")


def _axis_values(name: str, raw: Any) -> tuple[Any, ...]:
    rule = AXES[name]
    where = f"[axes].{name}"
    if isinstance(raw, dict):
        if rule.kind != "float":
            raise SweepSpecError(
                f"{where}: a {{start, stop, num}} table is only for real-valued axes; "
                f"give {name} as a list of values ({rule.describe()})"
            )
        unknown = sorted(set(raw) - set(_LINSPACE_KEYS))
        missing = [k for k in _LINSPACE_KEYS if k not in raw]
        if unknown:
            raise SweepSpecError(
                f"{where}: unknown key {unknown[0]!r}; allowed keys: start, stop, num"
            )
        if missing:
            raise SweepSpecError(f"{where}.{missing[0]} is required (start, stop, num)")
        start = rule.check(f"{where}.start", raw["start"])
        stop = rule.check(f"{where}.stop", raw["stop"])
        num = check_int(f"{where}.num", raw["num"], 1, MAX_AXIS_VALUES)
        if num > 1 and start == stop:
            raise fail(f"{where}.stop", raw["stop"], f"a value different from start = {start!r}")
        return tuple(float(v) for v in np.linspace(start, stop, num))
    if isinstance(raw, list):
        if not raw:
            raise fail(where, raw, f"a non-empty list of values, each {rule.describe()}")
        if len(raw) > MAX_AXIS_VALUES:
            raise fail(where, f"<{len(raw)} values>", f"at most {MAX_AXIS_VALUES} values")
        vals = tuple(rule.check(f"{where}[{i}]", v) for i, v in enumerate(raw))
        if len(set(vals)) != len(vals):
            dup = next(v for v in vals if vals.count(v) > 1)
            raise fail(where, raw, f"distinct values ({dup!r} appears twice)")
        return vals
    allowed = f"a list of values, each {rule.describe()}"
    if rule.kind == "float":
        allowed += ", or a table {start, stop, num}"
    raise fail(where, raw, allowed)


def auto_cells_per_task(n_cells: int, *, monte_carlo: bool, max_samples: int, max_m: int) -> int:
    """A task size: ~4·10⁶ AUV-samples of Monte Carlo (or 4096 bound-only cells) per task.

    Large enough that Dask's per-task overhead (~1 ms threads, ~10 ms distributed) is noise,
    small enough for a progress bar, checkpoints and load balancing; never fewer than 8 tasks
    when there are at least 8 cells.
    """
    if monte_carlo:
        k = max(1, min(256, math.ceil(4e6 / (max_samples * max_m))))
    else:
        k = 4096
    return max(1, min(k, math.ceil(n_cells / 8)))


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"{source} is not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(_TOP_KEYS))
    if unknown:
        raise SweepSpecError(
            f"{source}: unknown key {unknown[0]!r}; allowed keys: {', '.join(_TOP_KEYS)}"
        )
    return raw


def _flatten_overrides(overrides: Any) -> dict[str, Any]:
    """``[overrides]`` as ``{"section.key": value}`` (TOML parses ``a.b = 1`` as nested tables)."""
    if not isinstance(overrides, dict):
        raise fail("overrides", overrides, 'a table of "section.key" = value')
    flat: dict[str, Any] = {}
    for sec, val in overrides.items():
        if isinstance(val, dict):
            flat.update({f"{sec}.{k}": v for k, v in val.items()})
        else:
            flat[sec] = val
    return flat


def _scenario(raw: dict[str, Any], base_dir: Path | None) -> Scenario:
    """The sweep's scenario: a preset or a file (relative to ``base_dir``), with overrides."""
    sc_name = raw.get("scenario", "paper")
    if not isinstance(sc_name, str) or not sc_name:
        raise fail("scenario", sc_name, "a preset name or a scenario file path")
    for key in ("name", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise fail(key, raw[key], "a string")
    sc_path = Path(sc_name)
    if (sc_path.suffix == ".toml" or len(sc_path.parts) > 1) and not sc_path.is_absolute():
        scenario = load_scenario((base_dir or Path.cwd()) / sc_path)
    else:
        scenario = load_scenario(sc_name)
    flat = _flatten_overrides(raw.get("overrides", {}))
    if flat:
        scenario = scenario.with_overrides(flat)
    if scenario.usbl.sigma_model != "constant":
        raise SweepSpecError(
            f"[usbl].sigma_model = {scenario.usbl.sigma_model!r} is not supported by sweeps: "
            "expected 'constant' (sweep phase_noise_rad instead)"
        )
    return scenario


def _axes(axes_raw: Any) -> tuple[Axis, ...]:
    """The ``[axes]`` table: known axes, valid values, at most :data:`MAX_CELLS` cells."""
    if not isinstance(axes_raw, dict) or not axes_raw:
        raise SweepSpecError(f"[axes] is required: a table with at least one of {', '.join(AXES)}")
    unknown = sorted(set(axes_raw) - set(AXES))
    if unknown:
        raise SweepSpecError(
            f"[axes]: unknown axis {unknown[0]!r}; allowed axes: {', '.join(AXES)}"
        )
    axes = tuple(Axis(name, _axis_values(name, v)) for name, v in axes_raw.items())
    n_cells = math.prod(len(a.values) for a in axes)
    if n_cells > MAX_CELLS:
        raise SweepSpecError(
            f"[axes]: {n_cells} cells is too many: expected at most {MAX_CELLS} per sweep "
            "(split the sweep into several files)"
        )
    return axes


@dataclass(frozen=True)
class RunSettings:
    """The validated ``[run]`` table (defaults from the scenario and the axes)."""

    monte_carlo: bool
    samples: int
    seed: int
    cells_per_task: int


def _largest(axes: tuple[Axis, ...], name: str, default: int) -> int:
    values = next((a.values for a in axes if a.name == name), (default,))
    return int(max(values))


def _run_settings(run: Any, axes: tuple[Axis, ...], scenario: Scenario) -> RunSettings:
    """``[run]``: monte_carlo, samples, seed, cells_per_task (auto when absent)."""
    if not isinstance(run, dict):
        raise fail("run", run, "a table")
    unknown = sorted(set(run) - set(_RUN_KEYS))
    if unknown:
        raise SweepSpecError(
            f"[run]: unknown key {unknown[0]!r}; allowed keys: {', '.join(_RUN_KEYS)}"
        )
    mc = run.get("monte_carlo", False)
    if not isinstance(mc, bool):
        raise fail("[run].monte_carlo", mc, "true or false")
    if "samples" in run and any(a.name == "samples" for a in axes):
        raise SweepSpecError(
            "[run].samples and [axes].samples are both given: keep one (the axis sweeps it)"
        )
    samples = (
        check_int("[run].samples", run["samples"], 2, 1e10)
        if "samples" in run
        else scenario.montecarlo.samples
    )
    seed = (
        check_int("[run].seed", run["seed"], 0, 2**63 - 1)
        if "seed" in run
        else scenario.montecarlo.seed
    )
    if "cells_per_task" in run:
        cpt = check_int("[run].cells_per_task", run["cells_per_task"], 1, 10**7)
    else:
        cpt = auto_cells_per_task(
            math.prod(len(a.values) for a in axes),
            monte_carlo=mc,
            max_samples=_largest(axes, "samples", samples),
            max_m=_largest(axes, "m", scenario.formation.m),
        )
    return RunSettings(mc, samples, seed, cpt)


def loads_sweep(text: str, *, source: str = "<string>", base_dir: Path | None = None) -> SweepSpec:
    """Parse and validate a sweep specification from TOML text.

    ``scenario`` is a preset name or a scenario file path (relative paths are resolved against
    ``base_dir``, by default the current directory).
    """
    raw = _parse_toml(text, source)
    scenario = _scenario(raw, base_dir)
    axes = _axes(raw.get("axes"))
    run = _run_settings(raw.get("run", {}), axes, scenario)
    data = {
        "scenario": raw.get("scenario", "paper"),
        "name": raw.get("name", Path(source).stem if source != "<string>" else "sweep"),
        "description": raw.get("description", ""),
        "axes": {a.name: list(a.values) for a in axes},
        "run": {
            "monte_carlo": run.monte_carlo,
            "samples": run.samples,
            "seed": run.seed,
            "cells_per_task": run.cells_per_task,
        },
        "overrides": raw.get("overrides", {}),
    }
    return SweepSpec(
        scenario=scenario,
        axes=axes,
        monte_carlo=run.monte_carlo,
        samples=run.samples,
        seed=run.seed,
        cells_per_task=run.cells_per_task,
        name=data["name"],
        description=data["description"],
        source=source,
        data=data,
    )


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Load and validate a sweep file; a relative ``scenario`` path is relative to the file."""
    p = Path(path)
    text = read_text_file(p, kind="sweep", error=SweepSpecError)
    return loads_sweep(text, source=str(p), base_dir=p.parent)
