"""Stages "beyond the paper" that ``reproduce`` runs after the paper's own figures.

Each stage is a function of a :class:`~usblkit.reproduce.Context` returning a
:class:`~usblkit.reproduce.StageResult`, registered (after the paper's) in
:data:`usblkit.reproduce.REPORT_STAGES`, so the report shows them with the same layout: figure,
headline numbers, the claim and what we find. The stages, in order:

* ``error_budget``: the at-sea error budget (:func:`stage_error_budget`);
* ``calibration_patterns``: the calibration patterns (:func:`stage_calibration_patterns`);
* ``guidance``: the USV guidance policies (``tour``, ``station``, ``info``) × the formation
  policies (``fixed``, ``adaptive``), many independent missions each on the ``survey`` and the
  ``paper`` presets (:func:`guidance_study`, on :mod:`usblkit.sweep.missions`), with the table
  of mean ± standard error, the paired comparisons' power (:func:`paired_power`) and the
  figure of docs/guidance.md; :data:`STUDY_MISSIONS` sizes it per run mode.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.stats import t as student_t

from usblkit import mission, usbl
from usblkit.calibration import (
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    PATTERNS,
    CalibrationNoise,
    CalibrationState,
    PatternBound,
    RunSetup,
    Unknowns,
    VesselMotion,
    compare_patterns,
    pattern_track,
)
from usblkit.error_budget import (
    ILLUSTRATIVE_NOISE,
    STATUS,
    ErrorBudget,
    LinearityCheck,
    error_budget,
)
from usblkit.ocean import SoundSpeedProfile
from usblkit.profiles import load_profile
from usblkit.report import FigureEntry, Quantity, Table, fmt
from usblkit.reproduce import Context, StageResult, save_stage_figure, stage_figures
from usblkit.scenario import load_scenario
from usblkit.sweep.missions import (
    METRICS,
    MissionSweep,
    MissionSweepResult,
    PendingMissionSweep,
    paired_ratio,
    run_mission_sweep,
    submit_mission_sweep,
    summarize,
)
from usblkit.usbl import MeasurementNoise, UsblArray
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES

__all__ = [
    "AT_SEA",
    "STUDY_MISSIONS",
    "STUDY_SCENARIOS",
    "GuidanceStudy",
    "calibration_pattern_table",
    "guidance_study",
    "guidance_table",
    "paired_power",
    "prepare_guidance",
    "refraction_bias",
    "stage_calibration_patterns",
    "stage_error_budget",
    "stage_guidance",
]


def refraction_bias(
    profile: SoundSpeedProfile,
    *,
    depth: Any,
    horizontal_distance: Any,
    array_depth: float,
    array: UsblArray,
) -> dict[str, Any]:
    """Straight-ray fix (c at the array) minus ray-traced truth [m], vs distance and depth.

    ``depth`` and ``horizontal_distance`` broadcast (e.g. depths (n_z, 1) and distances
    (n_x,)); returns the horizontal, vertical and 3-D bias with the broadcast shape (lists).
    """
    z, X = np.broadcast_arrays(
        np.asarray(depth, dtype=float), np.asarray(horizontal_distance, dtype=float)
    )
    auv = np.stack([X, np.zeros_like(X), z], axis=-1)[..., None, :]
    ant = np.array([0.0, 0.0, array_depth])
    kw: dict[str, Any] = {"array": array, "profile": profile}
    m = usbl.sea_measurements(ant, auv, **kw)
    fix = usbl.position_from_phases_and_time_at_sea(
        m.phase_differences, m.travel_time, antenna_xyz=ant, straight_rays=True, **kw
    )
    err = (fix - auv)[..., 0, :]
    return {
        "depth_m": z.tolist(),
        "horizontal_distance_m": X.tolist(),
        "horizontal_bias_m": np.hypot(err[..., 0], err[..., 1]).tolist(),
        "vertical_bias_m": err[..., 2].tolist(),
        "bias_3d_m": np.linalg.norm(err, axis=-1).tolist(),
    }


#: The at-sea section's set-ups: the water (a profile source), the array's depth [m], the error
#: budget's slant-range span [m] and its reference point (slant range [m], elevation [deg]), and
#: the ray figure's AUVs (depth [m], horizontal distances [m]). Munk: the refraction sentence's
#: AUVs at 800 m; Baltic: a 100 m deep cast, AUVs at 40 m.
AT_SEA: dict[str, dict[str, Any]] = {
    "munk": {
        "source": "munk", "label": "Munk profile", "array_depth_m": 5.0,
        "slant_range_m": (200.0, 3000.0, 15), "reference": (1000.0, 30.0),
        "auv_depth_m": 800.0, "horizontal_distance_m": (500.0, 1000.0, 2000.0, 3000.0),
    },
    "baltic": {
        "source": "baltic-ctd", "label": "Baltic CTD cast", "array_depth_m": 2.0,
        "slant_range_m": (20.0, 500.0, 25), "reference": (200.0, 10.0),
        "auv_depth_m": 40.0, "horizontal_distance_m": (100.0, 200.0, 300.0, 400.0),
    },
}  # fmt: skip

#: The report section of the at-sea entries (the ray figures and the error budgets).
AT_SEA_SECTION = "At sea: refraction and the error budget (beyond the paper)"


def _budget_numbers(
    budget: ErrorBudget, noise: MeasurementNoise, *, slant_range: float, elevation: float
) -> dict[str, Any]:
    """The error budget's numbers at its reference point (on the grid: see
    :func:`_stage_budget`), which sources are random and which the largest, and how each
    point of the grid was evaluated (first order, Monte Carlo, no fix)."""
    at = budget.at(slant_range=slant_range, elevation=elevation)
    src = at["sources"]
    value = {n: v["bias_m" if v["kind"] == "model" else "sigma_m"] for n, v in src.items()}
    others = {n: v for n, v in value.items() if n not in ("refraction ignored", "phase noise")}
    largest_other = max(others, key=others.__getitem__)
    random = {n: v for n, v in value.items() if n != "refraction ignored"}
    return {
        "profile": budget.profile_name,
        "array_depth_m": budget.array_depth,
        "reference_slant_range_m": slant_range,
        "reference_elevation_deg": round(math.degrees(elevation), 9),
        "reference_status": at["status"],
        **{f"{name} [m]": v for name, v in value.items()},
        "total [m]": at["totals"]["sigma_m"],
        "DRMS [m]": at["totals"]["drms_m"],
        "2DRMS [m]": at["totals"]["twice_drms_m"],
        "largest_random_source": max(random, key=random.__getitem__),
        "largest_other_source": largest_other,
        "refraction_over_largest_other": value["refraction ignored"] / value[largest_other],
        "refraction_over_phase_noise": value["refraction ignored"] / value["phase noise"],
        "refraction_percent_of_slant_range": 100.0 * value["refraction ignored"] / slant_range,
        "points by status": {
            name: int(np.count_nonzero(budget.status == k)) for k, name in enumerate(STATUS)
        },
        "monte_carlo_samples": budget.check.samples,
        "noise": noise.display(),
    }


def _budget_caption(n: Mapping[str, Any]) -> str:
    """The error-budget figure's caption, its noise levels from the stage's numbers."""
    no = n["noise"]
    return (
        "Position error of a one-AUV USBL fix (phases + travel time, ray-traced) per source, "
        f"as % of slant range: 1σ of phase noise ({fmt(no['phase_rad'])} rad, the paper's σ), "
        f"timing ({fmt(no['timing_s'] * 1e3)} ms), heading ({fmt(no['heading_deg'])}°) and "
        f"roll/pitch ({fmt(no['roll_pitch_deg'])}°) (noise: redrawn every ping), the "
        f"misalignment residual ({fmt(no['misalignment_residual_deg'])}°) and a sound-speed "
        f"offset ({fmt(no['sound_speed_error_m_s'])} m/s) (biases: fixed over a mission; "
        "illustrative survey-grade values, not the paper's), and the bias of a straight-ray fix "
        "that ignores refraction (dashed, exact). Each point is checked: where the first order "
        "(the exact at-sea Jacobian) fails, the value is a Monte Carlo's "
        f"({n['monte_carlo_samples']} draws; hollow markers) with its share of fixes without a "
        f"solution. (a) vs slant range at {fmt(n['reference_elevation_deg'])}° elevation, (b) "
        f"vs elevation at {fmt(n['reference_slant_range_m'])} m slant range, the total 3-D "
        "(grey) and horizontal DRMS (dotted); (c) the total on the grid, hatched where there is "
        "no fix (shadow, below the cast); (d) the mean of N fixes: the noise averages down, the "
        "biases do not."
    )


def _budget_entry(
    ctx: Context,
    budget: ErrorBudget,
    noise: MeasurementNoise,
    *,
    name: str,
    setup: Mapping[str, Any],
) -> tuple[FigureEntry, dict[str, Any]]:
    from usblkit.figures.error_budget import plot_error_budget

    S, e_deg = setup["reference"]
    elevation = math.radians(e_deg)
    description = f"{setup['label']}, array at {fmt(setup['array_depth_m'])} m"
    fig = plot_error_budget(
        budget, elevation=elevation, slant_range=S, title=f"USBL error budget, {description}"
    )
    numbers = _budget_numbers(budget, noise, slant_range=S, elevation=elevation)
    at = budget.at(slant_range=S, elevation=elevation)
    entry = FigureEntry(
        key=f"error-budget-{name}",
        title=f"Beyond the paper: error budget, {description}",
        caption=_budget_caption(numbers),
        files=save_stage_figure(ctx, fig, f"beyond_error_budget_{name}"),
        numbers=numbers,
        paper_claim="Not in the paper: straight rays, one sound speed, an array that never moves.",
        verdict="new",
        headline=f"error budget, {description}",  # replaced with the finding's headline
        quantities=_budget_quantities(at),
        section=AT_SEA_SECTION,
        results_key=f"error_budget.{name}",
    )
    return entry, numbers


def _budget_quantities(at: dict[str, Any]) -> tuple[Quantity, ...]:
    """Each source's 1σ (or, for ignored refraction, its bias) and the totals at ``at``."""
    where = f"at $S$ = {fmt(at['slant_range_m'])} m, elevation {fmt(at['elevation_deg'])}°"
    out = []
    for name, v in at["sources"].items():
        model = v["kind"] == "model"
        first = not model and v["value_from"] == "first order"
        how = "model (bias)" if model else "model (1σ)" if first else "measured (Monte Carlo)"
        label = "bias" if model else f"1σ, {v['kind']}"
        out.append(Quantity(f"{name} ({label}) {where}",
                            v["bias_m" if model else "sigma_m"], "m", how))  # fmt: skip
    t = at["totals"]
    how = "model" if at["status"] == "linear" else "measured (Monte Carlo)"
    out += [Quantity(f"total 1σ 3-D {where}", t["sigma_m"], "m", how),
            Quantity(f"DRMS (horizontal) {where}", t["drms_m"], "m", how),
            Quantity(f"2DRMS {where}", t["twice_drms_m"], "m", how)]  # fmt: skip
    return tuple(out)


