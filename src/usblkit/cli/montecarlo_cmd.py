"""``usblkit montecarlo``: estimators against the Cramér-Rao bound (§4.2, Fig. 7)."""

from __future__ import annotations

import csv
import io
import time
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from usblkit.analysis import run_scenario_trials
from usblkit.cli._app import app
from usblkit.cli._common import (
    FormatOpt,
    OutOpt,
    OutputFormat,
    ScenarioOpt,
    SeedOpt,
    atomic_write_text,
    dumps,
    emit,
    guarded,
    scenario_with,
    stderr,
    stdout,
)
from usblkit.report import provenance


class _LazyProgress:
    """A Rich progress bar that appears only once a run has lasted more than a second."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.bar: Progress | None = None
        self.task: Any = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.t0 < 1.0:
                return
            self.bar = Progress(
                TextColumn("[bold]Monte Carlo"),
                BarColumn(),
                TextColumn("{task.completed:,}/{task.total:,} samples"),
                TimeRemainingColumn(),
                console=stderr,
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task("mc", total=total)
        self.bar.update(self.task, completed=done, total=total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


@app.command("montecarlo")
@guarded
def montecarlo_cmd(
    scenario: ScenarioOpt = "paper",
    estimator: Annotated[
        str | None,
        typer.Option("--estimator", help="known-depth, range or shared-offset (the J_m bound)."),
    ] = None,
    m: Annotated[
        list[int] | None, typer.Option("--m", help="Formation size m (repeat for several).")
    ] = None,
    depth: Annotated[float | None, typer.Option("--depth", help="AUV depth z [m].")] = None,
    horizontal_distance: Annotated[
        list[float] | None,
        typer.Option("--horizontal-distance", help="USV-AUV distance p [m] (repeat)."),
    ] = None,
    samples: Annotated[int | None, typer.Option("--samples", help="Samples per point.")] = None,
    n_jobs: Annotated[int, typer.Option("--n-jobs", min=1, help="Worker threads.")] = 1,
    fmt: FormatOpt = OutputFormat.table,
    out: OutOpt = None,
    seed: SeedOpt = None,
) -> None:
    """Point error ε_p² of a USBL estimator next to the bound it should meet (Fig. 7)."""
    sc = scenario_with(
        scenario,
        {
            "montecarlo.estimator": estimator,
            "montecarlo.m_values": m or None,
            "montecarlo.depth_m": depth,
            "montecarlo.horizontal_distances_m": horizontal_distance or None,
            "montecarlo.samples": samples,
        },
    )
    seed_value = sc.montecarlo.seed if seed is None else seed
    bar = _LazyProgress()
    t0 = time.perf_counter()
    try:
        results = run_scenario_trials(sc, seed=seed_value, n_jobs=n_jobs, progress=bar)
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    mc = sc.montecarlo
    records: list[dict[str, Any]] = []
    for mm, res in results.items():
        for rec in res.to_records():
            records.append({"m": mm, **rec})
    failed = sum(int(r.n_failed.sum()) for r in results.values())
    summary = {
        "estimator": mc.estimator,
        "depth_m": mc.depth,
        "samples": mc.samples,
        "seed": seed_value,
        "phase_noise_rad": sc.usbl.phase_noise,
        "elapsed_s": elapsed,
        "n_failed": failed,
        "points": records,
        "provenance": provenance(sc, seed=seed_value, command="montecarlo"),
    }
    if failed:
        stderr.print(
            f"[yellow]warning:[/yellow] {failed} samples failed (direction at/above the horizon, "
            "or Gauss-Newton not converged) and were dropped from the statistics"
        )
    if out is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.montecarlo import plot_fig7

        buf = io.StringIO()
        keys = list(records[0].keys())
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        w.writerows(records)
        save_figure(plot_fig7(results), out / "montecarlo")
        atomic_write_text(out / "montecarlo.csv", buf.getvalue())
        atomic_write_text(out / "montecarlo.json", dumps(summary) + "\n")

    def table() -> None:
        t = Table(
            title=f"Monte Carlo: {mc.estimator}, z = {mc.depth:g} m, n = {mc.samples}, "
            f"σ = {sc.usbl.phase_noise:g} rad, seed {seed_value} ({elapsed:.1f} s)",
            title_justify="left",
        )
        for col in ("m", "p [m]", "ε_p² [m²]", "bound [m²]", "ratio", "± s.e.", "|bias| [m]"):
            t.add_column(col.replace("[", "\\["), justify="right")
        for r in records:
            t.add_row(
                str(r["m"]),
                f"{r['horizontal_distance_m']:g}",
                f"{r['point_error_sq_m2']:.4g}",
                f"{r['bound_m2']:.4g}",
                f"{r['ratio']:.3f}",
                f"{r['ratio_std_error']:.3f}",
                f"{r['bias_m']:.3g}",
            )
        stdout.print(t)

    emit(summary, fmt, table)
