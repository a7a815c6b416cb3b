"""Guidance comparison figure: error vs time per policy, and one mission's tracks per policy.

Inputs are :class:`usblkit.sweep.missions.MissionSweepResult` and
:class:`usblkit.mission.MissionResult` objects; nothing here computes a model.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from usblkit.figures._common import new_figure
from usblkit.mission import MissionResult
from usblkit.sweep.missions import MissionSweepResult

__all__ = ["plot_guidance"]

_POLICY_COLOR = {"tour": "tab:blue", "station": "tab:green", "info": "tab:red"}
_AUV_COLORS = ["tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def plot_guidance(
    sweep: MissionSweepResult, tracks: Mapping[str, MissionResult], *, title: str = ""
) -> Figure:
    """Top: position error (mean over AUVs) vs time, mean over missions ± 2 SE, per policy
    (solid: fixed formation, dashed: adaptive). Bottom: the tracks of one mission per policy
    (USV in black, true AUV tracks in colour, fixed formation)."""
    spec = sweep.spec
    fig = new_figure(width=4.2 * max(3, len(tracks)), height=8.0)
    n = max(1, len(tracks))
    gs = fig.add_gridspec(2, n, height_ratios=[1.0, 1.25])
    ax = fig.add_subplot(gs[0, :])
    for g in spec.guidances:
        for f in spec.formation_policies:
            e = sweep.select(g, f)["error_time_m"]  # (n_missions, T)
            t = np.arange(e.shape[1])
            dt = float(spec.scenario.mission.time_step)
            mean = e.mean(axis=0)
            se = e.std(axis=0, ddof=1) / np.sqrt(e.shape[0]) if e.shape[0] > 1 else 0 * mean
            ls = "-" if f == "fixed" else "--"
            color = _POLICY_COLOR.get(g, "k")
            ax.plot(t * dt / 60.0, mean, color=color, ls=ls, lw=1.2, label=f"{g} ({f})")
            lo = np.maximum(mean - 2 * se, 0.0)
            ax.fill_between(t * dt / 60.0, lo, mean + 2 * se, color=color, alpha=0.12)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("position error, mean over AUVs [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(ncol=3, fontsize=8)
    ax.set_title(title or f"{spec.scenario.name}: {spec.n_missions} missions per policy")
    for j, (g, r) in enumerate(tracks.items()):
        a = fig.add_subplot(gs[1, j])
        for k, name in enumerate(r.names):
            a.plot(*r.true_position[:, k, :2].T, color=_AUV_COLORS[k % 6], lw=1.0, label=name)
        a.plot(r.usv_pose[:, 0], r.usv_pose[:, 1], color="k", lw=0.5, label="USV")
        a.plot(*r.usv_pose[0, :2], marker="^", color="k", ls="none")
        err = float(np.hypot(*np.moveaxis(r.position_error, -1, 0)).mean())
        a.set_title(f"{g}: mean error {err:.2f} m", fontsize=9)
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel("east [m]")
        if j == 0:
            a.set_ylabel("north [m]")
            a.legend(fontsize=7, loc="best")
        a.grid(True, alpha=0.3)
    return fig
