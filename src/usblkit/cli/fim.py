"""``usblkit fim-map`` and ``usblkit formation``: Fisher information maps and optimal formations."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from usblkit.cli import _common as c
from usblkit.cli._common import emit
from usblkit.cli._options import MOpt, PhaseNoiseOpt, given, opt
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.analysis import FimMap
    from usblkit.scenario import Scenario


def _fim_summary(sc: Scenario, result: FimMap, provenance: dict[str, Any]) -> dict[str, Any]:
    import numpy as np

    f = sc.formation
    flat = result.lg_det.reshape(-1)  # NaN-skipping reductions without a copy of the map
    return {
        "m": f.m,
        "azimuths_deg": np.degrees(result.azimuths).tolist(),
        "spread_F": result.spread,
        "spread_max": f.m * f.m / 4.0,
        "grid_points": [result.horizontal_distance.size, result.depth.size],
        "max_distance_m": f.map_max_distance,
        "max_depth_m": f.map_max_depth,
        "lg_det_min": float(np.fmin.reduce(flat)),
        "lg_det_max": float(np.fmax.reduce(flat)),
        "lg_det_at_far_corner": float(result.lg_det[-1, -1]),
        "phase_noise_rad": sc.usbl.phase_noise,
        "provenance": provenance,
    }


def _write_fim(folder: Path, sc: Scenario, result: FimMap) -> None:
    """fim_map.png/.svg (the figure) and fim_map.csv (p, z, lg det J)."""

    from usblkit.figures._common import save_figure
    from usblkit.figures.fim import plot_fim_map

    f = sc.formation
    _write_fim_csv(folder / "fim_map.csv", result)
    steps = "optimal" if f.azimuth_step is None else f"α = {math.degrees(f.azimuth_step):g}°"
    k = max(1, -(-result.depth.size // FIGURE_POINTS))  # a big grid is drawn every k-th point
    ax = plot_fim_map(
        result.horizontal_distance[::k],
        result.depth[::k],
        result.lg_det[::k, ::k],
        title=f"lg det $J_m$, m = {f.m} ({steps}, F = {result.spread:.3g}),\n"
        f"σ = {sc.usbl.phase_noise:g} rad",
    )
    save_figure(ax.get_figure(root=True), folder / "fim_map")  # type: ignore[arg-type]


FIGURE_POINTS = 1001  # grid points per axis drawn at most


def _write_fim_csv(path: Path, result: FimMap, rows_per_block: int = 1 << 18) -> None:
    """p, z, lg det J per grid point, written block by block (p = z = 0 is nan)."""
    import numpy as np

    p, z = result.horizontal_distance, result.depth
    lg = result.lg_det.reshape(-1)
    with path.open("w", encoding="utf-8") as fh:
        fh.write("horizontal_distance_m,depth_m,lg_det_J\n")
        for first in range(0, lg.size, rows_per_block):
            idx = np.arange(first, min(first + rows_per_block, lg.size))
            block = np.column_stack([p[idx // z.size], z[idx % z.size], lg[idx]])
            np.savetxt(fh, block, fmt=("%.6g", "%.6g", "%.10g"), delimiter=",")


def _fim_table(sc: Scenario, summary: dict[str, Any]) -> None:
    f, s = sc.formation, summary
    c.print_table(
        f"lg det J_m over p ≤ {f.map_max_distance:g} m, z ≤ {f.map_max_depth:g} m",
        [
            ("m", str(f.m)),
            ("bearings", ", ".join(f"{d:.1f}°" for d in s["azimuths_deg"])),
            ("spread F (max m²/4)", f"{s['spread_F']:.4f} ({s['spread_max']:g})"),
            ("lg det J range", f"{s['lg_det_min']:.3f} … {s['lg_det_max']:.3f}"),
            ("lg det J at far corner", f"{s['lg_det_at_far_corner']:.3f}"),
        ],
    )


FIM_FILES = ("fim_map.png", "fim_map.svg", "fim_map.csv", "fim_map.json")


@c.guarded
def fim_map(
    scenario: c.ScenarioOpt = "paper",
    m: MOpt = None,
    alpha_deg: Annotated[float | None, opt("--alpha-deg", "formation.azimuth_step_deg")] = None,
    max_distance_m: Annotated[
        float | None, opt("--max-distance-m", "formation.map_max_distance_m")
    ] = None,
    max_depth_m: Annotated[float | None, opt("--max-depth-m", "formation.map_max_depth_m")] = None,
    points: Annotated[int | None, opt("--points", "formation.map_points")] = None,
    phase_noise_rad: PhaseNoiseOpt = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """lg det J_m of a ring formation over horizontal distance p and depth z (Fig. 5)."""
    from usblkit import analysis, budget

    sc = c.scenario_with(scenario, given(fim_map, locals()))
    f = sc.formation
    cost = budget.fim_map_cost(points=f.map_points, m=f.m, rows_written=out is not None)
    budget.check(cost, force=force)
    run = c.Run.prepare("fim-map", out, force=force, files=FIM_FILES)
    phi = analysis.azimuths_from_step(f.m, f.azimuth_step)
    with working("lg det map", unit="rows") as bar:
        result = analysis.fim_map(
            phi, max_distance=f.map_max_distance, max_depth=f.map_max_depth,
            n_points=f.map_points, array=sc.array(), phase_noise=sc.usbl.phase_noise,
            progress=bar,
        )  # fmt: skip
    summary = _fim_summary(sc, result, run.provenance(sc, seed=seed))
    run.write(lambda tmp: _write_fim(tmp, sc, result), "fim_map.json", summary, label="writing")
    emit(summary, fmt, lambda: _fim_table(sc, summary))


def _write_formation(folder: Path, m: int, azimuths: Any) -> None:
    from usblkit import formation
    from usblkit.figures._common import save_figure
    from usblkit.figures.fim import plot_formations

    panels: list[tuple[str, Any]] = [(f"m = {m}", azimuths)]
    if m == 3:
        panels = [
            ("m = 3, first optimum", formation.azimuths_m3(math.radians(60.0))),
            ("m = 3, second optimum", formation.azimuths_m3(math.radians(120.0))),
        ]
    fig = plot_formations(panels, title=f"Optimal formation, m = {m}")
    save_figure(fig, folder / "formation")


@c.guarded
def formation_cmd(
    scenario: c.ScenarioOpt = "paper",
    m: MOpt = None,
    depth_m: Annotated[float | None, opt("--depth-m", "formation.depth_m")] = None,
    horizontal_distance_m: Annotated[
        float | None, opt("--horizontal-distance-m", "formation.horizontal_distance_m")
    ] = None,
    phase_noise_rad: PhaseNoiseOpt = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """Optimal formation of m AUVs: bearings, spread F, det J_m and ε_p (§3.3, Fig. 3)."""
    import numpy as np

    from usblkit import analysis, formation

    sc = c.scenario_with(scenario, given(formation_cmd, locals()))
    files = ("formation.png", "formation.svg", "formation.json")
    run = c.Run.prepare("formation", out, force=force, files=files)
    f = sc.formation
    s = analysis.formation_summary(
        f.m, horizontal_distance=f.horizontal_distance, depth=f.depth, array=sc.array(),
        phase_noise=sc.usbl.phase_noise,
    )  # fmt: skip
    summary = {**s.to_dict(), "provenance": run.provenance(sc, seed=seed)}
    if f.m == 3:
        alt = formation.azimuths_m3(math.radians(120.0))
        summary["alternative_optimum_deg"] = np.degrees(alt).tolist()
    run.write(lambda tmp: _write_formation(tmp, f.m, s.azimuths), "formation.json", summary)

    def table() -> None:
        c.print_table(
            f"Optimal formation of m = {f.m} AUVs at p = {f.horizontal_distance:g} m, "
            f"z = {f.depth:g} m",
            [
                ("bearings", ", ".join(f"{d:.1f}°" for d in np.degrees(s.azimuths))),
                ("spread F", f"{s.spread:.4f} (max m²/4 = {s.spread_max:g})"),
                ("det J_m", f"{s.determinant:.6g} 1/m⁴"),
                ("lg det J_m", f"{s.lg_det:.4f}"),
                ("point error bound ε_p", f"{s.point_error_bound:.4f} m"),
            ],
        )

    emit(summary, fmt, table)
