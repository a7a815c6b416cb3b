"""``usblkit error-budget``: USBL position error per source vs slant range and elevation."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._options import PhaseNoiseOpt, ProfileOpt, given, opt
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

EB_FILES = ("error_budget.png", "error_budget.svg", "error_budget.csv", "error_budget.json")


def _number(text: str, lo: float, hi: float, unit: str, default: float) -> Any:
    return typer.Option(help=f"{text} [{unit}], {lo:g}..{hi:g} (default {default:g}).",
                        show_default=False)  # fmt: skip


def _check(flag: str, value: float, lo: float, hi: float, unit: str, lo_open: bool = False) -> None:
    bad = not math.isfinite(value) or value > hi or (value <= lo if lo_open else value < lo)
    if bad:
        left = "(" if lo_open else "["
        raise ValueError(f"{flag} must be in {left}{lo:g}, {hi:g}] {unit}; got {value:g}")


def _noise(sc: Scenario) -> Any:
    from usblkit.error_budget import ILLUSTRATIVE_NOISE
    from usblkit.fisher import SeaNoise

    sea = sc.sea_noise()
    return SeaNoise(
        phase=sea.phase, **{k: getattr(sea, k) or v for k, v in ILLUSTRATIVE_NOISE.items()}
    )


def _data(sc: Scenario, budget: Any, at: Any, noise: Any, ref: dict[str, float],
          provenance: dict[str, Any], array_depth_m: float,
          profile: str) -> dict[str, Any]:  # fmt: skip
    return {
        "scenario": sc.name,
        "profile": profile,
        "noise": {
            "phase_rad": noise.phase,
            "timing_s": noise.timing,
            "heading_deg": math.degrees(noise.heading),
            "roll_pitch_deg": math.degrees(noise.roll_pitch),
            "misalignment_residual_deg": math.degrees(noise.misalignment),
            "sound_speed_error_m_s": noise.sound_speed,
        },
        "array_depth_m": array_depth_m,
        "reference_point": ref,
        "at_reference_point": at,
        "budget": budget.to_dict(),
        "provenance": provenance,
    }


def _write(folder: Path, fig: Any, budget: Any) -> None:
    from usblkit.figures._common import save_figure

    save_figure(fig, folder / "error_budget")
    buf = io.StringIO()
    rows = budget.rows()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    c.atomic_write_text(folder / "error_budget.csv", buf.getvalue())


def _table(sc: Scenario, data: dict[str, Any]) -> None:
    at, ref = data["at_reference_point"], data["reference_point"]
    rows = [
        (
            name,
            f"bias {v['bias_m']:.3g} m ({v['bias_percent']:.3g} %)"
            if name == "refraction ignored"
            else f"{v['sigma_m']:.3g} m ({v['sigma_percent']:.3g} %)",
        )
        for name, v in at.items()
    ]
    c.print_table(
        f"USBL error budget ({sc.name}, {data['profile']}) at S = {ref['slant_range_m']:g} m, "
        f"{ref['elevation_deg']:g}° below the horizontal",
        rows,
        headers=("source", "1σ 3-D error (bias)"),
    )


@c.guarded
def error_budget_cmd(
    scenario: c.ScenarioOpt = "paper",
    profile: ProfileOpt = None,
    array_depth_m: Annotated[
        float | None,
        typer.Option(
            help="Array depth [m], 0..1000 (default: from the scenario's lever arm).",
            show_default=False,
        ),
    ] = None,
    phase_noise_rad: PhaseNoiseOpt = None,
    timing_noise_s: Annotated[float | None, opt("--timing-noise-s", "usbl.timing_noise_s")] = None,
    heading_noise_deg: Annotated[
        float | None, opt("--heading-noise-deg", "usbl.heading_noise_deg")
    ] = None,
    roll_pitch_noise_deg: Annotated[
        float | None, opt("--roll-pitch-noise-deg", "usv.roll_pitch_noise_deg")
    ] = None,
    misalignment_residual_deg: Annotated[
        float | None, opt("--misalignment-residual-deg", "usbl.misalignment_residual_deg")
    ] = None,
    sound_speed_uncertainty_m_s: Annotated[
        float | None,
        opt("--sound-speed-uncertainty-m-s", "environment.sound_speed_uncertainty_m_s"),
    ] = None,
    max_slant_range_m: Annotated[
        float, _number("Largest slant range", 10.0, 20000.0, "m", 3000.0)
    ] = 3000.0,
    elevation_deg: Annotated[
        float, _number("Elevation of panel (a) and the table", 0.0, 90.0, "deg", 30.0)
    ] = 30.0,
    slant_range_m: Annotated[
        float, _number("Slant range of panel (b) and the table", 0.0, 20000.0, "m", 1000.0)
    ] = 1000.0,
    fmt: c.FormatOpt = c.OutputFormat.table,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Also write the figure (.png, .svg or .pdf).")
    ] = None,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """Position error (1σ and bias) per source, also as % of slant range (beyond the paper).

    Each source's σ is the option's, else the scenario's at-sea key when it is set (> 0),
    else an illustrative survey-grade value (usblkit.error_budget.ILLUSTRATIVE_NOISE).
    """
    sc = c.scenario_with(scenario, given(error_budget_cmd, locals()))
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    _check("--max-slant-range-m", max_slant_range_m, 10.0, 20000.0, "m")
    _check("--elevation-deg", elevation_deg, 0.0, 90.0, "deg", lo_open=True)
    _check("--slant-range-m", slant_range_m, 0.0, max_slant_range_m, "m", lo_open=True)
    if array_depth_m is not None:
        _check("--array-depth-m", array_depth_m, 0.0, 1000.0, "m")
    ssp = sc.sound_speed_profile()
    plot_target = c.prepare_plot(plot)
    run = c.Run.prepare("error-budget", out, force=force, files=EB_FILES)

    import numpy as np

    from usblkit import usbl
    from usblkit.error_budget import error_budget

    noise, inst = _noise(sc), sc.installation()
    if array_depth_m is None:
        array_depth_m = float(usbl.array_pose(np.zeros(3), installation=inst).position[2])
    with working("computing the error budget"):
        budget = error_budget(
            slant_range=np.linspace(max_slant_range_m / 30.0, max_slant_range_m, 30),
            elevation=np.radians(np.arange(5.0, 90.1, 5.0)),
            profile=ssp,
            noise=noise,
            array=sc.array(),
            array_depth=array_depth_m,
            installation=inst,
        )
    at = budget.at(slant_range=slant_range_m, elevation=math.radians(elevation_deg))
    ref = {"slant_range_m": slant_range_m, "elevation_deg": elevation_deg}
    prov = run.provenance(sc, seed=seed)
    data = _data(sc, budget, at, noise, ref, prov, array_depth_m, ssp.name)
    if plot_target is not None or run.target is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.error_budget import plot_error_budget

        fig = plot_error_budget(
            budget,
            elevation=math.radians(elevation_deg),
            slant_range=slant_range_m,
            title=f"USBL error budget: {sc.name}, profile {ssp.name}, array at {array_depth_m:g} m",
        )
        run.write(lambda tmp: _write(tmp, fig, budget), "error_budget.json", data)
        if plot_target is not None:
            plot_target.write(lambda path: save_figure(fig, path))
    c.emit(data, fmt, lambda: _table(sc, data))
