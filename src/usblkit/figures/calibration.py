"""Calibration figures: residuals before/after, pattern comparison, Monte Carlo vs CRLB."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from usblkit._types import FloatArray
from usblkit.calibration import (
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    CalibrationQuality,
    CalibrationResult,
    PatternBound,
)
from usblkit.calibration.quality import SECTORS
from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, SINGLE_COLUMN, new_figure, styled

__all__ = ["plot_mc_consistency", "plot_pattern_comparison", "plot_quality", "plot_residuals"]

_UNITS = dict(zip(PARAMETER_NAMES, PARAMETER_UNITS, strict=True))


def _display(name: str) -> tuple[float, str]:
    """Factor and unit for showing a parameter: angles in degrees, the scale in ppm."""
    unit = _UNITS[name]
    if unit == "rad":
        return 180.0 / math.pi, "deg"
    if unit == "1":
        return 1e6, "ppm"
    return 1.0, unit


@styled
def plot_residuals(result: CalibrationResult, *, title: str = "") -> Figure:
    """Residuals y - h per ping vs the transponder's bearing, before and after calibration.

    Three panels: the two phase differences [mrad] and the travel time [µs]; grey = the
    nominal installation (zero misalignment, s = 1) at the starting point, colour = the
    estimate.
    """
    fig = new_figure(width=DOUBLE_COLUMN, height=2.8)
    axes = fig.subplots(1, 3, sharex=True)
    b = np.degrees(np.mod(result.bearing, 2 * math.pi))
    labels = ("Δφ_x residual [mrad]", "Δφ_y residual [mrad]", "travel-time residual [µs]")
    scale = (1e3, 1e3, 1e6)
    for k, ax in enumerate(axes):
        ax.plot(b, scale[k] * result.residuals_before[:, k], "x", ms=2, mew=0.5, color="0.6",
                ls="none", label="before (nominal installation)")  # fmt: skip
        ax.plot(b, scale[k] * result.residuals_after[:, k], ".", ms=2, color=OKABE_ITO["blue"],
                ls="none", label="after (estimate)")  # fmt: skip
        ax.set_ylabel(labels[k])
        ax.set_xlim(0.0, 360.0)
        ax.grid(True)
    axes[0].legend(loc="best", markerscale=3)
    fig.supxlabel("transponder bearing from the vessel [deg, counter-clockwise from east]")
    fig.suptitle(title or f"Calibration residuals, {result.n_pings} pings")
    return fig


#: colour (Okabe-Ito, safe for colour-blind readers) and marker of each compass sector
_SECTOR_COLORS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#000000",
                  "#999933")  # fmt: skip
_SECTOR_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
_SECTOR_STYLE: dict[str, tuple[str, str]] = {
    s: (c, m) for s, c, m in zip(SECTORS, _SECTOR_COLORS, _SECTOR_MARKERS, strict=True)
}
_FS = 7.0  # the smallest text [pt]


@styled
def plot_quality(quality: CalibrationQuality, *, title: str = "") -> Figure:
    """The calibration's quality by heading cluster (7.0 in wide, text >= 7 pt).

    (a) Plan view of the per-ping fixes of the transponder minus the estimate: grey with the
    nominal installation (before), coloured by the vessel's heading sector after the
    calibration. (b) Per sector, the horizontal offset of its mean fix from the estimate,
    before (hollow) and after (filled): the same everywhere when the installation is right.
    (c) The whitened residuals after the calibration against the standard normal density.
    """
    fig = new_figure(width=7.0, height=3.3)
    ax_p, ax_s, ax_z = fig.subplots(1, 3, width_ratios=(1.15, 1.0, 1.0))
    b, a = quality.fixes_before, quality.fixes_after
    ax_p.plot(b[:, 0], b[:, 1], ".", ms=1.5, color="0.7", label="before", zorder=1)
    for k in np.unique(quality.sector):  # eight sectors at most
        color, marker = _SECTOR_STYLE[SECTORS[k]]
        on = quality.sector == k
        ax_p.plot(a[on, 0], a[on, 1], ls="none", marker=marker, ms=2.2, color=color,
                  label=SECTORS[k], zorder=2)  # fmt: skip
    ax_p.plot(0.0, 0.0, "k+", ms=8, mew=1.2, zorder=3)
    ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.set_xlabel("fix − estimate, east [m]", fontsize=_FS + 1)
    ax_p.set_ylabel("north [m]", fontsize=_FS + 1)
    ax_p.set_title("(a) per-ping fixes", fontsize=_FS + 1)
    fig.legend(*ax_p.get_legend_handles_labels(), loc="outside lower center", ncol=9,
               fontsize=_FS, markerscale=2, frameon=False, handletextpad=0.2,
               columnspacing=0.8, title="per-ping fixes: before, and after by heading sector",
               title_fontsize=_FS)  # fmt: skip
    x = np.arange(len(quality.clusters))
    for i, c in enumerate(quality.clusters):
        color, marker = _SECTOR_STYLE[c.name]
        ax_s.plot(i, c.horizontal_offset_before, ls="none", marker=marker, ms=6, mfc="white",
                  color=color)  # fmt: skip
        ax_s.plot(i, c.horizontal_offset_after, ls="none", marker=marker, ms=6, color=color)
    ax_s.set_yscale("log")
    ax_s.set_xticks(x, [c.name for c in quality.clusters])
    ax_s.set_xlabel("vessel heading sector", fontsize=_FS + 1)
    ax_s.set_ylabel("horizontal offset of the mean fix [m]", fontsize=_FS + 1)
    ax_s.set_title("(b) hollow before, filled after", fontsize=_FS + 1)
    z = quality.whitened.ravel()
    lim = max(4.0, float(np.max(np.abs(z))))
    r = quality.residuals
    ax_z.hist(z, bins=np.linspace(-lim, lim, 41), density=True, color="#0072B2", alpha=0.6,
              label=f"|z| > 3: {100 * r.share_beyond_3:.2g} %")  # fmt: skip
    u = np.linspace(-lim, lim, 200)
    ax_z.plot(u, np.exp(-0.5 * u * u) / math.sqrt(2 * math.pi), "k-", lw=1.0,
              label="N(0, 1): 0.27 %")  # fmt: skip
    ax_z.set_title("(c) whitened residuals after", fontsize=_FS + 1)
    ax_z.set_xlabel("whitened residual z", fontsize=_FS + 1)
    ax_z.legend(fontsize=_FS, frameon=False, loc="upper right")
    for ax in (ax_p, ax_s, ax_z):
        ax.tick_params(labelsize=_FS)
        ax.grid(alpha=0.3, lw=0.5)
    if title:
        fig.suptitle(title, fontsize=_FS + 2)
    return fig


@styled
def plot_pattern_comparison(bounds: Sequence[PatternBound], *, title: str = "") -> Figure:
    """CRLB 1σ of each parameter per pattern (same ship time), one panel per parameter.

    Horizontal bars on a log axis, the patterns named on the left of each row of panels (so
    no bar is told apart by its colour); a parameter that a pattern cannot observe (in an
    unseen combination of its Fisher information, :attr:`PatternBound.bounds`) is marked
    "unobservable" on its bar's row, and the combinations are listed in the last panel.
    """
    names = bounds[0].names
    n = len(names)
    cols = min(n + 1, 4)
    rows = math.ceil((n + 1) / cols)
    fig = new_figure(width=DOUBLE_COLUMN, height=0.35 + rows * (0.5 + 0.17 * len(bounds)))
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    labels = [b.pattern for b in bounds]
    y = np.arange(len(bounds))[::-1]
    for k, name in enumerate(names):
        ax = axes[k]
        f, unit = _display(name)
        vals = np.array([f * b.sigma[k] for b in bounds])
        finite = np.isfinite(vals)
        lo = float(np.min(vals[finite])) / 3.0 if np.any(finite) else 1.0
        top = float(np.max(vals[finite])) * 3.0 if np.any(finite) else 10.0
        ax.barh(y[finite], vals[finite] - lo, left=lo, height=0.7, color=OKABE_ITO["blue"])
        for i in np.flatnonzero(~finite):
            ax.text(lo * 1.1, y[i], "unobservable", ha="left", va="center", fontsize=7,
                    color=OKABE_ITO["vermillion"])  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlim(lo, top)
        if math.log10(top / lo) < 2.0:  # under two decades: label 1, 2 and 5 of each
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_yticks(y, labels if k % cols == 0 else [""] * len(labels))
        ax.set_ylim(-0.6, len(bounds) - 0.4)
        ax.set_title(f"{name.replace('_', ' ')} [{unit}]")
        ax.grid(axis="x")
    notes = [
        f"{b.pattern}: {words}"
        for b in bounds
        for words in (b.bounds.combinations if b.information is not None else ())
    ]
    key = axes[n]
    key.axis("off")
    key.text(0.0, 1.0, "unobservable combinations\n(null space of the information):\n"
             + ("\n".join(notes) if notes else "none"), transform=key.transAxes, ha="left",
             va="top", fontsize=7, wrap=True)  # fmt: skip
    for ax in axes[n + 1 :]:
        ax.set_visible(False)
    b0 = bounds[0]
    fig.suptitle(title or f"CRLB 1σ per pattern, same ship time {b0.ship_time:.0f} s")
    return fig


@styled
def plot_mc_consistency(
    names: Sequence[str], ratio: FloatArray, standard_error: FloatArray, *, title: str = ""
) -> Figure:
    """Monte Carlo variance / CRLB per parameter with ±4 SE bars (1 = efficient)."""
    fig = new_figure(width=SINGLE_COLUMN, height=2.6)
    ax = fig.subplots()
    x = np.arange(len(names))
    ax.errorbar(x, ratio, yerr=4.0 * np.asarray(standard_error), fmt="o", capsize=3, ms=3.5,
                color=OKABE_ITO["blue"], label="MC variance / CRLB (±4 SE)")  # fmt: skip
    ax.axhline(1.0, color="0.3", lw=1)
    ax.set_xticks(x, list(names), rotation=30, ha="right")
    ax.set_ylabel("variance ratio")
    ax.grid(True)
    ax.legend(loc="best")
    ax.set_title("\n".join(textwrap.wrap(title, 52)))  # a single column: wrap a long title
    return fig