#: Draws of the error budget's Monte Carlo where the first order fails, per run size: the share
#: of fixes without a solution to ±5 % (1 SE at a share of 1/2) by default, ±2.9 % with
#: ``--full`` (every draw is an at-sea fix through the first arrival, ~50-100 µs each).
BUDGET_SAMPLES = {"quick": 100, "default": 100, "full": 300}


def _stage_budget(
    ctx: Context, profile: SoundSpeedProfile, noise: MeasurementNoise, *, setup: Mapping[str, Any]
) -> ErrorBudget:
    """The stage's error budget of ``profile``: slant ranges over the set-up's span (first,
    last [m], number) and elevations 5-90°, each grid holding the reference point itself (the
    numbers quoted are read there, not at the nearest node), with a small Monte Carlo where
    the first order fails."""
    S, e_deg = setup["reference"]
    s0, s1, n = setup["slant_range_m"]
    return error_budget(
        slant_range=np.union1d(np.linspace(float(s0), float(s1), 12 if ctx.quick else n), [S]),
        elevation=np.radians(np.union1d(np.linspace(5.0, 90.0, 10 if ctx.quick else 18), [e_deg])),
        profile=profile, noise=noise, array_depth=setup["array_depth_m"],
        array=ctx.scenario.array(),
        check=LinearityCheck(samples=BUDGET_SAMPLES[ctx.mode], seed=ctx.seed),
    )  # fmt: skip


def _ray_entry(
    ctx: Context, profile: SoundSpeedProfile, *, name: str, setup: Mapping[str, Any]
) -> tuple[FigureEntry, dict[str, Any]]:
    """The ray figure of one profile (:func:`usblkit.analysis.ray_picture`) and its numbers."""
    from usblkit.analysis import ray_picture
    from usblkit.figures.rays import plot_rays

    za, z = setup["array_depth_m"], setup["auv_depth_m"]
    pic = ray_picture(
        profile, array_depth=za, auv_depth=z, horizontal_distance=setup["horizontal_distance_m"]
    )
    n = pic.summary()
    a = n["auvs"]
    fig = plot_rays(pic, title=f"Rays in the {setup['label']}: array at {za:g} m, AUVs at {z:g} m")
    far = -1
    finding = (
        f"The sound speed falls from {fmt(n['surface_speed_m_s'], 5)} m/s at the surface to "
        f"{fmt(n['min_speed_m_s'], 5)} m/s at {fmt(round(n['min_speed_depth_m'], 1))} m, so "
        "every ray bends down, toward the slower water. To the AUV at "
        f"{fmt(a['horizontal_distance_m'][far])} m the eigenray leaves the array "
        f"{fmt(-a['angle_error_deg'][far], 3)}° flatter than the straight line and takes "
        f"{fmt(a['travel_time_error_ms'][far], 3)} ms longer than the line's length over "
        f"c(array) = {fmt(n['array_speed_m_s'], 6)} m/s; a straight-ray processor, which puts "
        "the AUV at c(array)·T along the measured direction, is "
        f"{fmt(a['straight_fix_offset_m'][far], 3)} m off (at "
        f"{fmt(a['horizontal_distance_m'][0])} m: {fmt(a['straight_fix_offset_m'][0], 3)} m)."
    )
    entry = FigureEntry(
        key=f"rays-{name}",
        title=f"Beyond the paper: rays in the {setup['label']}",
        caption=(
            f"(a) The sound-speed profile (dashed: the array at {fmt(za)} m; dotted: the AUVs at "
            f"{fmt(z)} m). (b) A fan of rays from the array (grazing angles "
            f"{fmt(n['fan_launch_angle_deg'][0])}° to {fmt(n['fan_launch_angle_deg'][-1])}°) "
            "and, per AUV (one colour and marker each), the eigenray (solid), the straight line "
            "it replaces (dotted, the paper's ray) and the straight-ray fix (open marker). "
            "(c) Travel time along the eigenray minus the straight line's length over c(array) "
            "and (d) the eigenray's launch angle minus the line of sight's, against horizontal "
            "distance at the AUVs' depth. Rays from usblkit's closed-form tracer."
        ),
        files=save_stage_figure(ctx, fig, f"beyond_rays_{name}"),
        paper_claim="Not in the paper: rays are straight lines in water of one sound speed.",
        finding=finding,
        verdict="new",
        headline=(
            f"at {fmt(a['horizontal_distance_m'][far])} m the eigenray is "
            f"{fmt(-a['angle_error_deg'][far], 3)}° flatter and "
            f"{fmt(a['travel_time_error_ms'][far], 3)} ms longer than the straight line"
        ),
        quantities=tuple(
            Quantity(
                f"AUV at $x$ = {fmt(x)} m: launch angle, line of sight", (th, los), "°", "model"
            )
            for x, th, los in zip(
                a["horizontal_distance_m"],
                a["eigenray_launch_angle_deg"],
                a["line_of_sight_angle_deg"],
                strict=True,
            )  # fmt: skip
        ),
        section=AT_SEA_SECTION,
        results_key=f"rays.{name}",
    )
    return entry, n


