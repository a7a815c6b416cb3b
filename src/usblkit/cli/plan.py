"""``usblkit plan``: the USV route through the AUV circles (§3.4, §4.1, Fig. 6)."""

from __future__ import annotations

import io
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from usblkit.analysis import plan_scenario
from usblkit.cli._app import app
from usblkit.cli._common import (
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
    stdout,
)
from usblkit.cli._field import OriginLatOpt, OriginLonOpt, require_origin, resolve_origin
from usblkit.report import provenance


class PlanFormat(StrEnum):
    """What ``plan`` prints: a table, the JSON summary, or the route as GeoJSON."""

    table = "table"
    json = "json"
    geojson = "geojson"


@app.command("plan")
@guarded
def plan(
    scenario: ScenarioOpt = "paper",
    mode: Annotated[
        str | None, typer.Option("--mode", help="avoid (never enter a circle) or touch.")
    ] = None,
    angle_samples: Annotated[
        int | None, typer.Option("--angle-samples", help="Contact angles per circle.")
    ] = None,
    r_m_policy: Annotated[
        str | None,
        typer.Option("--r-m-policy", help="argmax (r_m = 0), det_fraction or crlb_limit."),
    ] = None,
    fmt: Annotated[
        PlanFormat, typer.Option("--format", "-f", help="Print a table, JSON or GeoJSON.")
    ] = PlanFormat.table,
    out: OutOpt = None,
    seed: SeedOpt = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            help="Write the route as an autopilot mission or GIS layer, by suffix: .plan "
            "(QGroundControl), .waypoints (QGC WPL 110), .geojson, .kml.",
        ),
    ] = None,
    chord_tolerance: Annotated[
        float,
        typer.Option(
            "--chord-tolerance-m",
            min=1e-6,
            max=1e3,
            show_default=True,
            help="Largest cross-track deviation of the mission waypoints from the route [m], "
            "1e-06..1000.",
        ),
    ] = 1.0,
    origin_latitude: OriginLatOpt = None,
    origin_longitude: OriginLonOpt = None,
) -> None:
    """Shortest Dubins route from start to goal passing every AUV at its circle (Fig. 6)."""
    sc = scenario_with(
        scenario,
        {
            "planner.mode": mode,
            "planner.angle_samples": angle_samples,
            "planner.r_m_policy": r_m_policy,
        },
    )
    origin = resolve_origin(sc, origin_latitude, origin_longitude)
    geo = export is not None or fmt is PlanFormat.geojson
    if geo:
        require_origin(origin, "a geodetic export")
    export_fmt = None
    if export is not None:
        from usblkit.formats.exports import route_format

        export_fmt = route_format(export)
    route, r_m = plan_scenario(sc)
    summary: dict[str, Any] = {
        **route.to_dict(),
        "r_m_m": r_m,
        "r_m_policy": sc.planner.r_m_policy,
        "method": route.info.get("method"),
        "provenance": provenance(sc, seed=seed, command="plan"),
    }
    geo_text: dict[str, str] = {}
    if geo:
        from usblkit.formats.exports import route_text

        meta = summary["provenance"]
        for kind in {export_fmt, "geojson" if fmt is PlanFormat.geojson else None} - {None}:
            geo_text[str(kind)] = route_text(
                route,
                str(kind),
                origin=origin,
                speed=sc.usv.speed,
                chord_tolerance=chord_tolerance,
                sample_step=sc.planner.sample_step,
                depths=[a.depth for a in sc.auvs],
                names=[a.name for a in sc.auvs],
                metadata=meta,
            )
    if export is not None and export_fmt is not None:
        atomic_write_text(export, geo_text[export_fmt])
    if out is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.planning import plot_route

        poses = route.sample(sc.planner.sample_step)
        buf = io.StringIO()
        buf.write("x_m,y_m,heading_rad\n")
        np.savetxt(buf, poses, delimiter=",", fmt="%.12g")
        fig = plot_route(route, sc.circles(), route.start, route.goal)
        save_figure(fig, out / "route")
        atomic_write_text(out / "route.csv", buf.getvalue())
        atomic_write_text(out / "plan.json", dumps(summary) + "\n")

    def table() -> None:
        names = [a.name or f"AUV {i + 1}" for i, a in enumerate(sc.auvs)]
        print_table(
            f"USV route ({sc.planner.mode} mode, r_s = {sc.usv.turning_radius:g} m)",
            [
                ("length", f"{route.length:.4f} m"),
                ("visiting order", " → ".join(names[k] for k in route.order)),
                ("r_m", f"{r_m:.4g} m ({sc.planner.r_m_policy})"),
                ("search", str(route.info.get("method"))),
            ],
        )
        table = Table(title="Contacts", title_justify="left")
        for col in ("circle", "r_k [m]", "contact x, y [m]", "heading", "turn", "clearance [m]"):
            table.add_column(escape(col), justify="left" if col == "circle" else "right")
        for k, pose, d in zip(route.order, route.contacts, route.directions, strict=True):
            table.add_row(
                names[k],
                f"{route.radii[k]:.4g}",
                f"{pose[0]:.3f}, {pose[1]:.3f}",
                f"{math.degrees(pose[2]):.1f}°",
                "ccw" if d > 0 else "cw",
                f"{route.min_clearance[k]:+.1e}",
            )
        stdout.print(table)
        if out is not None:
            stdout.print(f"Wrote {out}/route.png, route.svg, route.csv, plan.json")
        if export is not None:
            stdout.print(f"Wrote {export}")

    if fmt is PlanFormat.geojson:
        typer.echo(geo_text["geojson"], nl=False)
        return
    emit(summary, OutputFormat(fmt.value), table)
