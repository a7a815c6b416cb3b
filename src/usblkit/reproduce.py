"""The main job: every figure of the paper, recomputed, corrected and reported (SPEC §8).

This is the high-level chain on top of the models (like pvlib's ModelChain): each *stage* calls
the library functions that define its numbers, draws its figure(s) and returns
:class:`~usblkit.report.FigureEntry` items (caption, the paper's claim, what we find, a verdict,
named quantities, tables) with the stage's numbers for ``results.json``. :func:`reproduce` runs
the registered stages (:data:`REPORT_STAGES`: the paper's, then those beyond it) into a folder
and writes ``results.json``, ``provenance.json``, ``report.md`` and ``report.html`` there; a
stage beyond the paper lands in its own report section without touching the report code.

Every number in a sentence of the report is formatted from the stage's results (the same dict
that goes to ``results.json``), by the ``_*_text`` functions below; ``tests/test_reproduce.py``
recomputes each sentence's claim from ``results.json``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np

from usblkit import analysis, formation, montecarlo, planning
from usblkit._types import ArrayLike
from usblkit.figures._common import save_figure
from usblkit.registry import Ref, Registry, load
from usblkit.report import (
    Claim,
    FigureEntry,
    Note,
    Quantity,
    Report,
    Table,
    fmt,
    provenance,
    write_html,
    write_markdown,
)
from usblkit.scenario import Scenario
from usblkit.usbl import MeasurementNoise, UsblArray
from usblkit.vocab import Estimator

__all__ = [
    "PAPER_EXAMPLE",
    "REALISTIC_BANDWIDTHS_HZ",
    "REPORT_STAGES",
    "REALISTIC_SOURCE_LEVEL_DB",
    "Context",
    "ReportStage",
    "Stage",
    "StageResult",
    "fig4_tangent_path",
    "REPORT_FILES",
    "STAGE_FIGURE_FORMATS",
    "fig7_trials",
    "output_files",
    "paper_example",
    "reproduce",
    "all_stages",
    "save_stage_figure",
    "stage_figures",
    "stage_files",
    "stage_prepare",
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
    array: UsblArray,
    noise: MeasurementNoise,
    depth: float = 800.0,
    horizontal_distance: ArrayLike = (0.0, 250.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0),
    n_auv: tuple[int, ...] = (1, 2, 3, 4),
    estimator: Estimator = "shared-offset",
    design: montecarlo.TrialDesign | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[int, montecarlo.TrialResult]:
    """The Monte Carlo runs of Fig. 7 of [1] (§4.2: z = 800 m, p = 0..3000 m, m = 1..4).

    :func:`usblkit.montecarlo.trials_by_formation_size` with the figure's settings as defaults
    (``design`` default: 500 samples, seed 0).
    """
    return montecarlo.trials_by_formation_size(
        array=array,
        noise=noise,
        depth=depth,
        horizontal_distance=horizontal_distance,
        n_auv=n_auv,
        estimator=estimator,
        design=montecarlo.TrialDesign() if design is None else design,
        progress=progress,
    )


#: A realistic USBL source level [dB re 1 µPa at 1 m] (commercial systems: 180-200 dB).
REALISTIC_SOURCE_LEVEL_DB = 190.0
#: Receiver noise bandwidths shown next to the paper's implicit B = 1 Hz [Hz].
REALISTIC_BANDWIDTHS_HZ = (1.0, 1e3, 4e3)
#: Horizontal distances of the line plots of Figs. 8 and 9 [m].
THETA_LINE_DISTANCES_M = (400.0, 800.0, 1600.0, 3000.0)
#: The far end of Figs. 8 and 9's p range [m] (the paper's region) and the θ marked [deg].
THETA_FAR_DISTANCE_M = 3000.0
_MARKED_THETA_DEG = (60.0, 90.0, 120.0)


@dataclass(frozen=True)
class Context:
    """What every stage needs: the scenario, the output folder, the seed and the run size."""

    scenario: Scenario
    out: Path
    seed: int
    quick: bool
    #: The full-size studies (``reproduce --full``: 20 missions per guidance policy pair).
    full: bool = False
    #: ``tick(done, total)``: progress *within* the running stage (units of the stage's own
    #: work: missions, samples, grid blocks); a no-op unless the caller listens.
    tick: Callable[[int, int], None] = field(default=lambda done, total: None, repr=False)
    #: What the stage's ``prepare`` hook yielded (:func:`reproduce` sets it for the stage it
    #: runs); None: no hook, or the stage is called on its own.
    prepared: Any = field(default=None, repr=False)

    @property
    def mode(self) -> str:
        """The run's size: ``"quick"``, ``"full"`` or ``"default"`` (e.g. the guidance study's
        :data:`usblkit.beyond.STUDY_MISSIONS`)."""
        return "quick" if self.quick else "full" if self.full else "default"


@dataclass(frozen=True)
class StageResult:
    """A stage's figure entries and its headline numbers for ``results.json``."""

    figures: tuple[FigureEntry, ...]
    results: Mapping[str, Any] = field(default_factory=dict)


Stage = tuple[str, str, Callable[[Context], StageResult]]


def stage_prepare(
    fn: Callable[[Context], StageResult],
) -> Callable[[Context], AbstractContextManager[Any]] | None:
    """A stage function's ``prepare`` hook, or None.

    A stage whose work needs no other stage's output may start it early: its function carries
    an attribute ``prepare``, a function of the :class:`Context` returning a context manager.
    :func:`reproduce` enters every stage's hook before the first stage runs and passes what it
    yields to that stage as :attr:`Context.prepared`; the hooks' blocks end after the last
    stage, or when a stage raises (Ctrl-C included), so a hook that starts processes shuts
    them down there (e.g. :func:`usblkit.beyond.prepare_guidance`).
    """
    hook = getattr(fn, "prepare", None)
    return hook if callable(hook) else None


#: The formats every stage figure is saved in (:func:`save_stage_figure`).
STAGE_FIGURE_FORMATS = ("png", "svg")
#: The files of every report, next to the stages' figures (:func:`reproduce`).
REPORT_FILES = ("report.html", "report.md", "results.json", "provenance.json")

_F = TypeVar("_F", bound=Callable[..., Any])


def save_stage_figure(ctx: Context, fig: Any, stem: str) -> tuple[str, ...]:
    """Save a stage's figure as PNG and SVG in the output folder; return the file names."""
    paths = save_figure(fig, ctx.out / stem, formats=STAGE_FIGURE_FORMATS)
    return tuple(p.name for p in paths)