@stage_figures(
    ("beyond_rays_munk", "beyond_rays_baltic", "beyond_error_budget_munk",
     "beyond_error_budget_baltic")
)  # fmt: skip
def stage_error_budget(ctx: Context) -> StageResult:
    """At sea: the rays and the error budget of the Munk profile and the Baltic CTD cast."""
    sc = ctx.scenario
    noise = MeasurementNoise(phase=sc.usbl.phase_noise, **ILLUSTRATIVE_NOISE)
    entries: list[FigureEntry] = []
    budgets: dict[str, Any] = {}
    rays: dict[str, Any] = {}
    for name, setup in AT_SEA.items():
        profile = load_profile(setup["source"])
        ray_entry, rays[name] = _ray_entry(ctx, profile, name=name, setup=setup)
        budget = _stage_budget(ctx, profile, noise, setup=setup)
        entry, n = _budget_entry(ctx, budget, noise, name=name, setup=setup)
        if name == "munk":
            n["refraction_bias_at_auv_depth"] = refraction_bias(
                profile, depth=setup["auv_depth_m"],
                horizontal_distance=list(setup["horizontal_distance_m"]),
                array_depth=setup["array_depth_m"], array=sc.array(),
            )  # fmt: skip
        n["sound_speed"] = {
            k: rays[name][k]
            for k in ("surface_speed_m_s", "min_speed_m_s", "min_speed_depth_m", "array_speed_m_s")
        }
        n["water_depth_m"] = float(profile.depth[-1])
        finding, headline = _budget_text(name, n, sc.usbl.phase_noise)
        if name == "munk":
            n["low_elevation"] = _low_elevation_numbers(budget, slant_range=2000.0)
            finding += " " + _low_elevation_finding(n["low_elevation"])
        entries += [ray_entry, replace(entry, finding=finding, headline=headline)]
        budgets[name] = n
    return StageResult(tuple(entries), {"error_budget": budgets, "rays": rays})


def _budget_text(name: str, n: Mapping[str, Any], phase_noise: float) -> tuple[str, str]:
    """(finding, headline) of an error-budget entry, from its numbers."""
    c = n["sound_speed"]
    S, e = n["reference_slant_range_m"], n["reference_elevation_deg"]
    ref = (
        f"At the reference point ($S$ = {fmt(S)} m, {fmt(e)}° below the horizontal) the "
        f"straight-ray bias, {fmt(n['refraction ignored [m]'], 4)} m "
        f"({fmt(n['refraction_percent_of_slant_range'], 2)} % of range), is "
        f"{fmt(n['refraction_over_largest_other'], 2)} times the largest random term other than "
        f"the phase noise ({n['largest_other_source']}, "
        f"{fmt(n[n['largest_other_source'] + ' [m]'], 3)} m 1σ) and "
        f"{fmt(n['refraction_over_phase_noise'], 2)} times the phase noise's 1σ "
        f"({fmt(n['phase noise [m]'], 4)} m with the paper's σ = {fmt(phase_noise)} rad"
        + (", the largest random term)." if n["largest_random_source"] == "phase noise" else ").")
    )
    if name == "munk":
        b = n["refraction_bias_at_auv_depth"]
        X, z = b["horizontal_distance_m"], b["depth_m"]
        i1, i3 = X.index(1000.0), X.index(3000.0)
        lead = (
            f"Ignoring refraction (straight rays at c(array) = {fmt(c['array_speed_m_s'], 6)} m/s, "
            f"the speed at the array's {fmt(n['array_depth_m'])} m) misplaces an AUV at "
            f"{fmt(z[i1])} m depth by {fmt(b['bias_3d_m'][i1], 3)} m at {fmt(X[i1] / 1e3)} km "
            f"horizontal distance and {fmt(b['bias_3d_m'][i3], 3)} m at {fmt(X[i3] / 1e3)} km "
            f"(horizontal part {fmt(b['horizontal_bias_m'][i1], 3)} m and "
            f"{fmt(b['horizontal_bias_m'][i3], 3)} m; the rest is depth). "
        )
        headline = (
            f"straight rays misplace an AUV at {fmt(z[i1])} m depth by "
            f"{fmt(b['bias_3d_m'][i1], 3)} m at {fmt(X[i1] / 1e3)} km, "
            f"{fmt(b['bias_3d_m'][i3], 3)} m at {fmt(X[i3] / 1e3)} km"
        )
        return lead + ref, headline
    lead = (
        f"In {fmt(n['water_depth_m'], 3)} m of water with a thermocline (c from "
        f"{fmt(c['surface_speed_m_s'], 5)} m/s at the surface to {fmt(c['min_speed_m_s'], 5)} m/s "
        f"at {fmt(round(c['min_speed_depth_m'], 1))} m), refraction matters even at short range. "
    )
    headline = (
        f"straight-ray fix {fmt(n['refraction ignored [m]'], 4)} m off "
        f"({fmt(n['refraction_percent_of_slant_range'], 2)} % of range) at $S$ = {fmt(S)} m, "
        f"{fmt(e)}°"
    )
    return lead + ref, headline


def _low_elevation_numbers(budget: ErrorBudget, *, slant_range: float) -> dict[str, Any]:
    """The phase term at the lowest elevation and ``slant_range`` (nearest grid point): first
    order, Monte Carlo, share without a fix; the lowest elevation where every slant range
    passes the check."""
    at = budget.at(slant_range=slant_range, elevation=float(budget.elevation[0]))
    phase = at["sources"]["phase noise"]
    fine = np.all(budget.point_linear | (budget.status >= STATUS.index("shadow")), axis=1)
    ok = np.flatnonzero(fine & np.all(np.isfinite(budget.linear_sigma[0]), axis=1))
    return {
        "elevation_deg": at["elevation_deg"],
        "slant_range_m": at["slant_range_m"],
        "phase_first_order_m": phase["linear_sigma_m"],
        "phase_m": phase["sigma_m"],
        "phase_value_from": phase["value_from"],
        "phase_no_solution_share": phase["monte_carlo_no_solution_share"],
        "phase_no_solution_percent": 100.0 * phase["monte_carlo_no_solution_share"],
        "first_order_holds_from_deg": float(np.degrees(budget.elevation[ok[0]]))
        if ok.size
        else math.nan,
    }


