"""``usblkit calibrate``: estimate a USBL installation from records, or the bound of a pattern.

Command modules import only Typer and the standard library at start-up: the
calibration models, NumPy and SciPy load inside the command.
"""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.calibration import Unknowns
    from usblkit.calibration.patterns import VesselMotion

CAL_FILES = ("calibration.json", "calibration_residuals.png")


class Pattern(StrEnum):
    """Calibration patterns (usblkit.calibration.PATTERNS; a test keeps the two equal)."""

    circle = "circle"
    circle_ccw = "circle-ccw"
    box = "box"
    cross = "cross"
    star = "star"
    line = "line"


class Loss(StrEnum):
    """Loss functions of scipy.optimize.least_squares."""

    linear = "linear"
    soft_l1 = "soft_l1"
    huber = "huber"
    cauchy = "cauchy"
    arctan = "arctan"


def _num(text: str, lo: float, hi: float, unit: str, default: float | None) -> Any:
    shown = "none" if default is None else f"{default:g}"
    return typer.Option(help=f"{text} [{unit}], {lo:g}..{hi:g} (default {shown}).",
                        show_default=False)  # fmt: skip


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
    from usblkit.calibration import Unknowns

    return Unknowns(depth=solve_depth, sound_speed=solve_sound_speed, lever_arm=solve_lever_arm)


def _run_records(
    records_path: Path, unk: Unknowns, depth: float | None, profile: str | None, loss: str
) -> tuple[dict[str, Any], Any, list[tuple[str, str]]]:
    from usblkit.calibration import calibrate, read_records_csv
    from usblkit.calibration.solve import with_depth
    from usblkit.profiles import load_profile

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
    from usblkit.calibration import CalibrationNoise, CalibrationState, pattern_bound
    from usblkit.calibration.records import RunSetup
    from usblkit.profiles import load_profile

    if radius is None or depth is None:
        raise ValueError("--plan needs --radius-m and --depth-m")
    if turning_radius > radius:
        raise ValueError(
            f"--turning-radius-m {turning_radius:g} m is larger than --radius-m {radius:g} m: the "
            "pattern turns within its radius; give a larger --radius-m or a smaller "
            "--turning-radius-m"
        )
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


@c.guarded
def calibrate_cmd(
    records: Annotated[
        Path | None, typer.Argument(help="Calibration records CSV (docs/calibration.md).")
    ] = None,
    plan: Annotated[
        Pattern | None, typer.Option("--plan", help="Print the bound this pattern would give.")
    ] = None,
    radius_m: Annotated[float | None, _num("--plan: pattern radius", 0, 1e5, "m", None)] = None,
    depth_m: Annotated[
        float | None, _num("Transponder depth (known unless solved)", 0, 12000, "m", None)
    ] = None,
    solve_depth: Annotated[bool, typer.Option("--solve-depth", help="Estimate the depth.")] = False,
    solve_sound_speed: Annotated[
        bool, typer.Option("--solve-sound-speed", help="Estimate a sound-speed scale factor.")
    ] = False,
    solve_lever_arm: Annotated[
        bool, typer.Option("--solve-lever-arm", help="Estimate a lever-arm correction.")
    ] = False,
    sound_speed_profile: Annotated[
        str | None,
        typer.Option(
            "--sound-speed-profile",
            help="Sound-speed profile: munk, baltic-ctd, isovelocity-<speed m/s> or a CSV file "
            "(records: overrides the file's; plan: default munk).",
        ),
    ] = None,  # fmt: skip
    loss: Annotated[Loss, typer.Option("--loss", help="Least-squares loss.")] = Loss.linear,
    ship_time_s: Annotated[
        float | None, _num("--plan: ship time (default one cycle)", 0, 1e6, "s", None)
    ] = None,
    speed_m_s: Annotated[float, _num("--plan: USV speed", 0, 50, "m/s", 2.0)] = 2.0,
    ping_interval_s: Annotated[float, _num("--plan: time between pings", 0, 3600, "s", 2.0)] = 2.0,
    turning_radius_m: Annotated[
        float, _num("--plan: USV turning radius", 0, 1e5, "m", 20.0)
    ] = 20.0,
    scenario: c.ScenarioOpt = "paper",
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
) -> None:
    """Calibrate the array's installation from records, or print the bound a pattern gives."""
    if (records is None) == (plan is None):
        raise ValueError("give either RECORDS.csv or --plan PATTERN (exactly one)")
    _check("--radius-m", radius_m, 0.0, 1e5, "m")
    _check("--depth-m", depth_m, 0.0, 12000.0, "m")
    _check("--ship-time-s", ship_time_s, 0.0, 1e6, "s")
    _check("--speed-m-s", speed_m_s, 0.0, 50.0, "m/s")
    _check("--ping-interval-s", ping_interval_s, 0.0, 3600.0, "s")
    _check("--turning-radius-m", turning_radius_m, 0.0, 1e5, "m")
    sc = c.scenario_with(scenario)
    if records is not None and not records.is_file():
        raise ValueError(f"RECORDS {str(records)!r}: no such file")
    run = c.Run.prepare("calibrate", out, force=force, files=CAL_FILES)
    unk = _unknowns(solve_depth, solve_sound_speed, solve_lever_arm)
    if records is not None:
        with working("calibrating"):
            data, res, rows = _run_records(records, unk, depth_m, sound_speed_profile, loss.value)
        title = f"Calibration of {records.name}: estimate ± 1σ (CRLB)"
    else:
        from usblkit.calibration.patterns import VesselMotion

        motion = VesselMotion(speed=speed_m_s, ping_interval=ping_interval_s)
        pattern = plan.value if plan else ""
        with working(f"bound of the {pattern} pattern"):
            data, rows = _run_plan(pattern, radius_m, depth_m, unk, sound_speed_profile, sc,
                                   motion, ship_time_s, turning_radius_m)  # fmt: skip
        res = None
        title = f"Bound of the {plan} pattern (R = {radius_m:g} m, depth {depth_m:g} m)"
    data["provenance"] = run.provenance(sc, seed=None)

    def write(tmp: Path) -> None:
        if res is not None:
            from usblkit.figures._common import save_figure
            from usblkit.figures.calibration import plot_residuals

            save_figure(plot_residuals(res), tmp / "calibration_residuals", formats=("png",))

    run.write(write, "calibration.json", data, label="writing the outputs")

    def table() -> None:
        c.print_table(title, rows, headers=("parameter", "value"))

    c.emit(data, fmt, table)
