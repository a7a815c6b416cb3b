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
from dataclasses import dataclass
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
from usblkit.fisher import SeaNoise
from usblkit.ocean import SoundSpeedProfile
from usblkit.profiles import load_profile
from usblkit.report import FigureEntry, Quantity, Table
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
from usblkit.usbl import UsblArray
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES

__all__ = [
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


def _budget_entry(
    ctx: Context,
    budget: ErrorBudget,
    *,
    key: str,
    stem: str,
    elevation: float,
    slant_range: float,
    description: str,
) -> tuple[FigureEntry, dict[str, Any]]:
    from usblkit.figures.error_budget import plot_error_budget

    fig = plot_error_budget(
        budget,
        elevation=elevation,
        slant_range=slant_range,
        title=f"USBL error budget, {description}",
    )
    files = save_stage_figure(ctx, fig, stem)
    at = budget.at(slant_range=slant_range, elevation=elevation)
    src = at["sources"]
    numbers: dict[str, Any] = {
        "profile": budget.profile_name,
        "array_depth_m": budget.array_depth,
        "reference_slant_range_m": slant_range,
        "reference_elevation_deg": math.degrees(elevation),
        "reference_status": at["status"],
        **{f"{name} [m]": round(v["bias_m" if v["kind"] == "model" else "sigma_m"], 4)
           for name, v in src.items()},
        "total [m]": round(at["totals"]["sigma_m"], 4),
        "DRMS [m]": round(at["totals"]["drms_m"], 4),
        "2DRMS [m]": round(at["totals"]["twice_drms_m"], 4),
        "points by status": {
            name: int(np.count_nonzero(budget.status == k)) for k, name in enumerate(STATUS)
        },
        "monte_carlo_samples": budget.check.samples,
    }  # fmt: skip
    entry = FigureEntry(
        key=key,
        title=f"Beyond the paper: error budget, {description}",
        caption=(
            "Position error of a one-AUV USBL fix (phases + travel time, ray-traced) per "
            "source, as % of slant range: 1σ of phase noise (the paper's σ), timing, heading "
            "and roll/pitch (noise: redrawn every ping), the misalignment residual and a "
            "sound-speed offset (biases: fixed over a mission), and the bias of a straight-ray "
            "fix that ignores refraction (dashed, exact). Each point is checked: where the "
            "first order (the exact at-sea Jacobian) fails, the value is a Monte Carlo's "
            f"({budget.check.samples} draws; hollow markers) with its share of fixes without "
            "a solution. (a) vs slant range at one elevation, (b) vs elevation at one slant "
            "range, the total 3-D (grey) and horizontal DRMS (dotted); (c) the total on the "
            "grid, hatched where there is no fix (shadow, below the cast); (d) the mean of N "
            "fixes: the noise averages down, the biases do not."
        ),
        files=files,
        numbers=numbers,
        paper_claim="Not in the paper: straight rays, one sound speed, an array that never moves.",
        finding="",
        verdict="new",
        headline=f"error budget, {description}",
        quantities=_budget_quantities(budget, at),
        section="Beyond the paper",
    )
    return entry, numbers


def _budget_quantities(budget: ErrorBudget, at: dict[str, Any]) -> tuple[Quantity, ...]:
    """Each source's 1σ (or, for ignored refraction, its bias) and the totals at ``at``."""
    where = f"at $S$ = {at['slant_range_m']:.4g} m, elevation {at['elevation_deg']:.3g}°"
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


def _stage_budget(
    ctx: Context,
    profile: SoundSpeedProfile,
    noise: SeaNoise,
    *,
    slant_range: tuple[float, float, int],
    array_depth: float,
) -> ErrorBudget:
    """The stage's error budget of ``profile``: a grid of slant ranges (first, last [m],
    number) and 5-90° elevation, with a small Monte Carlo where the first order fails."""
    first, last, n = slant_range
    return error_budget(
        slant_range=np.linspace(first, last, 12 if ctx.quick else n),
        elevation=np.radians(np.linspace(5.0, 90.0, 18 if not ctx.quick else 10)),
        profile=profile, noise=noise, array_depth=array_depth, array=ctx.scenario.array(),
        check=LinearityCheck(samples=200 if ctx.quick else 300, seed=ctx.seed),
    )  # fmt: skip


@stage_figures(("beyond_error_budget_munk", "beyond_error_budget_baltic"))
def stage_error_budget(ctx: Context) -> StageResult:
    """Error budget for the Munk profile and the shallow Baltic CTD cast."""
    sc = ctx.scenario
    noise = SeaNoise(phase=sc.usbl.phase_noise, **ILLUSTRATIVE_NOISE)
    munk = SoundSpeedProfile.munk()
    b_munk = _stage_budget(ctx, munk, noise, slant_range=(200.0, 3000.0, 15), array_depth=5.0)
    e_munk, n_munk = _budget_entry(
        ctx, b_munk, key="error-budget-munk", stem="beyond_error_budget_munk",
        elevation=math.radians(30.0), slant_range=1000.0,
        description="Munk profile, array at 5 m",
    )  # fmt: skip
    bias = refraction_bias(
        munk, depth=800.0, horizontal_distance=[500.0, 1000.0, 2000.0, 3000.0],
        array_depth=0.0, array=sc.array(),
    )  # fmt: skip
    n_munk["refraction_bias_at_800_m_depth"] = bias
    h1, h3 = bias["horizontal_bias_m"][1], bias["horizontal_bias_m"][3]
    t1, t3 = bias["bias_3d_m"][1], bias["bias_3d_m"][3]
    e_munk = _with_finding(
        e_munk,
        f"Ignoring refraction (straight rays at c(array) = {munk.speed_at(0.0):.1f} m/s) misplaces "
        f"an AUV at 800 m depth by {t1:.0f} m at 1 km horizontal distance and {t3:.0f} m at "
        f"3 km (horizontal part {h1:.0f} m and {h3:.0f} m; the rest is depth): an order of "
        "magnitude above the attitude and installation terms. With the paper's σ = "
        f"{sc.usbl.phase_noise:g} rad the phase noise is still the largest random term. "
        + _low_elevation_finding(b_munk, slant_range=2000.0),
    )
    n_munk["low_elevation"] = _low_elevation_numbers(b_munk, slant_range=2000.0)
    baltic = load_profile("baltic-ctd")
    b_balt = _stage_budget(ctx, baltic, noise, slant_range=(20.0, 500.0, 25), array_depth=2.0)
    e_balt, n_balt = _budget_entry(
        ctx, b_balt, key="error-budget-baltic", stem="beyond_error_budget_baltic",
        elevation=math.radians(10.0), slant_range=200.0,
        description="Baltic CTD cast (59 N 20 E, 100 m water), array at 2 m",
    )  # fmt: skip
    r_b = n_balt["refraction ignored [m]"]
    e_balt = _with_finding(
        e_balt,
        f"In the shallow thermocline (c from {baltic.speed[0]:.1f} to {baltic.speed.min():.1f} "
        f"m/s in 50 m) a straight-ray fix is off by {r_b:.1f} m at 200 m slant range and 10° "
        "elevation, a few % of range; steep sound-speed gradients make refraction the dominant "
        "bias in shallow water even at short range.",
    )
    return StageResult((e_munk, e_balt), {"error_budget": {"munk": n_munk, "baltic": n_balt}})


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
        "first_order_holds_from_deg": float(np.degrees(budget.elevation[ok[0]]))
        if ok.size
        else math.nan,
    }


