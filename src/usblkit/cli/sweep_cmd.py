"""``usblkit sweep SPEC.toml``: a parameter sweep of the bound and the Monte Carlo on Dask."""

from __future__ import annotations

import importlib.util
import math
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from usblkit.cli._app import app
from usblkit.cli._common import (
    FormatOpt,
    OutOpt,
    OutputFormat,
    SeedOpt,
    atomic_write_text,
    dumps,
    emit,
    fail,
    guarded,
    print_table,
    provenance,
    stderr,
)
from usblkit.figures._common import public_mode, save_figure
from usblkit.sweep import SweepResult, SweepSpec, load_sweep, run_sweep


def sweep_provenance(spec: SweepSpec, result: SweepResult) -> dict[str, Any]:
    """Package version, sweep spec, scenario and seed of a sweep's outputs."""
    prov = provenance(spec.scenario, seed=spec.seed, command="sweep")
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


def write_outputs(result: SweepResult, out: Path, prov: dict[str, Any]) -> list[Path]:
    """results.csv, results.nc (with the xarray extra), provenance.json and the figures."""
    written = [atomic_write_text(out / "results.csv", result.to_csv_text())]
    if importlib.util.find_spec("xarray") is not None and importlib.util.find_spec("h5netcdf"):
        import os
        import tempfile

        ds = result.to_xarray(attrs={"title": f"usblkit sweep {result.spec.name}", **prov})
        fd, tmp = tempfile.mkstemp(prefix=".results.nc.", dir=out)
        os.close(fd)
        try:
            ds.to_netcdf(tmp, engine="h5netcdf")
            os.chmod(tmp, public_mode())
            os.replace(tmp, out / "results.nc")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(out / "results.nc")
    else:
        stderr.print("usblkit: note: xarray/h5netcdf not installed: no results.nc")
    written.append(atomic_write_text(out / "provenance.json", dumps(prov) + "\n"))

    from usblkit.figures.sweep import sweep_figures

    for stem, fig in sweep_figures(result).items():
        # PNG only: an SVG of a large pcolormesh grid is megabytes of paths
        written += save_figure(fig, out / "figures" / stem, formats=("png",))
    return written


@app.command("sweep")
@guarded
def sweep(
    spec_file: Annotated[Path, typer.Argument(help="Sweep spec TOML (see docs/sweeps.md).")],
    scheduler: Annotated[
        str,
        typer.Option(
            "--scheduler",
            help=(
                "auto (default: threads for a compiled Monte Carlo sweep, else synchronous), "
                "threads, processes, synchronous, or tcp://HOST:PORT of a cluster."
            ),
        ),
    ] = "auto",
    out: OutOpt = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Recompute only the tasks missing from DIR/tasks.")
    ] = False,
    seed: SeedOpt = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Threads/processes of the local schedulers."),
    ] = None,
    fmt: FormatOpt = OutputFormat.table,
) -> None:
    """Sweep the bound (and Monte Carlo) over the axes of SPEC_FILE on Dask."""
    spec = load_sweep(spec_file).with_seed(seed)
    if resume and out is None:
        raise ValueError("--resume needs --out DIR (the folder of the interrupted run)")
    t0 = time.perf_counter()
    state = {"done": 0, "total": len(spec.tasks())}
    try:
        with Progress(
            TextColumn("[bold]sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("tasks"),
            TimeElapsedColumn(),
            console=stderr,
            transient=False,
        ) as bar:
            task = bar.add_task("sweep", total=state["total"])

            def progress(done: int, total: int) -> None:
                state["done"] = done
                bar.update(task, completed=done, total=total)

            result = run_sweep(
                spec,
                scheduler=scheduler,
                out_dir=out,
                resume=resume,
                progress=progress,
                num_workers=workers,
            )
        elapsed = time.perf_counter() - t0
        if result.note:
            stderr.print(f"usblkit: note: {result.note}")
        info = summary(result, elapsed)
        if out is not None:
            prov = sweep_provenance(spec, result)
            info["outputs"] = [str(p) for p in write_outputs(result, out, prov)]
    except KeyboardInterrupt:
        where = ""
        if out is not None:
            where = f"; finished tasks are kept in {out / 'tasks'}: re-run with --resume"
        raise fail(f"interrupted after {state['done']} of {state['total']} tasks{where}") from None

    def table() -> None:
        rows = [
            ("sweep", f"{spec.name} ({spec.source})"),
            ("axes", ", ".join(f"{k} ({v})" for k, v in info["axes"].items())),
            ("cells", str(spec.n_cells)),
            ("tasks", f"{result.n_tasks} × ≤{spec.cells_per_task} cells"),
            ("computed / reused", f"{result.tasks_computed} / {result.tasks_reused}"),
            ("scheduler", result.scheduler),
            ("seed", str(spec.seed)),
            ("elapsed", f"{elapsed:.2f} s"),
        ]
        for name, r in info["results"].items():
            rows.append((name, f"{r['min']:.4g} … {r['max']:.4g}"))
        if out is not None:
            rows.append(("outputs", str(out)))
        print_table("Parameter sweep", rows)

    emit(info, fmt, table)
