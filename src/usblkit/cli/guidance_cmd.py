"""``usblkit compare-guidance``: the USV guidance comparison of docs/guidance.md.

Command modules import only Typer and the standard library at start-up: the study
(:mod:`usblkit.beyond`), NumPy, Matplotlib and Dask load inside the command.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _options
from usblkit.cli._progress import working
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES

GUIDANCE_FILES = ("results.json",)


KNOB = "--missions (or --duration-s)"


def check_cost(specs: list[Any], *, scheduler: str, workers: int | None, force: bool) -> None:
    """Refuse a study whose missions would take longer than the budget (:mod:`usblkit.budget`:
    every mission of every scenario, run two side by side on the reference laptop unless the
    scheduler is synchronous or ``--workers 1``)."""
    from usblkit import budget

    parallel = 1 if scheduler == "synchronous" else min(workers or 2, 2)
    costs = [spec.cost(parallel=parallel, knob=KNOB) for spec in specs]
    total = budget.Cost(KNOB, sum(x.work for x in costs), costs[0].unit,
                        sum(x.seconds for x in costs))  # fmt: skip
    budget.check(total, force=force)


@c.guarded
def compare_guidance(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="Output folder: new, empty or made by usblkit (see --force). "
            "[default: out/guidance]",
            show_default=False,
        ),
    ] = Path("out/guidance"),
    force: c.ForceOpt = False,
    scenarios: Annotated[
        list[str] | None,
        typer.Option(
            "--scenario", "-s", help="Preset or TOML (repeatable; default survey, paper)."
        ),
    ] = None,
    missions: Annotated[
        int,
        typer.Option(
            "--missions", min=1, max=100000, help="Missions per policy pair, 1..100000.",
        ),
    ] = 20,
    duration_s: Annotated[
        float | None,
        typer.Option(
            "--duration-s",
            help="Mission length [s], 0..1e7, 0 excluded (default: 1800 on survey, 600 on "
            "paper, else the scenario's [mission].duration_s).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[
        int,
        typer.Option("--seed", min=0, max=2**63 - 1, help="Root seed of the missions, 0..2^63-1."),
    ] = 0,
    guidances: _options.GuidancesOpt = None,
    formation_policies: _options.FormationPoliciesOpt = None,
    scheduler: Annotated[
        str,
        typer.Option(
            "--scheduler",
            help="threads, processes, synchronous, or a cluster address tcp://HOST:PORT.",
        ),
    ] = "processes",
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", min=1, max=1024,
            help="Threads/processes of the local schedulers, 1..1024 (default: the CPU count).",
        ),
    ] = None,
) -> None:  # fmt: skip
    """Missions per guidance policy x formation policy (the registered ones); table + figure."""
    from usblkit.cli.sweep_cmd import check_scheduler

    if duration_s is not None and not (math.isfinite(duration_s) and 0.0 < duration_s <= 1e7):
        raise ValueError(f"--duration-s must be in (0, 1e+07] s; got {duration_s:g}")
    defaults = {"survey": 1800.0, "paper": 600.0}  # usblkit.beyond.STUDY_SCENARIOS
    names = scenarios or list(defaults)
    loaded = [c.scenario_with(name) for name in names]  # every scenario checked before any work
    check_scheduler(scheduler)

    from usblkit.sweep.missions import MissionSweep

    specs = []
    for name, sc in zip(names, loaded, strict=True):
        policies = (
            tuple(map(str, formation_policies))
            if formation_policies
            else (tuple(FORMATION_POLICIES) if name == names[0] else ("fixed",))
        )
        specs.append(
            MissionSweep(
                sc,
                guidances=tuple(map(str, guidances or GUIDANCES)),
                formation_policies=policies,
                n_missions=missions,
                seed=seed,
                duration=duration_s if duration_s is not None else defaults.get(name),
            )
        )
    check_cost(specs, scheduler=scheduler, workers=workers, force=force)
    stems = [f"guidance_{sc.name}.{ext}" for sc in loaded for ext in ("png", "svg")]
    tables = [f"table_{sc.name}.md" for sc in loaded]
    target = c.prepare_output(
        out, command="compare-guidance", force=force,
        expected=(*GUIDANCE_FILES, *stems, *tables),
    )  # fmt: skip
    assert target is not None

    from usblkit.beyond import STUDY_SCENARIOS, guidance_study, guidance_table
    from usblkit.figures._common import save_figure
    from usblkit.figures.guidance import plot_guidance

    assert STUDY_SCENARIOS == defaults
    results: dict[str, Any] = {"missions": missions, "seed": seed, "scenarios": {}}
    printed: list[str] = []
    with target.staging() as tmp:
        for sc, spec in zip(loaded, specs, strict=True):
            with working(f"compare-guidance {sc.name}", unit="missions") as step:
                study = guidance_study(
                    spec,
                    scheduler=scheduler,
                    num_workers=workers,
                    progress=step,
                )
            fig = plot_guidance(study.sweep, study.tracks)
            save_figure(fig, tmp / f"guidance_{sc.name}", formats=("png", "svg"))
            table = guidance_table(study)
            c.atomic_write_text(tmp / f"table_{sc.name}.md", table)
            length = spec.duration
            results["scenarios"][sc.name] = {
                "duration_s": length if length is not None else sc.mission.duration,
                "stats": study.stats(),
                "margin_vs_tour": study.margin(),
                "scheduler": study.sweep.scheduler,
                "provenance": c.provenance(sc, seed=seed, command="compare-guidance"),
            }
            printed.append(f"\n{sc.name} ({missions} missions per policy)\n{table}")
        c.atomic_write_text(tmp / "results.json", json.dumps(results, indent=2, default=str) + "\n")
    for text in printed:
        c.stdout.print(text, markup=False)
    c.stdout.print(f"Wrote {out}/results.json, table_*.md and guidance_*.png.")


__all__ = ["compare_guidance"]
