"""The Dubins words figure builds under Agg and shows what it claims."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from numpy.testing import assert_allclose  # noqa: E402

from usblkit import dubins  # noqa: E402
from usblkit.figures.dubins import plot_dubins_words  # noqa: E402

START, GOAL, RHO = (0.0, 0.0, 0.0), (9.0, 1.5, math.pi), 3.0  # all six words feasible


def drawn_paths(fig: Figure) -> dict:
    (ax,) = fig.axes
    return {
        line.get_gid().removeprefix("dubins-"): line
        for line in ax.lines
        if (line.get_gid() or "").startswith("dubins-")
    }


def test_six_paths_drawn_shortest_highlighted() -> None:
    fig = plot_dubins_words(START, GOAL, RHO)
    paths = drawn_paths(fig)
    assert sorted(paths) == sorted(dubins.WORDS)
    best = dubins.shortest_path(START, GOAL, turning_radius=RHO)
    widths = {w: line.get_linewidth() for w, line in paths.items()}
    assert max(widths, key=widths.get) == best.word
    assert sum(w == max(widths.values()) for w in widths.values()) == 1
    for word, line in paths.items():
        xy = np.column_stack(line.get_data())
        assert_allclose(xy[0], START[:2], atol=1e-12)
        assert_allclose(xy[-1], GOAL[:2], atol=1e-9 * RHO)
        length = dubins.path(START, GOAL, turning_radius=RHO, word=word).length
        assert f"{length:.2f} m" in line.get_label()
    assert "(shortest)" in paths[best.word].get_label()
    fig.canvas.draw()  # renders without error under Agg


def test_infeasible_words_listed_not_drawn_and_given_axes_used() -> None:
    fig = Figure()
    ax = fig.add_subplot()
    out = plot_dubins_words((0, 0, 0), (30.0, 0.0, 0.0), 1.0, ax=ax)  # CCC need d <= 4 rho
    assert out is fig
    assert sorted(drawn_paths(fig)) == ["LSL", "LSR", "RSL", "RSR"]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "RLR: infeasible" in labels
    assert "LRL: infeasible" in labels
