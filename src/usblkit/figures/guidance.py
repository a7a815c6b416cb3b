"""Guidance comparison figure: per policy, the missions' RMS error against the PCRLB over time,
and one mission's tracks.

Inputs are :class:`usblkit.sweep.missions.MissionSweepResult` and
:class:`usblkit.mission.MissionResult` objects; nothing here computes a model.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from usblkit.figures._common import DOUBLE_COLUMN, MARKERS, OKABE_ITO, new_figure, styled
from usblkit.mission import MissionResult
from usblkit.sweep.missions import MissionSweepResult

__all__ = ["plot_guidance"]

_FORMATION_COLOR = {"fixed": OKABE_ITO["blue"], "adaptive": OKABE_ITO["vermillion"]}
_FORMATION_STYLE = {"fixed": "-", "adaptive": "--"}
_AUV_COLORS = tuple(OKABE_ITO[c] for c in ("vermillion", "green", "orange", "purple", "sky"))
_AUV_STYLES = ("-", "--", "-.", ":", "-")
#: Minor ticks of the log error axis that get a label [m].
_MINOR = (0.2, 0.5, 2.0, 5.0, 20.0, 50.0)
#: The most points a drawn track keeps (tracks are thinned to this).
TRACK_POINTS = 400


def _rms_band(sq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RMS over missions of a per-step mean square (n, T), and its standard error (delta
    method: SE(mean square) / (2 RMS); 0 for one mission)."""
    ms = sq.mean(axis=0)
    rms = np.sqrt(ms)
    n = sq.shape[0]
    se = sq.std(axis=0, ddof=1) / np.sqrt(n) / (2.0 * np.maximum(rms, 1e-300)) if n > 1 else 0 * rms
    return rms, se


def _error_panel(ax: Axes, sweep: MissionSweepResult, guidance: str) -> None:
    spec = sweep.spec
    dt = float(spec.scenario.mission.time_step)
    for f in spec.formation_policies:
        cols = sweep.select(guidance, f)
        rms, se = _rms_band(cols["error_sq_time_m2"])
        bound = np.sqrt(cols["pcrlb_sq_time_m2"].mean(axis=0))
        t = np.arange(rms.size) * dt / 60.0
        c, ls = _FORMATION_COLOR.get(f, "k"), _FORMATION_STYLE.get(f, "-.")
        ax.fill_between(t, np.maximum(rms - se, 1e-3), rms + se, color=c, alpha=0.2, lw=0)
        ax.plot(t, rms, color=c, ls=ls, lw=1.0)
        ax.plot(t, bound, color=c, ls=":", lw=1.0)
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if v in _MINOR else ""))
    ax.set_title(f"{guidance}", loc="left")
    ax.set_xlabel("time [min]")
    ax.grid(True, which="major")


def _thin(a: np.ndarray) -> np.ndarray:
    return a[:: max(1, -(-a.shape[0] // TRACK_POINTS))]


def _track_panel(ax: Axes, r: MissionResult, guidance: str) -> None:
    """The mission's tracks relative to the formation's centre (mean of the true AUV
    positions), thinned: the AUVs stay near their slots, the USV's path around them shows."""
    centre = r.true_position[:, :, :2].mean(axis=1)
    usv = _thin(r.usv_pose[:, :2] - centre)
    for k in range(len(r.names)):
        rel = _thin(r.true_position[:, k, :2] - centre)
        ax.plot(*rel.T, color=_AUV_COLORS[k % 5], ls=_AUV_STYLES[k % 5], lw=0.8)
        ax.plot(*rel[0], marker=MARKERS[k % len(MARKERS)], color=_AUV_COLORS[k % 5], ms=3.5,
                ls="none")  # fmt: skip
    ax.plot(*usv.T, color="k", lw=0.5, ls="-")
    ax.plot(*usv[0], marker="^", color="k", ms=4, ls="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{guidance}: tracks (one mission)", loc="left")
    ax.set_xlabel("east of the formation centre [m]")
    ax.grid(True)


@styled
def plot_guidance(
    sweep: MissionSweepResult, tracks: Mapping[str, MissionResult], *, title: str = ""
) -> Figure:
    """One column per guidance policy (7.0 in wide).

    Top: the RMS position error over the missions and AUVs against time, ± its standard error
    (shaded; delta method), per formation policy (colour and line style), and the RMS of the
    PCRLB's √trace (dotted): the same statistic, so the error may not fall below it. Bottom: the
    tracks of one mission per guidance (fixed formation) relative to the formation's centre,
    thinned to :data:`TRACK_POINTS` points (USV black, each AUV its colour, line style and
    start marker).
    """
    spec = sweep.spec
    n = max(1, len(spec.guidances))
    fig = new_figure(width=DOUBLE_COLUMN, height=4.9)
    gs = fig.add_gridspec(2, n, height_ratios=[1.0, 1.15])
    top = [fig.add_subplot(gs[0, j]) for j in range(n)]
    for j, g in enumerate(spec.guidances):
        _error_panel(top[j], sweep, g)
        if j:
            top[j].sharey(top[0])
            top[j].tick_params(labelleft=False)
    top[0].set_ylabel("RMS position error [m]")
    for j, (g, r) in enumerate(tracks.items()):
        a = fig.add_subplot(gs[1, j])
        _track_panel(a, r, g)
        if j == 0:
            a.set_ylabel("north of the centre [m]")
    handles = [
        *(
            Line2D([], [], color=_FORMATION_COLOR.get(f, "k"), ls=_FORMATION_STYLE.get(f, "-."),
                   lw=1.0, label=f"RMS error, {f} formation ± SE")
            for f in spec.formation_policies
        ),
        Line2D([], [], color="0.3", ls=":", lw=1.0, label="PCRLB (RMS of √trace)"),
        Line2D([], [], color="k", lw=0.6, ls="-", marker="^", ms=4, label="USV track (▲ start)"),
        Line2D([], [], color="0.4", lw=0.8, ls="-", marker="o", ms=3.5, label="AUV tracks"),
    ]  # fmt: skip
    fig.legend(handles=handles, loc="outside lower center", ncols=3)
    first = spec.scenario.name
    fig.suptitle(title or f"{first}: {spec.n_missions} missions per policy pair")
    return fig
