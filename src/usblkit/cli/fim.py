"""``usblkit fim-map`` and ``usblkit formation``: Fisher information maps and optimal formations."""

from __future__ import annotations

import io
import math
from typing import Annotated, Any

import numpy as np
import typer

from usblkit import analysis, formation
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
    print_table,
    scenario_with,
)
from usblkit.report import provenance
from usblkit.scenario import Scenario

MOpt = Annotated[int | None, typer.Option("--m", min=1, max=64, help="Number of AUVs m.")]


def _array(sc: Scenario) -> dict[str, float]:
    return {**sc.array_kwargs(), "phase_noise": sc.usbl.phase_noise}


@app.command("fim-map")
@guarded
def fim_map(
    scenario: ScenarioOpt = "paper",
    m: MOpt = None,
    alpha_deg: Annotated[
        float | None,
        typer.Option("--alpha-deg", help="Bearing step α: AUV k at k·α [deg] (default optimal)."),
    ] = None,
    max_distance_m: Annotated[
        float | None, typer.Option("--max-distance-m", help="Largest horizontal distance p [m].")
    ] = None,
    max_depth_m: Annotated[
        float | None, typer.Option("--max-depth-m", help="Largest depth z [m].")
    ] = None,
    points: Annotated[int | None, typer.Option("--points", help="Grid points per axis.")] = None,
    phase_noise_rad: Annotated[
        float | None, typer.Option("--phase-noise-rad", help="Phase noise σ [rad].")
    ] = None,
    fmt: FormatOpt = OutputFormat.table,
    out: OutOpt = None,
    seed: SeedOpt = None,
) -> None:
    """lg det J_m of a ring formation over horizontal distance p and depth z (Fig. 5)."""
    sc = scenario_with(
        scenario,
        {
            "formation.m": m,
            "formation.azimuth_step_deg": alpha_deg,
            "formation.map_max_distance_m": max_distance_m,
            "formation.map_max_depth_m": max_depth_m,
            "formation.map_points": points,
            "usbl.phase_noise_rad": phase_noise_rad,
        },
    )
    f = sc.formation
    phi = analysis.azimuths_from_step(f.m, f.azimuth_step)
    result = analysis.fim_map(
        phi,
        max_distance=f.map_max_distance,
        max_depth=f.map_max_depth,
        n_points=f.map_points,
        **_array(sc),
    )
    finite = result.lg_det[np.isfinite(result.lg_det)]
    i_far = result.horizontal_distance.size - 1
    summary: dict[str, Any] = {
        "m": f.m,
        "azimuths_deg": np.degrees(phi).tolist(),
        "spread_F": result.spread,
        "spread_max": f.m * f.m / 4.0,
        "grid_points": [result.horizontal_distance.size, result.depth.size],
        "max_distance_m": f.map_max_distance,
        "max_depth_m": f.map_max_depth,
        "lg_det_min": float(finite.min()),
        "lg_det_max": float(finite.max()),
        "lg_det_at_far_corner": float(result.lg_det[i_far, -1]),
        "phase_noise_rad": sc.usbl.phase_noise,
        "provenance": provenance(sc, seed=seed, command="fim-map"),
    }
    if out is not None:
        from usblkit.figures._common import new_figure, save_figure
        from usblkit.figures.fim import plot_fim_map

        buf = io.StringIO()
        P, Z = np.meshgrid(result.horizontal_distance, result.depth, indexing="ij")
        grid = np.column_stack([P.ravel(), Z.ravel(), result.lg_det.ravel()])
        # p = z = 0 (the array itself) is written as nan
        np.savetxt(
            buf,
            grid,
            fmt=("%.6g", "%.6g", "%.10g"),
            delimiter=",",
            header="horizontal_distance_m,depth_m,lg_det_J",
            comments="",
        )
        fig = new_figure(width=7.0, height=5.2)
        steps = "optimal" if f.azimuth_step is None else f"α = {math.degrees(f.azimuth_step):g}°"
        plot_fim_map(
            result.horizontal_distance,
            result.depth,
            result.lg_det,
            title=f"lg det $J_m$, m = {f.m} ({steps}, F = {result.spread:.3g}), "
            f"σ = {sc.usbl.phase_noise:g} rad",
            ax=fig.subplots(),
        )
        save_figure(fig, out / "fim_map")
        atomic_write_text(out / "fim_map.csv", buf.getvalue())
        atomic_write_text(out / "fim_map.json", dumps(summary) + "\n")

    def table() -> None:
        print_table(
            f"lg det J_m over p ≤ {f.map_max_distance:g} m, z ≤ {f.map_max_depth:g} m",
            [
                ("m", str(f.m)),
                ("bearings", ", ".join(f"{d:.1f}°" for d in np.degrees(phi))),
                ("spread F (max m²/4)", f"{result.spread:.4f} ({f.m * f.m / 4:g})"),
                ("lg det J range", f"{summary['lg_det_min']:.3f} … {summary['lg_det_max']:.3f}"),
                ("lg det J at far corner", f"{summary['lg_det_at_far_corner']:.3f}"),
            ],
        )

    emit(summary, fmt, table)


@app.command("formation")
@guarded
def formation_cmd(
    scenario: ScenarioOpt = "paper",
    m: MOpt = None,
    depth_m: Annotated[float | None, typer.Option("--depth-m", help="AUV depth z [m].")] = None,
    horizontal_distance_m: Annotated[
        float | None,
        typer.Option("--horizontal-distance-m", help="USV-AUV horizontal distance p [m]."),
    ] = None,
    phase_noise_rad: Annotated[
        float | None, typer.Option("--phase-noise-rad", help="Phase noise σ [rad].")
    ] = None,
    fmt: FormatOpt = OutputFormat.table,
    out: OutOpt = None,
    seed: SeedOpt = None,
) -> None:
    """Optimal formation of m AUVs: bearings, spread F, det J_m and ε_p (§3.3, Fig. 3)."""
    sc = scenario_with(
        scenario,
        {
            "formation.m": m,
            "formation.depth_m": depth_m,
            "formation.horizontal_distance_m": horizontal_distance_m,
            "usbl.phase_noise_rad": phase_noise_rad,
        },
    )
    f = sc.formation
    s = analysis.formation_summary(
        f.m, horizontal_distance=f.horizontal_distance, depth=f.depth, **_array(sc)
    )
    summary = {**s.to_dict(), "provenance": provenance(sc, seed=seed, command="formation")}
    if f.m == 3:
        alt = formation.azimuths_m3(math.radians(120.0))
        summary["alternative_optimum_deg"] = np.degrees(alt).tolist()
    if out is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.fim import plot_formations

        panels: list[tuple[str, Any]] = [(f"m = {f.m}", s.azimuths)]
        if f.m == 3:
            panels = [
                ("m = 3, first optimum", formation.azimuths_m3(math.radians(60.0))),
                ("m = 3, second optimum", formation.azimuths_m3(math.radians(120.0))),
            ]
        fig = plot_formations(panels, title=f"Optimal formation, m = {f.m}")
        save_figure(fig, out / "formation")
        atomic_write_text(out / "formation.json", dumps(summary) + "\n")

    def table() -> None:
        print_table(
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
