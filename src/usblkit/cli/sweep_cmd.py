"""``usblkit sweep SPEC.toml``: a parameter sweep of the bound and the Monte Carlo on Dask."""

from __future__ import annotations

import contextlib
import importlib.util
import math
import socket
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._progress import Working

if TYPE_CHECKING:
    from usblkit.sweep import SweepResult, SweepSpec

SWEEP_FILES = ("results.csv", "results.nc", "provenance.json")


def sweep_provenance(spec: SweepSpec, result: SweepResult) -> dict[str, Any]:
    """Package version, sweep spec, scenario and seed of a sweep's outputs."""
    prov = c.provenance(spec.scenario, seed=spec.seed, command="sweep")
    prov.update(
        {
            "sweep_source": spec.source,
            "sweep_spec": spec.to_dict(),
            "sweep_fingerprint": spec.fingerprint(),
            "seeding": "cell i uses numpy SeedSequence(seed, spawn_key=(i,))",
            "scheduler": result.scheduler,
            "n_cells": spec.n_cells,
            "n_tasks": result.n_tasks,
            "tasks_computed": result.tasks_computed,
            "tasks_reused": result.tasks_reused,
        }
    )
    return prov


def summary(result: SweepResult, elapsed: float) -> dict[str, Any]:
    """Headline numbers of a sweep: sizes, task counts and the range of every result."""
    import numpy as np

    spec = result.spec
    ranges = {}
    for r in spec.results:
        col = np.asarray(result.columns[r.csv], dtype=float)
        fin = col[np.isfinite(col)]
        ranges[r.csv] = {
            "min": float(fin.min()) if fin.size else math.nan,
            "max": float(fin.max()) if fin.size else math.nan,
        }
    return {
        "sweep": spec.name,
        "scenario": spec.scenario.name,
        "axes": {a.name: len(a.values) for a in spec.axes},
        "n_cells": spec.n_cells,
        "monte_carlo": spec.monte_carlo,
        "seed": spec.seed,
        "scheduler": result.scheduler,
        "n_tasks": result.n_tasks,
        "cells_per_task": spec.cells_per_task,
        "tasks_computed": result.tasks_computed,
        "tasks_reused": result.tasks_reused,
        "elapsed_s": elapsed,
        "results": ranges,
    }


def output_files(spec: SweepSpec) -> tuple[str, ...]:
    """Every file a sweep writes into ``--out``: :data:`SWEEP_FILES` and its figures."""
    from usblkit.figures.sweep import sweep_figure_axes

    return (*SWEEP_FILES, *(f"figures/{stem}.png" for stem in sweep_figure_axes(spec)))


def write_outputs(result: SweepResult, out: Path, prov: dict[str, Any]) -> list[Path]:
    """results.csv, results.nc (with the xarray extra), provenance.json and the figures."""
    written = [c.atomic_write_text(out / "results.csv", result.to_csv_text())]
    if importlib.util.find_spec("xarray") is not None and importlib.util.find_spec("h5netcdf"):
        from usblkit._files import replacing

        ds = result.to_xarray(attrs={"title": f"usblkit sweep {result.spec.name}", **prov})
        with replacing(out / "results.nc") as tmp, _no_dask_client():
            ds.to_netcdf(tmp, engine="h5netcdf")
        written.append(out / "results.nc")
    else:
        c.stderr.print("usblkit: note: xarray/h5netcdf not installed: no results.nc")
    written.append(c.atomic_write_text(out / "provenance.json", c.dumps(prov) + "\n"))

    from usblkit.figures._common import save_figure
    from usblkit.figures.sweep import sweep_figures

    for stem, fig in sweep_figures(result).items():
        # PNG only: an SVG of a large pcolormesh grid is megabytes of paths
        written += save_figure(fig, out / "figures" / stem, formats=("png",))
    return written


def _no_dask_client() -> contextlib.AbstractContextManager[Any]:
    """A ``with`` block in which Dask's current scheduler is the synchronous one.

    The dataset written is in memory (NumPy arrays), yet xarray's ``to_netcdf`` asks Dask
    which scheduler is current to choose its write lock: under a current
    ``distributed.Client`` that is a ``distributed.Lock`` held on the cluster's scheduler.
    Writing a file must not depend on a cluster, nor on whatever client a caller left current.
    """
    if importlib.util.find_spec("dask") is None:
        return contextlib.nullcontext()
    import dask

    return dask.config.set(scheduler="synchronous")


def _connect_timeout(seconds: str) -> contextlib.AbstractContextManager[Any]:
    """A ``with`` block in which dask.distributed gives up a connection after ``seconds``.

    distributed is imported first: its defaults enter ``dask.config`` when it is imported,
    and ``dask.config.set`` of a key in a section that does not exist yet creates the section
    and, on exit, deletes it whole, with every default merged into it in the meantime (after
    which anything that reads distributed's config, such as ``distributed.get_client``, which
    xarray calls, raises ``KeyError: 'distributed'``).
    """
    try:
        import distributed  # noqa: F401
    except ImportError:  # run_sweep says that a cluster needs the usblkit[dask] extra
        return contextlib.nullcontext()
    import dask

    return dask.config.set({"distributed.comm.timeouts.connect": seconds})


