"""Summary figures of a parameter sweep (:mod:`usblkit.sweep`): one per swept pair of axes.

Each figure shows, over the two axes (the other swept axes held at their first value, named in
the title), the paper's bound ε_p = √trace J_m⁻¹ on a log colour scale and, when the sweep ran
the Monte Carlo, the ratio ε̂_p²/bound of the estimator (1 = efficient) on a diverging scale
centred at 1; without Monte Carlo, lg det J_m. A sweep with a single swept axis gets line plots
instead (Monte Carlo points with ±2 standard-error bars).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from matplotlib.colors import LogNorm, TwoSlopeNorm
from matplotlib.figure import Figure

from usblkit.figures._common import new_figure
from usblkit.sweep import AXES, SweepResult

__all__ = ["plot_sweep_line", "plot_sweep_pair", "sweep_figures", "swept_axes"]

_LABELS = {
    "m": "number of AUVs m",
    "alpha_deg": "azimuth step α [deg]",
    "depth_m": "depth z [m]",
    "horizontal_distance_m": "horizontal distance p [m]",
    "phase_noise_rad": "phase noise σ [rad]",
    "timing_noise_s": "timing noise σ_t [s]",
    "estimator": "estimator",
    "samples": "Monte Carlo samples n",
}


def swept_axes(result: SweepResult) -> list[str]:
    """Names of the axes with more than one value."""
    return [a.name for a in result.spec.axes if len(a.values) > 1]


def _coords(result: SweepResult, name: str) -> tuple[np.ndarray, list[str] | None]:
    """Plot positions of an axis' values, and tick labels when they are not plotted as numbers."""
    axis = next(a for a in result.spec.axes if a.name == name)
    if AXES[name].kind == "str":
        return np.arange(len(axis.values), dtype=float), [str(v) for v in axis.values]
    vals = np.asarray(axis.values, dtype=float)
    if len(vals) > 1 and np.all(np.diff(vals) > 0):
        # integer axes (m, samples) get a tick per value, at the value
        return vals, ([f"{v:g}" for v in vals] if AXES[name].kind == "int" else None)
    return np.arange(len(vals), dtype=float), [f"{v:g}" for v in vals]


def _slice(result: SweepResult, column: str, keep: tuple[str, ...]) -> np.ndarray:
    """The column over the ``keep`` axes (in that order), other axes at their first value."""
    grid = result.grid(column)
    names = result.spec.axis_names
    index = tuple(slice(None) if n in keep else 0 for n in names)
    sub = grid[index]
    kept = [n for n in names if n in keep]
    return np.moveaxis(sub, [kept.index(k) for k in keep], list(range(len(keep))))


def _held(result: SweepResult, keep: tuple[str, ...]) -> str:
    held = [f"{a.name} = {a.values[0]}" for a in result.spec.axes if a.name not in keep]
    return ("; held at " + ", ".join(held)) if held else ""


def _set_ticks(ax: object, which: str, coords: np.ndarray, labels: list[str] | None) -> None:
    if labels is None:
        return
    step = max(1, math.ceil(len(coords) / 12))
    idx = np.arange(0, len(coords), step)
    getattr(ax, f"set_{which}ticks")(coords[idx], [labels[i] for i in idx])


