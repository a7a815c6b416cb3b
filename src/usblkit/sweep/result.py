"""The assembled sweep: every cell exactly once, in cell order; CSV and xarray views."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit.sweep.spec import SweepSpec

__all__ = ["SweepResult", "assemble"]


def assemble(spec: SweepSpec, parts: Iterable[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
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
