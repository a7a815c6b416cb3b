"""``usblkit rays``: a sound-speed profile, its rays and what straight rays get wrong.

Command modules import only Typer and the standard library at start-up: the tracer, NumPy and
Matplotlib load inside the command.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._options import ArrayDepthOpt, ProfileOpt, check_number, given, number
from usblkit.cli._progress import working

RAYS_FILES = ("rays.png", "rays.svg", "rays.json")

#: The AUVs' horizontal distances when none is given [m] (the report's Munk AUVs).
DEFAULT_DISTANCES_M = (500.0, 1000.0, 2000.0, 3000.0)


def _rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    a = data["auvs"]
    rows = [
        ("profile", str(data["profile"])),
        ("c at the array", f"{data['array_speed_m_s']:.2f} m/s"),
    ]
    for k, x in enumerate(a["horizontal_distance_m"]):
        if not math.isfinite(a["travel_time_s"][k]):
            rows.append((f"AUV at x = {x:g} m", "in a shadow zone: no direct ray reaches it"))
            continue
        rows.append(
            (
                f"AUV at x = {x:g} m",
                f"launch {a['eigenray_launch_angle_deg'][k]:.3f}° "
                f"(line of sight {a['line_of_sight_angle_deg'][k]:.3f}°), "
                f"T {a['travel_time_error_ms'][k]:+.3f} ms vs straight, "
                f"straight-ray fix {a['straight_fix_offset_m'][k]:.3g} m off",
            )
        )
    return rows


@c.guarded
def rays_cmd(
    scenario: c.ScenarioOpt = "paper",
    profile: ProfileOpt = None,
    array_depth_m: ArrayDepthOpt = None,
    depth_m: Annotated[
        float | None, number("AUV depth", 0.0, 12000.0, "m", "the scenario's [montecarlo] depth")
    ] = None,
    horizontal_distance_m: Annotated[
        list[float] | None,
        typer.Option(
            help="AUV horizontal distance x (repeat for several) [m], 0..100000 (default "
            "500, 1000, 2000, 3000).",
            show_default=False,
        ),
    ] = None,
    max_range_m: Annotated[
        float | None,
        number("Largest horizontal distance drawn", 0.0, 1e6, "m", "1.15 x max x", lo_open=True),
    ] = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
) -> None:
    """Rays of the water: the profile, a fan of rays, the eigenray to each AUV and the
    straight line it replaces, and the travel-time and angle errors of straight rays.

    From usblkit's own closed-form ray tracer (usblkit.ocean), as the report's at-sea section.
    """
    sc = c.scenario_with(scenario, given(rays_cmd, locals()))
    ssp = sc.sound_speed_profile()
    bottom = float(ssp.depth[-1])
    distances = tuple(horizontal_distance_m or DEFAULT_DISTANCES_M)
    for x in distances:
        check_number("--horizontal-distance-m", x, 0.0, 1e5, "m", lo_open=False)
    if array_depth_m is not None:
        check_number("--array-depth-m", array_depth_m, 0.0, bottom, "m (the profile's depths)",
               lo_open=False)  # fmt: skip
    z = sc.montecarlo.depth if depth_m is None else depth_m

    from usblkit.analysis import ray_picture

    za = array_depth_m
    if za is None:
        za = sc.installation().nominal_array_depth
    check_number("--depth-m", z, za, bottom, f"m (below the array at {za:g} m, in the profile)",
           lo_open=True)  # fmt: skip
    run = c.Run.prepare("rays", out, force=force, files=RAYS_FILES)
    with working("tracing the rays"):
        pic = ray_picture(
            ssp, array_depth=za, auv_depth=z, horizontal_distance=distances, max_range=max_range_m
        )
    data = {"scenario": sc.name, **pic.summary(), "provenance": run.provenance(sc, seed=None)}
    if run.target is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.rays import plot_rays

        fig = plot_rays(pic, title=f"Rays: {ssp.name}, array at {za:g} m, AUVs at {z:g} m")
        run.write(lambda tmp: save_figure(fig, tmp / "rays"), "rays.json", data)
    c.emit(
        data,
        fmt,
        lambda: c.print_table(
            f"Rays in {ssp.name}: array at {za:g} m, AUVs at {z:g} m", _rows(data)
        ),
    )
