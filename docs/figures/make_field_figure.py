"""The field chain of docs/field.md in one figure.

Run as ``.venv/bin/python docs/figures/make_field_figure.py``; writes
``docs/figures/field.png`` (7 in wide, the package's print style): (a) the paper's route
(§4.1) as autopilot waypoints with a 1 m and a 0.1 m chord tolerance, read back from the QGC
WPL file; (b) a simulated mission (the paper's preset, AUVs following the formation without
task circles) logged as NMEA (``$PSIMSSB`` + GNSS) and post-processed as ``usblkit track``
does, AUV 1 on longitude/latitude; (c) its position error over time: raw fixes, filter,
smoother, with the 2 sqrt(tr P) of filter and smoother.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from usblkit import geodesy, mission, planning, tracking
from usblkit.cli._field import LOG_START, log_rng
from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, new_figure, save_figure, styled
from usblkit.formats import fieldlog, mavlink, missionlog
from usblkit.formats.logwriter import LogSettings
from usblkit.formats.waypoints import route_waypoints
from usblkit.scenario import load_scenario

OUT = Path(__file__).resolve().parent / "field.png"
ORIGIN = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)


def _wpl_xy(text: str) -> np.ndarray:
    rows = [line.split("\t") for line in text.splitlines()[1:]]
    ll = np.array([[float(r[8]), float(r[9])] for r in rows if r[3] == "16"])
    return geodesy.enu_from_geodetic(
        np.radians(ll[:, 0]), np.radians(ll[:, 1]), 0.0, origin=ORIGIN
    )[:, :2]


@styled
def field_figure() -> Figure:
    """The three panels (module docstring), in the package's print style."""
    fig = new_figure(width=DOUBLE_COLUMN, height=6.6)  # the print style: 7 in, text >= 7 pt
    grid = fig.add_gridspec(2, 2, height_ratios=[1.15, 1.0])
    ax_r, ax_m = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_e = fig.add_subplot(grid[1, :])
    # (a) route -> waypoints -> WPL -> back
    route = planning.paper_example().plan()
    dense = route.sample(0.02)
    ax_r.plot(dense[:, 0], dense[:, 1], color="k", lw=2.2, alpha=0.35, label="Dubins route")
    for tol, style, colour in ((1.0, "o-", "blue"), (0.1, ".-", "orange")):
        wp = route_waypoints(route.legs, chord_tolerance=tol)
        enu = np.column_stack([wp.xy, np.zeros(len(wp))])
        text = mavlink.qgc_wpl(geodesy.geodetic_from_enu(enu, origin=ORIGIN)[:, :2], speed=2.0)
        xy = _wpl_xy(text)
        ax_r.plot(xy[:, 0], xy[:, 1], style, ms=3.5, lw=0.9, color=OKABE_ITO[colour],
                  label=f"WPL, {tol:g} m: {len(xy)} pts")  # fmt: skip
    for x, y, r in planning.paper_example().circles:
        ax_r.add_patch(Circle((x, y), r, fill=False, lw=0.6))
    ax_r.set_aspect("equal")
    ax_r.set_xlabel("east [m]")
    ax_r.set_ylabel("north [m]")
    ax_r.set_title("(a) route → autopilot waypoints")
    ax_r.legend(fontsize=7, loc="lower right")
    # (b), (c) mission -> NMEA log -> track
    # AUVs following the formation at constant velocity (no task circles): the tracker's model
    sc = load_scenario("paper").with_overrides(
        {"mission.duration_s": 1200.0, "mission.circle_radius_m": 0.0}
    )
    seed = 0
    res = mission.simulate_scenario(sc, seed=seed)
    rng = log_rng(seed)
    fx = missionlog.mission_fixes(res, array=sc.array(), range_noise=None, rng=rng)
    settings = LogSettings("nmea", LOG_START, corrupt_fraction=missionlog.CORRUPT_FRACTION)
    lines = missionlog.mission_log(
        res, fx, settings=settings, origin=ORIGIN, usv_speed=sc.usv.speed, rng=rng
    )
    log = fieldlog.read_log(lines, fmt="nmea")
    series, _, _, usv = fieldlog.usbl_fixes(log, origin=ORIGIN)
    q = 0.0
    tr = tracking.track_series(series[:1], acceleration_psd=q)[0]
    m = fx.auv == 0
    tt = tr.time - LOG_START.timestamp()
    truth = np.column_stack([np.interp(tt, fx.time[m], fx.true_xy[m, j]) for j in (0, 1)])

    def lonlat(xy: np.ndarray) -> np.ndarray:
        llh = geodesy.geodetic_from_enu(np.column_stack([xy, np.zeros(len(xy))]), origin=ORIGIN)
        return np.degrees(llh[:, [1, 0]])

    win = tt < 100.0  # the first 100 s
    g_win = log.gnss_time - LOG_START.timestamp() < 100.0
    ax_m.plot(*lonlat(usv[g_win]).T, color="0.65", lw=0.6, label="USV (GGA)")
    ax_m.plot(*lonlat(tr.fixes[win]).T, ".", ms=4, color=OKABE_ITO["blue"], label="$PSIMSSB fixes")
    ax_m.plot(*lonlat(truth[win]).T, color="k", lw=1.0, label="AUV 1 truth")
    ax_m.plot(*lonlat(tr.filtered[win, :2]).T, color=OKABE_ITO["blue"], lw=0.8, label="filtered")
    ax_m.plot(*lonlat(tr.smoothed[win, :2]).T, color=OKABE_ITO["vermillion"], lw=1.4,
              label="smoothed")  # fmt: skip
    ax_m.set_xlabel("longitude [°]")
    ax_m.set_ylabel("latitude [°]")
    ax_m.set_aspect(1.0 / math.cos(ORIGIN.latitude))
    ax_m.ticklabel_format(useOffset=False)
    ax_m.tick_params(axis="x", labelrotation=30, labelsize=7)
    ax_m.tick_params(axis="y", labelsize=7)
    ax_m.set_title("(b) NMEA log → usblkit track, first 100 s")
    ax_m.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncols=3)
    t_min = tt / 60.0
    for est, label, kw in (
        (tr.fixes, "fix", {"ls": "none", "marker": ".", "ms": 2.5, "color": "0.6"}),
        (tr.filtered[:, :2], "filter", {"lw": 0.8, "color": OKABE_ITO["blue"]}),
        (tr.smoothed[:, :2], "smoother", {"lw": 1.4, "color": OKABE_ITO["vermillion"]}),
    ):
        err = np.hypot(*(est - truth).T)
        ax_e.plot(t_min, err, label=f"{label}: RMS {math.sqrt(np.mean(err**2)):.2f} m", **kw)
    for cov, color, ls, label in (
        (tr.filtered_covariance, OKABE_ITO["blue"], "--", "filter"),
        (tr.smoothed_covariance, OKABE_ITO["vermillion"], "-.", "smoother"),
    ):
        rms_sigma = np.sqrt(np.trace(cov[:, :2, :2], axis1=1, axis2=2))
        ax_e.plot(t_min, 2 * rms_sigma, color=color, ls=ls, lw=0.8, label=f"{label} 2√tr P")
    ax_e.set_xlabel("time [min]")
    ax_e.set_ylabel("horizontal position error [m]")
    ax_e.set_ylim(0, 10.0)
    ax_e.grid(True, lw=0.3)
    ax_e.legend(fontsize=7, loc="upper right")
    ax_e.set_title(
        f"(c) AUV 1 at 800 m depth, 0.5 m/s; fixes σ ≈ {np.median(tr.sigma):.1f} m; q = {q:g}",
    )
    return fig


def main() -> None:
    save_figure(field_figure(), OUT)
    print(OUT)  # noqa: T201 - a script reports what it wrote


if __name__ == "__main__":
    main()
