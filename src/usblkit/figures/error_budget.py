"""Error-budget figure: position error per source as % of slant range (beyond the paper)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from usblkit.error_budget import ErrorBudget
from usblkit.figures._common import DOUBLE_COLUMN, MARKERS, OKABE_ITO, new_figure, styled

__all__ = ["plot_error_budget"]

_COLORS = tuple(OKABE_ITO.values())[:7]
_STYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 1)))


@styled
def plot_error_budget(
    budget: ErrorBudget, *, elevation: float, slant_range: float, title: str = ""
) -> Figure:
    """Two panels: each source's 1σ and the bias of ignoring refraction, as % of S, and the total.

    Panel (a) against slant range at the grid elevation closest to ``elevation`` [rad], panel
    (b) against elevation at the grid slant range closest to ``slant_range`` [m]. Each source
    has its own colour, line style and marker; the bias is the thick dashed black line, the
    total 1σ the wide grey band. Points where a source is undefined (no direct ray: a shadow
    zone, or outside the profile) are left out of its line.
    """
    i = int(np.argmin(np.abs(budget.elevation - elevation)))
    j = int(np.argmin(np.abs(budget.slant_range - slant_range)))
    fig = new_figure(width=DOUBLE_COLUMN, height=3.3)
    ax_s, ax_e = fig.subplots(1, 2, sharey=True)
    pct_sig, pct_bias = budget.percent_sigma, budget.percent_bias
    total = 100.0 * budget.total_sigma / budget.slant_range
    x_e = np.degrees(budget.elevation)
    every_s, every_e = max(1, budget.slant_range.size // 5), max(1, x_e.size // 5)
    k_random = 0
    for k, name in enumerate(budget.sources):
        if name == "refraction ignored":
            style = {"color": "k", "lw": 1.8, "ls": "--"}
            ax_s.plot(budget.slant_range, pct_bias[k, i], label=f"{name} (bias)", **style)
            ax_e.plot(x_e, pct_bias[k, :, j], **style)
            continue
        n = k_random
        k_random += 1
        style = {"color": _COLORS[n % 7], "ls": _STYLES[n % 7], "lw": 1.0,
                 "marker": MARKERS[n % len(MARKERS)], "ms": 3, "mfc": "white"}  # fmt: skip
        ax_s.plot(budget.slant_range, pct_sig[k, i], label=f"{name} (1σ)",
                  markevery=(n % every_s, every_s), **style)  # fmt: skip
        ax_e.plot(x_e, pct_sig[k, :, j], markevery=(n % every_e, every_e), **style)
    band = {"color": "0.55", "lw": 4.5, "alpha": 0.45, "zorder": 1, "ls": "-"}
    ax_s.plot(budget.slant_range, total[i], label="total 1σ, ray-traced fix", **band)
    ax_e.plot(x_e, total[:, j], **band)
    ax_s.set_yscale("log")
    ax_s.set_xlabel("slant range $S$ [m]")
    ax_s.set_ylabel("3-D position error [% of slant range]")
    ax_s.set_title(f"(a) elevation {x_e[i]:.3g}° below the horizontal", loc="left")
    ax_e.set_xlabel("elevation below the horizontal [°]")
    ax_e.set_title(f"(b) slant range {budget.slant_range[j]:.4g} m", loc="left")
    for ax in (ax_s, ax_e):
        ax.grid(True, which="major")
    ax_s.set_ylim(1e-3, None)
    fig.legend(*ax_s.get_legend_handles_labels(), loc="outside lower center", ncols=3)
    if title:
        fig.suptitle(title)
    return fig
