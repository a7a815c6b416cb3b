"""The cell function: one task's results, as thin adapters over fisher/formation and montecarlo.

The bound is vectorized over the cells of a task (one batched
:func:`usblkit.fisher.fisher_information` per (m, α) group); the Monte Carlo is one
:func:`usblkit.montecarlo.run_trials` call per cell, seeded by :func:`cell_seed`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from usblkit._types import FloatArray
from usblkit.sweep.spec import RESULTS, SweepSpec

__all__ = ["cell_seed", "compute_cells", "run_task"]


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
    array = spec.scenario.array()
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
            array=array,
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
) -> dict[str, FloatArray]:
    """One :func:`usblkit.montecarlo.run_trials` per cell, seeded by :func:`cell_seed`."""
    from usblkit import montecarlo
    from usblkit.usbl import MeasurementNoise

    n = cells.size
    names = [r.csv for r in RESULTS if r.monte_carlo]
    out = {k: np.empty(n) for k in names}
    array = spec.scenario.array()
    for j, i in enumerate(cells):
        m, step = int(par["m"][j]), float(par["azimuth_step"][j])
        res = montecarlo.run_trials(
            montecarlo.TrialGeometry.ring(
                float(par["horizontal_distance"][j]),
                float(par["depth"][j]),
                n_auv=m,
                azimuths=None if math.isnan(step) else _azimuths(m, step),
            ),
            array=array,
            noise=MeasurementNoise(
                phase=float(par["phase_noise"][j]), timing=float(par["timing_noise"][j])
            ),
            estimator=str(par["estimator"][j]),
            design=montecarlo.TrialDesign(
                n_samples=int(par["samples"][j]),
                seed=cell_seed(spec.seed, int(i)),
                max_seconds=None,  # the sweep's cost is checked as a whole (run.sweep_cost)
            ),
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


def compute_cells(spec: SweepSpec, cells: Iterable[int]) -> dict[str, np.ndarray]:
    """Results of the given cells: ``cell_index`` and one array per result column.

    This is the body of a task. The bound is vectorized over the cells; the Monte Carlo (when
    ``spec.monte_carlo``) is one :func:`usblkit.montecarlo.run_trials` call per cell with the
    seed :func:`cell_seed`.

    Parameters
    ----------
    spec : SweepSpec
    cells : iterable of int
        Cell indices in [0, spec.n_cells).
    """
    idx = np.asarray(list(cells) if not isinstance(cells, np.ndarray) else cells, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= spec.n_cells):
        raise ValueError(f"cells must be in [0, {spec.n_cells}); got {idx.min()}..{idx.max()}")
    par = spec.parameters(idx)
    out: dict[str, np.ndarray] = {"cell_index": idx}
    out.update(_bound_columns(spec, par))
    if spec.monte_carlo:
        out.update(_monte_carlo_columns(spec, par, idx))
    return out


def run_task(spec: SweepSpec, task_id: int, cells: range) -> tuple[int, dict[str, np.ndarray]]:
    """One task: ``(task_id, compute_cells(spec, cells))`` (what a Dask worker runs)."""
    return task_id, compute_cells(spec, np.arange(cells.start, cells.stop))
