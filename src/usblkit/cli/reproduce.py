"""``usblkit reproduce``: the main job, every figure of the paper with a report (SPEC §8)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.cli import _common as c


def stages() -> list[Any]:
    """The paper's stages (:func:`usblkit.reproduce.stages`, imported when needed)."""
    from usblkit.reproduce import stages as _stages

    return _stages()


def all_stages() -> list[Any]:
    """Every stage run: the paper's, then beyond it (:func:`usblkit.reproduce.all_stages`)."""
    from usblkit.reproduce import all_stages as _all_stages

    return _all_stages()


@c.guarded
def reproduce(
    scenario: c.ScenarioOpt = "paper",
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="Output folder: new, empty or made by usblkit (see --force). [default: out]",
            show_default=False,
        ),
    ] = Path("out"),
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="Coarse grids and few samples (seconds, for tests).")
    ] = False,
    full: Annotated[
        bool,
        typer.Option(
            "--full",
            help="The full guidance study: 20 paired missions per policy pair, not 4 (minutes).",
        ),
    ] = False,
    fmt: c.FormatOpt = c.OutputFormat.table,
) -> None:
    """Recompute every figure of the paper into DIR with results.json and report.html."""
    if quick and full:
        raise ValueError("--quick and --full exclude each other; give one of them")
    from usblkit.cli import montecarlo_cmd, plan

    sc = c.scenario_with(scenario)
    if not sc.auvs:
        raise ValueError(
            f"scenario {sc.name!r} has no [[auv]] entries; reproduce needs them for the route "
            "of Fig. 6 (see `usblkit scenario show paper`)"
        )
    if not quick:
        montecarlo_cmd.check_cost(sc, force=force, knob="[montecarlo].samples")
        plan.check_cost(sc, force=force)
    from usblkit.reproduce import output_files

    target = c.prepare_output(
        out, command="reproduce", force=force, expected=output_files(sc, quick=quick, full=full)
    )
    assert target is not None
    seed_value = sc.montecarlo.seed if seed is None else seed

    from usblkit.cli._progress import working
    from usblkit.reproduce import reproduce as run_reproduce

    t0 = time.perf_counter()
    with (
        working("reproduce", stages=len(all_stages())) as bar,
        target.staging() as tmp,
    ):
        results = run_reproduce(
            sc, tmp, seed=seed_value, quick=quick, full=full, progress=bar.begin, tick=bar
        )
        bar.begin("writing the outputs")
    elapsed = time.perf_counter() - t0
    if fmt is c.OutputFormat.json:
        typer.echo(c.dumps({"out": str(out), "elapsed_s": elapsed, "results": results}))
    else:
        c.stdout.print(
            f"Wrote {out}/report.html, report.md, results.json, provenance.json and the figures "
            f"({elapsed:.1f} s)."
        )
