"""The route figure (Fig. 6 of [1]) is built headless and shows what it claims."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.testing import assert_allclose

from usblkit.figures.planning import plot_route
from usblkit.reproduce import paper_example


def test_plot_route_content(tmp_path):
    pb = paper_example()
    route = pb.plan()
    fig = plot_route(route, pb.circles, pb.start, pb.goal)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    # r_k drawn filled + outlined per AUV; r̂_k (dotted) only where smaller than r_k: none here
    assert len(circles) == 2 * len(pb.circles)
    assert_allclose(sorted({c.radius for c in circles}), [3.0, 4.0])
    route_line = max(ax.lines, key=lambda ln: len(ln.get_xdata()))
    xy = np.c_[route_line.get_xdata(), route_line.get_ydata()]
    assert_allclose(xy[0], pb.start[:2], atol=1e-9)
    assert_allclose(xy[-1], pb.goal[:2], atol=1e-6)
    labels = {t.get_text() for t in ax.texts}
    assert {"1", "2", "3"} <= labels
    assert f"{route.length:.2f} m" in " ".join(t.get_text() for t in ax.get_legend().texts)
    out = tmp_path / "route.png"
    fig.savefig(out)
    assert out.stat().st_size > 10_000


def test_plot_route_into_given_axes():
    pb = paper_example()
    route = pb.plan(mode="touch", r_m=5.0)
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_route(route, pb.circles, pb.start, pb.goal, ax=ax) is fig
    # r̂ = 3, 4, 3 < r_k = 5: the dotted r̂ circles are drawn too
    assert sum(isinstance(p, Circle) for p in ax.patches) == 3 * len(pb.circles)
