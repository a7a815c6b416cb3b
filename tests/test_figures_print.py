"""Every figure of usblkit, rendered and checked for print (tests/_figure_checks.py).

The report's figures are the ones ``reproduce --quick`` saved in the session's run (kept by
``tests/conftest.py``); the others are drawn here from small inputs. Each must be 7.0 in or
3.4 in wide as saved, with no text under 7 pt, in the Okabe-Ito palette (or viridis /
cividis), no two legend entries told apart by colour alone. The mission GIF is a screen
animation (1280 px wide, tests/test_figures_mission.py), not a print figure.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from usblkit import analysis, formation
from usblkit.figures._common import DOUBLE_COLUMN, SINGLE_COLUMN

sys.path.insert(0, str(Path(__file__).parent))
from _figure_checks import MIN_FONT_PT, print_problems  # noqa: E402
from conftest import REPORT_FIGURES  # noqa: E402

#: The report's figures (file stems) in a ``--quick`` run.
REPORT_STEMS = (
    "link_budget", "fig3_formations", "fig5_fim_maps", "fig6_route", "fig7_montecarlo",
    "fig8_theta_m3", "fig9_theta_m4", "beyond_rays_munk", "beyond_error_budget_munk",
    "beyond_rays_baltic", "beyond_error_budget_baltic", "beyond_calibration_patterns",
    "guidance_survey",
)  # fmt: skip


@pytest.mark.parametrize("stem", REPORT_STEMS)
def test_report_figure_is_print_ready(reproduce_quick: Path, stem: str) -> None:
    fig = REPORT_FIGURES[stem]
    assert print_problems(fig, name=stem) == []
    # as saved: the PNG is the width at the style's 300 dpi
    width_px = mpimg.imread(reproduce_quick / f"{stem}.png").shape[1]
    assert width_px in (round(DOUBLE_COLUMN * 300), round(SINGLE_COLUMN * 300)), width_px


def test_every_report_figure_is_checked(reproduce_quick: Path) -> None:
    assert sorted(p.stem for p in reproduce_quick.glob("*.png")) == sorted(REPORT_STEMS)


def _fim_map(paper_array_sigma: dict) -> object:
    from usblkit.figures.fim import plot_fim_map

    mp = analysis.fim_map(formation.optimal_azimuths(3), max_distance=3000.0, max_depth=1000.0,
                          n_points=31, **paper_array_sigma)  # fmt: skip
    return plot_fim_map(mp.horizontal_distance, mp.depth, mp.lg_det, title="m = 3").figure


def _dubins(_: dict) -> object:
    from usblkit.figures.dubins import plot_dubins_words

    return plot_dubins_words((0.0, 0.0, 0.0), (8.0, 3.0, math.pi / 2), 2.0)


def _link(_: dict) -> object:
    from dataclasses import replace

    from usblkit.figures.link_budget import plot_link_budget
    from usblkit.scenario import load_scenario

    link = replace(load_scenario("paper").link_budget(), source_level=190.0, bandwidth=1e3)
    return plot_link_budget(link)  # its default overlays


def _mc(_: dict) -> object:
    from usblkit.figures.calibration import plot_mc_consistency

    return plot_mc_consistency(["east", "north", "yaw"], np.array([1.0, 0.9, 1.1]),
                               np.full(3, 0.05), title="t")  # fmt: skip


def _residuals(_: dict) -> object:
    from usblkit.calibration import (
        CalibrationState,
        CalibrationTruth,
        RunSetup,
        calibrate,
        pattern_track,
        simulate_run,
    )  # fmt: skip
    from usblkit.figures.calibration import plot_residuals
    from usblkit.profiles import load_profile

    setup = RunSetup(frequency=10e3, spacing=0.04, profile=load_profile("baltic-ctd"),
                     lever_arm=(0.0, 0.0, -3.0), transponder_depth=90.0)  # fmt: skip
    truth = CalibrationState((0.0, 0.0, 90.0), misalignment=(0.01, 0.0, 0.03))
    track = pattern_track("circle-both-ways", radius=100.0, turning_radius=15.0)
    rec = simulate_run(track, truth=CalibrationTruth(truth), setup=setup,
                       rng=np.random.default_rng(0))  # fmt: skip
    return plot_residuals(calibrate(rec))


def _mission(_: dict) -> object:
    from usblkit import mission
    from usblkit.figures.mission import plot_mission
    from usblkit.scenario import load_scenario

    sc = load_scenario("paper").with_overrides({"mission.duration_s": 60.0})
    return plot_mission(mission.simulate_scenario(sc, seed=1), title="t")


def _mission_stops(_: dict) -> object:
    """The formation's path ends in the mission (a line and a fourth legend entry): the
    legend that squeezed the lower panels off the canvas."""
    from usblkit import mission
    from usblkit.figures.mission import plot_mission
    from usblkit.scenario import load_scenario

    path = {"mission.waypoints_east_m": [0.0, 20.0], "mission.waypoints_north_m": [0.0, 0.0]}
    sc = load_scenario("paper").with_overrides({"mission.duration_s": 90.0, **path})
    return plot_mission(mission.simulate_scenario(sc, seed=1), title="t")


def _formations(_: dict) -> object:
    from usblkit.figures.fim import plot_formations

    return plot_formations(title="t", horizontal_distance=500.0, depth=800.0)


OTHER_FIGURES = {
    "fim-map (one map)": _fim_map,
    "dubins words": _dubins,
    "link budget (other overlays)": _link,
    "calibration Monte Carlo": _mc,
    "calibration residuals": _residuals,
    "mission": _mission,
    "mission (the formation stops)": _mission_stops,
    "formations (defaults)": _formations,
}


@pytest.mark.parametrize("name", list(OTHER_FIGURES))
def test_other_figure_is_print_ready(name: str, paper_array_sigma: dict) -> None:
    fig = OTHER_FIGURES[name](dict(paper_array_sigma))
    assert print_problems(fig, name=name) == []


def test_styled_figures_keep_their_style_drawn_outside_it(paper_array_sigma: dict) -> None:
    """Matplotlib makes tick labels at the first draw from the rcParams of that moment: a
    styled figure drawn with the user's defaults (10 pt) still has 7 pt tick labels."""
    fig = _fim_map(dict(paper_array_sigma))
    FigureCanvasAgg(fig).draw()  # no style context here
    sizes = {
        t.get_fontsize() for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()
    }
    assert sizes == {7.0}
    assert min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text()) >= MIN_FONT_PT


