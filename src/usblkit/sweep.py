r"""Parameter sweeps of the Fisher bound and the Monte Carlo, scaled out on Dask.

A *sweep* is a scenario plus named axes; its *cells* are the Cartesian product of the axis
values (C order: the last axis varies fastest), numbered 0..N-1 by their flat *cell index*.
Each cell evaluates

* the paper's bound of the shared 2-D unknown (SPEC §3): J_m from
  :func:`usblkit.fisher.fisher_information`, trace J_m⁻¹ [m²], ε_p = √trace J_m⁻¹ [m] and
  lg det J_m, for m AUVs on a ring (:func:`usblkit.formation.ring`, azimuths k·α or
  :func:`usblkit.formation.optimal_azimuths`) at horizontal distance p and depth z around the USV
  at the origin;
* optionally (``[run] monte_carlo = true``) a Monte Carlo estimate of the chosen estimator's
  point error ε̂_p² with its standard error, next to the bound that estimator should meet
  (:func:`usblkit.montecarlo.run_trials`).

Both are thin adapters over the model modules: this module only lays out the cells, batches
them into tasks, seeds them and moves the results around.

Tasks and determinism
---------------------
Cells are batched into tasks of ``cells_per_task`` consecutive cells (the bound is vectorized
over the cells of a task; the Monte Carlo is one :func:`~usblkit.montecarlo.run_trials` call per
cell, vectorized over its samples). The random stream of cell i is
``SeedSequence(seed, spawn_key=(i,))`` (the i-th child of ``SeedSequence(seed).spawn``),
whatever task it falls in, so the results do not depend on the scheduler, the number of workers
or the batch size. They depend on the seed and the cell's index, hence on the axes.

Schedulers
----------
``"threads"`` (default), ``"processes"`` and ``"synchronous"`` are Dask's local schedulers (no
cluster); ``"tcp://HOST:PORT"`` (or ``tls://``) connects a :class:`distributed.Client` to a
running cluster. Dask is optional: without it the local schedulers fall back to a serial loop
(:func:`run_sweep` reports that in :attr:`SweepResult.note`). The driver process writes each
finished task's results atomically to ``out_dir/tasks/`` as it arrives, so an interrupted sweep
re-run with ``resume=True`` recomputes only the missing tasks; results are assembled from those
files and checked to hold every cell exactly once.

Why hand-written: Dask supplies the scheduling, retries and transport; what is left here is
the sweep-file format, the seeding rule and the per-task checkpoints, which are specific to
these models (xarray-style parameter grids exist, e.g. in ``xarray.apply_ufunc``, but do not
checkpoint tasks or seed Monte Carlo cells reproducibly).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import __version__
from usblkit._types import FloatArray
from usblkit.montecarlo import ESTIMATORS
from usblkit.scenario import FieldRule, Scenario, ScenarioError, field_rule, load_scenario

__all__ = [
    "AXES",
    "ESTIMATORS",
    "LOCAL_SCHEDULERS",
    "RESULTS",
    "Axis",
    "AxisRule",
    "ResultColumn",
    "SweepResult",
    "SweepSpec",
    "SweepSpecError",
    "auto_cells_per_task",
    "cell_seed",
    "compute_cells",
    "load_sweep",
    "loads_sweep",
    "run_sweep",
]

LOCAL_SCHEDULERS: tuple[str, ...] = ("threads", "processes", "synchronous")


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


def _fail(where: str, value: Any, allowed: str) -> SweepSpecError:
    return SweepSpecError(f"{where} = {value!r} is invalid: expected {allowed}")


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
        s = _check_int("[run].seed", seed, 0, 2**63 - 1)
        data = dict(self.data)
        data["run"] = {**dict(data.get("run", {})), "seed": s}
        return _replace(self, seed=s, data=data)

    def with_cells_per_task(self, cells_per_task: int) -> SweepSpec:
        """The same sweep batched differently (the results do not change)."""
        k = _check_int("[run].cells_per_task", cells_per_task, 1, 10**7)
        data = dict(self.data)
        data["run"] = {**dict(data.get("run", {})), "cells_per_task": k}
        return _replace(self, cells_per_task=k, data=data)

    def to_dict(self) -> dict[str, Any]:
        """The validated sweep file content (for provenance)."""
        return json.loads(json.dumps(dict(self.data)))


def _replace(spec: SweepSpec, **changes: Any) -> SweepSpec:
    from dataclasses import replace

    return replace(spec, **changes)


def _check_int(where: str, value: Any, lo: int, hi: float) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise _fail(where, value, f"an integer in [{lo}, {hi:g}]")
    return int(value)


_TOP_KEYS = ("scenario", "name", "description", "axes", "run", "overrides")
_RUN_KEYS = ("monte_carlo", "samples", "seed", "cells_per_task")
_LINSPACE_KEYS = ("start", "stop", "num")
MAX_CELLS = 10_000_000
MAX_AXIS_VALUES = 1_000_000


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
        num = _check_int(f"{where}.num", raw["num"], 1, MAX_AXIS_VALUES)
        if num > 1 and start == stop:
            raise _fail(f"{where}.stop", raw["stop"], f"a value different from start = {start!r}")
        return tuple(float(v) for v in np.linspace(start, stop, num))
    if isinstance(raw, list):
        if not raw:
            raise _fail(where, raw, f"a non-empty list of values, each {rule.describe()}")
        if len(raw) > MAX_AXIS_VALUES:
            raise _fail(where, f"<{len(raw)} values>", f"at most {MAX_AXIS_VALUES} values")
        vals = tuple(rule.check(f"{where}[{i}]", v) for i, v in enumerate(raw))
        if len(set(vals)) != len(vals):
            dup = next(v for v in vals if vals.count(v) > 1)
            raise _fail(where, raw, f"distinct values ({dup!r} appears twice)")
        return vals
    allowed = f"a list of values, each {rule.describe()}"
    if rule.kind == "float":
        allowed += ", or a table {start, stop, num}"
    raise _fail(where, raw, allowed)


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


def loads_sweep(text: str, *, source: str = "<string>", base_dir: Path | None = None) -> SweepSpec:
    """Parse and validate a sweep specification from TOML text.

    ``scenario`` is a preset name or a scenario file path (relative paths are resolved against
    ``base_dir``, by default the current directory).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"{source} is not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(_TOP_KEYS))
    if unknown:
        raise SweepSpecError(
            f"{source}: unknown key {unknown[0]!r}; allowed keys: {', '.join(_TOP_KEYS)}"
        )
    sc_name = raw.get("scenario", "paper")
    if not isinstance(sc_name, str) or not sc_name:
        raise _fail("scenario", sc_name, "a preset name or a scenario file path")
    for key in ("name", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise _fail(key, raw[key], "a string")
    sc_path = Path(sc_name)
    if (sc_path.suffix == ".toml" or len(sc_path.parts) > 1) and not sc_path.is_absolute():
        sc_path = (base_dir or Path.cwd()) / sc_path
        scenario = load_scenario(sc_path)
    else:
        scenario = load_scenario(sc_name)
    overrides = raw.get("overrides", {})
    if not isinstance(overrides, dict):
        raise _fail("overrides", overrides, 'a table of "section.key" = value')
    if overrides:
        # TOML parses `a.b = 1` as nested tables: flatten one level to "section.key"
        flat: dict[str, Any] = {}
        for sec, val in overrides.items():
            if isinstance(val, dict):
                flat.update({f"{sec}.{k}": v for k, v in val.items()})
            else:
                flat[sec] = val
        scenario = scenario.with_overrides(flat)
    if scenario.usbl.sigma_model != "constant":
        raise SweepSpecError(
            f"[usbl].sigma_model = {scenario.usbl.sigma_model!r} is not supported by sweeps: "
            "expected 'constant' (sweep phase_noise_rad instead)"
        )

    axes_raw = raw.get("axes")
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

    run = raw.get("run", {})
    if not isinstance(run, dict):
        raise _fail("run", run, "a table")
    unknown = sorted(set(run) - set(_RUN_KEYS))
    if unknown:
        raise SweepSpecError(
            f"[run]: unknown key {unknown[0]!r}; allowed keys: {', '.join(_RUN_KEYS)}"
        )
    mc = run.get("monte_carlo", False)
    if not isinstance(mc, bool):
        raise _fail("[run].monte_carlo", mc, "true or false")
    if "samples" in run and "samples" in axes_raw:
        raise SweepSpecError(
            "[run].samples and [axes].samples are both given: keep one (the axis sweeps it)"
        )
    samples = (
        _check_int("[run].samples", run["samples"], 2, 1e10)
        if "samples" in run
        else scenario.montecarlo.samples
    )
    seed = (
        _check_int("[run].seed", run["seed"], 0, 2**63 - 1)
        if "seed" in run
        else scenario.montecarlo.seed
    )
    names = [a.name for a in axes]
    max_m = max(axes[names.index("m")].values) if "m" in names else scenario.formation.m
    max_samples = max(axes[names.index("samples")].values) if "samples" in names else samples
    if "cells_per_task" in run:
        cpt = _check_int("[run].cells_per_task", run["cells_per_task"], 1, 10**7)
    else:
        cpt = auto_cells_per_task(
            n_cells, monte_carlo=mc, max_samples=int(max_samples), max_m=int(max_m)
        )
    data = {
        "scenario": sc_name,
        "name": raw.get("name", Path(source).stem if source != "<string>" else "sweep"),
        "description": raw.get("description", ""),
        "axes": {a.name: list(a.values) for a in axes},
        "run": {
            "monte_carlo": mc,
            "samples": samples,
            "seed": seed,
            "cells_per_task": cpt,
        },
        "overrides": overrides,
    }
    return SweepSpec(
        scenario=scenario,
        axes=axes,
        monte_carlo=mc,
        samples=samples,
        seed=seed,
        cells_per_task=cpt,
        name=data["name"],
        description=data["description"],
        source=source,
        data=data,
    )


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Load and validate a sweep file; a relative ``scenario`` path is relative to the file."""
    p = Path(path)
    if not p.is_file():
        raise SweepSpecError(f"sweep file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepSpecError(f"cannot read sweep file {str(p)!r}: {exc}") from None
    return loads_sweep(text, source=str(p), base_dir=p.parent)


# ---------------------------------------------------------------------------------------------
# The cell function (thin adapters over fisher/formation and montecarlo)
# ---------------------------------------------------------------------------------------------
def cell_seed(seed: int, cell_index: int) -> int:
    """The integer seed of cell ``cell_index``: 128 bits of ``SeedSequence(seed, spawn_key=(i,))``.

    ``SeedSequence(seed, spawn_key=(i,))`` is the i-th child of ``SeedSequence(seed).spawn``;
    :func:`usblkit.montecarlo.run_trials` takes an integer seed, so the child's first 128 bits
    of state are handed over (distinct children give distinct, independent seeds).
    """
    state = np.random.SeedSequence(seed, spawn_key=(int(cell_index),)).generate_state(4, np.uint32)
    return int.from_bytes(state.astype("<u4").tobytes(), "little")


def _azimuths(m: int, step: float) -> FloatArray:
    from usblkit import formation

    if math.isnan(step):
        return np.asarray(formation.optimal_azimuths(m), dtype=np.float64)
    return np.arange(m, dtype=np.float64) * step


def _bound_columns(spec: SweepSpec, par: Mapping[str, np.ndarray]) -> dict[str, FloatArray]:
    """trace J_m⁻¹, ε_p and lg det J_m of the cells, vectorized per (m, α) group."""
    from usblkit import fisher, formation

    n = par["m"].size
    out = {k: np.empty(n) for k in ("crlb_trace_m2", "point_error_bound_m", "log10_det_fim_per_m4")}
    step_key = np.where(np.isnan(par["azimuth_step"]), -1.0, par["azimuth_step"])
    kw = spec.scenario.array_kwargs()
    groups = np.unique(np.stack([par["m"].astype(float), step_key]), axis=1)
    for m_f, key in groups.T:
        sel = np.flatnonzero((par["m"] == m_f) & (step_key == key))
        m = int(m_f)
        az = _azimuths(m, math.nan if key == -1.0 else float(key))
        auv = formation.ring(
            azimuths=az,
            horizontal_distance=par["horizontal_distance"][sel, None],
            depth=par["depth"][sel, None],
        )  # (g, m, 3)
        J = fisher.fisher_information(
            np.zeros((sel.size, 2)),
            auv,
            frequency=kw["frequency"],
            spacing=kw["spacing"],
            sound_speed=kw["sound_speed"],
            phase_noise=par["phase_noise"][sel, None],
        )  # (g, 2, 2)
        C = fisher.crlb(J)
        out["crlb_trace_m2"][sel] = C[:, 0, 0] + C[:, 1, 1]
        out["point_error_bound_m"][sel] = fisher.point_error_bound(J)
        out["log10_det_fim_per_m4"][sel] = fisher.log10_det(J)
    return out


def _monte_carlo_columns(
    spec: SweepSpec,
    par: Mapping[str, np.ndarray],
    cells: np.ndarray,
    trials: Callable[..., Any] | None,
) -> dict[str, FloatArray]:
    """One :func:`usblkit.montecarlo.run_trials` per cell, seeded by :func:`cell_seed`."""
    from usblkit.montecarlo import run_trials

    call: Callable[..., Any] = run_trials if trials is None else trials
    n = cells.size
    names = [r.csv for r in RESULTS if r.monte_carlo]
    out = {k: np.empty(n) for k in names}
    kw = spec.scenario.array_kwargs()
    for j, i in enumerate(cells):
        m, step = int(par["m"][j]), float(par["azimuth_step"][j])
        res = call(
            horizontal_distance=float(par["horizontal_distance"][j]),
            depth=float(par["depth"][j]),
            **kw,
            phase_noise=float(par["phase_noise"][j]),
            estimator=str(par["estimator"][j]),
            n_auv=m,
            azimuths=None if math.isnan(step) else _azimuths(m, step),
            timing_noise=float(par["timing_noise"][j]),
            n_samples=int(par["samples"][j]),
            seed=cell_seed(spec.seed, int(i)),
        )
        eps2 = float(res.point_error_sq[0])
        bound = float(res.bound[0])
        out["mc_point_error_m"][j] = math.sqrt(eps2)
        out["mc_point_error_sq_m2"][j] = eps2
        out["mc_point_error_sq_se_m2"][j] = float(res.ratio_std_error[0]) * bound
        out["mc_bound_m2"][j] = bound
        out["mc_ratio"][j] = float(res.ratio[0])
        out["mc_ratio_se"][j] = float(res.ratio_std_error[0])
        out["mc_n_failed"][j] = float(res.n_failed[0])
    return out


def compute_cells(
    spec: SweepSpec, cells: Iterable[int], *, trials: Callable[..., Any] | None = None
) -> dict[str, np.ndarray]:
    """Results of the given cells: ``cell_index`` and one array per result column.

    This is the body of a task. The bound is vectorized over the cells; the Monte Carlo (when
    ``spec.monte_carlo``) is one ``trials`` call per cell with the seed :func:`cell_seed`.

    Parameters
    ----------
    spec : SweepSpec
    cells : iterable of int
        Cell indices in [0, spec.n_cells).
    trials : callable, optional
        Stand-in for :func:`usblkit.montecarlo.run_trials` (same keywords, returns an object
        with ``point_error_sq``, ``bound``, ``ratio``, ``ratio_std_error``, ``n_failed``
        arrays of shape (1,)); default the real one.
    """
    idx = np.asarray(list(cells) if not isinstance(cells, np.ndarray) else cells, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= spec.n_cells):
        raise ValueError(f"cells must be in [0, {spec.n_cells}); got {idx.min()}..{idx.max()}")
    par = spec.parameters(idx)
    out: dict[str, np.ndarray] = {"cell_index": idx}
    out.update(_bound_columns(spec, par))
    if spec.monte_carlo:
        out.update(_monte_carlo_columns(spec, par, idx, trials))
    return out


def _run_task(
    spec: SweepSpec, task_id: int, cells: range, trials: Callable[..., Any] | None
) -> tuple[int, dict[str, np.ndarray]]:
    return task_id, compute_cells(spec, np.arange(cells.start, cells.stop), trials=trials)


# ---------------------------------------------------------------------------------------------
# Task files (checkpoints) and assembly
# ---------------------------------------------------------------------------------------------
_MANIFEST = "manifest.json"


def _public_mode() -> int:
    """0o666 less the umask (``tempfile`` makes private 0600 files; outputs are shared)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _task_path(tasks_dir: Path, task_id: int) -> Path:
    return tasks_dir / f"task-{task_id:06d}.npz"


def _write_task(tasks_dir: Path, task_id: int, result: Mapping[str, np.ndarray]) -> None:
    """Write one task's arrays atomically (temporary file in the same folder, then rename)."""
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **{k: np.asarray(v) for k, v in result.items()})
    target = _task_path(tasks_dir, task_id)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=tasks_dir)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        os.chmod(tmp, _public_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_task(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _prepare_tasks_dir(spec: SweepSpec, out_dir: Path, resume: bool) -> tuple[Path, set[int]]:
    """Create ``out_dir/tasks``; return it and the ids of the tasks already done (resume)."""
    tasks_dir = out_dir / "tasks"
    manifest = tasks_dir / _MANIFEST
    fp = spec.fingerprint()
    done: set[int] = set()
    if tasks_dir.exists() and resume and manifest.exists():
        info = json.loads(manifest.read_text(encoding="utf-8"))
        if info.get("fingerprint") != fp:
            raise ValueError(
                f"--resume: {str(tasks_dir)!r} holds tasks of a different sweep (another spec, "
                "scenario, seed, cells_per_task or usblkit version); run without --resume to "
                "start over, or use another --out"
            )
        n_tasks = len(spec.tasks())
        for p in tasks_dir.glob("task-*.npz"):
            tid = int(p.stem.split("-")[1])
            if 0 <= tid < n_tasks:
                done.add(tid)
    elif tasks_dir.exists():
        for p in tasks_dir.glob("task-*.npz"):
            p.unlink()
    tasks_dir.mkdir(parents=True, exist_ok=True)
    text = json.dumps(
        {"fingerprint": fp, "n_cells": spec.n_cells, "n_tasks": len(spec.tasks())}, indent=2
    )
    fd, tmp = tempfile.mkstemp(prefix=f".{_MANIFEST}.", dir=tasks_dir)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    os.chmod(tmp, _public_mode())
    os.replace(tmp, manifest)
    return tasks_dir, done


def _assemble(spec: SweepSpec, parts: Iterable[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Concatenate task results in cell order; every cell must appear exactly once."""
    parts = list(parts)
    keys = ["cell_index", *(r.csv for r in spec.results)]
    if not parts:
        raise ValueError("the sweep produced no results")
    cat = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in keys}
    idx = cat["cell_index"]
    order = np.argsort(idx, kind="stable")
    idx_sorted = idx[order]
    if idx.size != spec.n_cells or not np.array_equal(idx_sorted, np.arange(spec.n_cells)):
        counts = np.bincount(idx, minlength=spec.n_cells)
        missing = np.flatnonzero(counts == 0)
        dup = np.flatnonzero(counts > 1)
        raise ValueError(
            f"assembled results do not hold every cell exactly once: {missing.size} missing "
            f"(first {missing[:5].tolist()}), {dup.size} duplicated (first {dup[:5].tolist()})"
        )
    cols: dict[str, np.ndarray] = {"cell_index": idx_sorted}
    cols.update(spec.cell_values(idx_sorted))
    for k in keys[1:]:
        cols[k] = cat[k][order]
    return cols


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepResult:
    """The assembled sweep: one entry per cell in cell order.

    Attributes
    ----------
    spec : SweepSpec
    columns : dict of str -> ndarray
        ``cell_index``, one column per axis (edge units, named as in :data:`AXES`) and one per
        result (:data:`RESULTS`, units in the names).
    scheduler : str
        What ran it (``"threads"``, ..., ``"serial"`` without Dask, or the cluster address).
    n_tasks, tasks_computed, tasks_reused : int
        Tasks in the sweep, computed in this run, and taken from ``out_dir/tasks`` (resume).
    note : str
        A remark for the user (e.g. the serial fallback without Dask); empty otherwise.
    """

    spec: SweepSpec
    columns: dict[str, np.ndarray]
    scheduler: str
    n_tasks: int
    tasks_computed: int
    tasks_reused: int
    note: str = ""

    def grid(self, column: str) -> np.ndarray:
        """A result column reshaped to the sweep's axes, shape ``spec.shape``."""
        return np.asarray(self.columns[column]).reshape(self.spec.shape)

    def to_csv_text(self) -> str:
        """The tidy table: one row per cell, a column per axis and per result (units in names)."""
        names = ["cell_index", *self.spec.axis_names, *(r.csv for r in self.spec.results)]
        lines = [",".join(names)]
        cols = [self.columns[k] for k in names]
        for row in zip(*cols, strict=True):
            lines.append(",".join(_fmt_csv(v) for v in row))
        return "\n".join(lines) + "\n"

    def to_xarray(self, attrs: Mapping[str, Any] | None = None) -> Any:
        """An :class:`xarray.Dataset` with the axes as named dimensions and units in attributes.

        Needs the optional ``xarray`` extra (raises :class:`ImportError` without it).
        """
        import xarray as xr

        coords = {}
        for a in self.spec.axes:
            rule = a.rule
            vals = np.asarray(a.values, dtype=str if rule.kind == "str" else None)
            dim = a.name.removesuffix("_" + rule.unit) if rule.unit else a.name
            coords[dim] = (dim, vals, {"units": rule.unit or "1", "long_name": rule.description})
        dims = tuple(coords)
        data_vars = {
            r.name: (dims, self.grid(r.csv), {"units": r.units, "long_name": r.long_name})
            for r in self.spec.results
        }
        ds = xr.Dataset(data_vars=data_vars, coords=coords)
        ds.attrs.update(
            {k: (v if isinstance(v, str) else json.dumps(v)) for k, v in (attrs or {}).items()}
        )
        return ds


def _fmt_csv(v: Any) -> str:
    if isinstance(v, float | np.floating):
        return repr(float(v)) if math.isfinite(v) else ("nan" if math.isnan(v) else str(float(v)))
    return str(v)


def _dask_available() -> bool:
    try:
        import dask  # noqa: F401
    except ImportError:
        return False
    return True


def run_sweep(
    spec: SweepSpec,
    *,
    scheduler: str = "threads",
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    client: Any = None,
    trials: Callable[..., Any] | None = None,
    num_workers: int | None = None,
) -> SweepResult:
    """Run a sweep on Dask (or serially) and assemble its results.

    Parameters
    ----------
    spec : SweepSpec
    scheduler : str
        ``"threads"`` (default), ``"processes"``, ``"synchronous"`` (Dask's local schedulers),
        or a cluster address ``"tcp://HOST:PORT"`` / ``"tls://..."`` (dask.distributed).
    out_dir : path, optional
        With it, each finished task is written atomically to ``out_dir/tasks/`` by this
        process, and ``resume`` reuses those files.
    resume : bool
        Recompute only the tasks missing from ``out_dir/tasks`` (same spec, checked by a
        fingerprint); without it, old task files are removed first.
    progress : callable, optional
        ``progress(done, total)`` in tasks, called in this thread after each task (including
        once at the start with the reused ones).
    client : distributed.Client, optional
        An existing client to use instead of ``scheduler``.
    trials : callable, optional
        Stand-in for :func:`usblkit.montecarlo.run_trials` (see :func:`compute_cells`).
    num_workers : int, optional
        Threads or processes of the local Dask schedulers (default: Dask's, the CPU count).

    Returns
    -------
    SweepResult
    """
    is_cluster = client is not None or "://" in scheduler
    if not is_cluster and scheduler not in LOCAL_SCHEDULERS:
        raise ValueError(
            f"scheduler must be one of {', '.join(LOCAL_SCHEDULERS)} or a cluster address "
            f"'tcp://HOST:PORT'; got {scheduler!r}"
        )
    tasks = spec.tasks()
    n_tasks = len(tasks)
    done_ids: set[int] = set()
    tasks_dir: Path | None = None
    if out_dir is not None:
        tasks_dir, done_ids = _prepare_tasks_dir(spec, Path(out_dir), resume)
    elif resume:
        raise ValueError("resume needs out_dir (the folder holding the tasks of the first run)")
    todo = [t for t in range(n_tasks) if t not in done_ids]
    results: dict[int, Mapping[str, np.ndarray]] = {}
    count = len(done_ids)
    if progress is not None:
        progress(count, n_tasks)

    def sink(task_id: int, res: Mapping[str, np.ndarray]) -> None:
        nonlocal count
        if task_id in results:  # a retried task delivered twice: keep the first
            return
        if tasks_dir is not None:
            _write_task(tasks_dir, task_id, res)
        results[task_id] = res
        count += 1
        if progress is not None:
            progress(count, n_tasks)

    note = ""
    used = scheduler
    if todo:
        if is_cluster:
            used = _run_distributed(spec, tasks, todo, sink, scheduler, client, trials)
        elif _dask_available():
            _run_local_dask(spec, tasks, todo, sink, scheduler, trials, num_workers)
        else:
            used = "serial"
            note = "dask is not installed (pip install 'usblkit[dask]'): running serially"
            for t in todo:
                sink(*_run_task(spec, t, tasks[t], trials))
    parts: list[Mapping[str, np.ndarray]] = []
    for t in range(n_tasks):
        if t in results:
            parts.append(results[t])
        else:
            assert tasks_dir is not None
            parts.append(_read_task(_task_path(tasks_dir, t)))
    return SweepResult(
        spec=spec,
        columns=_assemble(spec, parts),
        scheduler=used,
        n_tasks=n_tasks,
        tasks_computed=len(todo),
        tasks_reused=len(done_ids),
        note=note,
    )


def _run_local_dask(
    spec: SweepSpec,
    tasks: list[range],
    todo: list[int],
    sink: Callable[[int, Mapping[str, np.ndarray]], None],
    scheduler: str,
    trials: Callable[..., Any] | None,
    num_workers: int | None,
) -> None:
    """Dask's local schedulers; a callback hands each finished task to ``sink`` in this thread."""
    import dask
    from dask.callbacks import Callback

    spec_d = dask.delayed(spec, traverse=False)
    keys = {f"usblkit-sweep-task-{t}": t for t in todo}
    graph = [
        dask.delayed(_run_task, pure=True)(
            spec_d, t, tasks[t], trials, dask_key_name=f"usblkit-sweep-task-{t}"
        )
        for t in todo
    ]

    class _Sink(Callback):
        def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
            if key in keys:
                sink(*result)

    kw: dict[str, Any] = {"scheduler": scheduler}
    if num_workers is not None and scheduler != "synchronous":
        kw["num_workers"] = num_workers
    with _Sink():
        dask.compute(*graph, **kw)


def _run_distributed(
    spec: SweepSpec,
    tasks: list[range],
    todo: list[int],
    sink: Callable[[int, Mapping[str, np.ndarray]], None],
    address: str,
    client: Any,
    trials: Callable[..., Any] | None,
) -> str:
    """dask.distributed: submit every task, collect them with ``as_completed``."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError(
            f"scheduler {address!r} needs dask.distributed: pip install 'usblkit[dask]'"
        ) from None

    own = client is None
    if own:
        client = Client(address, timeout="30s")
    try:
        fp = spec.fingerprint()[:12]
        # the spec (~5 kB pickled) travels inside every task rather than scattered once: data
        # scattered to a worker that dies is lost for good, and its dependents are cancelled
        futures = [
            client.submit(
                _run_task, spec, t, tasks[t], trials, key=f"usblkit-sweep-{fp}-{t}", pure=False
            )
            for t in todo
        ]
        for fut in as_completed(futures):
            sink(*fut.result())
            fut.release()
        return str(client.scheduler.address)
    finally:
        if own:
            client.close()
