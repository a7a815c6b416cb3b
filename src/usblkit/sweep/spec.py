"""What a sweep is: the axes it may vary, the results of a cell, and the validated spec.

:class:`SweepSpec` lays the cells out (C order, the last axis fastest), batches them into tasks
and gives every cell's model parameters in SI units; :data:`AXES` reuses the scenario's field
rules, so an axis accepts exactly what a scenario file accepts for that key.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from usblkit import __version__
from usblkit.scenario import FieldRule, Scenario, ScenarioError, field_rule

__all__ = [
    "AXES",
    "MAX_AXIS_VALUES",
    "MAX_CELLS",
    "RESULTS",
    "Axis",
    "AxisRule",
    "ResultColumn",
    "SweepSpec",
    "SweepSpecError",
    "check_int",
    "fail",
]

MAX_CELLS = 10_000_000
MAX_AXIS_VALUES = 1_000_000


class SweepSpecError(ValueError):
    """A sweep file is malformed; the message names the key, the value and the allowed range."""


# ---------------------------------------------------------------------------------------------
# Axis rules
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AxisRule:
    """What values an axis takes: the scenario key whose rule it reuses, and a description.

    The ranges live once, in :mod:`usblkit.scenario`'s field tables; a sweep axis is the same
    physical parameter as that key, so it accepts exactly what a scenario file accepts there.
    """

    section: str
    key: str
    description: str = ""

    @property
    def field(self) -> FieldRule:
        """The scenario rule (type, range, unit) of this axis."""
        return field_rule(self.section, self.key)

    @property
    def kind(self) -> str:
        """ "float", "int" or "str"."""
        return self.field.kind

    @property
    def unit(self) -> str:
        """Unit of the values (edge units, as in scenario files)."""
        return self.field.unit

    def describe(self) -> str:
        """The allowed values, for error messages."""
        return self.field.describe()

    def check(self, where: str, value: Any) -> Any:
        """Validate one value; return it as int, float or str."""
        try:
            return self.field.check(where, value)
        except ScenarioError as exc:
            raise SweepSpecError(str(exc)) from None


#: The axes a sweep may vary, with their allowed values (edge units, as in scenario files).
AXES: dict[str, AxisRule] = {
    "m": AxisRule("formation", "m", "number of AUVs on the ring"),
    "alpha_deg": AxisRule(
        "formation",
        "azimuth_step_deg",
        "azimuth step between neighbouring AUVs (default: optimal formation)",
    ),
    "depth_m": AxisRule("montecarlo", "depth_m", "AUV depth"),
    "horizontal_distance_m": AxisRule(
        "formation", "horizontal_distance_m", "horizontal distance p of every AUV from the USV"
    ),
    "phase_noise_rad": AxisRule("usbl", "phase_noise_rad", "phase-difference sigma"),
    "timing_noise_s": AxisRule(
        "usbl", "timing_noise_s", "round-trip timing sigma (range estimator)"
    ),
    "estimator": AxisRule("montecarlo", "estimator", "Monte Carlo estimator"),
    "samples": AxisRule("montecarlo", "samples", "Monte Carlo samples per cell"),
}


@dataclass(frozen=True)
class ResultColumn:
    """A result of a cell: CSV column name (with unit), NetCDF variable name, units, meaning."""

    csv: str
    name: str
    units: str
    long_name: str
    monte_carlo: bool = False


#: The result columns of a cell (those flagged ``monte_carlo`` only when it is run).
RESULTS: tuple[ResultColumn, ...] = (
    ResultColumn("crlb_trace_m2", "crlb_trace", "m2", "trace of the CRLB J_m^-1"),
    ResultColumn("point_error_bound_m", "point_error_bound", "m", "eps_p = sqrt(trace J_m^-1)"),
    ResultColumn("log10_det_fim_per_m4", "log10_det_fim", "lg(1/m4)", "lg det J_m"),
    ResultColumn("mc_point_error_m", "mc_point_error", "m", "Monte Carlo eps_p", monte_carlo=True),
    ResultColumn(
        "mc_point_error_sq_m2",
        "mc_point_error_sq",
        "m2",
        "Monte Carlo eps_p^2",
        monte_carlo=True,
    ),
    ResultColumn(
        "mc_point_error_sq_se_m2",
        "mc_point_error_sq_se",
        "m2",
        "standard error of the Monte Carlo eps_p^2",
        monte_carlo=True,
    ),
    ResultColumn(
        "mc_bound_m2",
        "mc_bound",
        "m2",
        "CRLB trace the estimator should meet",
        monte_carlo=True,
    ),
    ResultColumn("mc_ratio", "mc_ratio", "1", "Monte Carlo eps_p^2 / its bound", monte_carlo=True),
    ResultColumn("mc_ratio_se", "mc_ratio_se", "1", "standard error of mc_ratio", monte_carlo=True),
    ResultColumn(
        "mc_n_failed", "mc_n_failed", "1", "samples the estimator dropped", monte_carlo=True
    ),
)


def fail(where: str, value: Any, allowed: str) -> SweepSpecError:
    """The error for ``where = value``: ``expected <allowed>``."""
    return SweepSpecError(f"{where} = {value!r} is invalid: expected {allowed}")


def check_int(where: str, value: Any, lo: int, hi: float) -> int:
    """``value`` as an int in [lo, hi], or :class:`SweepSpecError` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise fail(where, value, f"an integer in [{lo}, {hi:g}]")
    return int(value)


