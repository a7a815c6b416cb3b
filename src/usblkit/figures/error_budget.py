"""Error-budget figure: position error per source as % of slant range (beyond the paper).

Print size 7.0 in wide, text 7 pt and larger; the sources are told apart by colour (the
Okabe-Ito palette, safe for colour-blind readers) and by marker; points whose value comes
from the Monte Carlo (the linearisation fails there) are drawn hollow, and the shadow and the
depths below the cast are shaded with their own hatching and named.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FormatStrFormatter

from usblkit.error_budget import STATUS, ErrorBudget
from usblkit.figures._common import new_figure, styled

__all__ = ["SOURCE_STYLE", "plot_error_budget"]

#: colour (Okabe-Ito) and marker of each source
SOURCE_STYLE = {
    "phase noise": ("#0072B2", "o"),
    "timing noise": ("#E69F00", "s"),
    "heading": ("#009E73", "^"),
    "roll/pitch": ("#CC79A7", "v"),
    "misalignment residual": ("#D55E00", "D"),
    "sound-speed error": ("#56B4E9", "P"),
    "refraction ignored": ("#000000", "X"),
}
_TOTAL = "0.35"
_NO_FIX = {  # status -> (face colour, hatch, label)
    STATUS.index("shadow"): ("0.85", "////", "shadow: no ray arrives"),
    STATUS.index("out-of-cast"): ("0.55", "xxxx", "below the cast: not modelled"),
}
_FS = 7.0  # the smallest text [pt]


def _line(ax: Axes, x: np.ndarray, y: np.ndarray, mc: np.ndarray, style: dict) -> None:
    """A curve with filled markers where the value is first order, hollow where Monte Carlo."""
    ax.plot(x, y, lw=1.2, color=style["color"], ls=style.get("ls", "-"), zorder=2)
    m = style["marker"]
    ms = 3.2
    ax.plot(x[~mc], y[~mc], ls="none", marker=m, ms=ms, color=style["color"], zorder=3)
    ax.plot(x[mc], y[mc], ls="none", marker=m, ms=ms + 0.8, mfc="white", mew=0.9,
            color=style["color"], zorder=3)  # fmt: skip


def _no_fix_spans(ax: Axes, x: np.ndarray, status: np.ndarray) -> None:
    """Shade the runs of grid points without a fix, half a grid step either side."""
    edges = np.concatenate([[x[0] - (x[1] - x[0]) / 2], (x[1:] + x[:-1]) / 2,
                            [x[-1] + (x[-1] - x[-2]) / 2]])  # fmt: skip
    for code, (face, hatch, _) in _NO_FIX.items():
        step = np.diff(np.concatenate([[0], (status == code).astype(int), [0]]))
        for a, b in zip(np.flatnonzero(step == 1), np.flatnonzero(step == -1), strict=True):
            ax.axvspan(edges[a], edges[b], facecolor=face, hatch=hatch, edgecolor="0.4",
                       lw=0.0, zorder=0)  # fmt: skip


def _panel_lines(
    ax: Axes, x: np.ndarray, budget: ErrorBudget, index: tuple[slice | int, slice | int]
) -> None:
    S = budget.slant_range[index[1]]
    status = budget.status[index]
    pct = budget.percent_sigma[(slice(None), *index)]
    pct_bias = budget.percent_bias[(slice(None), *index)]
    for k, name in enumerate(budget.sources):
        color, marker = SOURCE_STYLE[name]
        mc = ~budget.linear[(k, *index)]
        if name == "refraction ignored":
            _line(ax, x, pct_bias[k], mc, {"color": color, "marker": marker, "ls": "--"})
        else:
            _line(ax, x, pct[k], mc, {"color": color, "marker": marker})
    total = 100.0 * budget.total_sigma[index] / S
    drms = 100.0 * budget.drms[index] / S
    mc_total = status == STATUS.index("monte-carlo")
    ax.plot(x, total, color=_TOTAL, lw=4.0, alpha=0.45, zorder=1)
    ax.plot(x[mc_total], total[mc_total], ls="none", marker="o", ms=5, mfc="white",
            color=_TOTAL, mew=1.0, zorder=1)  # fmt: skip
    ax.plot(x, drms, color=_TOTAL, lw=1.4, ls=":", zorder=1)
    _no_fix_spans(ax, x, status)
    ax.set_yscale("log")
    ax.grid(True, which="major", alpha=0.3, lw=0.5)
    ax.tick_params(labelsize=_FS)


def _grid_map(ax: Axes, budget: ErrorBudget, i: int, j: int, fig: Figure) -> None:
    S, e = budget.slant_range, np.degrees(budget.elevation)
    pct = 100.0 * budget.total_sigma / S
    finite = pct[np.isfinite(pct) & (pct > 0)]
    norm = LogNorm(vmin=float(finite.min()), vmax=float(finite.max())) if finite.size else None
    mesh = ax.pcolormesh(S, e, np.where(np.isfinite(pct) & (pct > 0), pct, np.nan),
                         cmap="cividis", norm=norm, shading="nearest")  # fmt: skip
    for code, (face, hatch, _) in _NO_FIX.items():
        cells = np.ma.masked_where(budget.status != code, np.ones(budget.status.shape))
        ax.pcolor(S, e, cells, cmap=ListedColormap([face]), hatch=hatch, shading="nearest",
                  edgecolor="0.4", lw=0.0)  # fmt: skip
    ia, jb = np.nonzero(budget.status == STATUS.index("monte-carlo"))
    ax.plot(S[jb], e[ia], ls="none", marker="o", ms=2.6, mfc="white", mec="k", mew=0.5)
    ax.axhline(e[i], color="w", lw=0.8, ls="--")
    ax.axvline(S[j], color="w", lw=0.8, ls="--")
    cb = fig.colorbar(mesh, ax=ax, pad=0.02)
    cb.set_label("total 1σ 3-D [% of S]", fontsize=_FS)
    cb.ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    cb.ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    cb.ax.tick_params(which="both", labelsize=_FS)
    ax.set_xlabel("slant range S [m]", fontsize=_FS + 1)
    ax.set_ylabel("elevation [deg]", fontsize=_FS + 1)
    ax.set_title("(c) total on the grid; ○ Monte Carlo", fontsize=_FS + 1)
    ax.tick_params(labelsize=_FS)


def _averaging(ax: Axes, budget: ErrorBudget, i: int, j: int) -> None:
    N = np.logspace(0, 3, 31)
    avg = budget.averaged(N)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("fixes averaged N", fontsize=_FS + 1)
    ax.set_ylabel("error of the mean [m]", fontsize=_FS + 1)
    ax.set_title(
        f"(d) mean of N fixes at S = {budget.slant_range[j]:.0f} m, "
        f"{np.degrees(budget.elevation[i]):.0f}°",
        fontsize=_FS + 1,
    )
    ax.tick_params(labelsize=_FS)
    ax.grid(True, which="major", alpha=0.3, lw=0.5)
    if budget.status[i, j] != STATUS.index("linear"):
        why = {
            "monte-carlo": "the first order fails here\n(values from the Monte Carlo):\n"
            "the mean of N fixes is not modelled",
            "shadow": "no fix here:\nshadow (no ray arrives)",
            "out-of-cast": "no fix here:\nbelow the cast",
        }[STATUS[int(budget.status[i, j])]]
        ax.text(0.5, 0.5, why, transform=ax.transAxes, ha="center", va="center",
                fontsize=_FS + 1)  # fmt: skip
        ax.set_xlim(1, 1000)
        return
    ax.plot(N, avg["sigma_m"][:, i, j], color="k", lw=1.4, label="3-D")
    ax.plot(N, avg["horizontal_sigma_m"][:, i, j], color="k", lw=1.4, ls="--",
            label="horizontal (DRMS)")  # fmt: skip
    noise, bias = budget.noise_sigma[i, j], budget.bias_sigma[i, j]
    ax.plot(N, noise / np.sqrt(N), color=SOURCE_STYLE["phase noise"][0], lw=1.0, ls=":",
            label="noise alone: σ/√N")  # fmt: skip
    ax.axhline(bias, color=SOURCE_STYLE["misalignment residual"][0], lw=1.0, ls="-.",
               label="bias floor, 3-D (misalignment, sound speed)")  # fmt: skip
    ax.legend(fontsize=_FS, loc="lower left", frameon=False)


@styled
def plot_error_budget(
    budget: ErrorBudget, *, elevation: float, slant_range: float, title: str = ""
) -> Figure:
    """Four panels of the budget (7.0 in wide).

    (a) each source's 1σ (solid; bias dashed) as % of S against slant range at the grid
    elevation closest to ``elevation`` [rad]; (b) against elevation at the grid slant range
    closest to ``slant_range`` [m]; in both the total 1σ 3-D (thick grey) and its horizontal
    DRMS (dotted), hollow markers where the value is a Monte Carlo, hatched spans where there
    is no fix; (c) the total on the whole grid with the Monte Carlo points and the spans
    without a fix; (d) the error of the mean of N fixes at the reference point (noise
    averages down, the biases do not).
    """
    i = int(np.argmin(np.abs(budget.elevation - elevation)))
    j = int(np.argmin(np.abs(budget.slant_range - slant_range)))
    fig = new_figure(width=7.0, height=6.9)
    (ax_s, ax_e), (ax_m, ax_n) = fig.subplots(2, 2)
    x_e = np.degrees(budget.elevation)
    _panel_lines(ax_s, budget.slant_range, budget, (i, slice(None)))
    _panel_lines(ax_e, x_e, budget, (slice(None), j))
    ax_s.set_xlabel("slant range S [m]", fontsize=_FS + 1)
    ax_s.set_ylabel("position error [% of S]", fontsize=_FS + 1)
    ax_s.set_title(f"(a) elevation {x_e[i]:.0f}° below the horizontal", fontsize=_FS + 1)
    ax_e.set_xlabel("elevation below the horizontal [deg]", fontsize=_FS + 1)
    ax_e.set_title(f"(b) slant range {budget.slant_range[j]:.0f} m", fontsize=_FS + 1)
    lo = min(a.get_ylim()[0] for a in (ax_s, ax_e))
    hi = max(a.get_ylim()[1] for a in (ax_s, ax_e))
    for ax in (ax_s, ax_e):
        ax.set_ylim(max(lo, 1e-3), hi)
    _grid_map(ax_m, budget, i, j, fig)
    _averaging(ax_n, budget, i, j)
    handles = [
        _legend_line(name, *SOURCE_STYLE[name], ls="--" if budget.kinds[k] == "model" else "-",
                     label=f"{name} ({budget.kinds[k]})")
        for k, name in enumerate(budget.sources)
    ]  # fmt: skip
    handles += [
        _legend_line("", _TOTAL, "", lw=4.0, alpha=0.45, label="total 1σ 3-D, ray-traced fix"),
        _legend_line("", _TOTAL, "", lw=1.4, ls=":", label="total horizontal (DRMS)"),
        _legend_line("", "0.2", "o", ls="none", mfc="white",
                     label="hollow: Monte Carlo (linearisation fails)"),
    ]  # fmt: skip
    handles += [Patch(facecolor=f, hatch=h, edgecolor="0.4", label=lab)
                for f, h, lab in _NO_FIX.values()]  # fmt: skip
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=_FS, frameon=False)
    if title:
        fig.suptitle(title, fontsize=_FS + 2)
    return fig


def _legend_line(name: str, color: str, marker: str, *, label: str, **kw: Any) -> Any:
    from matplotlib.lines import Line2D

    kw.setdefault("lw", 1.2)
    return Line2D([], [], color=color, marker=marker or None, ms=4, label=label, **kw)