def _low_elevation_finding(n: Mapping[str, Any]) -> str:
    where = f"at {fmt(n['elevation_deg'], 3)}° and {fmt(n['slant_range_m'], 4)} m"
    if n["phase_value_from"] == "first order":
        return f"The first order holds {where}."
    return (
        f"The first order is wrong near the horizon: {where} it gives a phase term of "
        f"{fmt(n['phase_first_order_m'], 3)} m, while a Monte Carlo finds "
        f"{fmt(n['phase_no_solution_percent'], 2)} % of the fixes without a solution (the "
        f"measured direction above the horizon) and {fmt(n['phase_m'], 3)} m RMS for the rest; "
        f"it holds at every slant range from {fmt(n['first_order_holds_from_deg'], 3)}° up."
    )


def calibration_pattern_table(bounds: list[PatternBound]) -> dict[str, dict[str, float | None]]:
    """CRLB 1σ per pattern and parameter, display units (m, deg, ppm); None = unobservable.

    A rank-deficient pattern still bounds the parameters outside its unobservable
    combinations (:attr:`usblkit.calibration.PatternBound.bounds`).
    """
    factor = {"rad": 180.0 / math.pi, "1": 1e6}
    units = dict(zip(PARAMETER_NAMES, PARAMETER_UNITS, strict=True))
    out: dict[str, dict[str, float | None]] = {}
    for b in bounds:
        row: dict[str, float | None] = {}
        for name, s in zip(b.names, b.sigma, strict=True):
            unit = units[name]
            shown = {"rad": "deg", "1": "ppm"}.get(unit, unit)
            row[f"{name} [{shown}]"] = (
                float(s * factor.get(unit, 1.0)) if math.isfinite(s) else None
            )
        out[b.pattern] = row
    return out


def _v(x: float | None) -> str:
    return "unobservable" if x is None else f"{x:.3g}"


def _pattern_table(
    table: dict[str, dict[str, float | None]], unseen: Mapping[str, Mapping[str, str]]
) -> Table:
    """The CRLB 1σ of every parameter per pattern, formatted (3 significant figures); a
    parameter the pattern cannot observe names its combination."""
    params = tuple(next(iter(table.values())))
    names = [k.split(" [")[0] for k in params]
    return Table(
        caption=(
            "CRLB 1σ per parameter and pattern, for the same ship time; 'unobservable' names "
            "the combination of parameters the pattern's Fisher information cannot see (its "
            "null space)"
        ),
        header=("pattern", *(k.replace("sound_speed_scale", "sound-speed scale") for k in params)),
        rows=tuple(
            (
                pattern,
                *(
                    f"unobservable ({unseen[pattern][n]})" if row[k] is None else f"{row[k]:.3g}"
                    for n, k in zip(names, params, strict=True)
                ),
            )
            for pattern, row in table.items()
        ),
    )


def _calibration_numbers(
    bounds: list[PatternBound], motion: VesselMotion, noise: CalibrationNoise, **given: float
) -> dict[str, Any]:
    """The stage's numbers: bounds, ranks, unseen combinations, and the run's settings."""
    table = calibration_pattern_table(bounds)
    return {
        **given,
        "ship_time_h": given["ship_time_s"] / 3600.0,
        "n_patterns": len(bounds),
        "pings": {b.pattern: b.n_pings for b in bounds},
        "crlb_sigma": table,
        "rank": {b.pattern: b.observability.rank for b in bounds},
        "n_unknowns": len(bounds[0].names),
        "unobservable": {b.pattern: list(b.bounds.combinations) for b in bounds},
        "condition": {b.pattern: b.observability.condition for b in bounds},
        "motion": {
            "speed_m_s": motion.speed,
            "ping_interval_s": motion.ping_interval,
            "roll_amplitude_deg": math.degrees(motion.roll_amplitude),
            "pitch_amplitude_deg": math.degrees(motion.pitch_amplitude),
        },  # fmt: skip
        "noise": {
            "phase_rad": noise.phase,
            "travel_time_us": noise.travel_time * 1e6,
            "roll_pitch_deg": math.degrees(noise.roll_pitch),
            "heading_deg": math.degrees(noise.heading),
            "gnss_horizontal_cm": noise.gnss_horizontal * 100.0,
            "gnss_vertical_cm": noise.gnss_vertical * 100.0,
        },  # fmt: skip
    }


def _calibration_caption(n: Mapping[str, Any]) -> str:
    mo, no = n["motion"], n["noise"]
    return (
        "Cramér-Rao bound (1σ) of each calibration parameter (transponder east, north, depth; "
        "misalignment roll, pitch, yaw; sound-speed scale) for every registered pattern "
        f"({n['n_patterns']}: the vendors' cloverleaf, box with crossing lines and spin included) "
        "sailed for the same ship time "
        f"({fmt(n['ship_time_h'], 2)} h) by a USV (Dubins turns, "
        f"{fmt(mo['speed_m_s'])} m/s, a ping every {fmt(mo['ping_interval_s'])} s, "
        f"{fmt(mo['roll_amplitude_deg'])}°/{fmt(mo['pitch_amplitude_deg'])}° roll/pitch wave "
        f"motion), transponder at {fmt(n['depth_m'])} m, R = {fmt(n['radius_m'])} m, ray-traced "
        f"in the Munk profile with the at-sea measurement model; noise: phase "
        f"{fmt(no['phase_rad'])} rad (the paper's σ), travel time {fmt(no['travel_time_us'])} µs, "
        f"roll/pitch {fmt(no['roll_pitch_deg'])}°, heading {fmt(no['heading_deg'])}°, GNSS "
        f"{fmt(no['gnss_horizontal_cm'])} cm horizontal and {fmt(no['gnss_vertical_cm'])} cm "
        "vertical. A parameter a pattern cannot observe is marked with its combination; the "
        "pattern still bounds the others."
    )


def _calibration_finding(n: Mapping[str, Any]) -> tuple[str, str]:
    """(finding, headline) of the calibration stage, from its numbers."""
    t = n["crlb_sigma"]
    circ, box, star, line = (t[k] for k in ("circle-both-ways", "box-both-ways", "star",
                                            "line-one-way"))  # fmt: skip
    one = t["circle-one-way"]
    combos = "; ".join(n["unobservable"]["circle-one-way"]) or "nothing"
    seen = ", ".join(
        f"{k.split(' [')[0]} {v:.3g} {k.split('[')[1][:-1]}"
        for k, v in one.items()
        if v is not None
    )
    finding = (
        f"The circle sailed both ways gives the misalignment to {_v(circ['roll [deg]'])}/"
        f"{_v(circ['pitch [deg]'])}/{_v(circ['yaw [deg]'])}° (roll/pitch/yaw) but depth only to "
        f"{_v(circ['depth [m]'])} m: it sees the transponder at one elevation, so depth and "
        f"sound-speed scale are told apart only weakly; the box (corners at other ranges) gives "
        f"{_v(box['depth [m]'])} m and the star through the transponder {_v(star['depth [m]'])} m. "
        f"Sailed one way the circle's Fisher information has rank "
        f"{n['rank']['circle-one-way']} of {n['n_unknowns']}: its null space is {combos} (the "
        "transponder stays on one side of the array, where a roll tilt, the depth and the scale "
        f"all move only the elevation and the time); it still bounds {seen}. A straight line "
        f"hardly separates roll from the across-track position (north to {_v(line['north [m]'])} "
        "m): to first order a roll tilt moves the bearing as an across-track offset does."
    )
    if {"cloverleaf", "box-and-cross", "spin"} <= set(t):
        clover, boxx = t["cloverleaf"], t["box-and-cross"]
        spin = "; ".join(n["unobservable"]["spin"]) or "nothing"
        finding += (
            f" The vendors' cloverleaf and box with crossing lines give depth to "
            f"{_v(clover['depth [m]'])} and {_v(boxx['depth [m]'])} m and yaw to "
            f"{_v(clover['yaw [deg]'])} and {_v(boxx['yaw [deg]'])}°; a spin on the spot "
            f"alone has rank {n['rank']['spin']} of {n['n_unknowns']} and cannot observe "
            f"{spin}: seen from one place the range and the elevation never change, so a spin "
            "checks the heading against a transponder already known."
        )
    headline = (
        f"circle both ways: misalignment to {_v(circ['yaw [deg]'])}° (yaw), depth "
        f"{_v(circ['depth [m]'])} m; one way: {combos} unobservable"
    )
    return finding, headline


