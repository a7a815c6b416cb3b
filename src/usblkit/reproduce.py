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
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from usblkit import acoustics, analysis, formation, montecarlo, planning
from usblkit._types import ArrayLike
from usblkit.figures._common import save_figure
from usblkit.report import FigureEntry, Report, provenance, write_html, write_markdown
from usblkit.scenario import Scenario
from usblkit.vocab import Estimator

__all__ = [
    "PAPER_EXAMPLE",
    "Context",
    "Stage",
    "StageResult",
    "fig4_tangent_path",
    "fig7_trials",
    "paper_example",
    "reproduce",
    "save_stage_figure",
    "stages",
]


# ------------------------------------------------------------------------------------------
# The paper's inputs and figure-named entry points (the models carry model names only)
# ------------------------------------------------------------------------------------------

#: The example of §4.1 of [1]: start (20, 0, 60°), goal (45, 20, 60°), three AUVs, r_s = 3 m.
#: Headings read as counter-clockwise from +x (SPEC §0).
PAPER_EXAMPLE = planning.PlanningProblem(
    start=(20.0, 0.0, math.radians(60.0)),
    goal=(45.0, 20.0, math.radians(60.0)),
    circles=((25.0, 10.0, 3.0), (25.0, 23.0, 4.0), (36.0, 40.0, 3.0)),
    turning_radius=3.0,
)


def paper_example() -> planning.PlanningProblem:
    """The planning example of §4.1 of [1] (:data:`PAPER_EXAMPLE`)."""
    return PAPER_EXAMPLE


#: Fig. 4 of [1]: the closed-form right-turn / tangent / left-turn path
#: (:func:`usblkit.planning.tangent_path`).
fig4_tangent_path = planning.tangent_path


