"""``usblkit reproduce``: the main job, every figure of the paper with a report (SPEC §8)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from usblkit.cli._app import app
from usblkit.cli._common import (
    FormatOpt,
    OutputFormat,
    ScenarioOpt,
    SeedOpt,
    atomic_directory,
    dumps,
    guarded,
    scenario_with,
    stderr,
    stdout,
)
from usblkit.reproduce import reproduce as run_reproduce
from usblkit.reproduce import stages


@app.command("reproduce")
@guarded
def reproduce(
    scenario: ScenarioOpt = "paper",
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Output folder (replaced atomically).")
    ] = Path("out"),
    seed: SeedOpt = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="Coarse grids and few samples (seconds, for tests).")
    ] = False,
    fmt: FormatOpt = OutputFormat.table,
) -> None:
    """Recompute every figure of the paper into DIR with results.json and report.html."""
    sc = scenario_with(scenario)
    seed_value = sc.montecarlo.seed if seed is None else seed
    from usblkit import beyond

    n = len(stages()) + len(beyond.stages())
    t0 = time.perf_counter()
    with (
        Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            console=stderr,
            transient=False,
        ) as bar,
        atomic_directory(out) as tmp,
    ):
        task = bar.add_task("reproduce", total=n)
        done = {"n": 0}

        def step(label: str) -> None:
            if done["n"]:
                bar.advance(task)
            done["n"] += 1
            bar.update(task, description=label)

        results = run_reproduce(sc, tmp, seed=seed_value, quick=quick, progress=step)
        bar.update(task, completed=n, description="report written")
    elapsed = time.perf_counter() - t0
    if fmt is OutputFormat.json:
        typer.echo(dumps({"out": str(out), "elapsed_s": elapsed, "results": results}))
    else:
        stdout.print(
            f"Wrote {out}/report.html, report.md, results.json, provenance.json and the figures "
            f"({elapsed:.1f} s)."
        )
