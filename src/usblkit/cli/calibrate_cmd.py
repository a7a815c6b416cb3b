"""``usblkit calibrate``: estimate a USBL installation from records, or the bound of a pattern.

Command modules import only Typer and the standard library at start-up: the
calibration models, NumPy and SciPy load inside the command.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._options import number
from usblkit.cli._progress import working
from usblkit.vocab import CALIBRATION_PATTERN_ALIASES, CALIBRATION_PATTERNS

if TYPE_CHECKING:
    from usblkit.calibration import CalibrationNoise, Unknowns
    from usblkit.calibration.patterns import VesselMotion

CAL_FILES = ("calibration.json", "calibration_residuals.png", "calibration_quality.png")

#: ``--plan`` choices: the registered calibration patterns when the CLI is built
#: (:data:`usblkit.vocab.CALIBRATION_PATTERNS`).
Pattern = StrEnum("Pattern", {n: n for n in CALIBRATION_PATTERNS})  # type: ignore[misc]
#: The patterns' former names, accepted and shown nowhere.
PATTERN_ALIASES = CALIBRATION_PATTERN_ALIASES


def _pattern(value: str | None) -> str | None:
    """``--plan``'s value as a pattern's name: one of :data:`Pattern`, or a former name."""
    if value is None:
        return None
    name = PATTERN_ALIASES.get(value, value)
    if name not in {p.value for p in Pattern}:
        choices = ", ".join(repr(p.value) for p in Pattern)
        raise typer.BadParameter(f"{value!r} is not one of {choices}.")
    return name


class Loss(StrEnum):
    """Loss functions of scipy.optimize.least_squares."""

    linear = "linear"
    soft_l1 = "soft_l1"
    huber = "huber"
    cauchy = "cauchy"
    arctan = "arctan"


def _noise_opt(flag: str, text: str, default: str) -> Any:
    """The option of a noise flag, its range from :data:`_NOISE_FLAGS` (stated and checked)."""
    _, _, lo, hi, unit, lo_open = _NOISE_FLAGS[flag]
    return number(f"{text} (records: overrides the file's)", lo, hi, unit, default,
                  lo_open=lo_open)  # fmt: skip


def _shown(name: str, value: float) -> str:
    if name in ("roll", "pitch", "yaw"):
        return f"{math.degrees(value):.5f}°"
    if name == "sound_speed_scale":
        return f"{value:.7f}"
    return f"{value:.4f} m"


def _lever_arm(text: str | None) -> tuple[float, float, float] | None:
    """``--lever-arm-m forward,port,up`` [m], each in [-50, 50]."""
    if text is None:
        return None
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) and abs(x) <= 50.0 for x in v):
        raise ValueError(
            f"--lever-arm-m must be three numbers forward,port,up [m], each in [-50, 50] "
            f"(e.g. 1.5,0,-3); got {text!r}"
        )
    return (v[0], v[1], v[2])


#: the noise flags: flag -> (CalibrationNoise field, factor to SI, allowed range in the flag's
#: unit (lo, hi, unit, lo excluded)); the options state and check these ranges
_NOISE_FLAGS = {
    "--phase-noise-rad": ("phase", 1.0, 0.0, math.pi, "rad", True),
    "--travel-time-noise-s": ("travel_time", 1.0, 0.0, 1.0, "s", True),
    "--roll-pitch-noise-deg": ("roll_pitch", math.pi / 180.0, 0.0, 10.0, "deg", False),
    "--heading-noise-deg": ("heading", math.pi / 180.0, 0.0, 10.0, "deg", False),
    "--gnss-horizontal-noise-m": ("gnss_horizontal", 1.0, 0.0, 100.0, "m", False),
    "--gnss-vertical-noise-m": ("gnss_vertical", 1.0, 0.0, 100.0, "m", False),
}


def _noise(base: CalibrationNoise, given: dict[str, float | None]) -> CalibrationNoise:
    """``base`` with the noise flags that were given (in the flags' units, checked by their
    options) replaced."""
    from dataclasses import replace

    kw = {
        _NOISE_FLAGS[flag][0]: value * _NOISE_FLAGS[flag][1]
        for flag, value in given.items()
        if value is not None
    }
    return replace(base, **kw)


def _unknowns(solve_depth: bool, solve_sound_speed: bool, solve_lever_arm: bool) -> Unknowns:
    from usblkit.calibration import Unknowns

    return Unknowns(depth=solve_depth, sound_speed=solve_sound_speed, lever_arm=solve_lever_arm)


@dataclass(frozen=True)
class _Overrides:
    """What the flags set for a run's set-up (None: the records' header or the default)."""

    noise: dict[str, float | None]
    lever_arm: tuple[float, float, float] | None


def _run_records(
    records_path: Path, unk: Unknowns, depth: float | None, profile: str | None, loss: str,
    over: _Overrides,
) -> tuple[dict[str, Any], Any, list[tuple[str, str]]]:  # fmt: skip
    from dataclasses import replace

    from usblkit.calibration import (
        calibrate,
        calibration_quality,
        farthest_distance,
        read_records_csv,
        site_warnings,
    )
    from usblkit.calibration.solve import with_depth
    from usblkit.profiles import load_profile

    rec = read_records_csv(records_path, profile=load_profile(profile) if profile else None)
    setup = replace(rec.setup, noise=_noise(rec.setup.noise, over.noise))
    if over.lever_arm is not None:
        setup = replace(setup, lever_arm=over.lever_arm)
    rec = replace(rec, setup=setup)
    if depth is not None:
        rec = with_depth(rec, depth)
    res = calibrate(rec, unk, loss=loss)  # type: ignore[arg-type]
    quality = calibration_quality(rec, res)
    rows = [
        (n, f"{_shown(n, v)} ± {_shown(n, s).rstrip(' m°')}   (CRLB {_shown(n, b).rstrip(' m°')})")
        for n, v, s, b in zip(res.names, res.estimate, res.sigma, res.crlb_sigma, strict=True)
    ]
    rows.append(("reduced chi-square", f"{res.chi2_reduced:.3f}"))
    rows.append(("pings", str(res.n_pings)))
    tx = res.state.transponder
    warnings = site_warnings(farthest=farthest_distance(rec.antenna, tx), depth=tx[2])
    data = {"records": str(records_path), "loss": loss, **res.to_dict(), **quality.to_dict(),
            "warnings": list(warnings)}  # fmt: skip
    return data, (res, quality), rows


def _run_plan(
    plan: str, radius: float | None, depth: float | None, unk: Unknowns, profile: str | None,
    sc: Any, motion: VesselMotion, ship_time: float | None, turning_radius: float,
    over: _Overrides,
) -> tuple[dict[str, Any], list[tuple[str, str]]]:  # fmt: skip
    from usblkit.calibration import CalibrationNoise, CalibrationState, pattern_bound, site_warnings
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
    noise = _noise(CalibrationNoise(phase=sc.usbl.phase_noise), over.noise)
    lever = over.lever_arm or (0.0, 0.0, -3.0)  # antenna 1 m above the water, array 2 m below
    setup = RunSetup(
        frequency=sc.sonar.frequency, spacing=sc.usbl.spacing, profile=ssp,
        noise=noise, transponder_depth=depth, lever_arm=lever,
    )  # fmt: skip
    truth = CalibrationState((0.0, 0.0, depth))
    b = pattern_bound(
        plan, radius=radius, truth=truth, setup=setup, unknowns=unk, motion=motion,
        ship_time=ship_time, turning_radius=turning_radius,
    )  # fmt: skip
    bounds = b.bounds
    unseen = {n: words for g, words in zip(b.observability.unobservable, bounds.combinations,
                                           strict=True) for n in g}  # fmt: skip
    rows = [
        (n, f"unobservable (in {unseen[n]})" if n in unseen else f"CRLB 1σ {_shown(n, s)}")
        for n, s in zip(b.names, bounds.sigma, strict=True)
    ]
    rows += [("pings", str(b.n_pings)), ("ship time", f"{b.ship_time:.0f} s")]
    rows.append(("rank of the information", f"{b.observability.rank} of {len(b.names)}"))
    rows.append(("condition of the scaled information", f"{b.observability.condition:.3g}"))
    data = {
        "pattern": plan, "radius_m": radius, "depth_m": depth, "profile": ssp.name,
        "lever_arm_m": list(lever), "noise": _noise_dict(noise),
        "n_pings": b.n_pings, "ship_time_s": b.ship_time, "track_length_m": b.track_length,
        "farthest_m": b.farthest,
        "crlb_sigma": {n: (None if n in unseen else float(v))
                       for n, v in zip(b.names, bounds.sigma, strict=True)},
        "rank": b.observability.rank, "unobservable": list(bounds.combinations),
        "crlb": b.crlb, "condition": b.observability.condition,
        "warnings": list(site_warnings(farthest=b.farthest, depth=depth)),
    }  # fmt: skip
    return data, rows


def _noise_dict(n: CalibrationNoise) -> dict[str, float]:
    return {
        "phase_rad": n.phase, "travel_time_s": n.travel_time,
        "roll_pitch_deg": math.degrees(n.roll_pitch), "heading_deg": math.degrees(n.heading),
        "gnss_horizontal_m": n.gnss_horizontal, "gnss_vertical_m": n.gnss_vertical,
    }  # fmt: skip


def _quality_table(quality: Any) -> None:
    rows = [
        (cl.name, str(cl.n_pings), f"{cl.horizontal_offset_before:.3g} m",
         f"{cl.horizontal_offset_after:.3g} m",
         f"{math.hypot(*cl.spread_after[:2]):.3g} m",
         " ".join(f"{v:.2f}" for v in cl.rms_whitened))
        for cl in quality.clusters
    ]  # fmt: skip
    r = quality.residuals
    caption = (
        f"Whitened residuals: mean {', '.join(f'{v:+.2f}' for v in r.whitened_mean)}, std "
        f"{', '.join(f'{v:.2f}' for v in r.whitened_std)} (phase x, phase y, time; 0 and 1 if "
        f"the model and the noise are right), |z| > 3 in {100 * r.share_beyond_3:.2g} % "
        f"(0.27 % for Gaussian noise). Per-ping fixes after: DRMS {r.drms:.3g} m."
    )
    c.print_table(
        "Quality by heading cluster: the transponder as each heading's pings fix it",
        rows,
        headers=("heading", "pings", "offset before", "offset after", "spread", "RMS z"),
        caption=caption,
    )


@c.guarded
def calibrate_cmd(
    records: Annotated[
        Path | None, typer.Argument(help="Calibration records CSV (docs/calibration.md).")
    ] = None,
    plan: Annotated[
        str | None,
        typer.Option(
            "--plan",
            callback=_pattern,
            metavar="[" + "|".join(p.value for p in Pattern) + "]",
            help=f"Print the bound this pattern would give: {CALIBRATION_PATTERNS.describe()}; "
            "what it cannot observe is named as combinations.",
        ),
    ] = None,
    radius_m: Annotated[
        float | None, number("--plan: pattern radius", 0, 1e5, "m", None, lo_open=True)
    ] = None,
    depth_m: Annotated[
        float | None,
        number("Transponder depth (known unless solved)", 0, 12000, "m", None, lo_open=True),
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
        float | None,
        number("--plan: ship time (default one cycle)", 0, 1e6, "s", None, lo_open=True),
    ] = None,
    speed_m_s: Annotated[float, number("--plan: USV speed", 0, 50, "m/s", 2.0, lo_open=True)] = 2.0,
    ping_interval_s: Annotated[
        float, number("--plan: time between pings", 0, 3600, "s", 2.0, lo_open=True)
    ] = 2.0,
    turning_radius_m: Annotated[
        float, number("--plan: USV turning radius", 0, 1e5, "m", 20.0, lo_open=True)
    ] = 20.0,
    yaw_rate_deg_s: Annotated[
        float,
        number("--plan: rate of the turns on the spot (spin)", 0, 10, "deg/s", 1.0, lo_open=True),
    ] = 1.0,
    lever_arm_m: Annotated[
        str | None,
        typer.Option(
            "--lever-arm-m",
            help="Nominal lever arm antenna -> array, forward,port,up [m] (plan default "
            "0,0,-3; records: overrides the file's).",
            show_default=False,
        ),
    ] = None,
    phase_noise_rad: Annotated[
        float | None, _noise_opt("--phase-noise-rad", "Phase σ", "the scenario's")
    ] = None,
    travel_time_noise_s: Annotated[
        float | None, _noise_opt("--travel-time-noise-s", "One-way travel-time σ", "2e-05")
    ] = None,
    roll_pitch_noise_deg: Annotated[
        float | None, _noise_opt("--roll-pitch-noise-deg", "Roll and pitch σ of the AHRS", "0.02")
    ] = None,
    heading_noise_deg: Annotated[
        float | None, _noise_opt("--heading-noise-deg", "Heading σ", "0.05")
    ] = None,
    gnss_horizontal_noise_m: Annotated[
        float | None, _noise_opt("--gnss-horizontal-noise-m", "GNSS σ per horizontal axis", "0.02")
    ] = None,
    gnss_vertical_noise_m: Annotated[
        float | None, _noise_opt("--gnss-vertical-noise-m", "GNSS vertical σ", "0.04")
    ] = None,
    scenario: c.ScenarioOpt = "paper",
    fmt: c.FormatOpt = c.OutputFormat.table,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
) -> None:
    """Calibrate the array's installation from records, or print the bound a pattern gives."""
    if (records is None) == (plan is None):
        raise ValueError("give either RECORDS.csv or --plan PATTERN (exactly one)")
    over = _Overrides(
        noise={"--phase-noise-rad": phase_noise_rad, "--travel-time-noise-s": travel_time_noise_s,
               "--roll-pitch-noise-deg": roll_pitch_noise_deg,
               "--heading-noise-deg": heading_noise_deg,
               "--gnss-horizontal-noise-m": gnss_horizontal_noise_m,
               "--gnss-vertical-noise-m": gnss_vertical_noise_m},
        lever_arm=_lever_arm(lever_arm_m),
    )  # fmt: skip
    sc = c.scenario_with(scenario)
    if records is not None and not records.is_file():
        raise ValueError(f"RECORDS {str(records)!r}: no such file")
    run = c.Run.prepare("calibrate", out, force=force, files=CAL_FILES)
    unk = _unknowns(solve_depth, solve_sound_speed, solve_lever_arm)
    quality = None
    if records is not None:
        with working("calibrating"):
            data, (res, quality), rows = _run_records(
                records, unk, depth_m, sound_speed_profile, loss.value, over
            )
        title = f"Calibration of {records.name}: estimate ± 1σ (CRLB)"
    else:
        from usblkit.calibration.patterns import VesselMotion

        motion = VesselMotion(speed=speed_m_s, ping_interval=ping_interval_s,
                              yaw_rate=math.radians(yaw_rate_deg_s))  # fmt: skip
        pattern = plan or ""
        with working(f"bound of the {pattern} pattern"):
            data, rows = _run_plan(pattern, radius_m, depth_m, unk, sound_speed_profile, sc,
                                   motion, ship_time_s, turning_radius_m, over)  # fmt: skip
        res = None
        title = f"Bound of the {pattern} pattern (R = {radius_m:g} m, depth {depth_m:g} m)"
    data["provenance"] = run.provenance(sc, seed=None)

    def write(tmp: Path) -> None:
        if res is not None and quality is not None:
            from usblkit.figures._common import save_figure
            from usblkit.figures.calibration import plot_quality, plot_residuals

            save_figure(plot_residuals(res), tmp / "calibration_residuals", formats=("png",))
            save_figure(plot_quality(quality), tmp / "calibration_quality", formats=("png",))

    run.write(write, "calibration.json", data, label="writing the outputs")

    def table() -> None:
        c.print_table(title, rows, headers=("parameter", "value"))
        if quality is not None:
            _quality_table(quality)

    c.emit(data, fmt, table)
    for line in data["warnings"]:
        sys.stderr.write(f"usblkit: warning: {line}\n")
