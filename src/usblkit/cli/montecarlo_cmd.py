"""``usblkit montecarlo``: estimators against the Cramér-Rao bound (§4.2, Fig. 7)."""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _options
from usblkit.cli._options import given, opt
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

MC_FILES = ("montecarlo.png", "montecarlo.svg", "montecarlo.csv", "montecarlo.json")


def _records(results: dict[int, Any]) -> list[dict[str, Any]]:
    return [{"m": mm, **rec} for mm, res in results.items() for rec in res.to_records()]


def _write(folder: Path, results: dict[int, Any], records: list[dict[str, Any]]) -> None:
    from usblkit.figures._common import save_figure
    from usblkit.figures.montecarlo import plot_fig7

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(records[0].keys()))
    w.writeheader()
    w.writerows(records)
    save_figure(plot_fig7(results), folder / "montecarlo")
    c.atomic_write_text(folder / "montecarlo.csv", buf.getvalue())


def _table(sc: Scenario, summary: dict[str, Any]) -> None:
    from rich.table import Table

    s = summary
    t = Table(
        title=f"Monte Carlo: {s['estimator']}, z = {s['depth_m']:g} m, n = {s['samples']}, "
        f"σ = {sc.usbl.phase_noise:g} rad, seed {s['seed']} ({s['elapsed_s']:.1f} s)",
        title_justify="left",
    )
    for col in ("m", "p [m]", "ε_p² [m²]", "bound [m²]", "ratio", "± s.e.", "|bias| [m]"):
        t.add_column(col.replace("[", "\\["), justify="right")
    for r in s["points"]:
        t.add_row(
            str(r["m"]),
            f"{r['horizontal_distance_m']:g}",
            f"{r['point_error_sq_m2']:.4g}",
            f"{r['bound_m2']:.4g}",
            f"{r['ratio']:.3f}",
            f"{r['ratio_std_error']:.3f}",
            f"{r['bias_m']:.3g}",
        )
    c.stdout.print(t)


def check_cost(sc: Scenario, *, force: bool, knob: str = "--samples") -> None:
    """Refuse a Monte Carlo whose estimated time is above the budget (usblkit.budget)."""
    from usblkit import budget

    mc = sc.montecarlo
    cost = budget.montecarlo_cost(
        samples=mc.samples,
        m_values=mc.m_values,
        n_distances=len(mc.horizontal_distances),
        estimator=mc.estimator,
        knob=knob,
    )
    budget.check(cost, force=force)


@c.guarded
def montecarlo_cmd(
    scenario: c.ScenarioOpt = "paper",
    estimator: _options.EstimatorOpt = None,
    m: Annotated[list[int] | None, opt("--m", "montecarlo.m_values")] = None,
    depth_m: Annotated[float | None, opt("--depth-m", "montecarlo.depth_m")] = None,
    horizontal_distance_m: Annotated[
        list[float] | None, opt("--horizontal-distance-m", "montecarlo.horizontal_distances_m")
    ] = None,
    samples: Annotated[int | None, opt("--samples", "montecarlo.samples")] = None,
    n_jobs: Annotated[
        int, typer.Option("--n-jobs", min=1, max=256, help="Worker threads, 1..256.")
    ] = 1,
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """Point error ε_p² of a USBL estimator next to the bound it should meet (Fig. 7)."""
    sc = c.scenario_with(scenario, given(montecarlo_cmd, locals()))
    check_cost(sc, force=force)
    run = c.Run.prepare("montecarlo", out, force=force, files=MC_FILES)
    seed_value = sc.montecarlo.seed if seed is None else seed

    from usblkit.analysis import run_scenario_trials

    t0 = time.perf_counter()
    with working("Monte Carlo", unit="samples") as bar:
        results = run_scenario_trials(
            sc, seed=seed_value, n_jobs=n_jobs, progress=bar, max_seconds=None
        )  # checked above
    mc = sc.montecarlo
    failed = sum(int(r.n_failed.sum()) for r in results.values())
    summary: dict[str, Any] = {
        "estimator": mc.estimator,
        "depth_m": mc.depth,
        "samples": mc.samples,
        "seed": seed_value,
        "phase_noise_rad": sc.usbl.phase_noise,
        "elapsed_s": time.perf_counter() - t0,
        "n_failed": failed,
        "points": _records(results),
        "provenance": run.provenance(sc, seed=seed_value),
    }
    if failed:
        c.stderr.print(
            f"[yellow]warning:[/yellow] {failed} samples failed (direction at/above the horizon, "
            "or Gauss-Newton not converged) and were dropped from the statistics"
        )
    run.write(lambda tmp: _write(tmp, results, summary["points"]), "montecarlo.json", summary)
    c.emit(summary, fmt, lambda: _table(sc, summary))
