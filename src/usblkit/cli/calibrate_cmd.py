"""``usblkit calibrate``: estimate a USBL installation from records, or the bound of a pattern."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.calibration import (
    PATTERNS,
    CalibrationNoise,
    CalibrationState,
    Unknowns,
    calibrate,
    pattern_bound,
    read_records_csv,
)
from usblkit.calibration.patterns import VesselMotion
from usblkit.calibration.records import RunSetup
from usblkit.calibration.solve import with_depth
from usblkit.cli._app import app
from usblkit.cli._common import (
    FormatOpt,
    OutOpt,
    OutputFormat,
    ScenarioOpt,
    atomic_write_text,
    dumps,
    emit,
    guarded,
    print_table,
    provenance,
    scenario_with,
)
from usblkit.profiles import PROFILE_NAMES, load_profile

_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


def _shown(name: str, value: float) -> str:
    if name in ("roll", "pitch", "yaw"):
        return f"{math.degrees(value):.5f}°"
    if name == "sound_speed_scale":
        return f"{value:.7f}"
    return f"{value:.4f} m"


def _check(flag: str, value: float | None, lo: float, hi: float, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and lo < value <= hi):
        raise ValueError(f"{flag} must be in ({lo:g}, {hi:g}] {unit}; got {value:g}")


def _unknowns(solve_depth: bool, solve_sound_speed: bool, solve_lever_arm: bool) -> Unknowns:
    return Unknowns(depth=solve_depth, sound_speed=solve_sound_speed, lever_arm=solve_lever_arm)


def _run_records(
    records_path: Path, unk: Unknowns, depth: float | None, profile: str | None, loss: str
) -> tuple[dict[str, Any], Any, list[tuple[str, str]]]:
    rec = read_records_csv(records_path, profile=load_profile(profile) if profile else None)
    if depth is not None:
        rec = with_depth(rec, depth)
    res = calibrate(rec, unk, loss=loss)  # type: ignore[arg-type]
    rows = [
        (n, f"{_shown(n, v)} ± {_shown(n, s).rstrip(' m°')}   (CRLB {_shown(n, b).rstrip(' m°')})")
        for n, v, s, b in zip(res.names, res.estimate, res.sigma, res.crlb_sigma, strict=True)
    ]
    rows.append(("reduced chi-square", f"{res.chi2_reduced:.3f}"))
    rows.append(("pings", str(res.n_pings)))
    return {"records": str(records_path), "loss": loss, **res.to_dict()}, res, rows


def _run_plan(
    plan: str, radius: float | None, depth: float | None, unk: Unknowns, profile: str | None,
    sc: Any, motion: VesselMotion, ship_time: float | None, turning_radius: float,
) -> tuple[dict[str, Any], list[tuple[str, str]]]:  # fmt: skip
    if plan not in PATTERNS:
        raise ValueError(f"--plan must be one of {', '.join(PATTERNS)}; got {plan!r}")
    if radius is None or depth is None:
        raise ValueError("--plan needs --radius and --depth")
    ssp = load_profile(profile or "munk")
    setup = RunSetup(
        frequency=sc.sonar.frequency, spacing=sc.usbl.spacing, profile=ssp,
        noise=CalibrationNoise(phase=sc.usbl.phase_noise), transponder_depth=depth,
        lever_arm=(0.0, 0.0, -3.0),  # antenna 1 m above the water, array 2 m below
    )  # fmt: skip
    truth = CalibrationState((0.0, 0.0, depth))
    b = pattern_bound(
        plan, radius=radius, truth=truth, setup=setup, unknowns=unk, motion=motion,
        ship_time=ship_time, turning_radius=turning_radius,
    )  # fmt: skip
    if not b.observability.full_rank:
        raise ValueError(f"--plan {plan}: {b.observability.message()}")
    rows = [(n, f"CRLB 1σ {_shown(n, s)}") for n, s in zip(b.names, b.sigma, strict=True)]
    rows += [("pings", str(b.n_pings)), ("ship time", f"{b.ship_time:.0f} s")]
    rows.append(("condition of the scaled information", f"{b.observability.condition:.3g}"))
    data = {
        "pattern": plan, "radius_m": radius, "depth_m": depth, "profile": ssp.name,
        "n_pings": b.n_pings, "ship_time_s": b.ship_time, "track_length_m": b.track_length,
        "crlb_sigma": dict(zip(b.names, b.sigma.tolist(), strict=True)), "crlb": b.crlb,
        "condition": b.observability.condition,
    }  # fmt: skip
    return data, rows


@app.command("calibrate")
@guarded
def calibrate_cmd(
    records: Annotated[
        Path | None, typer.Argument(help="Calibration records CSV (docs/calibration.md).")
    ] = None,
    plan: Annotated[
        str | None, typer.Option("--plan", help=f"Bound of a pattern: {', '.join(PATTERNS)}.")
    ] = None,
    radius: Annotated[float | None, typer.Option("--radius", help="Pattern radius [m].")] = None,
    depth: Annotated[
        float | None, typer.Option("--depth", help="Transponder depth [m] (known unless solved).")
    ] = None,
    solve_depth: Annotated[bool, typer.Option("--solve-depth", help="Estimate the depth.")] = False,
    solve_sound_speed: Annotated[
        bool, typer.Option("--solve-sound-speed", help="Estimate a sound-speed scale factor.")
    ] = False,
    solve_lever_arm: Annotated[
        bool, typer.Option("--solve-lever-arm", help="Estimate a lever-arm correction.")
    ] = False,
    profile: Annotated[
        str | None,
        typer.Option(
            "--profile",
            help=f"Profile: {', '.join(PROFILE_NAMES)} or a CSV file "
            "(records: overrides the file's; plan: default munk).",
        ),
    ] = None,  # fmt: skip
    loss: Annotated[str, typer.Option("--loss", help=f"Loss: {', '.join(_LOSSES)}.")] = "linear",
    ship_time_s: Annotated[
        float | None, typer.Option("--ship-time-s", help="Plan: ship time [s] (one cycle).")
    ] = None,
    speed_m_s: Annotated[float, typer.Option("--speed-m-s", help="Plan: speed [m/s].")] = 2.0,
    ping_interval_s: Annotated[
        float, typer.Option("--ping-interval-s", help="Plan: time between pings [s].")
    ] = 2.0,
    turning_radius_m: Annotated[
        float, typer.Option("--turning-radius-m", help="Plan: USV turning radius [m].")
    ] = 20.0,
    scenario: ScenarioOpt = "paper",
    fmt: FormatOpt = OutputFormat.table,
    out: OutOpt = None,
) -> None:
    """Calibrate the array's installation from records, or print the bound a pattern gives."""
    if (records is None) == (plan is None):
        raise ValueError("give either RECORDS.csv or --plan PATTERN (exactly one)")
    if loss not in _LOSSES:
        raise ValueError(f"--loss must be one of {', '.join(_LOSSES)}; got {loss!r}")
    _check("--radius", radius, 0.0, 1e5, "m")
    _check("--depth", depth, 0.0, 12000.0, "m")
    _check("--ship-time-s", ship_time_s, 0.0, 1e6, "s")
    _check("--speed-m-s", speed_m_s, 0.0, 50.0, "m/s")
    _check("--ping-interval-s", ping_interval_s, 0.0, 3600.0, "s")
    _check("--turning-radius-m", turning_radius_m, 0.0, 1e5, "m")
    unk = _unknowns(solve_depth, solve_sound_speed, solve_lever_arm)
    sc = scenario_with(scenario)
    if records is not None:
        data, res, rows = _run_records(records, unk, depth, profile, loss)
        title = f"Calibration of {records.name}: estimate ± 1σ (CRLB)"
    else:
        motion = VesselMotion(speed=speed_m_s, ping_interval=ping_interval_s)
        data, rows = _run_plan(plan or "", radius, depth, unk, profile, sc, motion, ship_time_s,
                               turning_radius_m)  # fmt: skip
        res, title = None, f"Bound of the {plan} pattern (R = {radius:g} m, depth {depth:g} m)"
    data["provenance"] = provenance(sc, seed=None, command="calibrate")
    if out is not None:
        if res is not None:
            from usblkit.figures._common import save_figure
            from usblkit.figures.calibration import plot_residuals

            save_figure(plot_residuals(res), out / "calibration_residuals", formats=("png",))
        atomic_write_text(out / "calibration.json", dumps(data) + "\n")

    def table() -> None:
        print_table(title, rows, headers=("parameter", "value"))

    emit(data, fmt, table)