def plot_sweep_pair(result: SweepResult, x_axis: str, y_axis: str) -> Figure:
    """Bound ε_p and the Monte Carlo ratio (or lg det J_m) over two swept axes."""
    x, xl = _coords(result, x_axis)
    y, yl = _coords(result, y_axis)
    mc = result.spec.monte_carlo
    fig = new_figure(width=11.0, height=4.6)
    ax_b, ax_r = fig.subplots(1, 2)

    eps = _slice(result, "point_error_bound_m", (y_axis, x_axis))
    pos = eps[np.isfinite(eps) & (eps > 0)]
    norm = LogNorm(vmin=float(pos.min()), vmax=float(pos.max())) if pos.size else None
    if norm is not None and norm.vmin == norm.vmax:
        norm = LogNorm(vmin=float(pos.min()) / 1.01, vmax=float(pos.max()) * 1.01)
    mesh = ax_b.pcolormesh(x, y, eps, shading="nearest", norm=norm, cmap="viridis")
    fig.colorbar(mesh, ax=ax_b, label="bound ε_p = √tr J_m⁻¹ [m]")
    ax_b.set_title("paper's bound (shared 2-D unknown, SPEC §3)", fontsize=10)

    if mc:
        ratio = _slice(result, "mc_ratio", (y_axis, x_axis))
        finite = ratio[np.isfinite(ratio)]
        # clipped at ±0.5: one wild cell (a heavy-tailed estimator) must not wash out the rest
        spread = min(max(float(np.max(np.abs(finite - 1.0))) if finite.size else 0.1, 1e-3), 0.5)
        mesh_r = ax_r.pcolormesh(
            x,
            y,
            ratio,
            shading="nearest",
            cmap="RdBu_r",
            norm=TwoSlopeNorm(vcenter=1.0, vmin=1.0 - spread, vmax=1.0 + spread),
        )
        fig.colorbar(mesh_r, ax=ax_r, label="Monte Carlo ε̂_p² / its bound [-]", extend="both")
        se = _slice(result, "mc_ratio_se", (y_axis, x_axis))
        ax_r.set_title(
            f"estimator efficiency (median SE of ratio {float(np.nanmedian(se)):.2g})", fontsize=10
        )
    else:
        ld = _slice(result, "log10_det_fim_per_m4", (y_axis, x_axis))
        mesh_r = ax_r.pcolormesh(x, y, ld, shading="nearest", cmap="magma")
        fig.colorbar(mesh_r, ax=ax_r, label="lg det J_m [lg(1/m⁴)]")
        ax_r.set_title("lg det J_m (Figs. 5, 8, 9 of the paper)", fontsize=10)

    for ax in (ax_b, ax_r):
        ax.set_xlabel(_LABELS[x_axis])
        ax.set_ylabel(_LABELS[y_axis])
        _set_ticks(ax, "x", x, xl)
        _set_ticks(ax, "y", y, yl)
    fig.suptitle(
        f"Sweep {result.spec.name}: {y_axis} × {x_axis}{_held(result, (y_axis, x_axis))}",
        fontsize=11,
    )
    return fig


def plot_sweep_line(result: SweepResult, axis: str) -> Figure:
    """Bound ε_p (and Monte Carlo ε̂_p ± 2 SE) and lg det J_m along one swept axis."""
    x, xl = _coords(result, axis)
    fig = new_figure(width=11.0, height=4.4)
    ax_e, ax_d = fig.subplots(1, 2)
    eps = _slice(result, "point_error_bound_m", (axis,))
    ax_e.plot(x, eps, "-", color="C0", lw=2, label="bound ε_p = √tr J_m⁻¹ (shared unknown)")
    if result.spec.monte_carlo:
        mc_eps = _slice(result, "mc_point_error_m", (axis,))
        se_sq = _slice(result, "mc_point_error_sq_se_m2", (axis,))
        own = np.sqrt(_slice(result, "mc_bound_m2", (axis,)))
        ax_e.plot(x, own, "--", color="C2", lw=1.2, label="the estimator's own bound")
        ax_e.errorbar(
            x,
            mc_eps,
            yerr=2.0 * se_sq / (2.0 * mc_eps),
            fmt="o",
            color="C3",
            ms=4,
            capsize=2,
            label="Monte Carlo ε̂_p ± 2 SE",
        )
    ax_e.set_yscale("log")
    ax_e.set_ylabel("point error [m]")
    ax_e.legend(fontsize=8)
    ax_d.plot(x, _slice(result, "log10_det_fim_per_m4", (axis,)), "-", color="C1", lw=2)
    ax_d.set_ylabel("lg det J_m [lg(1/m⁴)]")
    for ax in (ax_e, ax_d):
        ax.set_xlabel(_LABELS[axis])
        ax.grid(True, alpha=0.3)
        _set_ticks(ax, "x", x, xl)
    fig.suptitle(f"Sweep {result.spec.name}: {axis}{_held(result, (axis,))}", fontsize=11)
    return fig


def sweep_figures(result: SweepResult) -> dict[str, Figure]:
    """Figures keyed by a file stem: ``sweep_<y>__<x>`` per swept pair, or one line figure."""
    names = swept_axes(result)
    if len(names) == 1:
        return {f"sweep_{names[0]}": plot_sweep_line(result, names[0])}
    figs = {}
    for y_axis, x_axis in itertools.combinations(names, 2):
        figs[f"sweep_{y_axis}__{x_axis}"] = plot_sweep_pair(result, x_axis, y_axis)
    return figs
