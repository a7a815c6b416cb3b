"""Recreate Fig. 6 of [1]: the planned USV route of the paper's example (§4.1).

Run as ``.venv/bin/python docs/figures/make_route_figure.py``; writes
``docs/figures/route_paper.png`` (avoid mode, left; touch mode, right).
"""

from __future__ import annotations

from pathlib import Path

from usblkit.figures._common import new_figure, save_figure
from usblkit.figures.planning import plot_route
from usblkit.reproduce import paper_example

OUT = Path(__file__).resolve().parent / "route_paper.png"


def main() -> None:
    pb = paper_example()
    fig = new_figure(width=12.0, height=6.2)
    axes = fig.subplots(1, 2)
    for ax, mode in zip(axes, ("avoid", "touch"), strict=True):
        route = pb.plan(mode=mode)
        plot_route(route, pb.circles, pb.start, pb.goal, ax=ax)
    fig.suptitle(
        "Paper §4.1 example: start (20, 0, 60°), goal (45, 20, 60°), $r_s$ = 3 m", fontsize=11
    )
    save_figure(fig, OUT)
    print(OUT)  # noqa: T201 - a script reports what it wrote


if __name__ == "__main__":
    main()
