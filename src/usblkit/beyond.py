"""Stages "beyond the paper" that ``reproduce`` runs after the paper's own figures.

Each entry is a :data:`usblkit.reproduce.Stage` (key, progress label, function of a
:class:`~usblkit.reproduce.Context` returning a :class:`~usblkit.reproduce.StageResult`),
so the report shows them with the same layout: figure, headline numbers, the claim and what
we find. Add a stage by appending to :func:`stages`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from usblkit import usbl
from usblkit.error_budget import ILLUSTRATIVE_NOISE, ErrorBudget, error_budget
from usblkit.fisher import SeaNoise
from usblkit.ocean import SoundSpeedProfile
from usblkit.profiles import load_profile
from usblkit.report import FigureEntry
from usblkit.reproduce import Context, Stage, StageResult, save_stage_figure

__all__ = ["refraction_bias", "stage_error_budget", "stages"]


def refraction_bias(
    profile: SoundSpeedProfile,
    *,
    depth: Any,
    horizontal_distance: Any,
    array_depth: float,
    frequency: float,
    spacing: float,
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
    kw: dict[str, Any] = {"frequency": frequency, "spacing": spacing, "profile": profile}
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
    numbers: dict[str, Any] = {
        "profile": budget.profile_name,
        "array_depth_m": budget.array_depth,
        "reference_slant_range_m": slant_range,
        "reference_elevation_deg": math.degrees(elevation),
        **{f"{name} [m]": round(v["bias_m" if name == "refraction ignored" else "sigma_m"], 4)
           for name, v in at.items()},
    }  # fmt: skip
    entry = FigureEntry(
        key=key,
        title=f"Beyond the paper: error budget, {description}",
        caption=(
            "3-D position error of a one-AUV USBL fix (phases + travel time, ray-traced) per "
            "source, as % of slant range: 1σ of phase noise (the paper's σ), timing, heading, "
            "roll/pitch, misalignment residual and a sound-speed offset (propagated through the "
            "exact at-sea Jacobian), and the bias of a straight-ray fix that ignores refraction "
            "(dashed, exact). (a) vs slant range at one elevation, (b) vs elevation at one "
            "slant range; gaps are shadow zones or below the profile."
        ),
        files=files,
        numbers=numbers,
        paper_claim="Not in the paper: straight rays, one sound speed, an array that never moves.",
        finding="",
    )
    return entry, numbers


def stage_error_budget(ctx: Context) -> StageResult:
    """Error budget for the Munk profile and the shallow Baltic CTD cast."""
    sc = ctx.scenario
    noise = SeaNoise(phase=sc.usbl.phase_noise, **ILLUSTRATIVE_NOISE)
    arr: dict[str, Any] = {"frequency": sc.sonar.frequency, "spacing": sc.usbl.spacing}
    n = 12 if ctx.quick else 30
    munk = SoundSpeedProfile.munk()
    b_munk = error_budget(
        slant_range=np.linspace(100.0, 3000.0, n),
        elevation=np.radians(np.linspace(5.0, 90.0, 18 if not ctx.quick else 10)),
        profile=munk, noise=noise, array_depth=5.0, **arr,
    )  # fmt: skip
    e_munk, n_munk = _budget_entry(
        ctx, b_munk, key="error-budget-munk", stem="beyond_error_budget_munk",
        elevation=math.radians(30.0), slant_range=1000.0,
        description="Munk profile, array at 5 m",
    )  # fmt: skip
    bias = refraction_bias(
        munk, depth=800.0, horizontal_distance=[500.0, 1000.0, 2000.0, 3000.0],
        array_depth=0.0, **arr,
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
        f"{sc.usbl.phase_noise:g} rad the phase noise is still the largest random term.",
    )
    baltic = load_profile("baltic-ctd")
    b_balt = error_budget(
        slant_range=np.linspace(20.0, 500.0, n),
        elevation=np.radians(np.linspace(5.0, 90.0, 18 if not ctx.quick else 10)),
        profile=baltic, noise=noise, array_depth=2.0, **arr,
    )  # fmt: skip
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


def _with_finding(entry: FigureEntry, finding: str) -> FigureEntry:
    from dataclasses import replace

    return replace(entry, finding=finding)


def stages() -> list[Stage]:
    """The extra stages, in order."""
    return [("error_budget", "beyond: error budget at sea", stage_error_budget)]
