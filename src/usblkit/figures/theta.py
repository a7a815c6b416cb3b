"""lg det J_m over horizontal distance and formation angle theta (Figs. 8 and 9 of [1])."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from usblkit.analysis import ThetaSweep
from usblkit.figures._common import new_figure

__all__ = ["plot_theta_sweeps"]


def plot_theta_sweeps(close: ThetaSweep, far: ThetaSweep, *, title: str) -> Figure:
    """Four panels as in the paper: (a) 3-D close, (b) 2-D close, (c) 3-D far, (d) 2-D far.

    Parameters
    ----------
    close, far : ThetaSweep
        lg det J_m on a (theta, p) grid for a short and a long range of p.
    title : str
        Figure title.
    """
    fig = new_figure(width=12.0, height=9.5)
    for row, (sweep, label) in enumerate(((close, "closer"), (far, "far"))):
        th = np.degrees(sweep.theta)
        P, TH = np.meshgrid(sweep.horizontal_distance, th)
        ax3 = fig.add_subplot(2, 2, 2 * row + 1, projection="3d")
        ax3.plot_surface(P, TH, sweep.lg_det, cmap="viridis", linewidth=0, antialiased=True)
        ax3.set_xlabel("p [m]")
        ax3.set_ylabel("θ [deg]")
        ax3.set_zlabel(r"$\lg\det J_m$")
        ax3.set_title(f"({'ac'[row]}) three-dimensional, {label} case", fontsize=10)
        ax3.view_init(elev=28, azim=-130)
        ax2 = fig.add_subplot(2, 2, 2 * row + 2)
        finite = sweep.lg_det[np.isfinite(sweep.lg_det)]
        lv = np.asarray(
            MaxNLocator(14).tick_values(float(finite.min()), float(finite.max())), dtype=float
        )
        if lv.size < 2 or np.ptp(finite) < 1e-12:
            lv = np.linspace(float(finite.min()) - 0.5, float(finite.max()) + 0.5, 3)
        cf = ax2.contourf(P, TH, sweep.lg_det, levels=lv, cmap="viridis")
        cl = ax2.contour(
            P, TH, sweep.lg_det, levels=lv, colors="k", linewidths=0.5, linestyles="solid"
        )
        ax2.clabel(cl, fmt="%.2f", fontsize=7)
        fig.colorbar(cf, ax=ax2, label=r"$\lg\det J_m$")
        ax2.set_xlabel("horizontal distance p [m]")
        ax2.set_ylabel("θ [deg]")
        ax2.set_title(
            f"({'bd'[row]}) two-dimensional, {label} case (z = {sweep.depth:g} m)", fontsize=10
        )
    fig.suptitle(title)
    return fig
