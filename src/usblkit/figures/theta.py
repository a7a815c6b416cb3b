"""lg det J_m against the formation angle θ (Figs. 8 and 9 of [1]).

The paper draws 3-D surfaces over (p, θ), at an angle that hides the ridges at θ = 60°/120°.
Here: (a) lg det J_m against θ, one line per horizontal distance p, with θ = 60°, 90° and 120°
marked; (b) the same relative to its best θ (the formation's effect); (c) the angular
spread F(θ) that sets that effect (F ≤ m²/4). For Fig. 9
(m = 4, α₁₂ = α₃₄ = 90°) the lines are flat, which is the refutation of the paper's claim.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from usblkit.analysis import ThetaSweep
from usblkit.figures._common import new_figure

__all__ = ["plot_theta_lines"]

_MARKED_DEG = (60.0, 90.0, 120.0)


def plot_theta_lines(sweep: ThetaSweep, *, title: str) -> Figure:
    """Two panels: lg det J_m against θ at each p of ``sweep``, and F(θ).

    Parameters
    ----------
    sweep : ThetaSweep
        lg det J_m on a (θ, p) grid; one line per p (a handful of distances).
    title : str
        Figure title.
    """
    th = np.degrees(sweep.theta)
    m = 3 if sweep.family == "m3" else 4
    fig = new_figure(width=14.0, height=4.4)
    ax_d, ax_r, ax_f = fig.subplots(1, 3, width_ratios=[1.2, 1.2, 1.0])
    cmap = matplotlib.colormaps["plasma"]
    n = sweep.horizontal_distance.size
    for j, p in enumerate(sweep.horizontal_distance):
        color = cmap(0.85 * j / max(1, n - 1))
        ax_d.plot(th, sweep.lg_det[:, j], color=color, lw=1.8, label=f"$p$ = {p:g} m")
        rel = sweep.lg_det[:, j] - np.max(sweep.lg_det[:, j])
        ax_r.plot(th, rel, color=color, lw=1.8, label=f"$p$ = {p:g} m")
    ax_r.set_ylabel(rf"$\lg\det J_{m} - \max_\theta \lg\det J_{m}$")
    ax_r.set_title("(b) the formation's effect (0 = best θ)", loc="left", fontsize=10)
    lo_r = float(np.min(ax_r.get_ylim()[0]))
    ax_r.set_ylim(min(lo_r, -0.05), 0.05)
    for ax in (ax_d, ax_r, ax_f):
        for deg in _MARKED_DEG:
            ax.axvline(deg, color="0.5", lw=0.8, ls=":")
        ax.set_xlim(0.0, 180.0)
        ax.set_xticks(np.arange(0.0, 181.0, 30.0))
        ax.set_xlabel("formation angle θ [°]")
        ax.grid(True, alpha=0.3)
    ax_d.set_ylabel(rf"$\lg(\det J_{m}\;/\;\mathrm{{m}}^{{-4}})$")
    ax_d.set_title(
        f"(a) $\\lg\\det J_{m}$ at depth $z$ = {sweep.depth:g} m", loc="left", fontsize=10
    )
    ax_d.legend(fontsize=8, loc="lower center", ncols=2)
    effect = float(np.max(np.ptp(sweep.lg_det, axis=0)))
    if effect < 1e-9:  # flat lines (Fig. 9): say so instead of zooming on rounding noise
        ax_r.set_ylim(-0.5, 0.1)
        ax_r.text(
            0.5,
            0.55,
            f"flat: $\\det J_{m}$ does not depend on θ\n(largest range over θ: {effect:.1g})",
            transform=ax_r.transAxes,
            ha="center",
            fontsize=10,
            color="C3",
        )
    ax_f.plot(th, sweep.spread, color="k", lw=1.8)
    ax_f.axhline(m * m / 4.0, color="C3", lw=1.0, ls="--", label=f"max $m^2/4$ = {m * m / 4:g}")
    ax_f.set_ylim(-0.1, m * m / 4.0 * 1.25)
    ax_f.set_ylabel(r"spread $F = \sum_{i<j}\sin^2\alpha_{ij}$")
    ax_f.set_title("(c) angular spread", loc="left", fontsize=10)
    ax_f.legend(fontsize=8, loc="lower center")
    fig.suptitle(title, fontsize=11)
    return fig
