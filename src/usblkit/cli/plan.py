"""``usblkit plan``: the USV route through the AUV circles (§3.4, §4.1, Fig. 6)."""

from __future__ import annotations

import io
import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _field
from usblkit.cli._options import ModeOpt, RmPolicyOpt, given, opt
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.planning import Route
    from usblkit.scenario import Scenario

PLAN_FILES = ("route.png", "route.svg", "route.csv", "plan.json")


class PlanFormat(StrEnum):
    """What ``plan`` prints: a table, the JSON summary, or the route as GeoJSON."""

    table = "table"
    json = "json"
    geojson = "geojson"


EXACT_LIMIT = 7  # planning.plan_route(search="auto") searches orders exactly up to 7 circles


MAX_ROUTE_ROWS = 1_000_000  # route.csv rows (~40 MB) written without --force
FIGURE_POSES = 200_000  # poses drawn in route.png/svg at most


def check_cost(sc: Scenario, *, force: bool, length: float | None = None) -> None:
    """Refuse a route search, or a route.csv, above the budget (usblkit.budget).

    Before planning ``length`` is a lower bound of the route length (start → farthest circle
    → goal); after planning, the route's length.
    """
    from usblkit import budget

    n = len(sc.auvs)
    cost = budget.plan_cost(
        n_circles=n, angle_samples=sc.planner.angle_samples, exact=n <= EXACT_LIMIT
    )
    budget.check(cost, force=force)
    rows = (_length_lower_bound(sc) if length is None else length) / sc.planner.sample_step
    if rows > MAX_ROUTE_ROWS and not force:
        raise budget.BudgetError(
            f"[planner].sample_step_m = {sc.planner.sample_step:g} m: route.csv would hold "
            f"about {rows:.3g} poses, above the limit of {MAX_ROUTE_ROWS:.0e}; raise "
            "[planner].sample_step_m or add --force"
        )


def _length_lower_bound(sc: Scenario) -> float:
    """A lower bound of any route's length: through the circle farthest from start and goal."""
    if sc.usv.start is None or sc.usv.goal is None:
        return 0.0
    (sx, sy), (gx, gy) = (sc.usv.start.x, sc.usv.start.y), (sc.usv.goal.x, sc.usv.goal.y)
    best = math.hypot(gx - sx, gy - sy)
    for a in sc.auvs:
        r = max(a.min_spacing, sc.usv.turning_radius)
        best = max(best, math.hypot(a.x - sx, a.y - sy) + math.hypot(gx - a.x, gy - a.y) - 2 * r)
    return best


def _write(folder: Path, sc: Scenario, route: Route) -> None:
    import numpy as np

    from usblkit.figures._common import save_figure
    from usblkit.figures.planning import plot_route

    poses = route.sample(sc.planner.sample_step)
    buf = io.StringIO()
    buf.write("x_m,y_m,heading_rad\n")
    np.savetxt(buf, poses, delimiter=",", fmt="%.12g")
    step = max(route.turning_radius / 20.0, route.length / FIGURE_POSES)
    fig = plot_route(route, sc.circles(), route.start, route.goal, step=step)
    save_figure(fig, folder / "route")
    c.atomic_write_text(folder / "route.csv", buf.getvalue())


def _table(sc: Scenario, route: Route, r_m: float) -> None:
    from rich.markup import escape
    from rich.table import Table

    names = [a.name or f"AUV {i + 1}" for i, a in enumerate(sc.auvs)]
    c.print_table(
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
    c.stdout.print(table)


@c.guarded
def plan(
    scenario: c.ScenarioOpt = "paper",
    mode: ModeOpt = None,
    angle_samples: Annotated[int | None, opt("--angle-samples", "planner.angle_samples")] = None,
    r_m_policy: RmPolicyOpt = None,
    fmt: Annotated[
        PlanFormat, typer.Option("--format", "-f", help="Print a table, JSON or GeoJSON.")
    ] = PlanFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            help="Write the route as an autopilot mission or GIS layer, by suffix: "
            f"{_field.export_help()}.",
        ),
    ] = None,
    chord_tolerance: _field.ChordToleranceOpt = 1.0,
    origin_latitude: _field.OriginLatOpt = None,
    origin_longitude: _field.OriginLonOpt = None,
) -> None:
    """Shortest Dubins route from start to goal passing every AUV at its circle (Fig. 6)."""
    sc = c.scenario_with(scenario, given(plan, locals()))
    origin = _field.resolve_origin(sc, origin_latitude, origin_longitude)
    geo = export is not None or fmt is PlanFormat.geojson
    if geo:
        _field.require_origin(origin, "a geodetic export")
    export_fmt = None
    if export is not None:
        from usblkit.formats.exports import route_format

        export_fmt = route_format(export)
    sampled = out is not None or geo  # the route is sampled at [planner].sample_step_m
    check_cost(sc, force=force, length=None if sampled else 0.0)
    export_target = _field.prepare_file(export, flag="--export", command="plan")
    run = c.Run.prepare("plan", out, force=force, files=PLAN_FILES)

    from usblkit.analysis import plan_scenario

    with working("planning the route"):
        route, r_m = plan_scenario(sc, max_seconds=None)  # checked above
    if sampled:
        check_cost(sc, force=force, length=route.length)
    summary: dict[str, Any] = {
        **route.to_dict(),
        "r_m_m": r_m,
        "r_m_policy": sc.planner.r_m_policy,
        "method": route.info.get("method"),
        "provenance": run.provenance(sc, seed=seed),
    }
    geo_text: dict[str, str] = {}
    if geo:
        from usblkit.formats.exports import RouteExport, route_text

        export_of = RouteExport(
            route=route,
            origin=origin,
            speed=sc.usv.speed,
            chord_tolerance=chord_tolerance,
            sample_step=sc.planner.sample_step,
            depths=[a.depth for a in sc.auvs],
            names=[a.name for a in sc.auvs],
            metadata=summary["provenance"],
        )
        for kind in {export_fmt, "geojson" if fmt is PlanFormat.geojson else None} - {None}:
            geo_text[str(kind)] = route_text(export_of, str(kind))
    run.write(lambda tmp: _write(tmp, sc, route), "plan.json", summary)
    if export_target is not None and export_fmt is not None:
        _field.commit_text(export_target, geo_text[export_fmt])
    if fmt is PlanFormat.geojson:
        typer.echo(geo_text["geojson"], nl=False)
        return
    c.emit(summary, c.OutputFormat(fmt.value), lambda: _table(sc, route, r_m))
    if fmt is PlanFormat.table:
        if run.target is not None:
            c.stdout.print(f"Wrote {out}/route.png, route.svg, route.csv, plan.json")
        if export is not None:
            c.stdout.print(f"Wrote {export}")