def _low_elevation_finding(budget: ErrorBudget, *, slant_range: float) -> str:
    n = _low_elevation_numbers(budget, slant_range=slant_range)
    where = f"at {n['elevation_deg']:.3g}° and {n['slant_range_m']:.4g} m"
    if n["phase_value_from"] == "first order":
        return f"The first order holds {where}."
    return (
        f"The first order is wrong near the horizon: {where} it gives a phase term of "
        f"{n['phase_first_order_m']:.3g} m, while a Monte Carlo finds "
        f"{100 * n['phase_no_solution_share']:.2g} % of the fixes without a solution (the "
        f"measured direction above the horizon) and {n['phase_m']:.3g} m RMS for the rest; "
        f"it holds at every slant range from {n['first_order_holds_from_deg']:.3g}° up."
    )


def _with_finding(entry: FigureEntry, finding: str) -> FigureEntry:
    from dataclasses import replace

    return replace(entry, finding=finding)


def calibration_pattern_table(bounds: list[PatternBound]) -> dict[str, dict[str, float | None]]:
    """CRLB 1σ per pattern and parameter, display units (m, deg, ppm); None = unobservable."""
    factor = {"rad": 180.0 / math.pi, "1": 1e6}
    out: dict[str, dict[str, float | None]] = {}
    for b in bounds:
        row: dict[str, float | None] = {}
        for name, s in zip(b.names, b.sigma, strict=True):
            unit = dict(zip(PARAMETER_NAMES, PARAMETER_UNITS, strict=True))[name]
            shown = {"rad": "deg", "1": "ppm"}.get(unit, unit)
            row[f"{name} [{shown}]"] = (
                float(s * factor.get(unit, 1.0)) if math.isfinite(s) else None
            )
        out[b.pattern] = row
    return out


