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

Both are thin adapters over the model modules: this package only lays out the cells, batches
them into tasks, seeds them and moves the results around, in five modules read in pipeline
order: ``spec`` (axes, result columns, :class:`SweepSpec`) · ``load`` (the sweep file) ·
``cells`` (:func:`compute_cells`, the body of a task) · ``store`` (task checkpoints and their
manifest) · ``run`` (scheduling, :func:`run_sweep`) · ``result`` (:class:`SweepResult`).
None of them imports matplotlib, Typer, Rich, the CLI, figures or report (workers import
the package; an import-linter contract in pyproject.toml keeps it so).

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

from usblkit.sweep.cells import cell_seed, compute_cells
from usblkit.sweep.load import auto_cells_per_task, load_sweep, loads_sweep
from usblkit.sweep.result import SweepResult, assemble
from usblkit.sweep.run import (
    LOCAL_SCHEDULERS,
    THREADED_MIN_WORK,
    auto_scheduler,
    monte_carlo_work,
    run_sweep,
    sweep_cost,
)
from usblkit.sweep.spec import (
    AXES,
    MAX_AXIS_VALUES,
    MAX_CELLS,
    RESULTS,
    Axis,
    AxisRule,
    ResultColumn,
    SweepSpec,
    SweepSpecError,
)
from usblkit.vocab import ESTIMATORS

__all__ = [
    "AXES",
    "ESTIMATORS",
    "LOCAL_SCHEDULERS",
    "MAX_AXIS_VALUES",
    "MAX_CELLS",
    "RESULTS",
    "Axis",
    "AxisRule",
    "ResultColumn",
    "SweepResult",
    "SweepSpec",
    "SweepSpecError",
    "assemble",
    "auto_cells_per_task",
    "THREADED_MIN_WORK",
    "auto_scheduler",
    "cell_seed",
    "compute_cells",
    "load_sweep",
    "loads_sweep",
    "monte_carlo_work",
    "sweep_cost",
    "run_sweep",
]