@stage_figures(("beyond_calibration_patterns",))
def stage_calibration_patterns(ctx: Context) -> StageResult:
    """Which calibration pattern calibrates what: CRLB per parameter for the same ship time."""
    from usblkit.figures.calibration import plot_pattern_comparison

    sc = ctx.scenario
    depth, radius = 1000.0, 1000.0
    munk = SoundSpeedProfile.munk()
    keep = munk.depth <= depth + 100.0  # the water column used: fewer layers, the same rays
    if ctx.quick:  # a 50 m table of the same profile (the ray tracer loops over layers)
        keep &= np.isclose(np.mod(munk.depth, 50.0), 0.0)
    water = SoundSpeedProfile(depth=munk.depth[keep], speed=munk.speed[keep], name="munk")
    noise = CalibrationNoise(phase=sc.usbl.phase_noise)
    setup = RunSetup(
        frequency=sc.sonar.frequency, spacing=sc.usbl.spacing, profile=water,
        lever_arm=(0.0, 0.0, -3.0), noise=noise, transponder_depth=depth,
    )  # fmt: skip
    motion = VesselMotion(ping_interval=16.0 if ctx.quick else 2.0)
    truth = CalibrationState((0.0, 0.0, depth))
    unknowns = Unknowns(depth=True, sound_speed=True)
    ship_time = pattern_track("circle-both-ways", radius=radius).length / motion.speed
    bounds = compare_patterns(
        tuple(PATTERNS), radius=radius, truth=truth, setup=setup, unknowns=unknowns,
        ship_time=ship_time, motion=motion,
    )  # fmt: skip
    numbers = _calibration_numbers(
        bounds, motion, noise, ship_time_s=ship_time, depth_m=depth, radius_m=radius
    )
    fig = plot_pattern_comparison(
        bounds,
        title=f"Calibration patterns, CRLB 1σ for the same ship time ({ship_time / 3600:.1f} h)"
        f"\ntransponder at {depth:g} m, R = {radius:g} m, Munk profile",
    )
    files = save_stage_figure(ctx, fig, "beyond_calibration_patterns")
    unseen = {
        b.pattern: {
            n: words
            for group, words in zip(
                b.observability.unobservable, b.bounds.combinations, strict=True
            )
            for n in group
        }  # fmt: skip
        for b in bounds
    }
    finding, headline = _calibration_finding(numbers)
    entry = FigureEntry(
        key="calibration-patterns",
        title="Beyond the paper: which calibration pattern calibrates what",
        caption=_calibration_caption(numbers),
        files=files,
        numbers=numbers,
        verdict="new",
        headline=headline,
        section="Beyond the paper",
        tables=(_pattern_table(numbers["crlb_sigma"], unseen),),
        paper_claim="Not in the paper (no installation errors).",
        finding=finding,
        results_key="calibration_patterns",
    )
    return StageResult((entry,), {"calibration_patterns": numbers})


# -- USV guidance ------------------------------------------------------------------------
#: The comparison's scenarios and mission lengths [s] (None: the preset's), sized for a 2-core
#: machine: 30 min of the survey (the first 2 km leg and the turn), 10 min of the paper's
#: mission (its AUVs are 13 m apart: every policy serves all of them).
STUDY_SCENARIOS: dict[str, float | None] = {"survey": 1800.0, "paper": 600.0}

#: Paired missions per policy pair in each run mode of ``reproduce``: ``quick`` (tests, 10 min
#: of the survey only), ``default`` (``make demo``: sized so the whole run takes seconds on two
#: cores; its power is stated in the report) and ``full`` (``reproduce --full``).
STUDY_MISSIONS: dict[str, int] = {"quick": 2, "default": 4, "full": 20}

#: One-sided standard-normal quantile for 80 % power, used with the 2 SE threshold: a true
#: paired difference of (2 + z_0.8) SE is declared with probability 0.8 [-].
_Z_POWER_80 = 0.8416212335729143