def check_cost(spec: SweepSpec, *, force: bool) -> None:
    """Refuse a sweep whose estimated time is above the budget (:func:`usblkit.sweep.sweep_cost`:
    the cells, their Monte Carlo and the tasks' overhead)."""
    from usblkit import budget
    from usblkit.sweep import sweep_cost

    budget.check(sweep_cost(spec), force=force)


def check_scheduler(scheduler: str, timeout: float = 5.0) -> None:
    """Refuse an unknown scheduler, and a cluster address where nothing answers (in seconds)."""
    from usblkit.sweep import LOCAL_SCHEDULERS

    if scheduler in LOCAL_SCHEDULERS:
        return
    scheme, sep, rest = scheduler.partition("://")
    if not sep or scheme not in ("tcp", "tls"):
        raise ValueError(
            f"--scheduler {scheduler!r}: expected one of {', '.join(LOCAL_SCHEDULERS)} or a "
            "cluster address tcp://HOST:PORT"
        )
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(
            f"--scheduler {scheduler!r}: no Dask scheduler answers ({reason})"
        ) from None


def _run(spec: SweepSpec, scheduler: str, target: Any, resume: bool, workers: int | None,
         bar: Any) -> SweepResult:  # fmt: skip
    from usblkit.sweep import run_sweep

    out_dir = target.folder if target is not None else None
    if target is not None:
        target.claim_tree("tasks")
    limit: Any = contextlib.nullcontext()
    if "://" in scheduler:  # a cluster that stops answering fails within seconds, not 30 s
        limit = _connect_timeout("8s")
    with limit:
        return run_sweep(spec, scheduler=scheduler, out_dir=out_dir, resume=resume,
                         progress=bar, num_workers=workers, max_seconds=None)  # fmt: skip


def _table(spec: SweepSpec, result: SweepResult, info: dict[str, Any], out: Path | None) -> None:
    rows = [
        ("sweep", f"{spec.name} ({spec.source})"),
        ("axes", ", ".join(f"{k} ({v})" for k, v in info["axes"].items())),
        ("cells", str(spec.n_cells)),
        ("tasks", f"{result.n_tasks} × ≤{spec.cells_per_task} cells"),
        ("computed / reused", f"{result.tasks_computed} / {result.tasks_reused}"),
        ("scheduler", result.scheduler),
        ("seed", str(spec.seed)),
        ("elapsed", f"{info['elapsed_s']:.2f} s"),
    ]
    for name, r in info["results"].items():
        rows.append((name, f"{r['min']:.4g} … {r['max']:.4g}"))
    if out is not None:
        rows.append(("outputs", str(out)))
    c.print_table("Parameter sweep", rows)


@c.guarded
def sweep(
    spec_file: Annotated[Path, typer.Argument(help="Sweep spec TOML (see docs/sweeps.md).")],
    scheduler: Annotated[
        str,
        typer.Option(
            "--scheduler",
            help=(
                "auto (default: threads for a compiled Monte Carlo sweep, else synchronous), "
                "threads, processes, synchronous, or tcp://HOST:PORT of a running cluster."
            ),
        ),
    ] = "auto",
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    resume: Annotated[
        bool, typer.Option("--resume", help="Recompute only the tasks missing from DIR/tasks.")
    ] = False,
    seed: c.SeedOpt = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, max=1024, help="Threads/processes of the local "
                     "schedulers, 1..1024 (default: the CPU count)."),
    ] = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
) -> None:  # fmt: skip
    """Sweep the bound (and Monte Carlo) over the axes of SPEC_FILE on Dask."""
    from usblkit.sweep import load_sweep

    spec = load_sweep(spec_file).with_seed(seed)
    if resume and out is None:
        raise ValueError("--resume needs --out DIR (the folder of the interrupted run)")
    check_cost(spec, force=force)
    check_scheduler(scheduler)
    target = c.prepare_output(
        out, command="sweep", force=force, expected=output_files(spec), trees=("tasks",)
    )
    t0 = time.perf_counter()
    bar = Working("sweep", unit="tasks")
    try:
        bar.start()
        result = _run(spec, scheduler, target, resume, workers, bar)
        bar.close()
        if result.note:
            c.stderr.print(f"usblkit: note: {result.note}")
        info = summary(result, time.perf_counter() - t0)
        if target is not None:
            prov = sweep_provenance(spec, result)
            with target.staging() as tmp:
                written = write_outputs(result, tmp, prov)
            info["outputs"] = [str(target.folder / p.relative_to(tmp)) for p in written]
    except c.InterruptedAfterWrite:
        raise  # the outputs are complete: guarded says so
    except KeyboardInterrupt:
        bar.close()  # erased before the line, so that the line is the last thing on a terminal
        where = f"; finished tasks are kept in {out / 'tasks'}: re-run with --resume" if out else ""
        total = bar.total or len(spec.tasks())
        raise c.interrupted(f"interrupted after {bar.done} of {total} tasks{where}") from None
    finally:
        bar.close()
    c.emit(info, fmt, lambda: _table(spec, result, info, out))
