"""``usblkit link-budget``: the sonar equation of Eqs. (1)-(9) for a scenario."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._options import SpacingOpt, given, opt

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def link_scenario(name: str, new: dict[str, Any]) -> Scenario:
    """The scenario with link-budget overrides ``{"section.key": value}``.

    The link budget does not use the array spacing d. When only the frequency changes, d is
    scaled with the wavelength (d/λ kept) so that the scenario's rule d < λ/2 still holds;
    ``--spacing-m`` (``usbl.spacing_m``) sets it explicitly.
    """
    sc = c.scenario_with(name)
    new = dict(new)
    khz = new.get("sonar.frequency_khz")
    if "usbl.spacing_m" not in new and khz is not None and 0.0 < khz < float("inf"):
        ratio = sc.sonar.frequency / (1e3 * float(khz))
        new["usbl.spacing_m"] = sc.usbl.spacing * ratio
    return c.scenario_with(name, new)


def _table(summary: dict[str, Any]) -> None:
    s = summary
    rows = [
        ("scenario", s["scenario"]),
        ("source level SL", f"{s['source_level_db']:.1f} dB"),
        ("frequency", f"{s['frequency_hz'] / 1e3:g} kHz"),
        ("Thorp absorption α", f"{s['absorption_db_per_km']:.6f} dB/km"),
        ("noise spectral level NL", f"{s['noise_level_db']:.6f} dB re 1 µPa²/Hz"),
        (
            "in-band noise (B = " + f"{s['bandwidth_hz']:g} Hz)",
            f"{s['noise_level_in_band_db']:.3f} dB",
        ),
        ("directivity index DI", f"{s['directivity_index_db']:.3f} dB"),
        ("max one-way TL", f"{s['max_transmission_loss_db']:.3f} dB"),
        ("detection range r_c", f"{s['detection_range_m']:.1f} m"),
        ("TL at r_c", f"{s['transmission_loss_at_detection_range_db']:.3f} dB"),
    ]
    c.print_table("USBL link budget (Eqs. 1-9)", rows)


@c.guarded
def link_budget(
    scenario: c.ScenarioOpt = "paper",
    source_level_db: Annotated[
        float | None, opt("--source-level-db", "sonar.source_level_db")
    ] = None,
    frequency_khz: Annotated[float | None, opt("--frequency-khz", "sonar.frequency_khz")] = None,
    bandwidth_hz: Annotated[float | None, opt("--bandwidth-hz", "sonar.bandwidth_hz")] = None,
    spreading: Annotated[float | None, opt("--spreading", "sonar.spreading")] = None,
    wind_speed_m_s: Annotated[
        float | None, opt("--wind-speed-m-s", "environment.wind_speed_m_s")
    ] = None,
    shipping: Annotated[float | None, opt("--shipping", "environment.shipping")] = None,
    spacing_m: SpacingOpt = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="Also write the figure to this file (.png, .svg or .pdf)."),
    ] = None,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """Detection range, noise level and losses of the USBL link (paper Eqs. 1-9)."""
    sc = link_scenario(scenario, given(link_budget, locals()))
    if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    plot_target = c.prepare_plot(plot)
    files = ("link_budget.png", "link_budget.svg", "link_budget.json")
    run = c.Run.prepare("link-budget", out, force=force, files=files)

    from usblkit.analysis import link_budget_summary

    summary = link_budget_summary(sc)
    summary["provenance"] = run.provenance(sc, seed=seed)
    if plot_target is not None or run.target is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.link_budget import plot_link_budget

        fig = plot_link_budget(
            sc.link_budget(),
            title=f"Link budget: {sc.name}",
            region=sc.formation.map_max_distance,
        )
        run.write(lambda tmp: save_figure(fig, tmp / "link_budget"), "link_budget.json", summary)
        if plot_target is not None:
            plot_target.write(lambda path: save_figure(fig, path))
    c.emit(summary, fmt, lambda: _table(summary))
