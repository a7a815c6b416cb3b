"""Helpers shared by the figure modules: the one style, figure creation and atomic saving.

Every figure of usblkit is drawn in one Matplotlib style, the package's ``usblkit.mplstyle``
(:data:`STYLE`): sized for print at the size it is saved, :data:`DOUBLE_COLUMN` (7.0 in) or
:data:`SINGLE_COLUMN` (3.4 in) wide with no text under 7 pt, the Okabe-Ito palette
(:data:`OKABE_ITO`) paired with line styles and markers so that no series is told apart by
colour alone, and viridis or cividis for maps. A public figure function is decorated with
:func:`styled` (the style is active while it draws, and its tick labels keep it afterwards);
:func:`save_figure` saves under the same style. ``tests/test_figures_print.py`` renders every
figure and checks its width, its smallest font and its colours.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import ParamSpec, TypeVar

import matplotlib.style
from matplotlib import rcParams
from matplotlib.figure import Figure

from usblkit._files import replacing

__all__ = [
    "DOUBLE_COLUMN",
    "MARKERS",
    "OKABE_ITO",
    "SINGLE_COLUMN",
    "STYLE",
    "new_figure",
    "save_figure",
    "styled",
]

#: The package's Matplotlib style file.
STYLE = Path(__file__).with_name("usblkit.mplstyle")
#: Figure widths as saved [in]: a double-column and a single-column figure.
DOUBLE_COLUMN = 7.0
SINGLE_COLUMN = 3.4
#: The Okabe-Ito colours by name (the style's colour cycle is these, from "blue" on, then
#: black); "yellow" is kept out of the cycle (too light for lines on white).
OKABE_ITO = {
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "green": "#009E73",
    "orange": "#E69F00",
    "purple": "#CC79A7",
    "sky": "#56B4E9",
    "black": "#000000",
    "yellow": "#F0E442",
}
#: Marker per series index, paired with the colour cycle (a series has both).
MARKERS = ("o", "s", "^", "D", "v", "P", "X")

_P = ParamSpec("_P")
_R = TypeVar("_R")


def _freeze_ticks(fig: Figure) -> None:
    """Create each axis' first ticks now, under the style: Matplotlib makes ticks lazily (at
    the first draw) from the rcParams of that moment, and later ticks copy the first."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            axis.get_major_ticks()
            axis.get_minor_ticks()
        ax.tick_params(
            which="both", labelsize=rcParams["xtick.labelsize"], width=rcParams["xtick.major.width"]
        )


def styled(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Draw ``fn``'s figure in the package's style (:data:`STYLE`).

    The style is active while ``fn`` runs; the ticks of the returned figure (or of the figure
    of a returned Axes) are made under it too, so the figure keeps the style when it is saved
    or drawn elsewhere.
    """

    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with matplotlib.style.context(STYLE):
            out = fn(*args, **kwargs)
            fig = out if isinstance(out, Figure) else getattr(out, "figure", None)
            if isinstance(fig, Figure):
                _freeze_ticks(fig)
        return out

    return wrapper


def new_figure(*, width: float = DOUBLE_COLUMN, height: float = 3.0) -> Figure:
    """A pyplot-free Figure with a constrained layout, ``width`` x ``height`` [in].

    ``width`` is the size the figure is saved and printed at: :data:`DOUBLE_COLUMN` or
    :data:`SINGLE_COLUMN` for every figure meant for print.
    """
    fig = Figure(figsize=(width, height), layout="constrained")
    fig.set_dpi(100)
    return fig


def save_figure(
    fig: Figure, path: str | os.PathLike[str], *, formats: Iterable[str] | None = None
) -> list[Path]:
    """Save ``fig`` atomically (temporary file + rename).

    ``path`` with a suffix is written in that format; without one, once per entry of
    ``formats`` (default PNG and SVG) with that suffix, in the package's style (PNG at its
    300 dpi). Returns the paths written.

    The figure's layout (constrained: a full draw without rendering before each save) is
    computed by the first save only; the other formats reuse it (the axes are where the first
    format put them, to a fraction of a point), which saves a third of the time of two saves.
    """
    target = Path(path)
    if target.suffix and formats is None:
        targets = [target]
    else:
        stem = target.with_suffix("") if target.suffix else target
        targets = [stem.with_suffix("." + f.lstrip(".")) for f in (formats or ("png", "svg"))]
    written = []
    engine = fig.get_layout_engine()
    with matplotlib.style.context(STYLE):
        for n, t in enumerate(targets):
            written.append(_save_atomic(fig, t, relayout=n == 0 or engine is None))
    return written


def _save_atomic(fig: Figure, t: Path, *, relayout: bool) -> Path:
    """Save into a temporary file next to ``t``, then rename it into place."""
    t.parent.mkdir(parents=True, exist_ok=True)
    with replacing(t, suffix=t.suffix) as tmp:
        _save_one(fig, tmp, t.suffix, relayout=relayout)
    return t


def _save_one(fig: Figure, path: str, suffix: str, *, relayout: bool) -> None:
    """``fig.savefig`` in the format of ``suffix``; without ``relayout``, the layout engine is
    off for this save (the last save's layout is kept) and set back afterwards."""
    fmt, dpi = suffix.lstrip("."), rcParams["savefig.dpi"] if suffix == ".png" else None
    if relayout:
        fig.savefig(path, format=fmt, dpi=dpi)
        return
    engine = fig.get_layout_engine()
    fig.set_layout_engine("none")
    try:
        fig.savefig(path, format=fmt, dpi=dpi)
    finally:
        fig.set_layout_engine(engine)