def paired_power(a: Any, b: Any, *, threshold: float = 2.0) -> dict[str, float | int | bool | str]:
    """What n paired missions resolve: the mean paired difference a − b and its power.

    ``a``, ``b`` (n,): one metric of two policies on the same n missions (common random
    numbers). With the differences d_i = a_i − b_i, their sample standard deviation s_d
    (ddof 1) and SE = s_d / √n, the comparison resolves abs(mean d) ≥ ``threshold`` · SE.
    ``mdd`` = threshold · SE is the smallest difference that reaches the threshold (detected
    half the time), ``mdd_80`` = (threshold + 0.84) · SE the one detected 80 % of the time;
    both also as a fraction of mean(b). ``p_value``: two-sided Student-t (n − 1 degrees of
    freedom) of mean d / SE, and ``false_alarm``: the chance that the threshold rule calls a
    difference of zero a gain or loss (2 SE: 0.14 at n = 4, 0.06 at n = 20). ``verdict``:
    "lower" / "higher" (a's mean below / above b's by at least the threshold), "not resolved"
    otherwise (also for n < 2: no SE).
    Units are those of the metric.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"a and b must be paired 1-D samples; got shapes {x.shape}, {y.shape}")
    d = x - y
    n = int(d.size)
    mean_d = float(np.mean(d))
    sd = float(np.std(d, ddof=1)) if n > 1 else float("nan")
    se = sd / math.sqrt(n) if n > 1 else float("nan")
    base = float(np.mean(y))
    resolved = n > 1 and abs(mean_d) >= threshold * se
    verdict = "not resolved" if not resolved else ("lower" if mean_d < 0.0 else "higher")
    dof = n - 1
    p_value = float(2.0 * student_t.sf(abs(mean_d) / se, dof)) if n > 1 and se > 0.0 else 1.0
    false_alarm = _false_alarm(n, threshold)
    return {
        "n_missions": n,
        "mean_difference": mean_d,
        "sd_difference": sd,
        "se_difference": se,
        "threshold_se": threshold,
        "mdd": threshold * se,
        "mdd_80": (threshold + _Z_POWER_80) * se,
        "mdd_fraction": threshold * se / base,
        "mdd_80_fraction": (threshold + _Z_POWER_80) * se / base,
        "p_value": p_value,
        "false_alarm": false_alarm,
        "verdict": verdict,
    }


def _false_alarm(n: int, threshold: float = 2.0) -> float:
    """The chance that the ``threshold``-SE rule calls a zero paired difference of ``n``
    missions a gain or loss: 2 P(T > threshold), T Student-t with n − 1 degrees of freedom."""
    return float(2.0 * student_t.sf(threshold, n - 1)) if n > 1 else 1.0


@dataclass(frozen=True)
class GuidanceStudy:
    """The comparison on one scenario: the sweep and one mission's result per guidance."""

    sweep: MissionSweepResult
    tracks: Mapping[str, mission.MissionResult]

    def stats(self) -> dict[str, dict[str, list[float]]]:
        """{"guidance/formation": {metric: [mean, SE]}} across missions."""
        spec = self.sweep.spec
        out: dict[str, dict[str, list[float]]] = {}
        for g in spec.guidances:
            for f in spec.formation_policies:
                cols = self.sweep.select(g, f)
                out[f"{g}/{f}"] = {m: list(summarize(cols[m])) for m in METRICS}
                per = cols["error_mean_m_auv"]
                out[f"{g}/{f}"]["error_mean_m_per_auv"] = [float(v) for v in per.mean(axis=0)]
        return out

    def margin(self, metric: str = "error_mean_m") -> dict[str, list[float]]:
        """1 - mean(policy)/mean(tour) per policy (fixed formation) ± delta-method SE."""
        spec = self.sweep.spec
        base = self.sweep.select("tour", "fixed")[metric] if "tour" in spec.guidances else None
        out: dict[str, list[float]] = {}
        if base is None:
            return out
        for g in spec.guidances:
            for f in spec.formation_policies:
                if (g, f) == ("tour", "fixed"):
                    continue
                r, se = paired_ratio(self.sweep.select(g, f)[metric], base)
                out[f"{g}/{f}"] = [1.0 - r, se]
        return out

    def rms_over_pcrlb(self) -> dict[str, list[float]]:
        """Per policy pair, [R, SE]: R the RMS error over the missions over the PCRLB's, the
        root of the mean square of ``error_rms_m`` over that of ``pcrlb_rms_m`` (the same
        statistic: E|e|² >= trace PCRLB, so R >= 1 but for chance), SE by the delta method
        (:func:`usblkit.sweep.missions.paired_ratio` of the squares, halved over R)."""
        spec = self.sweep.spec
        out = {}
        for g in spec.guidances:
            for f in spec.formation_policies:
                c = self.sweep.select(g, f)
                r2, se2 = paired_ratio(c["error_rms_m"] ** 2, c["pcrlb_rms_m"] ** 2)
                r = math.sqrt(r2)
                out[f"{g}/{f}"] = [r, se2 / (2.0 * r)]
        return out

    def comparisons(self) -> list[tuple[str, str]]:
        """The paired comparisons reported: every pair vs tour/fixed, then adaptive vs fixed
        per guidance (as ("guidance/formation", "baseline guidance/formation"))."""
        spec = self.sweep.spec
        keys = [f"{g}/{f}" for g in spec.guidances for f in spec.formation_policies]
        out = [(k, "tour/fixed") for k in keys if k != "tour/fixed" and "tour/fixed" in keys]
        if {"fixed", "adaptive"} <= set(spec.formation_policies):
            out += [(f"{g}/adaptive", f"{g}/fixed") for g in spec.guidances]
        return out

    def power(self) -> dict[str, dict[str, dict[str, Any]]]:
        """{"a - b": {metric: :func:`paired_power`}} for each of :meth:`comparisons`."""
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for a, b in self.comparisons():
            ca, cb = self.sweep.select(*a.split("/")), self.sweep.select(*b.split("/"))
            out[f"{a} - {b}"] = {m: paired_power(ca[m], cb[m]) for m in METRICS}
        return out