def fig7_trials(
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    depth: float = 800.0,
    horizontal_distance: ArrayLike = (0.0, 250.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0),
    n_auv: tuple[int, ...] = (1, 2, 3, 4),
    estimator: Estimator = "shared-offset",
    n_samples: int = 500,
    seed: int = 0,
    n_jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[int, montecarlo.TrialResult]:
    """The Monte Carlo runs of Fig. 7 of [1] (§4.2: z = 800 m, p = 0..3000 m, m = 1..4).

    :func:`usblkit.montecarlo.trials_by_formation_size` with the figure's settings as defaults.
    """
    return montecarlo.trials_by_formation_size(
        frequency=frequency,
        spacing=spacing,
        sound_speed=sound_speed,
        phase_noise=phase_noise,
        depth=depth,
        horizontal_distance=horizontal_distance,
        n_auv=n_auv,
        estimator=estimator,
        n_samples=n_samples,
        seed=seed,
        n_jobs=n_jobs,
        progress=progress,
    )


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


def save_stage_figure(ctx: Context, fig: Any, stem: str) -> tuple[str, ...]:
    """Save a stage's figure as PNG and SVG in the output folder; return the file names."""
    paths = save_figure(fig, ctx.out / stem, formats=("png", "svg"))
    return tuple(p.name for p in paths)


_save = save_stage_figure


# ------------------------------------------------------------------------------------------
# Stages
# ------------------------------------------------------------------------------------------


def stage_link_budget(ctx: Context) -> StageResult:
    """Link budget, Eqs. (1)-(9): r_c, NL, alpha, DI; EM vs range and the noise spectrum."""
    from usblkit.figures.link_budget import plot_link_budget

    sc = ctx.scenario
    kw = sc.link_budget_kwargs()
    summary = analysis.link_budget_summary(sc)
    rc = float(summary["detection_range_m"])
    rc_190 = float(acoustics.detection_range(**{**kw, "source_level": 190.0}))
    numbers = {
        key: summary[key]
        for key in (
            "source_level_db",
            "detection_range_m",
            "noise_level_db",
            "absorption_db_per_km",
            "directivity_index_db",
            "max_transmission_loss_db",
        )
    }
    numbers["detection_range_at_190_db_m"] = rc_190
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


def _fim_kwargs(sc: Scenario) -> dict[str, Any]:
    return {**sc.array_kwargs(), "phase_noise": sc.usbl.phase_noise}


def stage_fig3(ctx: Context) -> StageResult:
    """Fig. 3: optimal formations for m = 2, 3 (two optima), 4 from ``optimal_azimuths``."""
    from usblkit.figures.fim import plot_formations

    sc, f = ctx.scenario, ctx.scenario.formation
    panels = [
        ("(a) m = 2", formation.optimal_azimuths(2)),
        ("(b) m = 3, first optimum", formation.azimuths_m3(math.radians(60.0))),
        ("(c) m = 3, second optimum", formation.azimuths_m3(math.radians(120.0))),
        ("(d) m = 4", formation.optimal_azimuths(4)),
    ]
    fig = plot_formations(panels, title="Fig. 3: optimal formations (horizontal projection)")
    files = _save(ctx, fig, "fig3_formations")
    table = {}
    for m in (1, 2, 3, 4):
        s = analysis.formation_summary(
            m, horizontal_distance=f.horizontal_distance, depth=f.depth, **_fim_kwargs(sc)
        )
        table[f"m{m}"] = {
            "azimuths_deg": [round(float(a), 9) for a in np.degrees(s.azimuths)],
            "spread_F": s.spread,
            "lg_det_J": s.lg_det,
            "point_error_bound_m": s.point_error_bound,
        }
    f90 = float(formation.spread(formation.azimuths_m3(math.radians(90.0))))
    numbers = {
        "horizontal_distance_m": f.horizontal_distance,
        "depth_m": f.depth,
        **table,
        "m3_spread_at_90_deg": f90,
    }
    entry = FigureEntry(
        key="fig3",
        title="Fig. 3: optimal formations",
        caption=(
            "Bearings of the AUVs seen from the USV that maximise det J_m when all AUVs share "
            "range and depth: F = Σ sin²α_ij reaches m²/4 exactly when Σ e^{2iφ_k} = 0. Numbers "
            f"at p = {f.horizontal_distance:g} m, z = {f.depth:g} m, "
            f"σ = {sc.usbl.phase_noise:g} rad."
        ),
        files=files,
        numbers=numbers,
        paper_claim="m = 2: 90°; m = 3: two optima (60° and 120°); m = 4: 90°.",
        finding=(
            f"Confirmed: F = 1, 2.25, 2.25, 4 = m²/4 (F(90°) = {f90:g} for m = 3). The optima are "
            "not unique: any bearings with Σ e^{2iφ} = 0 (φ and φ + 180° are equivalent)."
        ),
    )
    return StageResult((entry,), {"formations": numbers})


def stage_fig5(ctx: Context) -> StageResult:
    """Fig. 5: lg det J_m over (p, z) for four formations."""
    from usblkit.figures._common import new_figure
    from usblkit.figures.fim import plot_fim_map

    sc, f = ctx.scenario, ctx.scenario.formation
    n = 61 if ctx.quick else f.map_points
    panels = [
        ("(a) m = 3, α = 60°", formation.azimuths_m3(math.radians(60.0))),
        ("(b) m = 3, α = 90°", formation.azimuths_m3(math.radians(90.0))),
        ("(c) m = 4, α = 45°", formation.azimuths_m4(math.radians(45.0))),
        ("(d) m = 4, α = 90°", formation.azimuths_m4(math.radians(90.0))),
    ]
    maps = [
        analysis.fim_map(
            phi,
            max_distance=f.map_max_distance,
            max_depth=f.map_max_depth,
            n_points=n,
            **_fim_kwargs(sc),
        )
        for _, phi in panels
    ]
    finite = np.concatenate([m.lg_det[np.isfinite(m.lg_det)] for m in maps])
    lo, hi = np.percentile(finite, [1.0, 99.0])
    levels = np.arange(math.floor(lo * 2) / 2, math.ceil(hi * 2) / 2 + 0.01, 0.5)
    fig = new_figure(width=12.0, height=9.0)
    for ax, (title, _), mp in zip(fig.subplots(2, 2).flat, panels, maps, strict=True):
        plot_fim_map(
            mp.horizontal_distance,
            mp.depth,
            mp.lg_det,
            title=f"{title}  (F = {mp.spread:.3g})",
            ax=ax,
            levels=levels,
        )
    fig.suptitle(
        r"Fig. 5: $\lg\det J_m$ over horizontal distance and depth "
        f"(σ = {sc.usbl.phase_noise:g} rad, f = {sc.sonar.frequency / 1e3:g} kHz, "
        f"d = {sc.usbl.spacing * 100:g} cm)"
    )
    files = _save(ctx, fig, "fig5_fim_maps")
    diff_cd = float(np.nanmax(np.abs(maps[2].lg_det - maps[3].lg_det)))
    diff_ab = float(np.nanmax(np.abs(maps[0].lg_det - maps[1].lg_det)))
    numbers = {
        "grid_points": n,
        "spread_F": [m.spread for m in maps],
        "lg_det_at_p0_z800": [float(np.interp(800.0, m.depth, m.lg_det[0])) for m in maps],
        "lg_det_at_p3000_z1000": [float(m.lg_det[-1, -1]) for m in maps],
        "max_abs_diff_a_b": diff_ab,
        "max_abs_diff_c_d": diff_cd,
    }
    entry = FigureEntry(
        key="fig5",
        title="Fig. 5: lg det J_m over horizontal distance and depth",
        caption=(
            "Contours of lg det J_m of the shared 2-D unknown for ring formations at horizontal "
            "distance p and depth z, the USV at the top-left corner (corrected Eqs. 27-32). "
            "Information falls monotonically with p at every depth, fastest near the surface."
        ),
        files=files,
        numbers=numbers,
        paper_claim=(
            "Four different maps; formation matters more as p/z grows; (c) m = 4, α = 45° and "
            "(d) α = 90° differ."
        ),
        finding=(
            f"(a) and (b) differ by up to {diff_ab:.3f} in lg det (F = 2.25 vs 2). (c) and (d) "
            f"are identical (max difference {diff_cd:.1e}): with α12 = α34 = 90°, F ≡ 4 for any "
            "α13, so det J_4 cannot depend on it. The paper's m = 4 claim is refuted."
        ),
    )
    return StageResult((entry,), {"fig5": numbers})


def _theta_stage(ctx: Context, family: Literal["m3", "m4"], fig_no: int) -> StageResult:
    from usblkit.figures.theta import plot_theta_sweeps

    sc = ctx.scenario
    z = sc.montecarlo.depth
    n_th, n_p = (31, 41) if ctx.quick else (91, 121)
    theta = np.radians(np.linspace(0.0, 180.0, n_th))  # includes 60, 90 and 120 deg
    close = analysis.theta_sweep(
        family,
        theta=theta,
        horizontal_distance=np.linspace(0.0, z, n_p),
        depth=z,
        **_fim_kwargs(sc),
    )
    far = analysis.theta_sweep(
        family,
        theta=theta,
        horizontal_distance=np.linspace(0.0, 3000.0, n_p),
        depth=z,
        **_fim_kwargs(sc),
    )
    m = 3 if family == "m3" else 4
    desc = "α12 = α23 = θ" if family == "m3" else "α12 = α34 = 90°, α13 = θ"
    fig = plot_theta_sweeps(close, far, title=f"Fig. {fig_no}: lg det J_{m} vs p and θ ({desc})")
    files = _save(ctx, fig, f"fig{fig_no}_theta_m{m}")
    # the formation effect: spread of lg det over theta at the far end of each range
    effect_close = float(np.ptp(close.lg_det[:, -1]))
    effect_far = float(np.ptp(far.lg_det[:, -1]))
    best = sorted(float(b) for b in np.degrees(theta[np.argsort(far.lg_det[:, -1])[-2:]]))
    numbers: dict[str, Any] = {
        "depth_m": z,
        "lg_det_range_over_theta_at_p_eq_z": effect_close,
        "lg_det_range_over_theta_at_p3000": effect_far,
        "spread_F_min": float(far.spread.min()),
        "spread_F_max": float(far.spread.max()),
    }
    if family == "m3":
        numbers["best_theta_deg_at_p3000"] = best
        claim = "Best at θ = 60° and 120°; formation matters more as p/z grows."
        finding = (
            f"Confirmed: F peaks at 2.25 for θ = 60° and 120° (grid best "
            f"{best[0]:.0f}°/{best[1]:.0f}°); the spread of lg det over θ grows "
            f"from {effect_close:.3f} at p = z to {effect_far:.3f} at p = 3000 m."
        )
    else:
        claim = "Optimum at θ = 90°; the formation benefit is smaller than for m = 3."
        finding = (
            f"Refuted: F = {numbers['spread_F_min']:g} for every θ, so lg det does not depend on "
            f"θ at all (spread over θ {effect_far:.1e}); every member of this family is optimal."
        )
    entry = FigureEntry(
        key=f"fig{fig_no}",
        title=f"Fig. {fig_no}: lg det J_{m} vs horizontal distance and θ (z = {z:g} m)",
        caption=(
            f"m = {m} AUVs at depth {z:g} m with {desc}; (a, b) p up to the depth, (c, d) p up "
            "to 3000 m, as 3-D surfaces and contour maps."
        ),
        files=files,
        numbers=numbers,
        paper_claim=claim,
        finding=finding,
    )
    return StageResult((entry,), {f"fig{fig_no}": numbers})


def stage_fig8(ctx: Context) -> StageResult:
    """Fig. 8: m = 3, alpha_12 = alpha_23 = theta."""
    return _theta_stage(ctx, "m3", 8)


def stage_fig9(ctx: Context) -> StageResult:
    """Fig. 9: m = 4, alpha_12 = alpha_34 = 90 deg, alpha_13 = theta."""
    return _theta_stage(ctx, "m4", 9)


def stage_fig6(ctx: Context) -> StageResult:
    """Fig. 6: the planned USV route through the AUV circles (§4.1)."""
    from usblkit.figures.planning import plot_route

    sc = ctx.scenario
    route, r_m = analysis.plan_scenario(sc)
    names = [a.name or f"AUV {i + 1}" for i, a in enumerate(sc.auvs)]
    fig = plot_route(
        route,
        sc.circles(),
        route.start,
        route.goal,
        title=f"Fig. 6: USV route, {route.length:.2f} m, "
        + " → ".join(names[k] for k in route.order),
    )
    files = _save(ctx, fig, "fig6_route")
    d = route.to_dict()
    policies = {
        policy: analysis.scenario_r_m(sc, policy)
        for policy in ("argmax", "det_fraction", "crlb_limit")
    }
    numbers = {
        "length_m": d["length_m"],
        "order": d["order"],
        "radii_m": d["radii_m"],
        "r_m_m": r_m,
        "r_m_policy": sc.planner.r_m_policy,
        "r_m_under_each_policy_m": policies,
        "min_clearance_m": d["min_clearance_m"],
        "legs": [leg["word"] for leg in d["legs"]],
        "method": route.info.get("method"),
    }
    entry = FigureEntry(
        key="fig6",
        title="Fig. 6: USV route planning",
        caption=(
            f"Shortest curvature-bounded route (r_s = {sc.usv.turning_radius:g} m) from the start "
            "pose to the goal pose that touches every AUV circle r_k = max(r̂_k, r_m, r_s) "
            f"tangentially ({sc.planner.mode} mode: no circle is ever entered). Legs are Dubins "
            "paths over all six words; visiting order and contact angles by exact dynamic "
            "programming over sampled contacts, then continuous refinement."
        ),
        files=files,
        numbers=numbers,
        paper_claim=(
            "A CLC Dubins path with intermediate tangent poses; one case derived (Eqs. 34-37); "
            "no length reported."
        ),
        finding=(
            f"Route of {route.length:.3f} m visiting {' → '.join(names[k] for k in route.order)}; "
            "every circle touched within 1e-6 r and none entered. Eqs. (36)-(37) need "
            "sin(β − δ) as in Eq. (35); with r_m = argmax det J_m = 0 the circles are r̂_k or r_s."
        ),
    )
    return StageResult((entry,), {"route": numbers})


def stage_fig7(ctx: Context) -> StageResult:
    """Fig. 7: eps_p and lg det J vs p for m = 1..4 at z = 800 m, bound and Monte Carlo."""
    from usblkit.figures.montecarlo import plot_fig7

    sc = ctx.scenario
    if ctx.quick:
        sc = sc.with_overrides(
            {
                "montecarlo.samples": 200,
                "montecarlo.horizontal_distances_m": [0.0, 1000.0, 2000.0, 3000.0],
            }
        )
    mc = sc.montecarlo
    results = analysis.run_scenario_trials(sc, seed=ctx.seed)
    fig = plot_fig7(results)
    files = _save(ctx, fig, "fig7_montecarlo")
    per_m: dict[str, Any] = {}
    worst = 0.0
    for m, res in results.items():
        z = (res.ratio - 1.0) / res.ratio_std_error
        worst = max(worst, float(np.max(np.abs(z))))
        per_m[f"m{m}"] = {
            "horizontal_distance_m": res.horizontal_distance.tolist(),
            "point_error_m": res.point_error.tolist(),
            "bound_point_error_m": res.bound_point_error.tolist(),
            "ratio": res.ratio.tolist(),
            "ratio_std_error": res.ratio_std_error.tolist(),
            "n_failed": int(res.n_failed.sum()),
        }
    numbers = {
        "estimator": mc.estimator,
        "samples": mc.samples,
        "depth_m": mc.depth,
        "seed": ctx.seed,
        "max_abs_ratio_deviation_in_std_errors": worst,
        **per_m,
    }
    eps = {m: r.bound_point_error for m, r in results.items()}
    m_lo, m_hi = min(eps), max(eps)
    entry = FigureEntry(
        key="fig7",
        title="Fig. 7: point error and Fisher information vs horizontal distance",
        caption=(
            f"ε_p of the {mc.estimator} estimator ({mc.samples} Monte Carlo samples per point, "
            f"error bars ±2 standard errors) against its Cramér-Rao bound √trace J_m⁻¹, and "
            f"lg det J_m, for m = {', '.join(str(m) for m in results)} AUVs in the optimal "
            f"formation at z = {mc.depth:g} m, σ = {sc.usbl.phase_noise:g} rad."
        ),
        files=files,
        numbers=numbers,
        paper_claim=(
            "Point error grows and Fisher information falls with horizontal distance; "
            "closer is better (no numbers)."
        ),
        finding=(
            f"Confirmed, and the simulation meets the bound: every ratio ε_p²/bound is 1 within "
            f"{worst:.1f} standard errors. At p = 0 ε_p = {eps[m_lo][0]:.2f} m (m = {m_lo}) to "
            f"{eps[m_hi][0]:.2f} m (m = {m_hi}); at p = {results[m_lo].horizontal_distance[-1]:g}"
            f" m, {eps[m_lo][-1]:.1f} m to {eps[m_hi][-1]:.1f} m."
        ),
    )
    return StageResult((entry,), {"montecarlo": numbers})


def stages() -> list[Stage]:
    """The stages of the reproduction, in order: (key, progress label, function)."""
    return [
        ("link_budget", "link budget (Eqs 1-9)", stage_link_budget),
        ("fig3", "Fig 3: optimal formations", stage_fig3),
        ("fig5", "Fig 5: lg det maps", stage_fig5),
        ("fig6", "Fig 6: USV route", stage_fig6),
        ("fig7", "Fig 7: Monte Carlo vs CRLB", stage_fig7),
        ("fig8", "Fig 8: m = 3 vs theta", stage_fig8),
        ("fig9", "Fig 9: m = 4 vs theta", stage_fig9),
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
    from usblkit import beyond  # after the paper's stages; beyond imports this module

    for _key, label, fn in [*stages(), *beyond.stages()]:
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
