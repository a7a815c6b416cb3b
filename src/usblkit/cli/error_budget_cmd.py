"""``usblkit error-budget``: USBL position error per source vs slant range and elevation."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from usblkit import usbl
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
from usblkit.error_budget import ILLUSTRATIVE_NOISE, error_budget
from usblkit.fisher import SeaNoise
from usblkit.profiles import PROFILE_NAMES
from usblkit.report import provenance


@app.command("error-budget")
@guarded
def error_budget_cmd(
    scenario: ScenarioOpt = "paper",
    profile: Annotated[
        str | None,
        typer.Option(
            "--profile",
            help=f"Sound-speed profile: {', '.join(PROFILE_NAMES)} or a CSV file "
            "(default: the scenario's [environment].sound_speed_profile).",
        ),
    ] = None,
    array_depth_m: Annotated[
        float | None,
        typer.Option("--array-depth-m", help="Array depth [m] (default: from the lever arm)."),
    ] = None,
    phase_noise_rad: Annotated[
        float | None, typer.Option("--phase-noise-rad", help="Phase σ [rad] (scenario's).")
    ] = None,
    timing_noise_s: Annotated[
        float | None, typer.Option("--timing-noise-s", help="Round-trip time σ [s].")
    ] = None,
    heading_noise_deg: Annotated[
        float | None, typer.Option("--heading-noise-deg", help="Heading σ [deg].")
    ] = None,
    roll_pitch_noise_deg: Annotated[
        float | None, typer.Option("--roll-pitch-noise-deg", help="Roll and pitch σ [deg].")
    ] = None,
    misalignment_residual_deg: Annotated[
        float | None,
        typer.Option("--misalignment-residual-deg", help="Misalignment σ per axis [deg]."),
    ] = None,
    sound_speed_error_m_s: Annotated[
        float | None, typer.Option("--sound-speed-error-m-s", help="Profile offset σ [m/s].")
    ] = None,
    max_slant_range_m: Annotated[
        float, typer.Option("--max-slant-range-m", help="Largest slant range [m].")
    ] = 3000.0,
    elevation_deg: Annotated[
        float, typer.Option("--elevation-deg", help="Elevation of panel (a) and the table [deg].")
    ] = 30.0,
    slant_range_m: Annotated[
        float, typer.Option("--slant-range-m", help="Slant range of panel (b) and the table [m].")
    ] = 1000.0,
    fmt: FormatOpt = OutputFormat.table,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Write the figure (PNG/SVG/PDF).")
    ] = None,
    out: OutOpt = None,
    seed: SeedOpt = None,
) -> None:
    """Position error (1σ and bias) per source, also as % of slant range (beyond the paper).

    Each source's σ is the option's, else the scenario's at-sea key when it is set (> 0),
    else an illustrative survey-grade value (usblkit.error_budget.ILLUSTRATIVE_NOISE).
    """
    sc = scenario_with(
        scenario,
        {
            "usbl.phase_noise_rad": phase_noise_rad,
            "usbl.timing_noise_s": timing_noise_s,
            "usbl.heading_noise_deg": heading_noise_deg,
            "usv.roll_pitch_noise_deg": roll_pitch_noise_deg,
            "usbl.misalignment_residual_deg": misalignment_residual_deg,
            "environment.sound_speed_uncertainty_m_s": sound_speed_error_m_s,
            "environment.sound_speed_profile": profile,
        },
    )
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    if not (math.isfinite(max_slant_range_m) and 10.0 <= max_slant_range_m <= 20000.0):
        raise ValueError(f"--max-slant-range-m must be in [10, 20000] m; got {max_slant_range_m:g}")
    if not (0.0 < elevation_deg <= 90.0):
        raise ValueError(f"--elevation-deg must be in (0, 90] deg; got {elevation_deg:g}")
    ssp = sc.sound_speed_profile()
    given = sc.sea_noise()
    noise = SeaNoise(
        phase=given.phase,
        **{k: getattr(given, k) or v for k, v in ILLUSTRATIVE_NOISE.items()},
    )
    inst = sc.installation()
    if array_depth_m is None:
        array_depth_m = float(usbl.array_pose(np.zeros(3), installation=inst).position[2])
    budget = error_budget(
        slant_range=np.linspace(max_slant_range_m / 30.0, max_slant_range_m, 30),
        elevation=np.radians(np.arange(5.0, 90.1, 5.0)),
        profile=ssp,
        noise=noise,
        frequency=sc.sonar.frequency,
        spacing=sc.usbl.spacing,
        array_depth=array_depth_m,
        installation=inst,
    )
    at = budget.at(slant_range=slant_range_m, elevation=math.radians(elevation_deg))
    data = {
        "scenario": sc.name,
        "profile": ssp.name,
        "noise": {
            "phase_rad": noise.phase,
            "timing_s": noise.timing,
            "heading_deg": math.degrees(noise.heading),
            "roll_pitch_deg": math.degrees(noise.roll_pitch),
            "misalignment_residual_deg": math.degrees(noise.misalignment),
            "sound_speed_error_m_s": noise.sound_speed,
        },
        "array_depth_m": array_depth_m,
        "reference_point": {"slant_range_m": slant_range_m, "elevation_deg": elevation_deg},
        "at_reference_point": at,
        "budget": budget.to_dict(),
        "provenance": provenance(sc, seed=seed, command="error-budget"),
    }
    if plot is not None or out is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.error_budget import plot_error_budget

        fig = plot_error_budget(
            budget,
            elevation=math.radians(elevation_deg),
            slant_range=slant_range_m,
            title=f"USBL error budget: {sc.name}, profile {ssp.name}, array at {array_depth_m:g} m",
        )
        if plot is not None:
            save_figure(fig, plot)
        if out is not None:
            save_figure(fig, out / "error_budget")
            buf = io.StringIO()
            rows = budget.rows()
            writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
            atomic_write_text(out / "error_budget.csv", buf.getvalue())
            atomic_write_text(out / "error_budget.json", dumps(data) + "\n")

    def table() -> None:
        rows = [
            (
                name,
                f"bias {v['bias_m']:.3g} m ({v['bias_percent']:.3g} %)"
                if name == "refraction ignored"
                else f"{v['sigma_m']:.3g} m ({v['sigma_percent']:.3g} %)",
            )
            for name, v in at.items()
        ]
        print_table(
            f"USBL error budget ({sc.name}, {ssp.name}) at S = {slant_range_m:g} m, "
            f"{elevation_deg:g}° below the horizontal",
            rows,
            headers=("source", "1σ 3-D error (bias)"),
        )

    emit(data, fmt, table)
