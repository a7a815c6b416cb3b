"""Beyond the paper: stages of ``reproduce`` that measure what the paper does not.

Each stage has the shape of the paper's stages in :mod:`usblkit.reproduce` (a function of a
:class:`~usblkit.reproduce.Context` returning a :class:`~usblkit.reproduce.StageResult` of
:class:`~usblkit.report.FigureEntry`); :func:`usblkit.reproduce.reproduce` runs
:func:`stages` after the paper's.

* ``guidance``: the USV guidance policies (``tour``, ``station``, ``info``) × the formation
  policies (``fixed``, ``adaptive``), many independent missions each on the ``survey`` and the
  ``paper`` presets (:func:`guidance_study`, on :mod:`usblkit.sweep.missions`), with the table
  of mean ± standard error and the figure of docs/guidance.md.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from usblkit import mission
from usblkit.figures._common import save_figure
from usblkit.report import FigureEntry
from usblkit.reproduce import Context, Stage, StageResult
from usblkit.scenario import Scenario, load_scenario
from usblkit.sweep.missions import (
    METRICS,
    MissionSweep,
    MissionSweepResult,
    paired_ratio,
    run_mission_sweep,
    summarize,
)
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES

__all__ = [
    "STUDY_SCENARIOS",
    "GuidanceStudy",
    "guidance_study",
    "guidance_table",
    "stage_guidance",
    "stages",
]

#: The comparison's scenarios and mission lengths [s] (None: the preset's), sized for a 2-core
#: machine: 30 min of the survey (the first 2 km leg and the turn), 10 min of the paper's
#: mission (its AUVs are 13 m apart: every policy serves all of them).
STUDY_SCENARIOS: dict[str, float | None] = {"survey": 1800.0, "paper": 600.0}


@dataclass(frozen=True)
class GuidanceStudy:
    """The comparison on one scenario: the sweep and one mission's result per guidance."""

    sweep: MissionSweepResult
    tracks: Mapping[str, mission.MissionResult]

    def stats(self) -> dict[str, dict[str, list[float]]]:
        """{"guidance/formation": {metric: [mean, SE]}} across missions."""
        spec = self.sweep.spec
        out: dict[str, dict[str, list[float]]] = {}
        for g in spec.guidances:
            for f in spec.formation_policies:
                cols = self.sweep.select(g, f)
                out[f"{g}/{f}"] = {m: list(summarize(cols[m])) for m in METRICS}
                per = cols["error_mean_m_auv"]
                out[f"{g}/{f}"]["error_mean_m_per_auv"] = [float(v) for v in per.mean(axis=0)]
        return out

    def margin(self, metric: str = "error_mean_m") -> dict[str, list[float]]:
        """1 - mean(policy)/mean(tour) per policy (fixed formation) ± delta-method SE."""
        spec = self.sweep.spec
        base = self.sweep.select("tour", "fixed")[metric] if "tour" in spec.guidances else None
        out: dict[str, list[float]] = {}
        if base is None:
            return out
        for g in spec.guidances:
            for f in spec.formation_policies:
                if (g, f) == ("tour", "fixed"):
                    continue
                r, se = paired_ratio(self.sweep.select(g, f)[metric], base)
                out[f"{g}/{f}"] = [1.0 - r, se]
        return out