def stage_figures(stems: Sequence[str] | Callable[[Context], Sequence[str]]) -> Callable[[_F], _F]:
    """Declare the figure stems a stage function saves (:func:`save_stage_figure`): a tuple, or
    a function of the :class:`Context` returning one. ``reproduce`` checks every declared name
    against the output folder before the first stage runs (:func:`output_files`), so that a
    user's file of that name is refused before any work, not after it."""

    def mark(fn: _F) -> _F:
        fn.__dict__["files"] = stems
        return fn

    return mark


def stage_files(fn: Callable[[Context], StageResult], ctx: Context) -> tuple[str, ...]:
    """The figure stems a stage function declared (:func:`stage_figures`; none if it did not)."""
    declared = getattr(fn, "files", ())
    return tuple(declared(ctx) if callable(declared) else declared)


def output_files(scenario: Scenario, *, quick: bool = False, full: bool = False) -> tuple[str, ...]:
    """Every file :func:`reproduce` writes for these settings: the report's (:data:`REPORT_FILES`)
    and each stage's figures, as declared (:func:`stage_figures`)."""
    ctx = Context(scenario=scenario, out=Path(), seed=0, quick=quick, full=full and not quick)
    names = list(REPORT_FILES)
    for _key, _label, fn in all_stages():
        names += [f"{stem}.{ext}" for stem in stage_files(fn, ctx) for ext in STAGE_FIGURE_FORMATS]
    return tuple(names)


def _km(metres: float) -> str:
    return f"{fmt(metres / 1000.0, 4)} km" if metres >= 1000.0 else f"{fmt(metres, 4)} m"


def _bw(hz: float) -> str:
    return f"{fmt(hz / 1000.0)} kHz" if hz >= 1000.0 else f"{fmt(hz)} Hz"


_save = save_stage_figure


# ------------------------------------------------------------------------------------------
# Link budget
# ------------------------------------------------------------------------------------------


def _link_budget_numbers(sc: Scenario) -> dict[str, Any]:
    link = sc.link_budget()
    summary = analysis.link_budget_summary(sc)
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
    numbers["detection_range_at_190_db_m"] = replace(
        link, source_level=REALISTIC_SOURCE_LEVEL_DB
    ).detection_range()
    levels = sorted({link.source_level, REALISTIC_SOURCE_LEVEL_DB}, reverse=True)
    numbers["bandwidth_hz"] = link.bandwidth
    numbers["detection_range_by_bandwidth"] = {
        "source_level_db": levels,
        "bandwidth_hz": list(REALISTIC_BANDWIDTHS_HZ),
        "detection_range_m": [
            [
                replace(link, source_level=sl, bandwidth=b).detection_range()
                for b in REALISTIC_BANDWIDTHS_HZ
            ]
            for sl in levels
        ],
    }
    excess = link.source_level - REALISTIC_SOURCE_LEVEL_DB
    numbers["source_level_excess_db"] = excess
    numbers["source_level_excess_lg_intensity"] = excess / 10.0
    numbers["source_level_excess_lg_pressure"] = excess / 20.0
    numbers["region_m"] = float(sc.formation.map_max_distance)
    return numbers


def _link_budget_text(n: Mapping[str, Any]) -> tuple[str, str]:
    """(finding, headline) of the link budget, from its results."""
    table = n["detection_range_by_bandwidth"]
    region = n["region_m"]
    parts = []
    for sl, ranges in zip(table["source_level_db"], table["detection_range_m"], strict=True):
        cells = ", ".join(
            f"{_km(r)} at $B$ = {_bw(b)}"
            for b, r in zip(table["bandwidth_hz"], ranges, strict=True)
        )
        parts.append(f"SL = {fmt(sl)} dB: $r_c$ = {cells}")
    real = dict(zip(table["source_level_db"], table["detection_range_m"], strict=True))
    short = [
        _bw(b)
        for b, r in zip(table["bandwidth_hz"], real[REALISTIC_SOURCE_LEVEL_DB], strict=True)
        if r < region
    ]
    cover = (
        f"At {fmt(REALISTIC_SOURCE_LEVEL_DB)} dB the link does not span the {_km(region)} region "
        f"for $B$ = {' and '.join(short)}; it does only for the spectral level ($B$ = 1 Hz)."
        if short
        else f"At {fmt(REALISTIC_SOURCE_LEVEL_DB)} dB the link spans the {_km(region)} region "
        "for every bandwidth shown."
    )
    excess = n["source_level_excess_db"]
    finding = "; ".join(parts) + ". " + cover
    if excess > 0:
        finding += (
            f" The printed 500 dB is {fmt(excess)} dB above a realistic source: "
            f"$10^{{{fmt(n['source_level_excess_lg_intensity'])}}}$ in intensity "
            f"($10^{{{fmt(n['source_level_excess_lg_pressure'])}}}$ in pressure)."
        )
    headline = (
        f"$r_c$ = {_km(n['detection_range_m'])} at the printed SL, $B$ = {_bw(n['bandwidth_hz'])}; "
        f"{_km(real[REALISTIC_SOURCE_LEVEL_DB][1])} at SL = {fmt(REALISTIC_SOURCE_LEVEL_DB)} dB, "
        f"$B$ = {_bw(table['bandwidth_hz'][1])}"
    )
    return finding, headline


@stage_figures(("link_budget",))
def stage_link_budget(ctx: Context) -> StageResult:
    """Link budget, Eqs. (1)-(9): r_c, NL, alpha, DI; EM vs range and the noise spectrum."""
    from usblkit.figures.link_budget import plot_link_budget

    sc = ctx.scenario
    n = _link_budget_numbers(sc)
    fig = plot_link_budget(
        sc.link_budget(),
        title=f"Link budget ({sc.name})",
        overlays=(
            {"source_level": REALISTIC_SOURCE_LEVEL_DB},
            {"source_level": REALISTIC_SOURCE_LEVEL_DB, "bandwidth": REALISTIC_BANDWIDTHS_HZ[1]},
        ),
        region=n["region_m"],
    )
    finding, headline = _link_budget_text(n)
    entry = FigureEntry(
        key="link-budget",
        results_key="link_budget",
        title="Link budget (Eqs. 1-9)",
        caption=(
            "(a) Echo margin EM of the active sonar equation (Eq. 1) against one-way range $l$ "
            "for the printed source level and a realistic one, with the detection range $r_c$ "
            "where EM = 0 (corrected Eq. 9, Lambert-W closed form) and the paper's 3 km region "
            "shaded. (b) Stojanovic's four ambient-noise components and their sum (Eqs. 4-8) "
            "in dB re 1 µPa²/Hz; the dot marks the operating frequency."
        ),
        files=_save(ctx, fig, "link_budget"),
        paper_claim=r"Source level 'TL = 500 dB'; $r_c = \mathrm{arg\,max}_l\{\mathrm{EM} \ge 0\}$ "
        "(no number, no bandwidth given).",
        finding=finding,
        verdict="corrected",
        headline=headline,
        quantities=(
            Quantity("source level SL", n["source_level_db"], "dB re 1 µPa at 1 m", "input"),
            Quantity("receiver bandwidth $B$", n["bandwidth_hz"], "Hz", "input"),
            Quantity(
                f"detection range $r_c$ ($B$ = {_bw(n['bandwidth_hz'])})",
                n["detection_range_m"] / 1000.0,
                "km",
                "derived",
            ),
            Quantity("noise spectral level NL", n["noise_level_db"], "dB re 1 µPa²/Hz", "derived"),
            Quantity(
                r"absorption $\alpha(f)$ (Thorp)", n["absorption_db_per_km"], "dB/km", "derived"
            ),
            Quantity("directivity index DI", n["directivity_index_db"], "dB", "derived"),
            Quantity(
                "largest transmission loss that closes the link",
                n["max_transmission_loss_db"],
                "dB",
                "derived",
            ),
        ),
        tables=(_detection_range_table(n),),
    )
    return StageResult((entry,), {"link_budget": n})


