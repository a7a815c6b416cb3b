"""Render the six Dubins words for one pose pair into docs/figures/dubins_words.png.

Run: ``.venv/bin/python docs/figures/make_dubins_words.py``. Turning radius 3 m (the paper's
r_s, §4.1); the goal, 9 m ahead and reversed, is one where all six words exist.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from usblkit.figures._common import save_figure  # noqa: E402
from usblkit.figures.dubins import plot_dubins_words  # noqa: E402

HERE = Path(__file__).resolve().parent


def main() -> None:
    fig = plot_dubins_words((0.0, 0.0, 0.0), (9.0, 1.5, math.pi), 3.0)
    save_figure(fig, HERE / "dubins_words.png")


if __name__ == "__main__":
    main()