def guidance_study(
    scenario: Scenario,
    *,
    n_missions: int,
    seed: int = 0,
    duration: float | None = None,
    guidances: tuple[str, ...] = GUIDANCES,
    formation_policies: tuple[str, ...] = FORMATION_POLICIES,
    scheduler: str = "threads",
    num_workers: int | None = None,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> GuidanceStudy:
    """Run the missions of one scenario (:func:`usblkit.sweep.missions.run_mission_sweep`)
    and one mission (the first seed, fixed formation) per guidance for the track figure."""
    spec = MissionSweep(
        scenario,
        guidances=guidances,
        formation_policies=formation_policies,
        n_missions=n_missions,
        seed=seed,
        duration=duration,
    )
    sweep = run_mission_sweep(
        spec, scheduler=scheduler, num_workers=num_workers, client=client, progress=progress
    )
    first = {spec.cell(i)[:2]: i for i in reversed(range(spec.n_cells))}
    tracks = {g: spec.run_cell(first[(g, formation_policies[0])]) for g in guidances}
    return GuidanceStudy(sweep, tracks)


def guidance_table(study: GuidanceStudy) -> str:
    """The Markdown table of mean ± SE per policy (docs/guidance.md)."""
    stats = study.stats()
    margin = study.margin()
    head = (
        "| guidance / formation | time-mean error [m] | p95 error [m] | PCRLB [m] | fix rate | "
        "longest gap [s] | USV distance [km] | error vs tour/fixed |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for key, s in stats.items():
        m = margin.get(key)
        vs = "—" if m is None else f"{100 * m[0]:.1f} % ± {100 * m[1]:.1f} % lower"
        if m is not None and m[0] < 0:
            vs = f"{-100 * m[0]:.1f} % ± {100 * m[1]:.1f} % higher"
        rows.append(
            f"| {key} | {s['error_mean_m'][0]:.3f} ± {s['error_mean_m'][1]:.3f} "
            f"| {s['error_p95_m'][0]:.3f} ± {s['error_p95_m'][1]:.3f} "
            f"| {s['pcrlb_mean_m'][0]:.3f} ± {s['pcrlb_mean_m'][1]:.3f} "
            f"| {s['fix_rate'][0]:.3f} ± {s['fix_rate'][1]:.3f} "
            f"| {s['longest_gap_s'][0]:.0f} ± {s['longest_gap_s'][1]:.0f} "
            f"| {s['usv_distance_m'][0] / 1e3:.2f} ± {s['usv_distance_m'][1] / 1e3:.2f} | {vs} |"
        )
    return head + "\n".join(rows) + "\n"


def stage_guidance(ctx: Context) -> StageResult:
    """USV guidance policies × formation policies on ``survey`` and ``paper``."""
    from usblkit.figures.guidance import plot_guidance

    n_missions = 2 if ctx.quick else 20
    entries, numbers = [], {}
    for name, duration in STUDY_SCENARIOS.items():
        if ctx.quick and name != "survey":
            continue
        sc = load_scenario(name)
        length = 600.0 if ctx.quick else duration
        policies = ("fixed",) if ctx.quick or name != "survey" else FORMATION_POLICIES
        study = guidance_study(
            sc,
            n_missions=n_missions,
            seed=ctx.seed,
            duration=length,
            formation_policies=policies,
            scheduler="synchronous" if ctx.quick else "processes",
        )
        fig = plot_guidance(study.sweep, study.tracks)
        paths = save_figure(fig, ctx.out / f"guidance_{name}", formats=("png", "svg"))
        files = tuple(p.name for p in paths)
        stats, margin = study.stats(), study.margin()
        numbers[name] = {"n_missions": n_missions, "stats": stats, "margin_vs_tour": margin}
        info = margin.get("info/fixed", [float("nan"), float("nan")])
        entries.append(
            FigureEntry(
                key=f"guidance_{name}",
                title=f"Beyond the paper: USV guidance on '{name}'",
                caption=(
                    f"Position error vs time (mean over {n_missions} missions ± 2 SE) for the "
                    "USV guidance policies tour (the paper's repeated tours), station (the "
                    "summed-FIM optimum carried with the formation) and info (receding-horizon "
                    "expected information), and one mission's tracks per policy."
                ),
                files=files,
                numbers={"margin_info_vs_tour": info},
                paper_claim="The USV follows a tour passing every AUV at its optimal distance.",
                finding=(
                    f"info's time-mean error is {100 * info[0]:.1f} % ± {100 * info[1]:.1f} % "
                    f"lower than tour's (paired missions; negative: higher)."
                ),
            )
        )
    return StageResult(tuple(entries), {"guidance": numbers})


def stages() -> list[Stage]:
    """The stages beyond the paper, in order: (key, progress label, function)."""
    return [("guidance", "beyond: USV guidance policies", stage_guidance)]