def test_the_checks_catch_a_figure_that_is_not_print_ready() -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 4.0))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1], color="tab:red", label="a")
    ax.plot([0, 1], [1, 0], color="tab:green", label="b")
    ax.legend(fontsize=6)
    problems = print_problems(fig)
    assert any("12 in wide" in p for p in problems)
    assert any("6 pt text" in p for p in problems)
    assert any("colour #d62728" in p for p in problems)
    assert any("differ by colour only" in p for p in problems)


def test_the_checks_catch_a_layout_squeezed_off_the_canvas(paper_array_sigma: dict) -> None:
    """The mission figure as it was: the fix-rate legend inside the TDMA panel in one row of
    four ~40-character entries, which the constrained layout made room for by pushing the
    lower panels off the left edge of the page."""
    fig = _mission_stops(dict(paper_array_sigma))
    assert print_problems(fig, name="as now") == []
    legend = fig.legends[0]
    handles, labels = legend.legend_handles, [t.get_text() for t in legend.get_texts()]
    legend.remove()
    fig.axes[-1].legend(handles, labels, loc="upper left", ncols=4, markerscale=2)
    problems = print_problems(fig, name="as it was")
    squeezed = [p for p in problems if "TDMA" in p and "beyond the canvas" in p or "collapsed" in p]
    assert squeezed, problems
