"""``usblkit compare-guidance``: the USV guidance comparison of docs/guidance.md (issue 18)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from usblkit.beyond import STUDY_SCENARIOS, guidance_study, guidance_table
from usblkit.cli._app import app
from usblkit.cli._common import (
    atomic_directory,
    guarded,
    provenance,
    scenario_with,
    stderr,
    stdout,
)
from usblkit.vocab import FORMATION_POLICIES


@app.command("compare-guidance")
@guarded
def compare_guidance(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Output folder (replaced atomically).")
    ] = Path("out/guidance"),
    scenarios: Annotated[
        list[str] | None,
        typer.Option(
            "--scenario", "-s", help="Preset or TOML (repeatable; default survey, paper)."
        ),
    ] = None,
    missions: Annotated[
        int, typer.Option("--missions", min=1, max=100000, help="Missions per policy pair.")
    ] = 20,
    duration: Annotated[
        float | None,
        typer.Option("--duration", min=1.0, help="Mission length [s] (default: per scenario)."),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Root seed of the missions.")] = 0,
    formation_policies: Annotated[
        list[str] | None,
        typer.Option(
            "--formation-policy",
            help="fixed and/or adaptive (repeatable; default both on the first scenario, "
            "fixed on the others).",
        ),
    ] = None,
    scheduler: Annotated[
        str,
        typer.Option(
            "--scheduler",
            help="threads, processes, synchronous, or a cluster address tcp://HOST:PORT.",
        ),
    ] = "processes",
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Threads/processes of the local schedulers."),
    ] = None,
) -> None:
    """Missions per guidance (tour, station, info) x formation policy; table + figure."""
    names = scenarios or list(STUDY_SCENARIOS)
    results: dict[str, Any] = {"missions": missions, "seed": seed, "scenarios": {}}
    from usblkit.figures._common import save_figure
    from usblkit.figures.guidance import plot_guidance

    with (
        Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total} missions"),
            TimeElapsedColumn(),
            console=stderr,
        ) as bar,
        atomic_directory(out) as tmp,
    ):
        for name in names:
            sc = scenario_with(name)
            length = duration if duration is not None else STUDY_SCENARIOS.get(name)
            task = bar.add_task(name, total=None)

            def step(done: int, total: int, task: Any = task) -> None:
                bar.update(task, completed=done, total=total)

            policies = (
                tuple(formation_policies)
                if formation_policies
                else (FORMATION_POLICIES if name == names[0] else ("fixed",))
            )
            study = guidance_study(
                sc,
                formation_policies=policies,
                n_missions=missions,
                seed=seed,
                duration=length,
                scheduler=scheduler,
                num_workers=workers,
                progress=step,
            )
            fig = plot_guidance(study.sweep, study.tracks)
            save_figure(fig, tmp / f"guidance_{sc.name}", formats=("png", "svg"))
            table = guidance_table(study)
            (tmp / f"table_{sc.name}.md").write_text(table)
            results["scenarios"][sc.name] = {
                "duration_s": length if length is not None else sc.mission.duration,
                "stats": study.stats(),
                "margin_vs_tour": study.margin(),
                "scheduler": study.sweep.scheduler,
                "provenance": provenance(sc, seed=seed, command="compare-guidance"),
            }
            stdout.print(f"\n{sc.name} ({missions} missions per policy)\n{table}", markup=False)
        (tmp / "results.json").write_text(json.dumps(results, indent=2, default=str) + "\n")
    stdout.print(f"Wrote {out}/results.json, table_*.md and guidance_*.png.")


__all__ = ["compare_guidance"]
