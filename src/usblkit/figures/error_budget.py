"""Error-budget figure: position error per source as % of slant range (beyond the paper)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from usblkit.error_budget import ErrorBudget
from usblkit.figures._common import new_figure

__all__ = ["plot_error_budget"]


def plot_error_budget(
    budget: ErrorBudget, *, elevation: float, slant_range: float, title: str = ""
) -> Figure:
    """Two panels: each source's 1σ (solid) and bias (dashed) as % of S, and the total.

    (a) against slant range at the grid elevation closest to ``elevation`` [rad];
    (b) against elevation at the grid slant range closest to ``slant_range`` [m].
    """
    i = int(np.argmin(np.abs(budget.elevation - elevation)))
    j = int(np.argmin(np.abs(budget.slant_range - slant_range)))
    fig = new_figure(width=12.0, height=4.8)
    ax_s, ax_e = fig.subplots(1, 2, sharey=True)
    pct_sig, pct_bias = budget.percent_sigma, budget.percent_bias
    total = 100.0 * budget.total_sigma / budget.slant_range
    x_e = np.degrees(budget.elevation)
    for k, name in enumerate(budget.sources):
        color = f"C{k}"
        if name == "refraction ignored":
            ax_s.plot(
                budget.slant_range, pct_bias[k, i], "--", color=color, lw=2, label=f"{name} (bias)"
            )
            ax_e.plot(x_e, pct_bias[k, :, j], "--", color=color, lw=2)
            continue
        ax_s.plot(budget.slant_range, pct_sig[k, i], color=color, lw=1.5, label=f"{name} (1σ)")
        ax_e.plot(x_e, pct_sig[k, :, j], color=color, lw=1.5)
    ax_s.plot(budget.slant_range, total[i], color="0.3", lw=5, alpha=0.45, zorder=1,
              label="total 1σ, ray-traced fix")  # fmt: skip
    ax_e.plot(x_e, total[:, j], color="0.3", lw=5, alpha=0.45, zorder=1)
    ax_s.set_yscale("log")
    ax_s.set_xlabel("slant range S [m]")
    ax_s.set_ylabel("3-D position error [% of slant range]")
    ax_s.set_title(f"(a) elevation {x_e[i]:.0f}° below the horizontal", fontsize=10)
    ax_e.set_xlabel("elevation below the horizontal [deg]")
    ax_e.set_title(f"(b) slant range {budget.slant_range[j]:.0f} m", fontsize=10)
    for ax in (ax_s, ax_e):
        ax.grid(True, which="major", alpha=0.3)
    ax_s.set_ylim(1e-3, None)
    fig.legend(*ax_s.get_legend_handles_labels(), loc="outside right center", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