def _v(x: float | None) -> str:
    return "unobservable" if x is None else f"{x:.3g}"


def _pattern_table(table: dict[str, dict[str, float | None]]) -> Table:
    """The CRLB 1σ of every parameter per pattern, formatted (3 significant figures)."""
    params = tuple(next(iter(table.values())))
    return Table(
        caption="CRLB 1σ per parameter and pattern, for the same ship time",
        header=("pattern", *params),
        rows=tuple((name, *(_v(row[k]) for k in params)) for name, row in table.items()),
    )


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
    setup = RunSetup(
        frequency=sc.sonar.frequency, spacing=sc.usbl.spacing, profile=water,
        lever_arm=(0.0, 0.0, -3.0), noise=CalibrationNoise(phase=sc.usbl.phase_noise),
        transponder_depth=depth,
    )  # fmt: skip
    motion = VesselMotion(ping_interval=16.0 if ctx.quick else 2.0)
    truth = CalibrationState((0.0, 0.0, depth))
    unknowns = Unknowns(depth=True, sound_speed=True)
    ship_time = pattern_track("circle", radius=radius).length / motion.speed
    bounds = compare_patterns(
        tuple(PATTERNS), radius=radius, truth=truth, setup=setup, unknowns=unknowns,
        ship_time=ship_time, motion=motion,
    )  # fmt: skip
    fig = plot_pattern_comparison(
        bounds,
        title=f"Calibration patterns, CRLB 1σ for the same ship time ({ship_time / 3600:.1f} h); "
        f"transponder at {depth:g} m, R = {radius:g} m, Munk profile",
    )
    files = save_stage_figure(ctx, fig, "beyond_calibration_patterns")
    table = calibration_pattern_table(bounds)
    circ, box, star, line = (table[k] for k in ("circle", "box", "star", "line"))
    clover, boxx = table["cloverleaf"], table["box-and-cross"]
    ccw = next(b for b in bounds if b.pattern == "circle-ccw").observability
    spin = next(b for b in bounds if b.pattern == "spin").observability
    numbers: dict[str, Any] = {
        "ship_time_s": ship_time,
        "depth_m": depth,
        "radius_m": radius,
        "pings": {b.pattern: b.n_pings for b in bounds},
        "crlb_sigma": table,
        "condition": {b.pattern: b.observability.condition for b in bounds},
    }
    entry = FigureEntry(
        key="calibration-patterns",
        title="Beyond the paper: which calibration pattern calibrates what",
        caption=(
            "Cramér-Rao bound (1σ) of each calibration parameter (transponder east, north, "
            "depth; misalignment roll, pitch, yaw; sound-speed scale) for every registered "
            "pattern (the vendors' cloverleaf, box with crossing lines and spin included) sailed "
            "for the same ship time by a USV (Dubins turns, 2 m/s, a ping every "
            f"{motion.ping_interval:g} s, 2°/1° roll/pitch wave motion), ray-traced in the Munk "
            "profile with the at-sea measurement model, phase σ of the paper, 20 µs travel "
            "time, 0.02°/0.05° attitude and 2-4 cm GNSS noise."
        ),
        files=files,
        numbers=numbers,
        verdict="new",
        section="Beyond the paper",
        tables=(_pattern_table(table),),
        paper_claim="Not in the paper (no installation errors).",
        finding=(
            f"The circle sailed both ways gives the misalignment to "
            f"{_v(circ['roll [deg]'])}/{_v(circ['pitch [deg]'])}/{_v(circ['yaw [deg]'])}° "
            f"(roll/pitch/yaw) but depth only to {_v(circ['depth [m]'])} m: it sees the "
            "transponder at one elevation, so depth and sound-speed scale are told apart only "
            f"weakly; the box (corners at other ranges) gives {_v(box['depth [m]'])} m and the "
            f"star through the transponder {_v(star['depth [m]'])} m. Sailed in one direction "
            f"the circle cannot observe {'; '.join(' + '.join(g) for g in ccw.unobservable)} "
            f"(rank {ccw.rank} of {len(ccw.names)}): the transponder stays on one side of the "
            "array. A straight line hardly separates roll from the across-track position "
            f"(north to {_v(line['north [m]'])} m): to first order a roll tilt moves the "
            "bearing as an across-track offset does. The vendors' cloverleaf and box with "
            f"crossing lines give depth to {_v(clover['depth [m]'])} and "
            f"{_v(boxx['depth [m]'])} m and yaw to {_v(clover['yaw [deg]'])} and "
            f"{_v(boxx['yaw [deg]'])}°; a spin on the spot alone cannot observe "
            f"{'; '.join(' + '.join(g) for g in spin.unobservable)} (rank {spin.rank} of "
            f"{len(spin.names)}): seen from one place the range and the elevation never change "
            "and the transponder's bearing moves with the yaw misalignment, so a spin checks "
            "the heading against a transponder already known."
        ),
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


def guidance_table(study: GuidanceStudy) -> str:
    """The Markdown table of mean ± SE per policy (docs/guidance.md); one mission: means only."""
    stats = study.stats()
    margin = study.margin()
    n = study.sweep.spec.n_missions
    head = (
        "| guidance / formation | time-mean error [m] | p95 error [m] | PCRLB [m] | fix rate | "
        "longest gap [s] | USV distance [km] | error vs tour/fixed |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for key, s in stats.items():
        m = margin.get(key)
        pm = f" ± {100 * m[1]:.1f} %" if m is not None and n > 1 else ""
        vs = "—" if m is None else f"{100 * m[0]:.1f} %{pm} lower"
        if m is not None and m[0] < 0:
            vs = f"{-100 * m[0]:.1f} %{pm} higher"
        rows.append(
            f"| {key} | {_mean_se(s['error_mean_m'], n)} | {_mean_se(s['error_p95_m'], n)} "
            f"| {_mean_se(s['pcrlb_mean_m'], n)} | {_mean_se(s['fix_rate'], n)} "
            f"| {_mean_se(s['longest_gap_s'], n, digits=0)} "
            f"| {_mean_se(s['usv_distance_m'], n, scale=1e-3, digits=2)} | {vs} |"
        )
    note = "" if n > 1 else "\n(one mission per policy: no standard errors)\n"
    return head + "\n".join(rows) + "\n" + note


def _verdict_text(p: Mapping[str, Any]) -> str:
    """A paired comparison of the time-mean error in words: gain/loss at ≥ 2 SE, else the
    smallest difference this run could resolve."""
    if p["n_missions"] < 2:
        return "one mission: no standard error"
    d, se = p["mean_difference"], p["se_difference"]
    if p["verdict"] == "not resolved":
        return (
            f"not resolved ({d:+.3f} ± {se:.3f} m; resolves ≥ {p['mdd']:.3f} m, "
            f"{100 * p['mdd_fraction']:.1f} %)"
        )
    word = "gain" if p["verdict"] == "lower" else "loss"
    return f"{word}: {d:+.3f} ± {se:.3f} m (≥ {p['threshold_se']:g} SE)"


def _guidance_report_table(
    study: GuidanceStudy, n_missions: int, power: Mapping[str, Any]
) -> Table:
    """The report's table of mean ± SE per policy pair (the rows of :func:`guidance_table`)
    with the paired difference of the time-mean error to tour/fixed and its verdict."""
    stats, margin = study.stats(), study.margin()
    n = study.sweep.spec.n_missions
    rows = []
    for key, s in stats.items():
        m = margin.get(key)
        p = power.get(f"{key} - tour/fixed")
        rows.append(
            (
                key,
                _mean_se(s["error_mean_m"], n),
                _mean_se(s["error_p95_m"], n),
                _mean_se(s["pcrlb_mean_m"], n),
                _mean_se(s["fix_rate"], n),
                _mean_se(s["longest_gap_s"], n, digits=0),
                "—"
                if m is None
                else f"{100 * m[0]:.1f} %" + (f" ± {100 * m[1]:.1f} %" if n > 1 else ""),
                "—" if p is None else _verdict_text(p["error_mean_m"]),
            )
        )
    return Table(
        caption=(
            f"Mean ± standard error over {n_missions} paired missions per policy pair; the "
            "last column is the paired difference of the time-mean error to tour/fixed, a "
            "gain or loss only at ≥ 2 SE"
        ),
        header=(
            "guidance / formation", "time-mean error [m]", "p95 error [m]", "PCRLB [m]",
            "fix rate", "longest gap [s]", "error lower than tour/fixed",
            "paired difference vs tour/fixed",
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
            unres.append(f"{name} (resolves ≥ {q['mdd']:.3f} m, {100 * q['mdd_fraction']:.1f} %)")
        else:
            word = "lower" if q["verdict"] == "lower" else "higher"
            res.append(f"{name} {q['mean_difference']:+.3f} ± {q['se_difference']:.3f} m ({word})")
    if n < 2:
        return "One mission per policy pair: no standard errors, no comparison is resolved."
    alarm = _false_alarm(n)
    return (
        f"With {n} paired missions, resolved at ≥ 2 SE of the paired differences: "
        f"{'; '.join(res) or 'none'}. Not resolved: {'; '.join(unres) or 'none'}. "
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
    numbers = {
        "n_missions": n_missions,
        "mode": mode,
        "stats": stats,
        "margin_vs_tour": margin,
        "power": power,
    }
    info = margin.get("info/fixed", [float("nan"), float("nan")])
    p_info = power.get("info/fixed - tour/fixed", {}).get("error_mean_m")
    said = "" if p_info is None else f" ({_verdict_text(p_info)})"
    more = "" if mode == "full" else " `reproduce --full` runs 20 missions per policy pair."
    entry = FigureEntry(
        key=f"guidance_{name}",
        title=f"Beyond the paper: USV guidance on '{name}'",
        caption=(
            f"Position error vs time (mean over {n_missions} missions ± 2 SE) for the "
            "USV guidance policies tour (the paper's repeated tours), station (the "
            "summed-FIM optimum carried with the formation) and info (receding-horizon "
            "expected information), and one mission's tracks per policy."
        ),
        files=files,
        numbers={"margin_info_vs_tour": info, "n_missions": n_missions, "mode": mode},
        paper_claim="The USV follows a tour passing every AUV at its optimal distance.",
        finding=(
            f"info's time-mean error is {100 * info[0]:.1f} % ± {100 * info[1]:.1f} % "
            f"lower than tour's (paired missions; negative: higher){said}. "
            f"{_power_finding(n_missions, power)}{more}"
        ),
        verdict="new",
        headline=(
            f"'{name}': info guidance {100 * info[0]:.1f} % ± {100 * info[1]:.1f} % "
            f"lower time-mean error than the tour{said}"
        ),
        quantities=tuple(
            Quantity(f"time-mean error, {key}", s["error_mean_m"][0], "m", "measured")
            for key, s in stats.items()
        ),
        tables=(_guidance_report_table(study, n_missions, power),),
        section="Beyond the paper",
    )
    return entry, numbers
