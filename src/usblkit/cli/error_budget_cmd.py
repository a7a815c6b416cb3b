"""``usblkit error-budget``: USBL position error per source vs slant range and elevation."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli._options import (
    ArrayDepthOpt,
    PhaseNoiseOpt,
    ProfileOpt,
    check_number,
    given,
    number,
    opt,
)
from usblkit.cli._progress import working

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

EB_FILES = ("error_budget.png", "error_budget.svg", "error_budget.csv", "error_budget.json")


def _noise(sc: Scenario) -> Any:
    from usblkit.error_budget import ILLUSTRATIVE_NOISE
    from usblkit.usbl import MeasurementNoise

    sea = sc.noise()
    return MeasurementNoise(
        phase=sea.phase, **{k: getattr(sea, k) or v for k, v in ILLUSTRATIVE_NOISE.items()}
    )


def _data(sc: Scenario, budget: Any, at: Any, noise: Any, ref: dict[str, float],
          provenance: dict[str, Any], array_depth_m: float,
          profile: str) -> dict[str, Any]:  # fmt: skip
    return {
        "scenario": sc.name,
        "profile": profile,
        "noise": noise.display(),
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


def _m(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.3g} m" if abs(v) >= 1e-6 else "0 m"  # below a micrometre: round-off


def _pct(v: float, S: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{100.0 * v / S:.3g}" if abs(v) >= 1e-6 else "0"


def _share(v: dict[str, Any], key: str = "monte_carlo_no_solution_share") -> str:
    share = v.get(key, math.nan)
    return f"{100.0 * share:.3g} %" if math.isfinite(share) else "-"


def _table(sc: Scenario, data: dict[str, Any]) -> None:
    at, ref = data["at_reference_point"], data["reference_point"]
    S = at["slant_range_m"]
    title = (
        f"USBL error budget ({sc.name}, {data['profile']}) at S = {ref['slant_range_m']:g} m, "
        f"{ref['elevation_deg']:g}° below the horizontal"
    )
    headers = ("source", "kind", "1σ 3-D", "% of S", "horiz.", "no fix")
    if at["status"] == "shadow":
        rows = [("no fix", "", "-", "-", "-", "100 %")]
        caption = "shadow: no direct ray from the array reaches the AUV at this point"
        c.print_table(title, rows, headers=headers, caption=caption)
        return
    rows = []
    first = []
    for name, v in at["sources"].items():
        if v["kind"] == "model":
            rows.append((name, "model", _m(v["bias_m"]), _pct(v["bias_m"], S),
                         _m(v["horizontal_bias_m"]), "-"))  # fmt: skip
            continue
        if v["value_from"] != "first order":
            first.append(f"{name} {_m(v['linear_sigma_m'])}")
        rows.append((name, v["kind"], _m(v["sigma_m"]), _pct(v["sigma_m"], S),
                     _m(v["horizontal_sigma_m"]), _share(v)))  # fmt: skip
    t = at["totals"]
    rows.append(("noise total", "noise", _m(t["noise_sigma_m"]), _pct(t["noise_sigma_m"], S),
                 "", ""))  # fmt: skip
    rows.append(("bias total", "bias", _m(t["bias_sigma_m"]), _pct(t["bias_sigma_m"], S),
                 "", ""))  # fmt: skip
    rows.append(("total", "", _m(t["sigma_m"]), _pct(t["sigma_m"], S), _m(t["drms_m"]),
                 _share(t)))  # fmt: skip
    avg = at["mean_of_n_fixes"]
    lines = [
        "Noise is redrawn every ping, the biases stay for a mission; refraction ignored: the "
        "exact bias of a straight-ray processor (not in the total).",
        f"Total: ray-traced fix; DRMS {_m(t['drms_m'])}, 2DRMS {_m(t['twice_drms_m'])} "
        "(horizontal).",
    ]
    if at["status"] == "linear":
        means = ", ".join(
            f"{n:g}: {_m(s)}" for n, s in zip(avg["n_fixes"][1:], avg["sigma_m"][1:], strict=True)
        )
        lines.append(f"Mean of N fixes (3-D): {means}; the biases do not average down "
                     f"(floor {_m(avg['bias_floor_m'])}).")  # fmt: skip
    else:
        check = data["budget"]["check"]
        lines.append(
            f"The first order fails here: values from a Monte Carlo of "
            f"{check['monte_carlo_samples']} draws per source (RMS of the fixes with a "
            f"solution); first order (not valid): {'; '.join(first)}. The mean of N fixes is "
            "not modelled here."
        )
    c.print_table(title, rows, headers=headers, caption="\n".join(lines))


def _check_reference(ssp: Any, depth: float, ref: dict[str, float], za: float) -> None:
    """Refuse a reference point below the profile (its numbers would not exist)."""
    if depth > ssp.depth[-1]:
        raise ValueError(
            f"--slant-range-m {ref['slant_range_m']:g} at --elevation-deg "
            f"{ref['elevation_deg']:g} puts the AUV at {depth:.6g} m (array at {za:g} m), below "
            f"the sound-speed profile {ssp.name} ({ssp.depth[0]:g}-{ssp.depth[-1]:g} m): "
            f"choose a point above {ssp.depth[-1]:g} m or a profile that reaches {depth:.6g} m"
        )


@c.guarded
def error_budget_cmd(
    scenario: c.ScenarioOpt = "paper",
    profile: ProfileOpt = None,
    array_depth_m: ArrayDepthOpt = None,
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
        float, number("Largest slant range", 10.0, 20000.0, "m", 3000.0)
    ] = 3000.0,
    elevation_deg: Annotated[
        float, number("Elevation of panel (a) and the table", 0.0, 90.0, "deg", 30.0, lo_open=True)
    ] = 30.0,
    slant_range_m: Annotated[
        float, number("Slant range of panel (b) and the table", 0.0, 20000.0, "m", 1000.0)
    ] = 1000.0,
    mc_samples: Annotated[
        int,
        number(
            "Monte Carlo draws per source at each grid point where the linearisation fails",
            100,
            20000,
            "draws",
            500,
        ),
    ] = 500,
    linearity_tolerance: Annotated[
        float,
        number("Largest nonlinearity for the first-order value", 0.0, 1.0, "1", 0.07, lo_open=True),
    ] = 0.07,
    fmt: c.FormatOpt = c.OutputFormat.table,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Also write the figure (.png, .svg or .pdf).")
    ] = None,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    seed: c.SeedOpt = None,
) -> None:
    """Position error per source (1σ noise, biases), 3-D and horizontal, also as % of S.

    Each source's σ is the option's, else the scenario's at-sea key when it is set (> 0),
    else an illustrative survey-grade value (usblkit.error_budget.ILLUSTRATIVE_NOISE). Where
    the first order does not hold (low elevations) the value is a Monte Carlo's.
    """
    sc = c.scenario_with(scenario, given(error_budget_cmd, locals()))
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    check_number("--slant-range-m", slant_range_m, 0.0, max_slant_range_m, "m", lo_open=True)
    ssp = sc.sound_speed_profile()
    if array_depth_m is not None:
        check_number("--array-depth-m", array_depth_m, 0.0, float(ssp.depth[-1]),
                     "m (the profile's depths)")  # fmt: skip
    plot_target = c.prepare_plot(plot)
    run = c.Run.prepare("error-budget", out, force=force, files=EB_FILES)

    import numpy as np

    from usblkit.error_budget import LinearityCheck, MonteCarloTooLarge, error_budget

    noise, inst = _noise(sc), sc.installation()
    if array_depth_m is None:
        array_depth_m = inst.nominal_array_depth
    slant = np.linspace(max_slant_range_m / 30.0, max_slant_range_m, 30)
    elev = np.radians(np.arange(5.0, 90.1, 5.0))
    ref = {"slant_range_m": slant_range_m, "elevation_deg": elevation_deg}
    Sr = float(slant[np.argmin(np.abs(slant - slant_range_m))])
    er = float(elev[np.argmin(np.abs(elev - math.radians(elevation_deg)))])
    _check_reference(ssp, array_depth_m + Sr * math.sin(er), ref, array_depth_m)
    seed_value = sc.montecarlo.seed if seed is None else seed
    from usblkit import budget as cost

    per_fix = cost.error_budget_cost(fixes=1.0, layers=ssp.n_layers).seconds
    limit = None if force else int(cost.DEFAULT_LIMIT_S / per_fix)
    check = LinearityCheck(tolerance=linearity_tolerance, samples=mc_samples, seed=seed_value,
                           max_fixes=limit)  # fmt: skip
    try:
        with working("computing the error budget", unit="fixes") as progress:
            budget = error_budget(
                slant_range=slant, elevation=elev, profile=ssp, noise=noise, array=sc.array(),
                array_depth=array_depth_m, installation=inst, check=check, progress=progress,
            )  # fmt: skip
    except MonteCarloTooLarge as exc:  # the work of the check is done: refuse the rest
        cost.check(cost.error_budget_cost(fixes=exc.fixes, layers=ssp.n_layers))
        raise
    at = budget.at(slant_range=slant_range_m, elevation=math.radians(elevation_deg))
    prov = run.provenance(sc, seed=seed_value)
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