def _detection_range_table(n: Mapping[str, Any]) -> Table:
    t = n["detection_range_by_bandwidth"]
    return Table(
        caption="Detection range $r_c$ [km] by source level and receiver noise bandwidth $B$",
        header=("SL [dB re 1 µPa at 1 m]", *(f"$B$ = {_bw(b)}" for b in t["bandwidth_hz"])),
        rows=tuple(
            (fmt(sl), *(fmt(r / 1000.0) for r in row))
            for sl, row in zip(t["source_level_db"], t["detection_range_m"], strict=True)
        ),
    )


# ------------------------------------------------------------------------------------------
# Fig. 3 and the sigma scaling
# ------------------------------------------------------------------------------------------


def _formation_numbers(sc: Scenario) -> dict[str, Any]:
    f = sc.formation
    table: dict[str, Any] = {}
    for m in (1, 2, 3, 4):
        s = analysis.formation_summary(
            m,
            horizontal_distance=f.horizontal_distance,
            depth=f.depth,
            array=sc.array(),
            phase_noise=sc.usbl.phase_noise,
        )
        table[f"m{m}"] = {
            "azimuths_deg": [round(math.degrees(a), 9) for a in s.azimuths],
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
    # m = 4: bearings 45 deg apart (0, 45, 90, 135) and 90 deg apart (0, 90, 180, 270)
    numbers["m4_spread_45_and_90_deg_spacing"] = [
        float(formation.spread(np.radians(step * np.arange(4.0)))) for step in (45.0, 90.0)
    ]
    return numbers


def _sigma_scaling(sc: Scenario) -> dict[str, Any]:
    """lg det J_m and the bound at sigma and 10 sigma (m = 3): lengths ∝ σ, lg det −4 lg σ."""
    f = sc.formation
    sigma = sc.usbl.phase_noise
    one, ten = (
        analysis.formation_summary(
            3,
            horizontal_distance=f.horizontal_distance,
            depth=f.depth,
            array=sc.array(),
            phase_noise=factor * sigma,
        )
        for factor in (1.0, 10.0)
    )
    return {
        "phase_noise_rad": sigma,
        "point_error_bound_ratio_for_10x_sigma": ten.point_error_bound / one.point_error_bound,
        "lg_det_shift_for_10x_sigma": ten.lg_det - one.lg_det,
    }


@stage_figures(("fig3_formations",))
def stage_fig3(ctx: Context) -> StageResult:
    """Fig. 3: optimal formations for m = 2, 3 (two optima), 4 from ``optimal_azimuths``."""
    from usblkit.figures.fim import plot_formations

    sc, f = ctx.scenario, ctx.scenario.formation
    n = _formation_numbers(sc)
    fig = plot_formations(
        None,
        title="Fig. 3: optimal formations (horizontal projection)",
        horizontal_distance=f.horizontal_distance,
        depth=f.depth,
    )
    F = [n[f"m{m}"]["spread_F"] for m in (2, 3, 4)]
    f45, f90 = n["m4_spread_45_and_90_deg_spacing"]
    entry = FigureEntry(
        key="fig3",
        results_key="formations",
        title="Fig. 3: optimal formations",
        caption=(
            r"Bearings of the AUVs seen from the USV that maximise $\det J_m$ when all AUVs share "
            r"range and depth: $F = \sum_{i<j}\sin^2\alpha_{ij}$ reaches $m^2/4$ exactly when "
            r"$\sum_k e^{2i\varphi_k} = 0$. Numbers at "
            f"$p$ = {fmt(f.horizontal_distance)} m, $z$ = {fmt(f.depth)} m, "
            f"$\\sigma$ = {fmt(sc.usbl.phase_noise)} rad."
        ),
        files=_save(ctx, fig, "fig3_formations"),
        paper_claim="$m = 2$: 90°; $m = 3$: two optima (60° and 120°); $m = 4$: 90°.",
        finding=(
            f"Confirmed: $F$ = {fmt(F)} = $m^2/4$ for $m$ = 2, 3, 4 "
            f"($F$ = {fmt(n['m3_spread_at_90_deg'])} at 90° for $m = 3$). "
            "The optima are not unique: any bearings with "
            r"$\sum_k e^{2i\varphi_k} = 0$ ($\varphi$ and $\varphi + 180°$ are equivalent); for "
            f"$m = 4$, 45° and 90° spacing both give $F$ = {fmt(f45)} and {fmt(f90)}."
        ),
        verdict="confirmed",
        headline=f"$F = m^2/4$ = {fmt(F)}; the optimum is not unique",
        quantities=tuple(
            q
            for m in (1, 2, 3, 4)
            for q in (
                Quantity(
                    f"$m$ = {m}: spread $F$ (bearings {fmt(n[f'm{m}']['azimuths_deg'])}°)",
                    n[f"m{m}"]["spread_F"],
                    "",
                    "derived",
                ),
                Quantity(
                    f"$m$ = {m}: bound $\\varepsilon_p = \\sqrt{{\\mathrm{{tr}}\\,J_m^{{-1}}}}$",
                    n[f"m{m}"]["point_error_bound_m"],
                    "m",
                    "bound",
                ),
            )
        ),
    )
    return StageResult((entry,), {"formations": n, "sigma_scaling": _sigma_scaling(sc)})


# ------------------------------------------------------------------------------------------
# Fig. 5
# ------------------------------------------------------------------------------------------

_FIG5_PANELS = (
    ("(a) $m = 3$, α = 60°", "m3", 60.0),
    ("(b) $m = 3$, α = 90°", "m3", 90.0),
    ("(c) $m = 4$, α = 45°", "m4", 45.0),
    ("(d) $m = 4$, α = 90°", "m4", 90.0),
)


def _fig5_maps(sc: Scenario, n: int, max_distance: float, max_depth: float) -> list[Any]:
    fams = {"m3": formation.azimuths_m3, "m4": formation.azimuths_m4}
    return [
        analysis.fim_map(
            fams[fam](math.radians(deg)),
            max_distance=max_distance,
            max_depth=max_depth,
            n_points=n,
            array=sc.array(),
            phase_noise=sc.usbl.phase_noise,
        )
        for _, fam, deg in _FIG5_PANELS
    ]


def _fig5_numbers(maps: Sequence[Any], n: int, levels: np.ndarray) -> dict[str, Any]:
    """Fig. 5's numbers: F, lg det J_m at two points, and where the formations differ."""
    a, b, c, d = maps
    z = a.depth
    p = a.horizontal_distance
    zmax = float(z[-1])
    j_z = int(np.argmin(np.abs(z - zmax)))
    at_p = [0.0, zmax, float(p[-1])]  # p/z = 0, 1 and the region's edge, at the deepest z
    i_p = [int(np.argmin(np.abs(p - q))) for q in at_p]
    ab = np.abs(b.lg_det - a.lg_det)
    return {
        "grid_points": n,
        "spread_F": [m.spread for m in maps],
        "lg_det_at_p0_z800": [float(np.interp(800.0, m.depth, m.lg_det[0])) for m in maps],
        "lg_det_at_p3000_z1000": [float(m.lg_det[-1, -1]) for m in maps],
        "alpha_deg": [deg for _, _, deg in _FIG5_PANELS],
        # where the two lg det J_m values above are read: (p, z) [m]
        "lg_det_points_m": [[0.0, 800.0], [float(p[-1]), zmax]],
        "max_abs_diff_a_b": float(np.nanmax(ab)),
        "max_abs_diff_c_d": float(np.nanmax(np.abs(d.lg_det - c.lg_det))),
        "abs_diff_a_b_at_depth": {
            "depth_m": float(z[j_z]),
            "horizontal_distance_m": [float(p[i]) for i in i_p],
            "p_over_z": [float(p[i]) / float(z[j_z]) for i in i_p],
            "abs_diff": [float(ab[i, j_z]) for i in i_p],
        },
        "colour_levels": [float(levels[0]), float(levels[-1]), float(levels[1] - levels[0])],
    }


@stage_figures(("fig5_fim_maps",))
def stage_fig5(ctx: Context) -> StageResult:
    """Fig. 5: lg det J_m over (p, z) for four formations, with the differences (b)-(a), (d)-(c)."""
    from usblkit.figures.fim import fim_levels, plot_fim_maps

    sc, f = ctx.scenario, ctx.scenario.formation
    n = 61 if ctx.quick else f.map_points
    maps = _fig5_maps(sc, n, f.map_max_distance, f.map_max_depth)
    levels = fim_levels([m.lg_det for m in maps])
    fig = plot_fim_maps(
        [t for t, _, _ in _FIG5_PANELS],
        maps,
        pairs=((0, 1), (2, 3)),
        levels=levels,
        title=r"Fig. 5: $\lg\det J_m$ over horizontal distance and depth "
        f"(σ = {sc.usbl.phase_noise:g} rad, f = {sc.sonar.frequency / 1e3:g} kHz, "
        f"d = {sc.usbl.spacing * 100:g} cm)",
    )
    numbers = _fig5_numbers(maps, n, levels)
    finding, claims = _fig5_text(numbers)
    entry = FigureEntry(
        key="fig5",
        title=r"Fig. 5: $\lg\det J_m$ over horizontal distance and depth",
        caption=(
            r"Contours of $\lg\det J_m$ of the shared 2-D unknown for ring formations at "
            "horizontal distance $p$ and depth $z$, the USV at the top-left corner (corrected "
            "Eqs. 27-32). Each row: two formations on one colour scale "
            f"({fmt(numbers['colour_levels'][2])} per level, "
            r"in $\lg(\det J_m / \mathrm{m}^{-4})$) and, right, their difference "
            r"$\Delta\lg\det J_m$ (the second minus the first), where they differ. "
            "Information falls monotonically with $p$ at every depth, fastest near the surface."
        ),
        files=_save(ctx, fig, "fig5_fim_maps"),
        paper_claim=(
            "Four different maps; formation matters more as $p/z$ grows; (c) $m = 4$, α = 45° and "
            "(d) α = 90° differ."
        ),
        finding=finding,
        verdict="refuted",
        headline=claims[1].headline,
        claims=claims,
        results_key="fig5",
        quantities=tuple(
            q
            for (title, _, _), mp, v0, v1 in zip(
                _FIG5_PANELS,
                maps,
                numbers["lg_det_at_p0_z800"],
                numbers["lg_det_at_p3000_z1000"],
                strict=True,
            )  # fmt: skip
            for q in (
                Quantity(f"{title}: spread $F$", mp.spread, "", "derived"),
                *(
                    Quantity(
                        f"{title}: $\\lg\\det J_m$ at $p$ = {fmt(pz[0])} m, $z$ = {fmt(pz[1])} m",
                        v,
                        "lg m⁻⁴",
                        "derived",
                    )  # fmt: skip
                    for pz, v in zip(numbers["lg_det_points_m"], (v0, v1), strict=True)
                ),
            )
        ),
    )
    return StageResult((entry,), {"fig5": numbers})


def _fig5_text(n: Mapping[str, Any]) -> tuple[str, tuple[Claim, ...]]:
    """(finding, the two claims with their verdicts) of Fig. 5, from its results."""
    F = n["spread_F"]
    g = n["abs_diff_a_b_at_depth"]
    z = g["depth_m"]
    d0, d1, d2 = g["abs_diff"]
    p2 = g["horizontal_distance_m"][2]
    grows = (
        f"$|\\Delta\\lg\\det J_3|$ = {fmt(d0, 3)} at $p$ = 0, {fmt(d1, 3)} at $p = z$ and "
        f"{fmt(d2, 3)} at $p$ = {fmt(p2)} m ($z$ = {fmt(z)} m)"
    )
    finding = (
        f"(b) − (a): the two $m = 3$ formations ($F$ = {fmt(F[0])} vs {fmt(F[1])}) differ by up "
        f"to {fmt(n['max_abs_diff_a_b'], 3)} in $\\lg\\det$, and more as $p/z$ grows: {grows}. "
        f"(d) − (c) is zero everywhere (largest difference {fmt(n['max_abs_diff_c_d'], 2)}): with "
        r"$\alpha_{12} = \alpha_{34}$ = 90°, $F \equiv 4$ for any $\alpha_{13}$, so $\det J_4$ "
        "cannot depend on it. The paper's four different maps are three: its $m = 4$ claim is "
        "refuted; that the formation matters more as $p/z$ grows is confirmed for $m = 3$."
    )
    claims = (
        Claim(
            "Formation matters more as $p/z$ grows ((a) vs (b), $m = 3$).",
            "confirmed",
            f"confirmed: {grows}",
        ),
        Claim(
            "Four different maps: (c) $m = 4$, α = 45° and (d) α = 90° differ.",
            "refuted",
            f"(c) ≡ (d): largest difference {fmt(n['max_abs_diff_c_d'], 2)}",
        ),
    )
    return finding, claims


# ------------------------------------------------------------------------------------------
# Figs. 8 and 9
# ------------------------------------------------------------------------------------------


def _theta_numbers(ctx: Context, family: Literal["m3", "m4"]) -> tuple[dict[str, Any], Any]:
    sc = ctx.scenario
    z = sc.montecarlo.depth
    n_th, n_p = (31, 41) if ctx.quick else (91, 121)
    theta = np.radians(np.linspace(0.0, 180.0, n_th))  # includes 60, 90 and 120 deg
    close, far = (
        analysis.theta_sweep(
            family,
            theta=theta,
            horizontal_distance=np.linspace(0.0, pmax, n_p),
            depth=z,
            array=sc.array(),
            phase_noise=sc.usbl.phase_noise,
        )
        for pmax in (z, THETA_FAR_DISTANCE_M)
    )
    lines = analysis.theta_sweep(
        family,
        theta=np.radians(np.linspace(0.0, 180.0, 4 * (n_th - 1) + 1)),
        horizontal_distance=np.asarray(THETA_LINE_DISTANCES_M),
        depth=z,
        array=sc.array(),
        phase_noise=sc.usbl.phase_noise,
    )
    best = sorted(float(b) for b in np.degrees(theta[np.argsort(far.lg_det[:, -1])[-2:]]))
    numbers: dict[str, Any] = {
        "depth_m": z,
        "marked_theta_deg": list(_MARKED_THETA_DEG),
        "far_horizontal_distance_m": float(far.horizontal_distance[-1]),
        "lg_det_range_over_theta_at_p_eq_z": float(np.ptp(close.lg_det[:, -1])),
        "lg_det_range_over_theta_at_p3000": float(np.ptp(far.lg_det[:, -1])),
        "spread_F_min": float(far.spread.min()),
        "spread_F_max": float(far.spread.max()),
        "lines_horizontal_distance_m": list(THETA_LINE_DISTANCES_M),
        "lines_lg_det_range_over_theta": [float(v) for v in np.ptp(lines.lg_det, axis=0)],
    }
    if family == "m3":
        numbers["best_theta_deg_at_p3000"] = best
    return numbers, lines


def _theta_text(family: str, n: Mapping[str, Any]) -> tuple[str, str, tuple[Claim, ...]]:
    """(claim, finding, the claim's parts with their verdicts) of Fig. 8 (m3) or Fig. 9 (m4)."""
    ps = ", ".join(f"{fmt(p)}" for p in n["lines_horizontal_distance_m"])
    spreads = ", ".join(fmt(v, 3) for v in n["lines_lg_det_range_over_theta"])
    t60, t90, t120 = (fmt(t) for t in n["marked_theta_deg"])
    far = fmt(n["far_horizontal_distance_m"])
    if family == "m3":
        b0, b1 = n["best_theta_deg_at_p3000"]
        claim = f"Best at θ = {t60}° and {t120}°; formation matters more as $p/z$ grows."
        grows = (
            f"the range of $\\lg\\det J_3$ over θ grows from "
            f"{fmt(n['lg_det_range_over_theta_at_p_eq_z'], 3)} at $p = z$ to "
            f"{fmt(n['lg_det_range_over_theta_at_p3000'], 3)} at $p$ = {far} m"
        )
        finding = (
            f"Confirmed: $F$ peaks at {fmt(n['spread_F_max'])} for θ = {t60}° and {t120}° (grid "
            f"best {b0:.0f}°/{b1:.0f}°); {grows} ({spreads} at $p$ = {ps} m)."
        )
        claims: tuple[Claim, ...] = (
            Claim(f"Best at θ = {t60}° and {t120}°.", "confirmed",
                  f"confirmed: best θ = {b0:.0f}°, {b1:.0f}° (grid)"),
            Claim("Formation matters more as $p/z$ grows.", "confirmed", f"confirmed: {grows}"),
        )  # fmt: skip
    else:
        claim = f"Optimum at θ = {t90}°; the formation benefit is smaller than for $m = 3$."
        finding = (
            f"Degenerate: $F$ = {fmt(n['spread_F_min'])} for every θ, so $\\lg\\det J_4$ does "
            f"not depend on θ at all (range over θ {spreads} at $p$ = {ps} m): every θ is "
            f"optimal, {t90}° no more than any other, and the formation has no effect to be "
            "smaller than $m = 3$'s."
        )
        claims = (
            Claim(claim, "degenerate",
                  f"degenerate: flat in θ ($F$ = {fmt(n['spread_F_min'])} for every θ)"),
        )  # fmt: skip
    return claim, finding, claims


def _theta_stage(ctx: Context, family: Literal["m3", "m4"], fig_no: int) -> StageResult:
    from usblkit.figures.theta import plot_theta_lines

    z = ctx.scenario.montecarlo.depth
    m = 3 if family == "m3" else 4
    desc = (
        r"$\alpha_{12} = \alpha_{23} = \theta$"
        if family == "m3"
        else r"$\alpha_{12} = \alpha_{34} = 90°$, $\alpha_{13} = \theta$"
    )
    numbers, lines = _theta_numbers(ctx, family)
    fig = plot_theta_lines(
        lines, title=f"Fig. {fig_no}: $\\lg\\det J_{m}$ against θ"
        + ("\n" if family == "m4" else " ") + f"({desc}, $z$ = {z:g} m)",
        single=family == "m4",
    )  # fmt: skip
    claim, finding, claims = _theta_text(family, numbers)
    ps = ", ".join(fmt(p) for p in numbers["lines_horizontal_distance_m"])
    marked = "°, ".join(fmt(t) for t in numbers["marked_theta_deg"]) + "°"
    caption = (
        f"$m$ = {m} AUVs at depth {fmt(z)} m with {desc}: (a) $\\lg\\det J_{m}$ against θ at "
        f"$p$ = {ps} m, θ = {marked} marked; (b) the same relative to its best θ (the "
        r"formation's effect); (c) the angular spread $F(\theta)$ that sets that effect. The "
        "paper's 3-D surfaces hide these ridges; the lines show them."
        if family == "m3"
        else f"$m$ = {m} AUVs at depth {fmt(z)} m with {desc}: $\\lg\\det J_{m}$ against θ at "
        f"$p$ = {ps} m, θ = {marked} marked. The lines are flat: one panel says all the "
        "paper's 3-D surface does."
    )
    entry = FigureEntry(
        key=f"fig{fig_no}",
        title=f"Fig. {fig_no}: $\\lg\\det J_{m}$ against θ ($z$ = {fmt(z)} m)",
        caption=caption,
        files=_save(ctx, fig, f"fig{fig_no}_theta_m{m}"),
        paper_claim=claim,
        finding=finding,
        verdict=claims[0].verdict,
        headline=claims[0].headline,
        claims=claims,
        results_key=f"fig{fig_no}",
        quantities=(
            Quantity("depth $z$", z, "m", "input"),
            Quantity(
                r"range of $\lg\det J$ over θ at $p = z$",
                numbers["lg_det_range_over_theta_at_p_eq_z"],
                "lg m⁻⁴",
                "derived",
                3,
            ),
            Quantity(
                r"range of $\lg\det J$ over θ at $p$ = "
                f"{fmt(numbers['far_horizontal_distance_m'])} m",
                numbers["lg_det_range_over_theta_at_p3000"],
                "lg m⁻⁴",
                "derived",
                3,
            ),
            Quantity(
                "spread $F$: min, max over θ",
                (numbers["spread_F_min"], numbers["spread_F_max"]),
                "",
                "derived",
            ),
        ),
    )
    return StageResult((entry,), {f"fig{fig_no}": numbers})


@stage_figures(("fig8_theta_m3",))
def stage_fig8(ctx: Context) -> StageResult:
    """Fig. 8: m = 3, alpha_12 = alpha_23 = theta."""
    return _theta_stage(ctx, "m3", 8)


@stage_figures(("fig9_theta_m4",))
def stage_fig9(ctx: Context) -> StageResult:
    """Fig. 9: m = 4, alpha_12 = alpha_34 = 90 deg, alpha_13 = theta."""
    return _theta_stage(ctx, "m4", 9)


# ------------------------------------------------------------------------------------------
# Fig. 6
# ------------------------------------------------------------------------------------------


def _route_numbers(sc: Scenario, route: Any, r_m: float) -> dict[str, Any]:
    d = route.to_dict()
    policies = {
        policy: analysis.scenario_r_m(sc, policy)
        for policy in ("argmax", "det_fraction", "crlb_limit")
    }
    # the planner's own acceptance tolerance (planning.Route.min_clearance)
    tol = 1e-9 * max(float(np.max(route.radii)), float(route.turning_radius))
    clear = [0.0 if abs(c) <= tol else float(c) for c in d["min_clearance_m"]]
    return {
        "length_m": d["length_m"],
        "order": d["order"],
        "radii_m": d["radii_m"],
        "r_m_m": r_m,
        "r_m_policy": sc.planner.r_m_policy,
        "r_m_under_each_policy_m": policies,
        "min_clearance_m": d["min_clearance_m"],
        "legs": [leg["word"] for leg in d["legs"]],
        "method": route.info.get("method"),
        "visit_order_one_based": [k + 1 for k in d["order"]],
        "clearance_tolerance_m": tol,
        "min_clearance_shown_m": clear,
        "turning_radius_m": float(route.turning_radius),
    }


def _route_text(n: Mapping[str, Any], names: Sequence[str]) -> tuple[str, str]:
    order = " → ".join(names[k - 1] for k in n["visit_order_one_based"])
    touched = all(c == 0.0 for c in n["min_clearance_shown_m"])
    contact = (
        f"every circle touched (clearance 0 within the planner's tolerance "
        f"{fmt(n['clearance_tolerance_m'], 2)} m) and none entered"
        if touched
        else f"clearances {fmt(n['min_clearance_shown_m'])} m"
    )
    finding = (
        f"Route of {fmt(n['length_m'], 5)} m visiting {order}; {contact}. Eqs. (36)-(37) need "
        r"$\sin(\beta - \delta)$ as in Eq. (35). With $r_m = \mathrm{arg\,max}\det J_m$ = "
        f"{fmt(n['r_m_under_each_policy_m']['argmax'])} m the circles are "
        r"$r_k = \max(\hat r_k, r_s)$."
    )
    return finding, f"{fmt(n['length_m'], 5)} m, {order}"


@stage_figures(("fig6_route",))
def stage_fig6(ctx: Context) -> StageResult:
    """Fig. 6: the planned USV route through the AUV circles (§4.1)."""
    from usblkit.figures.planning import plot_route

    sc = ctx.scenario
    route, r_m = analysis.plan_scenario(sc, max_seconds=None)  # reproduce's caller checks
    names = [a.name or f"AUV {i + 1}" for i, a in enumerate(sc.auvs)]
    n = _route_numbers(sc, route, r_m)
    fig = plot_route(
        route,
        sc.circles(),
        route.start,
        route.goal,
        title=f"Fig. 6: USV route, {route.length:.2f} m, "
        + " → ".join(names[k] for k in route.order)
        + f"\n$r_m$ = {r_m:g} m, so the circles are $r_k = \\max(\\hat r_k, r_s)$",
    )
    finding, headline = _route_text(n, names)
    entry = FigureEntry(
        key="fig6",
        results_key="route",
        title="Fig. 6: USV route planning",
        caption=(
            f"Shortest curvature-bounded route ($r_s$ = {fmt(sc.usv.turning_radius)} m) from the "
            r"start pose to the goal pose that touches every AUV circle "
            r"$r_k = \max(\hat r_k, r_m, r_s)$ tangentially "
            f"({sc.planner.mode} mode: no circle is ever entered). Legs are Dubins paths over all "
            "six words; visiting order and contact angles by exact dynamic programming over "
            "sampled contacts, then continuous refinement. Arrows: start and goal headings."
        ),
        files=_save(ctx, fig, "fig6_route"),
        paper_claim=(
            "A CLC Dubins path with intermediate tangent poses; one case derived (Eqs. 34-37); "
            "no length reported."
        ),
        finding=finding,
        verdict="corrected",
        headline=headline,
        quantities=(
            Quantity("route length", n["length_m"], "m", "derived", 5),
            Quantity(
                "visiting order", " → ".join(names[k - 1] for k in n["visit_order_one_based"])
            ),
            Quantity("Dubins words of the legs", " ".join(n["legs"])),
            Quantity(r"circle radii $r_k$", n["radii_m"], "m", "input"),
            Quantity(
                "smallest clearance per circle (0 = touched)",
                n["min_clearance_shown_m"],
                "m",
                "derived",
            ),
            *(
                Quantity(f"$r_m$ under the {pol} policy", val, "m", "derived")
                for pol, val in n["r_m_under_each_policy_m"].items()
            ),
            Quantity("search", str(n["method"])),
        ),
    )
    return StageResult((entry,), {"route": n})


# ------------------------------------------------------------------------------------------
# Fig. 7
# ------------------------------------------------------------------------------------------


def _fig7_numbers(ctx: Context, sc: Scenario, results: Mapping[int, Any]) -> dict[str, Any]:
    mc = sc.montecarlo
    per_m: dict[str, Any] = {}
    worst, where = -1.0, (0, 0.0)
    inside = total = 0
    for m, res in results.items():
        z = np.abs((res.ratio - 1.0) / res.ratio_std_error)
        i = int(np.argmax(z))
        if z[i] > worst:
            worst, where = float(z[i]), (int(m), float(res.horizontal_distance[i]))
        inside += int(np.sum(z <= 2.0))
        total += int(z.size)
        per_m[f"m{m}"] = {
            "horizontal_distance_m": res.horizontal_distance.tolist(),
            "point_error_m": res.point_error.tolist(),
            "bound_point_error_m": res.bound_point_error.tolist(),
            "ratio": res.ratio.tolist(),
            "ratio_std_error": res.ratio_std_error.tolist(),
            "n_failed": int(res.n_failed.sum()),
        }
    return {
        "estimator": mc.estimator,
        "samples": mc.samples,
        "depth_m": mc.depth,
        "seed": ctx.seed,
        "max_abs_ratio_deviation_in_std_errors": worst,
        "max_abs_ratio_deviation_at": {"m": where[0], "horizontal_distance_m": where[1]},
        "ratios_within_2_std_errors": inside,
        "ratios": total,
        **per_m,
    }


def _fig7_text(n: Mapping[str, Any]) -> tuple[str, str]:
    ms = sorted(int(k[1:]) for k in n if k.startswith("m") and k[1:].isdigit())
    lo, hi = f"m{ms[0]}", f"m{ms[-1]}"
    at = n["max_abs_ratio_deviation_at"]
    p_end = n[lo]["horizontal_distance_m"][-1]

    def pair(key: str, i: int) -> str:
        return (
            f"bound {fmt(n[lo][key][i])} m, measured {fmt(n[lo]['point_error_m'][i])} m "
            f"($m$ = {ms[0]}); bound {fmt(n[hi][key][i])} m, measured "
            f"{fmt(n[hi]['point_error_m'][i])} m ($m$ = {ms[-1]})"
        )

    finding = (
        "Confirmed: $\\varepsilon_p$ grows and $\\lg\\det J_m$ falls with $p$, and the estimator "
        f"meets the bound. At $p$ = 0: {pair('bound_point_error_m', 0)}; at $p$ = {fmt(p_end)} m: "
        f"{pair('bound_point_error_m', -1)}. The ratio $\\hat\\varepsilon_p^2/\\mathrm{{bound}}^2$ "
        f"is within 2 standard errors of 1 for {n['ratios_within_2_std_errors']} of {n['ratios']} "
        f"points; the largest deviation is {fmt(n['max_abs_ratio_deviation_in_std_errors'], 4)} "
        f"standard errors ($m$ = {at['m']}, $p$ = {fmt(at['horizontal_distance_m'])} m)."
    )
    headline = (
        "confirmed; the estimator meets the bound (largest deviation "
        f"{fmt(n['max_abs_ratio_deviation_in_std_errors'], 4)} standard errors)"
    )
    return finding, headline


def _fig7_table(n: Mapping[str, Any]) -> Table:
    ms = sorted(int(k[1:]) for k in n if k.startswith("m") and k[1:].isdigit())
    header = ["$p$ [m]"]
    for _ in ms:
        header += ["bound [m]", "measured [m]", "ratio ± SE"]
    rows = []
    for i, p in enumerate(n[f"m{ms[0]}"]["horizontal_distance_m"]):
        row = [fmt(p)]
        for m in ms:
            d = n[f"m{m}"]
            row += [  # 4 significant figures, trailing zeros kept: columns line up
                f"{d['bound_point_error_m'][i]:#.4g}",
                f"{d['point_error_m'][i]:#.4g}",
                f"{d['ratio'][i]:.3f} ± {d['ratio_std_error'][i]:.3f}",
            ]
        rows.append(tuple(row))
    return Table(
        caption=(
            r"Point error: the bound $\sqrt{\mathrm{tr}\,J_m^{-1}}$ and the Monte Carlo "
            r"$\hat\varepsilon_p$, and the ratio $\hat\varepsilon_p^2/\mathrm{bound}^2$ ± its "
            "standard error (an efficient estimator gives one)"
        ),
        header=tuple(header),
        rows=tuple(rows),
        groups=(("distance", 1), *((f"$m$ = {m}", 3) for m in ms)),
    )


@stage_figures(("fig7_montecarlo",))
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
    results = analysis.run_scenario_trials(
        sc, seed=ctx.seed, progress=ctx.tick, max_seconds=None
    )  # reproduce's caller checks the cost (the CLI: before the first stage)
    n = _fig7_numbers(ctx, sc, results)
    finding, headline = _fig7_text(n)
    entry = FigureEntry(
        key="fig7",
        results_key="montecarlo",
        title="Fig. 7: point error and Fisher information vs horizontal distance",
        caption=(
            f"(a) $\\varepsilon_p$ of the {mc.estimator} estimator ({mc.samples} Monte Carlo "
            r"samples per point, error bars ±2 standard errors) against its Cramér-Rao bound "
            r"$\sqrt{\mathrm{tr}\,J_m^{-1}}$; (b) $\lg\det J_m$, for "
            f"$m$ = {', '.join(str(m) for m in results)} AUVs in the optimal formation at "
            f"$z$ = {fmt(mc.depth)} m, $\\sigma$ = {fmt(sc.usbl.phase_noise)} rad. Colour = $m$, "
            "line = bound, circles = Monte Carlo. The paper's panel (a) is our $m = 2$ pair of "
            "curves in both panels, its (b) our $m = 3$."
        ),
        files=_save(ctx, plot_fig7(results), "fig7_montecarlo"),
        paper_claim=(
            "Point error grows and Fisher information falls with horizontal distance; "
            "closer is better (no numbers)."
        ),
        finding=finding,
        verdict="confirmed",
        headline=headline,
        tables=(_fig7_table(n),),
    )
    return StageResult((entry,), {"montecarlo": n})


# ------------------------------------------------------------------------------------------
# The chain
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReportStage:
    """A registered stage of the report: its function and whether it is one of the paper's.

    Attributes
    ----------
    run : callable or Ref
        ``run(Context) -> StageResult``; may carry a ``prepare`` hook (:func:`stage_prepare`).
    paper : bool
        One of the paper's figures (:func:`stages`); False: beyond the paper (its entries
        carry their own ``section``, e.g. "Beyond the paper").
    """

    run: Any
    paper: bool = False


#: The report's stages in the order they run (name: the key, description: the progress
#: label): the paper's, then those beyond it, whose functions live in :mod:`usblkit.beyond`
#: (referenced lazily: that module builds on this one). A new stage is one ``add`` here, or
#: ``REPORT_STAGES.add(...)`` from any module imported before :func:`reproduce` runs.
REPORT_STAGES: Registry[ReportStage] = Registry("report stage")
for _key, _label, _fn in (
    ("link_budget", "link budget (Eqs 1-9)", stage_link_budget),
    ("fig3", "Fig 3: optimal formations", stage_fig3),
    ("fig5", "Fig 5: lg det maps", stage_fig5),
    ("fig6", "Fig 6: USV route", stage_fig6),
    ("fig7", "Fig 7: Monte Carlo vs CRLB", stage_fig7),
    ("fig8", "Fig 8: m = 3 vs theta", stage_fig8),
    ("fig9", "Fig 9: m = 4 vs theta", stage_fig9),
):
    REPORT_STAGES.add(_key, ReportStage(_fn, paper=True), description=_label)
for _key, _label, _ref in (
    ("error_budget", "beyond: rays and the error budget at sea", "stage_error_budget"),
    ("calibration_patterns", "beyond: calibration patterns", "stage_calibration_patterns"),
    ("guidance", "beyond: USV guidance policies", "stage_guidance"),
):
    REPORT_STAGES.add(_key, ReportStage(Ref(f"usblkit.beyond:{_ref}")), description=_label)
del _key, _label, _fn, _ref


def _as_stages(*, paper: bool) -> list[Stage]:
    chosen = [(n, REPORT_STAGES.get(n)) for n in REPORT_STAGES]
    return [
        (n, REPORT_STAGES.entry(n).description, load(st.run))
        for n, st in chosen
        if st.paper is paper
    ]


def stages() -> list[Stage]:
    """The paper's stages of :data:`REPORT_STAGES`, in order: (key, progress label, function)."""
    return _as_stages(paper=True)


def all_stages() -> list[Stage]:
    """Every stage run: the paper's (:func:`stages`), then those beyond the paper."""
    return stages() + _as_stages(paper=False)


def report_notes(results: Mapping[str, Any]) -> tuple[Note, ...]:
    """The notes at the top of the report: the σ assumption and the schematic figures."""
    s = results.get("sigma_scaling")
    notes = []
    if s:
        notes.append(
            Note(
                "Assumption: phase noise σ",
                f"The paper never gives the phase-difference noise σ (only $R = \\sigma^2 I$); "
                "every number here uses "
                f"$\\sigma$ = {fmt(s['phase_noise_rad'])} rad. $J_m \\propto 1/\\sigma^2$, so "
                r"every length (bounds, $\varepsilon_p$) scales with $\sigma$ and "
                r"$\lg\det J_m$ shifts by $-4\lg\sigma$: at $10\sigma$ the bound is "
                f"{fmt(s['point_error_bound_ratio_for_10x_sigma'])} times larger and "
                f"$\\lg\\det J_m$ changes by {fmt(s['lg_det_shift_for_10x_sigma'])}. The shapes, "
                "optima and verdicts do not depend on σ.",
                callout=True,
                results_key="sigma_scaling",
            )
        )
    notes.append(
        Note(
            "Figs. 1, 2 and 4 (schematics)",
            "These have no data, so nothing is recomputed for them: the USV-AUV network "
            "(Fig. 1; the scenario files and "
            "the simulate command stand for it), the orthogonal five-element USBL array (Fig. 2; "
            "usblkit.usbl, Eqs. 10-15, with the spacing $d$ and $K = 2\\pi f d/c$) and the "
            "tangent construction of one CLC leg (Fig. 4; Eqs. 34-37, checked against the Dubins "
            "RSL word and drawn as every leg of Fig. 6).",
        )
    )
    return tuple(notes)


def reproduce(
    scenario: Scenario,
    out: Path,
    *,
    seed: int,
    quick: bool = False,
    full: bool = False,
    progress: Callable[[str], None] | None = None,
    tick: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run every stage (:func:`all_stages`) into the (existing, empty) folder ``out`` and write
    the report files.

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
    full
        The full-size guidance study (:data:`usblkit.beyond.STUDY_MISSIONS`); ignored with
        ``quick``.
    progress
        Called with the label of each stage as it starts.
    tick
        Called as ``tick(done, total)`` with the progress within the running stage
        (:attr:`Context.tick`).

    Every stage's ``prepare`` hook (:func:`stage_prepare`) is entered before the first stage,
    so its work overlaps the stages before it; the hooks end when the stages are done or one
    of them raises.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    ctx = Context(scenario=scenario, out=out, seed=seed, quick=quick, full=full and not quick)
    if tick is not None:
        ctx = replace(ctx, tick=tick)
    figures: list[FigureEntry] = []
    results: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": seed,
        "quick": quick,
        "mode": ctx.mode,
    }
    run = all_stages()
    with ExitStack() as hooks:
        # stages with a prepare hook start their work now (stage_prepare), the others run on
        prepared = {
            i: hooks.enter_context(hook(ctx))
            for i, (_key, _label, fn) in enumerate(run)
            if (hook := stage_prepare(fn)) is not None
        }
        for i, (_key, label, fn) in enumerate(run):
            if progress is not None:
                progress(label)
            res = fn(replace(ctx, prepared=prepared.get(i)))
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
            "paper's claim next to what we find; bounds (Cramér-Rao, model predictions) and "
            "measured values (Monte Carlo) are labelled as such."
        ),
        figures=figures,
        provenance=prov,
        notes=report_notes(results),
    )
    write_markdown(report, out / "report.md")
    write_html(report, out)
    return results