# ---------------------------------------------------------------------------------------------
# The sweep specification
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One swept axis: its name (with the unit, as in :data:`AXES`) and its values."""

    name: str
    values: tuple[Any, ...]

    @property
    def rule(self) -> AxisRule:
        """The axis' :class:`AxisRule`."""
        return AXES[self.name]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: scenario, axes and run settings.

    Attributes
    ----------
    scenario : Scenario
        Supplies every parameter that is not swept (its ``[formation]``, ``[usbl]``, ...).
    axes : tuple of Axis
        In file order; the last varies fastest in the cell index.
    monte_carlo : bool
        Whether cells run the Monte Carlo as well as the bound.
    samples : int
        Monte Carlo samples per cell unless ``samples`` is an axis.
    seed : int
        Root of the cells' ``SeedSequence``.
    cells_per_task : int
        Cells per Dask task (``None`` in the file: chosen by :meth:`auto_cells_per_task`).
    name, description, source : str
        From the file; ``source`` is its path.
    data : dict
        The validated file content (for provenance and the resume fingerprint).
    """

    scenario: Scenario
    axes: tuple[Axis, ...]
    monte_carlo: bool
    samples: int
    seed: int
    cells_per_task: int
    name: str = "sweep"
    description: str = ""
    source: str = "<string>"
    data: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each axis."""
        return tuple(len(a.values) for a in self.axes)

    @property
    def n_cells(self) -> int:
        """Total number of cells."""
        return math.prod(self.shape)

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Names of the axes, in order."""
        return tuple(a.name for a in self.axes)

    @property
    def results(self) -> tuple[ResultColumn, ...]:
        """The result columns this sweep produces."""
        return tuple(r for r in RESULTS if self.monte_carlo or not r.monte_carlo)

    def tasks(self) -> list[range]:
        """The tasks: consecutive ranges of cell indices, ``cells_per_task`` each."""
        n, k = self.n_cells, self.cells_per_task
        return [range(lo, min(lo + k, n)) for lo in range(0, n, k)]

    def cell_values(self, cells: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        """Axis values (edge units) of the given cell indices, one array per axis."""
        idx = np.unravel_index(np.asarray(cells, dtype=np.int64), self.shape)
        out: dict[str, np.ndarray] = {}
        for axis, i in zip(self.axes, idx, strict=True):
            vals = np.asarray(axis.values, dtype=object if axis.rule.kind == "str" else None)
            out[axis.name] = vals[i]
        return out

    def parameters(self, cells: Sequence[int] | np.ndarray) -> dict[str, np.ndarray]:
        """Every model parameter of the given cells in SI units (swept or from the scenario).

        Keys: ``m``, ``azimuth_step`` [rad] (NaN: optimal formation), ``depth`` [m],
        ``horizontal_distance`` [m], ``phase_noise`` [rad], ``timing_noise`` [s],
        ``estimator``, ``samples``.
        """
        n = len(cells)
        sc = self.scenario
        step = sc.formation.azimuth_step
        fixed: dict[str, Any] = {
            "m": sc.formation.m,
            "alpha_deg": math.nan if step is None else math.degrees(step),
            "depth_m": sc.formation.depth,
            "horizontal_distance_m": sc.formation.horizontal_distance,
            "phase_noise_rad": sc.usbl.phase_noise,
            "timing_noise_s": sc.usbl.timing_noise,
            "estimator": sc.montecarlo.estimator,
            "samples": self.samples,
        }
        vals = self.cell_values(cells)
        cols = {
            k: (vals[k] if k in vals else np.full(n, v, dtype=object if k == "estimator" else None))
            for k, v in fixed.items()
        }
        return {
            "m": cols["m"].astype(np.int64),
            "azimuth_step": np.radians(cols["alpha_deg"].astype(float)),
            "depth": cols["depth_m"].astype(float),
            "horizontal_distance": cols["horizontal_distance_m"].astype(float),
            "phase_noise": cols["phase_noise_rad"].astype(float),
            "timing_noise": cols["timing_noise_s"].astype(float),
            "estimator": cols["estimator"].astype(str),
            "samples": cols["samples"].astype(np.int64),
        }

    def fingerprint(self) -> str:
        """SHA-256 of everything that determines the task files (spec, scenario, package)."""
        blob = json.dumps(
            {
                "usblkit": __version__,
                "axes": [[a.name, list(a.values)] for a in self.axes],
                "monte_carlo": self.monte_carlo,
                "samples": self.samples,
                "seed": self.seed,
                "cells_per_task": self.cells_per_task,
                "scenario": self.scenario.to_dict(),
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_seed(self, seed: int | None) -> SweepSpec:
        """The same sweep with another root seed (``None``: unchanged)."""
        if seed is None:
            return self
        s = check_int("[run].seed", seed, 0, 2**63 - 1)
        data = dict(self.data)
        data["run"] = {**dict(data.get("run", {})), "seed": s}
        return replace(self, seed=s, data=data)

    def with_cells_per_task(self, cells_per_task: int) -> SweepSpec:
        """The same sweep batched differently (the results do not change)."""
        k = check_int("[run].cells_per_task", cells_per_task, 1, 10**7)
        data = dict(self.data)
        data["run"] = {**dict(data.get("run", {})), "cells_per_task": k}
        return replace(self, cells_per_task=k, data=data)

    def to_dict(self) -> dict[str, Any]:
        """The validated sweep file content (for provenance)."""
        return json.loads(json.dumps(dict(self.data)))
