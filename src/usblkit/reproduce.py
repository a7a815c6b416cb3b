"""The main job: every figure of the paper, recomputed, corrected and reported (SPEC §8).

This is the high-level chain on top of the models (like pvlib's ModelChain): each *stage* calls
the library functions that define its numbers, draws its figure(s) and returns a
:class:`~usblkit.report.FigureEntry` with the headline numbers, the paper's claim and what we
find. :func:`reproduce` runs the stages into a folder and writes ``results.json``,
``provenance.json``, ``report.md`` and ``report.html`` there. The CLI wraps it in an atomic
folder swap and a progress bar.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from usblkit import acoustics
from usblkit.figures._common import save_figure
from usblkit.report import FigureEntry, Report, provenance, write_html, write_markdown
from usblkit.scenario import Scenario

__all__ = ["Context", "StageResult", "reproduce", "stages"]


@dataclass(frozen=True)
class Context:
    """What every stage needs: the scenario, the output folder, the seed and the run size."""

    scenario: Scenario
    out: Path
    seed: int
    quick: bool


@dataclass(frozen=True)
class StageResult:
    """A stage's figure entries and its headline numbers for ``results.json``."""

    figures: tuple[FigureEntry, ...]
    results: Mapping[str, Any] = field(default_factory=dict)


Stage = tuple[str, str, Callable[[Context], StageResult]]


def _save(ctx: Context, fig: Any, stem: str) -> tuple[str, ...]:
    paths = save_figure(fig, ctx.out / stem, formats=("png", "svg"))
    return tuple(p.name for p in paths)


# ------------------------------------------------------------------------------------------
# Stages
# ------------------------------------------------------------------------------------------


def stage_link_budget(ctx: Context) -> StageResult:
    """Link budget, Eqs. (1)-(9): r_c, NL, alpha, DI; EM vs range and the noise spectrum."""
    from usblkit.figures.link_budget import plot_link_budget

    sc = ctx.scenario
    kw = sc.link_budget_kwargs()
    env = {"wind_speed": kw["wind_speed"], "shipping": kw["shipping"]}
    rc = float(acoustics.detection_range(**kw))
    realistic = {**kw, "source_level": 190.0}
    rc_190 = float(acoustics.detection_range(**realistic))
    numbers = {
        "source_level_db": kw["source_level"],
        "detection_range_m": rc,
        "detection_range_at_190_db_m": rc_190,
        "noise_level_db": float(acoustics.noise_spectrum_level(kw["frequency"], **env)),
        "absorption_db_per_km": float(acoustics.thorp_absorption(kw["frequency"])),
        "directivity_index_db": float(acoustics.directivity_index(kw["n_transducers"])),
        "max_transmission_loss_db": float(
            acoustics.max_transmission_loss(**{k: v for k, v in kw.items() if k != "spreading"})
        ),
    }
    fig = plot_link_budget(kw, title=f"Link budget ({sc.name})")
    files = _save(ctx, fig, "link_budget")
    entry = FigureEntry(
        key="link-budget",
        title="Link budget (Eqs. 1-9)",
        caption=(
            "Left: echo margin EM of the active sonar equation (Eq. 1) against one-way range, with "
            "the detection range r_c where EM = 0 (corrected Eq. 9, Lambert-W closed form). Right: "
            "Stojanovic's four ambient-noise components and their sum (Eqs. 4-8); the dot marks "
            "the operating frequency."
        ),
        files=files,
        numbers=numbers,
        paper_claim="Source level 'TL = 500 dB'; r_c = argmax_l {EM ≥ 0} (no number given).",
        finding=(
            f"SL = 500 dB gives r_c = {rc / 1000:.1f} km, far beyond the 3 km region; a realistic "
            f"SL = 190 dB gives {rc_190 / 1000:.2f} km, which still covers the paper's region."
            if kw["source_level"] == 500.0
            else f"r_c = {rc / 1000:.2f} km at SL = {kw['source_level']:g} dB."
        ),
    )
    return StageResult((entry,), {"link_budget": numbers})


def stages() -> list[Stage]:
    """The stages of the reproduction, in order: (key, progress label, function)."""
    return [
        ("link_budget", "link budget (Eqs 1-9)", stage_link_budget),
    ]


def reproduce(
    scenario: Scenario,
    out: Path,
    *,
    seed: int,
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every stage into the (existing, empty) folder ``out`` and write the report files.

    Parameters
    ----------
    scenario
        The scenario (normally the ``paper`` preset).
    out
        Folder to write into; the CLI passes a temporary folder that it renames on success.
    seed
        Root seed for every random draw (Monte Carlo).
    quick
        Smaller grids and sample counts (for tests): same outputs, coarser numbers.
    progress
        Called with the label of each stage as it starts.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    ctx = Context(scenario=scenario, out=out, seed=seed, quick=quick)
    figures: list[FigureEntry] = []
    results: dict[str, Any] = {"scenario": scenario.name, "seed": seed, "quick": quick}
    for _key, label, fn in stages():
        if progress is not None:
            progress(label)
        res = fn(ctx)
        figures.extend(res.figures)
        results.update(res.results)
    prov = provenance(scenario, seed=seed, command="reproduce")
    results["provenance"] = {k: prov[k] for k in ("version", "seed", "created_utc")}
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    (out / "provenance.json").write_text(json.dumps(prov, indent=2, default=str) + "\n")
    report = Report(
        title="usblkit: USBL cooperative location of an AUV formation, reproduced",
        summary=(
            "Every figure of the paper 'Fisher-Information-Matrix-Based USBL Cooperative Location "
            "in USV-AUV Networks' recomputed by usblkit from the scenario "
            f"'{scenario.name}', with the paper's errata corrected. Each figure shows the "
            "paper's claim next to what we find."
        ),
        figures=figures,
        provenance=prov,
    )
    write_markdown(report, out / "report.md")
    write_html(report, out)
    return results
