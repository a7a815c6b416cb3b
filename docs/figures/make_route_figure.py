"""Recreate Fig. 6 of [1]: the planned USV route of the paper's example (§4.1).

Run as ``.venv/bin/python docs/figures/make_route_figure.py``; writes
``docs/figures/route_paper.png`` (avoid mode, left; touch mode, right).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.style

from usblkit.figures._common import DOUBLE_COLUMN, STYLE, new_figure, save_figure
from usblkit.figures.planning import plot_route
from usblkit.reproduce import paper_example

OUT = Path(__file__).resolve().parent / "route_paper.png"


def main() -> None:
    pb = paper_example()
    with matplotlib.style.context(STYLE):  # the package's style for the axes made here
        fig = new_figure(width=DOUBLE_COLUMN, height=4.6)
        axes = fig.subplots(1, 2)
        for ax, mode in zip(axes, ("avoid", "touch"), strict=True):
            route = pb.plan(mode=mode)
            plot_route(route, pb.circles, pb.start, pb.goal, ax=ax)
        fig.suptitle("Paper §4.1 example: start (20, 0, 60°), goal (45, 20, 60°), $r_s$ = 3 m")
    save_figure(fig, OUT)
    print(OUT)  # noqa: T201 - a script reports what it wrote


if __name__ == "__main__":
    main()
