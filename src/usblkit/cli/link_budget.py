"""``usblkit link-budget``: the sonar equation of Eqs. (1)-(9) for a scenario."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from usblkit.analysis import link_budget_summary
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


@app.command("link-budget")
@guarded
def link_budget(
    scenario: ScenarioOpt = "paper",
    source_level: Annotated[
        float | None, typer.Option("--source-level", help="SL [dB re 1 µPa at 1 m].")
    ] = None,
    frequency_khz: Annotated[
        float | None, typer.Option("--frequency-khz", help="Centre frequency [kHz].")
    ] = None,
    bandwidth_hz: Annotated[
        float | None, typer.Option("--bandwidth-hz", help="Noise bandwidth B [Hz].")
    ] = None,
    spreading: Annotated[
        float | None, typer.Option("--spreading", help="Spreading factor k (2 spherical).")
    ] = None,
    wind_speed: Annotated[float | None, typer.Option("--wind-speed", help="Wind [m/s].")] = None,
    shipping: Annotated[float | None, typer.Option("--shipping", help="Shipping, 0..1.")] = None,
    fmt: FormatOpt = OutputFormat.table,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Write the link-budget figure (PNG/SVG/PDF).")
    ] = None,
    out: OutOpt = None,
    seed: SeedOpt = None,
) -> None:
    """Detection range, noise level and losses of the USBL link (paper Eqs. 1-9)."""
    sc = scenario_with(
        scenario,
        {
            "sonar.source_level_db": source_level,
            "sonar.frequency_khz": frequency_khz,
            "sonar.bandwidth_hz": bandwidth_hz,
            "sonar.spreading": spreading,
            "environment.wind_speed_m_s": wind_speed,
            "environment.shipping": shipping,
        },
    )
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    summary = link_budget_summary(sc)
    summary["provenance"] = provenance(sc, seed=seed, command="link-budget")

    if plot is not None or out is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.link_budget import plot_link_budget

        fig = plot_link_budget(
            sc.link_budget_kwargs(),
            title=f"Link budget: {sc.name}",
            region=sc.formation.map_max_distance,
        )
        if plot is not None:
            save_figure(fig, plot)
        if out is not None:
            save_figure(fig, out / "link_budget")
            atomic_write_text(out / "link_budget.json", dumps(summary) + "\n")

    def table() -> None:
        rows = [
            ("scenario", sc.name),
            ("source level SL", f"{summary['source_level_db']:.1f} dB"),
            ("frequency", f"{summary['frequency_hz'] / 1e3:g} kHz"),
            ("Thorp absorption α", f"{summary['absorption_db_per_km']:.6f} dB/km"),
            ("noise spectral level NL", f"{summary['noise_level_db']:.6f} dB re 1 µPa²/Hz"),
            (
                "in-band noise (B = " + f"{summary['bandwidth_hz']:g} Hz)",
                f"{summary['noise_level_in_band_db']:.3f} dB",
            ),
            ("directivity index DI", f"{summary['directivity_index_db']:.3f} dB"),
            ("max one-way TL", f"{summary['max_transmission_loss_db']:.3f} dB"),
            ("detection range r_c", f"{summary['detection_range_m']:.1f} m"),
            ("TL at r_c", f"{summary['transmission_loss_at_detection_range_db']:.3f} dB"),
        ]
        print_table("USBL link budget (Eqs. 1-9)", rows)

    emit(summary, fmt, table)
