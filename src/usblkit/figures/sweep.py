"""Summary figures of a parameter sweep (:mod:`usblkit.sweep`): one per swept pair of axes.

Each figure shows, over the two axes (the other swept axes held at their first value, named in
the title), the paper's bound ε_p = √trace J_m⁻¹ on a log colour scale and, when the sweep ran
the Monte Carlo, the ratio ε̂_p²/bound of the estimator (1 = efficient) on a fixed diverging scale
(0.5 … 1.5) centred at 1, cells more than 2 standard errors from 1 hatched and failed samples
written in their cell; without Monte Carlo, lg det J_m. Every axis is categorical (one cell
per swept value). A sweep with a single swept axis gets line plots
instead (Monte Carlo points with ±2 standard-error bars).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import ScalarFormatter

from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, new_figure, styled
from usblkit.sweep import AXES, SweepResult, SweepSpec

__all__ = [
    "plot_sweep_line",
    "plot_sweep_pair",
    "sweep_figure_axes",
    "sweep_figures",
    "swept_axes",
]

_LABELS = {
    "m": "number of AUVs $m$",
    "alpha_deg": r"azimuth step $\alpha$ [°]",
    "depth_m": "depth $z$ [m]",
    "horizontal_distance_m": "horizontal distance $p$ [m]",
    "phase_noise_rad": r"phase noise $\sigma$ [rad]",
    "timing_noise_s": r"timing noise $\sigma_t$ [s]",
    "estimator": "estimator",
    "samples": "Monte Carlo samples $n$",
}
#: short symbols for "held at" notes: (symbol, unit)
_SYMBOLS = {
    "m": ("$m$", ""),
    "alpha_deg": (r"$\alpha$", "°"),
    "depth_m": ("$z$", " m"),
    "horizontal_distance_m": ("$p$", " m"),
    "phase_noise_rad": (r"$\sigma$", " rad"),
    "timing_noise_s": (r"$\sigma_t$", " s"),
    "estimator": ("estimator", ""),
    "samples": ("$n$", ""),
}
#: the ratio colour scale is fixed, so two sweeps' figures compare at a glance
RATIO_RANGE = (0.5, 1.5)


def swept_axes(result: SweepResult) -> list[str]:
    """Names of the axes with more than one value."""
    return [a.name for a in result.spec.axes if len(a.values) > 1]


def _coords(result: SweepResult, name: str) -> tuple[np.ndarray, list[str]]:
    """Categorical plot positions 0 … n − 1 of an axis' values, and their tick labels.

    Every axis is drawn as categories: a sweep samples a few values (depth ∈ {400, 800}), and
    drawing cells as continuous blocks between midpoints would invent values in between.
    """
    axis = next(a for a in result.spec.axes if a.name == name)
    if AXES[name].kind == "str":
        labels = [str(v) for v in axis.values]
    else:
        labels = [f"{float(v):g}" for v in axis.values]
    return np.arange(len(axis.values), dtype=float), labels


def _line_coords(result: SweepResult, name: str) -> tuple[np.ndarray, list[str] | None]:
    """x of a line plot: the values themselves for a numeric axis, categories for text."""
    axis = next(a for a in result.spec.axes if a.name == name)
    if AXES[name].kind == "str":
        return _coords(result, name)
    return np.asarray(axis.values, dtype=float), None


def _slice(result: SweepResult, column: str, keep: tuple[str, ...]) -> np.ndarray:
    """The column over the ``keep`` axes (in that order), other axes at their first value."""
    grid = result.grid(column)
    names = result.spec.axis_names
    index = tuple(slice(None) if n in keep else 0 for n in names)
    sub = grid[index]
    kept = [n for n in names if n in keep]
    return np.moveaxis(sub, [kept.index(k) for k in keep], list(range(len(keep))))


def _held(result: SweepResult, keep: tuple[str, ...]) -> str:
    held = []
    for a in result.spec.axes:
        if a.name in keep:
            continue
        sym, unit = _SYMBOLS.get(a.name, (a.name, ""))
        v = a.values[0]
        held.append(f"{sym} = {v:g}{unit}" if isinstance(v, int | float) else f"{sym} = {v}")
    return ("; held at " + ", ".join(held)) if held else ""


def _set_ticks(ax: object, which: str, coords: np.ndarray, labels: list[str]) -> None:
    step = max(1, math.ceil(len(coords) / 12))
    idx = np.arange(0, len(coords), step)
    getattr(ax, f"set_{which}ticks")(coords[idx], [labels[i] for i in idx])


def _mark_cells(ax: Axes, x: np.ndarray, y: np.ndarray, flag: np.ndarray, **kw: Any) -> int:
    """Hatch the (y, x) cells where ``flag`` is true; returns how many."""
    n = 0
    for i, j in zip(*np.nonzero(flag), strict=True):
        ax.add_patch(Rectangle((x[j] - 0.5, y[i] - 0.5), 1.0, 1.0, fill=False, lw=0, **kw))
        n += 1
    return n


def _ratio_panel(
    fig: Figure, ax: Axes, result: SweepResult, keep: tuple[str, str], x: np.ndarray, y: np.ndarray
) -> None:
    """Monte Carlo ratio on a fixed diverging scale; cells > 2 SE from 1 hatched; failures."""
    ratio = _slice(result, "mc_ratio", keep)
    se = _slice(result, "mc_ratio_se", keep)
    mesh = ax.pcolormesh(
        x,
        y,
        ratio,
        shading="nearest",
        cmap="cividis",  # colour-blind safe; 1 (efficient) is its middle
        norm=TwoSlopeNorm(vcenter=1.0, vmin=RATIO_RANGE[0], vmax=RATIO_RANGE[1]),
    )
    fig.colorbar(
        mesh, ax=ax, label=r"$\hat\varepsilon_p^2\,/\,$bound$^2$ (1 = efficient)", extend="both"
    )
    with np.errstate(invalid="ignore"):
        off = np.abs(ratio - 1.0) > 2.0 * se
    n_off = _mark_cells(ax, x, y, off, hatch="///", edgecolor="k")
    failed = _slice(result, "mc_n_failed", keep)
    few = ratio.size <= 48  # room to write each cell's value
    for i, j in np.ndindex(ratio.shape):
        lines = [f"{ratio[i, j]:.2f}±{se[i, j]:.2f}"] if few and np.isfinite(ratio[i, j]) else []
        if failed[i, j] > 0:
            lines.append(f"{int(failed[i, j])} failed")
        if lines:
            ax.text(
                float(x[j]), float(y[i]), "\n".join(lines), ha="center", va="center", fontsize=7
            )
    total = int(np.nansum(failed))
    ax.set_title(
        f"estimator efficiency: {n_off} of {ratio.size} cells > 2 SE from 1 (hatched); "
        f"failed samples: {total}",
    )


@styled
def plot_sweep_pair(result: SweepResult, x_axis: str, y_axis: str) -> Figure:
    """Bound ε_p and the Monte Carlo ratio (or lg det J_m) over two swept axes."""
    x, xl = _coords(result, x_axis)
    y, yl = _coords(result, y_axis)
    keep = (y_axis, x_axis)
    fig = new_figure(width=DOUBLE_COLUMN, height=3.2)
    ax_b, ax_r = fig.subplots(1, 2)

    eps = _slice(result, "point_error_bound_m", keep)
    pos = eps[np.isfinite(eps) & (eps > 0)]
    norm = LogNorm(vmin=float(pos.min()), vmax=float(pos.max())) if pos.size else None
    if norm is not None and norm.vmin == norm.vmax:
        norm = LogNorm(vmin=float(pos.min()) / 1.01, vmax=float(pos.max()) * 1.01)
    mesh = ax_b.pcolormesh(x, y, eps, shading="nearest", norm=norm, cmap="viridis")
    cb = fig.colorbar(
        mesh, ax=ax_b, label=r"bound $\varepsilon_p = \sqrt{\mathrm{tr}\,J_m^{-1}}$ [m]"
    )
    cb.ax.yaxis.set_major_formatter(ScalarFormatter())
    cb.ax.yaxis.set_minor_formatter(ScalarFormatter())
    ax_b.set_title("Cramér-Rao bound (shared 2-D unknown)")

    if result.spec.monte_carlo:
        _ratio_panel(fig, ax_r, result, keep, x, y)
    else:
        ld = _slice(result, "log10_det_fim_per_m4", keep)
        mesh_r = ax_r.pcolormesh(x, y, ld, shading="nearest", cmap="cividis")
        fig.colorbar(mesh_r, ax=ax_r, label=r"$\lg(\det J_m\;/\;\mathrm{m}^{-4})$")
        ax_r.set_title(r"$\lg\det J_m$ (Figs. 5, 8, 9 of the paper)")

    for ax in (ax_b, ax_r):
        ax.set_xlabel(_LABELS[x_axis])
        ax.set_ylabel(_LABELS[y_axis])
        _set_ticks(ax, "x", x, xl)
        _set_ticks(ax, "y", y, yl)
    fig.suptitle(
        f"Sweep {result.spec.name}: {_LABELS[y_axis]} × {_LABELS[x_axis]}{_held(result, keep)}",
    )
    return fig


@styled
def plot_sweep_line(result: SweepResult, axis: str) -> Figure:
    """Bound ε_p (and Monte Carlo ε̂_p ± 2 SE) and lg det J_m along one swept axis."""
    x, xl = _line_coords(result, axis)
    fig = new_figure(width=DOUBLE_COLUMN, height=3.0)
    ax_e, ax_d = fig.subplots(1, 2)
    eps = _slice(result, "point_error_bound_m", (axis,))
    ax_e.plot(
        x,
        eps,
        "o-",
        color=OKABE_ITO["blue"],
        lw=1.4,
        ms=3.5,
        label=r"bound $\sqrt{\mathrm{tr}\,J_m^{-1}}$ (shared unknown)",
    )
    if result.spec.monte_carlo:
        mc_eps = _slice(result, "mc_point_error_m", (axis,))
        se_sq = _slice(result, "mc_point_error_sq_se_m2", (axis,))
        own = np.sqrt(_slice(result, "mc_bound_m2", (axis,)))
        failed = _slice(result, "mc_n_failed", (axis,))
        ax_e.plot(x, own, "--", color=OKABE_ITO["green"], lw=1.0, label="the estimator's own bound")
        ax_e.errorbar(
            x,
            mc_eps,
            yerr=2.0 * se_sq / (2.0 * mc_eps),
            fmt="s",
            color=OKABE_ITO["vermillion"],
            mfc="white",
            ms=3.5,
            capsize=2,
            label=r"Monte Carlo $\hat\varepsilon_p$ ± 2 SE",
        )
        for xi, yi, nf in zip(x, mc_eps, failed, strict=True):
            if nf > 0:
                ax_e.annotate(
                    f"{int(nf)} failed",
                    (xi, yi),
                    xytext=(0, 8),
                    textcoords="offset points",
                    fontsize=7,
                    ha="center",
                )
        ax_e.set_title(f"{int(np.nansum(failed))} failed samples in total")
    ax_e.set_yscale("log")
    ax_e.set_ylabel(r"point error $\varepsilon_p$ [m]")
    ax_e.legend()
    ax_d.plot(x, _slice(result, "log10_det_fim_per_m4", (axis,)), "D-", color=OKABE_ITO["orange"],
              lw=1.4, ms=3.5)  # fmt: skip
    ax_d.set_ylabel(r"$\lg(\det J_m\;/\;\mathrm{m}^{-4})$")
    for ax in (ax_e, ax_d):
        ax.set_xlabel(_LABELS[axis])
        ax.grid(True)
        if xl is not None:
            _set_ticks(ax, "x", x, xl)
    fig.suptitle(f"Sweep {result.spec.name}: {_LABELS[axis]}{_held(result, (axis,))}")
    return fig


def sweep_figure_axes(spec: SweepSpec) -> dict[str, tuple[str, ...]]:
    """The figures of a sweep by file stem, before it runs: ``sweep_<y>__<x>`` → ``(y, x)``
    per swept pair of axes, or ``sweep_<x>`` → ``(x,)`` for a single swept axis (the CLI checks
    these names against ``--out`` before any work)."""
    names = [a.name for a in spec.axes if len(a.values) > 1]
    if len(names) == 1:
        return {f"sweep_{names[0]}": (names[0],)}
    return {f"sweep_{y}__{x}": (y, x) for y, x in itertools.combinations(names, 2)}


def sweep_figures(result: SweepResult) -> dict[str, Figure]:
    """Figures keyed by a file stem (:func:`sweep_figure_axes`): a map per swept pair, or one
    line figure."""
    return {
        stem: plot_sweep_line(result, axes[0]) if len(axes) == 1
        else plot_sweep_pair(result, axes[1], axes[0])
        for stem, axes in sweep_figure_axes(result.spec).items()
    }  # fmt: skip