def guidance_study(
    spec: MissionSweep,
    *,
    scheduler: str = "threads",
    num_workers: int | None = None,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> GuidanceStudy:
    """Run the missions of one scenario (:func:`usblkit.sweep.missions.run_mission_sweep`)
    and one mission (the first seed, first formation policy) per guidance for the track figure.

    ``spec`` names the scenario, the guidances and formation policies compared, the missions
    per pair, the root seed and the mission length [s].
    """
    sweep = run_mission_sweep(
        spec, scheduler=scheduler, num_workers=num_workers, client=client, progress=progress
    )
    tracks = {g: spec.run_cell(i) for g, i in _track_cells(spec).items()}
    return GuidanceStudy(sweep, tracks)


#: Relative CPU time of one 30-min survey mission per policy pair (measured; the station
#: search of :meth:`usblkit.mission.policies.StationKeeper.optimum` once per process
#: included): the order in which the stage's tasks go to the pool, the longest first.
_MISSION_COST: dict[str, float] = {
    "station/adaptive": 2.1,
    "tour/adaptive": 1.9,
    "info/adaptive": 1.3,
    "station/fixed": 1.1,
    "tour/fixed": 1.1,
    "info/fixed": 0.9,
}


@dataclass(frozen=True)
class _StudyPart:
    """One scenario's part of the stage: its sweep and the cells whose tracks are drawn."""

    name: str
    spec: MissionSweep
    track_cells: Mapping[str, int]


def _study_names(ctx: Context) -> list[str]:
    """The scenarios of the stage: those of :data:`STUDY_SCENARIOS` (the survey alone with
    ``quick``)."""
    return [name for name in STUDY_SCENARIOS if not (ctx.quick and name != "survey")]


def _guidance_stems(ctx: Context) -> list[str]:
    """The stage's figures, one per scenario (:func:`_guidance_entry`)."""
    return [f"guidance_{name}" for name in _study_names(ctx)]


def _study_parts(ctx: Context) -> list[_StudyPart]:
    """The stage's sweeps: every policy pair on the survey, the fixed formation on the paper
    (the survey alone, 10 min, fixed formation, with ``quick``); one task per policy pair
    (its missions in one process: the station search is done once per formation shape)."""
    n_missions = STUDY_MISSIONS[ctx.mode]
    parts = []
    for name in _study_names(ctx):
        duration = STUDY_SCENARIOS[name]
        policies = ("fixed",) if ctx.quick or name != "survey" else FORMATION_POLICIES
        spec = MissionSweep(
            load_scenario(name),
            guidances=GUIDANCES,
            formation_policies=policies,
            n_missions=n_missions,
            seed=ctx.seed,
            duration=600.0 if ctx.quick else duration,
            cells_per_task=1 if ctx.quick else n_missions,
        )
        parts.append(_StudyPart(name, spec, _track_cells(spec)))
    return parts


def _track_cells(spec: MissionSweep) -> dict[str, int]:
    """Per guidance, the cell of its track figure: the first mission, first formation policy."""
    first = {spec.cell(i)[:2]: i for i in reversed(range(spec.n_cells))}
    return {g: first[(g, spec.formation_policies[0])] for g in spec.guidances}


def _task_costs(spec: MissionSweep) -> list[float]:
    """Estimated CPU time of each task of ``spec`` (relative: :data:`_MISSION_COST` x mission
    length x missions)."""
    out = []
    for cells in spec.tasks():
        g, f, _ = spec.cell(cells.start)
        unit = _MISSION_COST.get(f"{g}/{f}", 1.0) * (spec.duration or 1800.0) / 1800.0
        out.append(unit * len(cells))
    return out


def _pool_workers() -> int:
    """Processes of the guidance stage's pool: one per core (the parent draws the paper's
    figures meanwhile; on 2 cores one worker alone would take longer than the rest of the run).
    """
    return max(1, os.cpu_count() or 1)


@contextmanager
def prepare_guidance(ctx: Context) -> Iterator[dict[str, PendingMissionSweep] | None]:
    """The guidance stage's ``prepare`` hook (:func:`usblkit.reproduce.reproduce`): start every
    mission of the stage in a process pool and yield {scenario: pending sweep} at once, so the
    missions sail while the other stages run; :func:`stage_guidance` collects them.

    Every task of both scenarios goes to one pool (spawned processes: a forked one would
    inherit the parent's threads and locks), the costliest first (:data:`_MISSION_COST`).
    The pool is closed when the block ends, and terminated (no worker outlives it) when it
    ends by an exception, Ctrl-C included. ``quick`` yields None: the stage then runs its few
    missions serially in this process.
    """
    if ctx.quick:
        yield None
        return
    from usblkit.sweep.run import spawn_pool

    parts = sorted(_study_parts(ctx), key=lambda p: -max(_task_costs(p.spec)))
    n_tasks = sum(len(p.spec.tasks()) for p in parts)
    pool = spawn_pool(min(_pool_workers(), n_tasks))
    try:
        pending = {
            p.name: submit_mission_sweep(
                p.spec,
                pool,
                keep=p.track_cells.values(),
                order=list(np.argsort([-c for c in _task_costs(p.spec)], kind="stable")),
            )
            for p in parts
        }
        yield pending
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()


def _mean_se(v: list[float], n_missions: int, *, scale: float = 1.0, digits: int = 3) -> str:
    """ "mean ± SE", or the mean alone for one mission (no standard error from one sample)."""
    if n_missions < 2:
        return f"{v[0] * scale:.{digits}f}"
    return f"{v[0] * scale:.{digits}f} ± {v[1] * scale:.{digits}f}"


def _margin_text(m: list[float] | None, n: int) -> str:
    """The time-mean error against tour/fixed in words: "x % ± se lower/higher" when it is at
    least 2 SE from zero, else "no significant difference (error ±x % ± se)" with the signed
    change of the error (minus: lower than the baseline); "—" for the baseline."""
    if m is None:
        return "—"
    x, se = 100.0 * m[0], 100.0 * m[1]
    if n < 2:
        return (
            f"{x:.1f} % lower (one mission: no SE)"
            if x >= 0
            else f"{-x:.1f} % higher (one mission: no SE)"
        )
    if abs(x) < 2.0 * se:
        return f"no significant difference (error {-x:+.1f} % ± {se:.1f} %)"
    return f"{x:.1f} % ± {se:.1f} % lower" if x > 0 else f"{-x:.1f} % ± {se:.1f} % higher"


def guidance_table(study: GuidanceStudy) -> str:
    """The Markdown table of mean ± SE per policy (docs/guidance.md); one mission: means only.

    The RMS error and the PCRLB are the same statistic (an RMS over time and AUVs), so the
    error cannot fall below the bound; the time-mean error is a mean (lower than its RMS).
    """
    stats = study.stats()
    margin = study.margin()
    n = study.sweep.spec.n_missions
    head = (
        "| guidance / formation | time-mean error [m] | RMS error [m] | PCRLB (RMS) [m] | "
        "p95 error [m] | fix rate | longest gap [s] | USV distance [km] | "
        "time-mean error vs tour/fixed |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for key, s in stats.items():
        rows.append(
            f"| {key} | {_mean_se(s['error_mean_m'], n)} | {_mean_se(s['error_rms_m'], n)} "
            f"| {_mean_se(s['pcrlb_rms_m'], n)} | {_mean_se(s['error_p95_m'], n)} "
            f"| {_mean_se(s['fix_rate'], n)} | {_mean_se(s['longest_gap_s'], n, digits=0)} "
            f"| {_mean_se(s['usv_distance_m'], n, scale=1e-3, digits=2)} "
            f"| {_margin_text(margin.get(key), n)} |"
        )
    note = "" if n > 1 else "\n(one mission per policy: no standard errors)\n"
    return head + "\n".join(rows) + "\n" + note


def _bound_threshold(n_missions: int) -> float:
    """t_{0.975, n-1}: how many SE below 1 the ratio RMS error / PCRLB of ``n_missions``
    paired missions must lie to say the bound is beaten (one mission: no test is made, the
    value is that of 1 degree of freedom)."""
    return float(student_t.ppf(0.975, max(n_missions - 1, 1)))


def _verdict_text(p: Mapping[str, Any]) -> str:
    """A paired comparison of the time-mean error in words: a gain or a loss only at ≥ 2 SE,
    else "no significant difference (d ± se)" with the smallest difference the run resolves."""
    if p["n_missions"] < 2:
        return "one mission: no standard error"
    d, se = p["mean_difference"], p["se_difference"]
    if p["verdict"] == "not resolved":
        return (
            f"no significant difference ({d:+.3f} ± {se:.3f} m; this run resolves "
            f"≥ {p['mdd']:.3f} m, {100 * p['mdd_fraction']:.1f} %)"
        )
    word = "gain" if p["verdict"] == "lower" else "loss"
    return f"{word}: {d:+.3f} ± {se:.3f} m (≥ {p['threshold_se']:g} SE)"


def _guidance_report_table(
    study: GuidanceStudy, n_missions: int, power: Mapping[str, Any]
) -> Table:
    """The report's table of mean ± SE per policy pair (the rows of :func:`guidance_table`)
    with the paired difference of the time-mean error to tour/fixed and its verdict."""
    stats, margin = study.stats(), study.margin()
    ratio = study.rms_over_pcrlb()
    n = study.sweep.spec.n_missions
    rows = []
    for key, s in stats.items():
        p = power.get(f"{key} - tour/fixed")
        rows.append(
            (
                key,
                _mean_se(s["error_mean_m"], n),
                _mean_se(s["error_rms_m"], n),
                _mean_se(s["pcrlb_rms_m"], n),
                _mean_se(ratio[key], n),
                _mean_se(s["fix_rate"], n),
                _mean_se(s["longest_gap_s"], n, digits=0),
                _margin_text(margin.get(key), n),
                "—" if p is None else _verdict_text(p["error_mean_m"]),
            )
        )
    return Table(
        caption=(
            f"Mean ± standard error over {n_missions} paired missions per policy pair. The RMS "
            "error and the PCRLB are the same statistic (RMS over time and AUVs): their ratio "
            "(RMS over the missions of each, ± SE) is 1 for an efficient estimator and not "
            "below; the time-mean error is a mean and lower than its RMS. The last two columns "
            "compare the "
            "time-mean error with tour/fixed: a gain or loss only at ≥ 2 SE"
        ),
        header=(
            "guidance / formation", "time-mean error [m]", "RMS error [m]", "PCRLB (RMS) [m]",
            "RMS error / PCRLB", "fix rate", "longest gap [s]",
            "time-mean error vs tour/fixed", "paired difference vs tour/fixed",
        ),
        rows=tuple(rows),
    )  # fmt: skip


def _power_finding(n: int, power: Mapping[str, Any]) -> str:
    """The comparisons of the time-mean error this run of ``n`` paired missions resolves
    (≥ 2 SE) and those it does not, with the smallest difference it could resolve, in words."""
    res, unres = [], []
    for name, p in power.items():
        q = p["error_mean_m"]
        if q["verdict"] == "not resolved":
            unres.append(
                f"{name} ({q['mean_difference']:+.3f} ± {q['se_difference']:.3f} m; resolves "
                f"≥ {q['mdd']:.3f} m, {100 * q['mdd_fraction']:.1f} %)"
            )
        else:
            word = "lower" if q["verdict"] == "lower" else "higher"
            res.append(f"{name} {q['mean_difference']:+.3f} ± {q['se_difference']:.3f} m ({word})")
    if n < 2:
        return "One mission per policy pair: no standard errors, no comparison is resolved."
    alarm = _false_alarm(n)
    return (
        f"With {n} paired missions, resolved at ≥ 2 SE of the paired differences: "
        f"{'; '.join(res) or 'none'}. No significant difference: {'; '.join(unres) or 'none'}. "
        f"At n = {n} the 2 SE rule calls a zero difference a gain or loss with probability "
        f"{alarm:.2f} (Student t, {n - 1} degrees of freedom)."
    )


@stage_figures(_guidance_stems)
def stage_guidance(ctx: Context) -> StageResult:
    """USV guidance policies × formation policies on ``survey`` and ``paper``.

    Collects the missions that :func:`prepare_guidance` started (``ctx.prepared``, when
    :func:`usblkit.reproduce.reproduce` ran the hook); called on its own, starts them itself.
    """
    if ctx.prepared is None:
        with prepare_guidance(ctx) as pending:
            return _collect_guidance(ctx, pending)
    return _collect_guidance(ctx, ctx.prepared)


def _collect_guidance(ctx: Context, pending: Mapping[str, Any] | None) -> StageResult:
    """The stage's entries and numbers from the pending sweeps (None: run them here, serially)."""
    mode = ctx.mode
    parts = _study_parts(ctx)
    total = sum(len(p.spec.tasks()) for p in parts)
    offset = 0
    entries, numbers = [], {}
    for part in parts:

        def tick(done: int, _n: int, at: int = offset) -> None:
            ctx.tick(at + done, total)

        if pending is None:
            sweep = run_mission_sweep(part.spec, scheduler="synchronous", progress=tick)
            tracks = {g: part.spec.run_cell(i) for g, i in part.track_cells.items()}
        else:
            sweep, kept = pending[part.name].collect(progress=tick)
            tracks = {g: kept[i] for g, i in part.track_cells.items()}
        study = GuidanceStudy(sweep, tracks)
        offset += len(part.spec.tasks())
        entry, numbers[part.name] = _guidance_entry(ctx, study, part.name, mode)
        entries.append(entry)
    return StageResult(tuple(entries), {"guidance": numbers})


#: The stage's hook run by :func:`usblkit.reproduce.reproduce` before the first stage.
stage_guidance.prepare = prepare_guidance  # type: ignore[attr-defined]


def _guidance_entry(
    ctx: Context, study: GuidanceStudy, name: str, mode: str
) -> tuple[FigureEntry, dict[str, Any]]:
    """The report's entry of one scenario's study and its numbers for results.json."""
    from usblkit.figures.guidance import plot_guidance

    n_missions = study.sweep.spec.n_missions
    fig = plot_guidance(study.sweep, study.tracks)
    files = save_stage_figure(ctx, fig, f"guidance_{name}")  # _guidance_stems
    stats, margin, power = study.stats(), study.margin(), study.power()
    ratio = study.rms_over_pcrlb()
    numbers = {
        "n_missions": n_missions,
        "mode": mode,
        "stats": stats,
        "margin_vs_tour": margin,
        "power": power,
        "rms_error_over_pcrlb": ratio,
        "threshold_se": 2.0,
        "bound_threshold_se": _bound_threshold(n_missions),
        "bound_dof": max(n_missions - 1, 1),
        "bound_one_sided_pct": 2.5,
        "full_missions": STUDY_MISSIONS["full"],
    }
    info = margin.get("info/fixed")
    p_info = power.get("info/fixed - tour/fixed", {}).get("error_mean_m")
    said = "" if p_info is None else f" ({_verdict_text(p_info)})"
    more = (
        ""
        if mode == "full"
        else f" `reproduce --full` runs {STUDY_MISSIONS['full']} missions per policy pair."
    )
    lo, hi = min(r for r, _ in ratio.values()), max(r for r, _ in ratio.values())
    t_crit = _bound_threshold(n_missions)
    dof = f"{n_missions - 1} degree{'s' if n_missions != 2 else ''} of freedom"
    below = [k for k, (r, se) in ratio.items() if n_missions > 1 and r + t_crit * se < 1.0]
    skew = (
        f" With {n_missions} missions this is weak evidence either way: a mission's mean square "
        "error is right-skewed (a few missions have long excursions), so the mean of a few "
        "missions usually lies below its expectation and its SE is underestimated; over many "
        "more survey missions the bound holds within its standard error "
        "(tests/test_mission_pcrlb.py)."
    )
    bound = (
        f"The RMS error over time and AUVs is {lo:.3f}–{hi:.3f} times the PCRLB (the RMS of its "
        "√trace, the same statistic) across the policy pairs: "
        + (
            f"none is below the bound by more than t = {t_crit:.2f} SE (Student's t, {dof}, "
            "2.5 % one-sided)."
            if not below
            else f"below it by more than t = {t_crit:.2f} SE (Student's t, {dof}, 2.5 % "
            f"one-sided) for {', '.join(below)}."
        )
        + (skew if n_missions < 60 else "")
    )
    if info is None:
        compare = "No info/fixed pair in this run."
        headline = f"'{name}': {n_missions} missions per policy pair"
    else:
        compare = (
            "info/fixed against tour/fixed, time-mean error: "
            f"{_margin_text(info, n_missions)}{said}."
        )
        headline = (
            f"'{name}': info vs tour guidance, time-mean error: {_margin_text(info, n_missions)}"
        )
    entry = FigureEntry(
        key=f"guidance_{name}",
        title=f"Beyond the paper: USV guidance on '{name}'",
        caption=(
            f"Per USV guidance policy (columns): tour (a closed Dubins tour past every AUV, "
            "re-planned and sailed again as the formation moves; the paper's USV passes each "
            "AUV once), station (the summed-FIM optimum carried with the formation) and info "
            "(receding-horizon expected information). Top: the RMS position error over "
            f"{n_missions} missions and the AUVs against time ± its standard error, per "
            "formation policy, and the PCRLB (RMS of √trace, dotted). Bottom: one mission's "
            "tracks relative to the formation's centre, thinned."
        ),
        files=files,
        numbers={"margin_info_vs_tour": info, "n_missions": n_missions, "mode": mode},
        paper_claim="The USV follows a tour passing every AUV at its optimal distance.",
        finding=f"{compare} {bound} {_power_finding(n_missions, power)}{more}",
        verdict="new",
        headline=headline,
        quantities=tuple(
            q
            for key, s in stats.items()
            for q in (
                Quantity(f"time-mean error, {key}", s["error_mean_m"][0], "m", "measured"),
                Quantity(f"RMS error, {key}", s["error_rms_m"][0], "m", "measured"),
                Quantity(f"PCRLB (RMS), {key}", s["pcrlb_rms_m"][0], "m", "bound"),
            )
        ),
        tables=(_guidance_report_table(study, n_missions, power),),
        section="Beyond the paper",
        results_key=f"guidance.{name}",
    )
    return entry, numbers
