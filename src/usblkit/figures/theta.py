"""lg det J_m against the formation angle θ (Figs. 8 and 9 of [1]).

The paper draws 3-D surfaces over (p, θ), at an angle that hides the ridges at θ = 60°/120°.
Here, for Fig. 8 (m = 3, α₁₂ = α₂₃ = θ): (a) lg det J_m against θ, one line per horizontal
distance p, with θ = 60°, 90° and 120° marked; (b) the same relative to its best θ (the
formation's effect); (c) the angular spread F(θ) that sets that effect (F ≤ m²/4). For Fig. 9
(m = 4, α₁₂ = α₃₄ = 90°, α₁₃ = θ) the lines are flat, F ≡ 4: one panel shows it.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from usblkit.analysis import ThetaSweep
from usblkit.figures._common import (
    DOUBLE_COLUMN,
    MARKERS,
    OKABE_ITO,
    SINGLE_COLUMN,
    new_figure,
    styled,
)

__all__ = ["plot_theta_lines"]

_MARKED_DEG = (60.0, 90.0, 120.0)
_COLORS = tuple(OKABE_ITO[c] for c in ("blue", "vermillion", "green", "orange", "purple", "sky"))
_STYLES = ("-", "--", "-.", ":", "-", "--")


def _lines(ax: Axes, th: np.ndarray, values: np.ndarray, distances: np.ndarray) -> None:
    """One line per horizontal distance: colour, line style and a sparse marker each."""
    every = max(1, th.size // 6)
    for j, p in enumerate(distances):
        ax.plot(th, values[:, j], color=_COLORS[j % 6], ls=_STYLES[j % 6], lw=1.1,
                marker=MARKERS[j % len(MARKERS)], ms=3, mfc="white",
                markevery=(j * every // 4, every), label=f"$p$ = {p:g} m")  # fmt: skip


def _theta_axis(ax: Axes) -> None:
    for deg in _MARKED_DEG:
        ax.axvline(deg, color="0.5", lw=0.6, ls=":")
    ax.set_xlim(0.0, 180.0)
    ax.set_xticks(np.arange(0.0, 181.0, 30.0))
    ax.set_xlabel("formation angle θ [°]")
    ax.grid(True)


@styled
def plot_theta_lines(sweep: ThetaSweep, *, title: str, single: bool | None = None) -> Figure:
    """lg det J_m against θ at each p of ``sweep`` (a handful of distances).

    Three panels (7.0 in): (a) lg det J_m, (b) lg det J_m minus its best over θ, (c) F(θ).
    ``single`` (default: when lg det J_m does not depend on θ, as for Fig. 9): one panel
    (3.4 in), lg det J_m against θ, flat, with its largest range over θ written on it.
    """
    th = np.degrees(sweep.theta)
    m = 3 if sweep.family == "m3" else 4
    effect = float(np.max(np.ptp(sweep.lg_det, axis=0)))
    if single is None:
        single = effect < 1e-9
    p = sweep.horizontal_distance
    label = rf"$\lg(\det J_{m}\;/\;\mathrm{{m}}^{{-4}})$"
    if single:
        fig = new_figure(width=SINGLE_COLUMN, height=3.1)
        ax = fig.subplots()
        _lines(ax, th, sweep.lg_det, p)
        _theta_axis(ax)
        ax.set_ylabel(label)
        levels = np.sort(np.mean(sweep.lg_det, axis=0))
        lo, hi = float(levels[0]), float(levels[-1])
        pad = 0.15 * (hi - lo) + 0.2
        ax.set_ylim(lo - pad, hi + pad)
        edges = np.concatenate([[lo - pad], levels, [hi + pad]])
        k = int(np.argmax(np.diff(edges)))  # the note goes into the widest gap between lines
        ax.text(90.0, 0.5 * (edges[k] + edges[k + 1]),
                f"flat: the largest range over θ is {effect:.1g};\n"
                f"$F$ = {float(np.max(sweep.spread)):g} for every θ",
                ha="center", va="center", fontsize=7,
                bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1.0})  # fmt: skip
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncols=2)
        ax.set_title(title)
        return fig
    fig = new_figure(width=DOUBLE_COLUMN, height=2.9)
    ax_d, ax_r, ax_f = fig.subplots(1, 3, width_ratios=[1.15, 1.15, 1.0])
    _lines(ax_d, th, sweep.lg_det, p)
    _lines(ax_r, th, sweep.lg_det - np.max(sweep.lg_det, axis=0), p)
    ax_r.set_ylabel(rf"$\lg\det J_{m} - \max_\theta \lg\det J_{m}$")
    ax_r.set_title("(b) the formation's effect (0 = best θ)", loc="left")
    ax_r.set_ylim(min(float(ax_r.get_ylim()[0]), -0.05), 0.05)
    ax_d.set_ylabel(label)
    ax_d.set_title(f"(a) $\\lg\\det J_{m}$ at depth $z$ = {sweep.depth:g} m", loc="left")
    ax_d.legend(loc="lower center", ncols=2)
    ax_f.plot(th, sweep.spread, color="k", lw=1.2, ls="-", label="$F(θ)$")
    ax_f.axhline(m * m / 4.0, color=OKABE_ITO["vermillion"], lw=0.9, ls="--",
                 label=f"max $m^2/4$ = {m * m / 4:g}")  # fmt: skip
    ax_f.set_ylim(-0.1, m * m / 4.0 * 1.3)
    ax_f.set_ylabel(r"spread $F = \sum_{i<j}\sin^2\alpha_{ij}$")
    ax_f.set_title("(c) angular spread", loc="left")
    ax_f.legend(loc="lower center")
    for ax in (ax_d, ax_r, ax_f):
        _theta_axis(ax)
    fig.suptitle(title)
    return fig
