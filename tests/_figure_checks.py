"""Print-readiness of a Matplotlib figure: its width, its smallest text and its colours.

:func:`print_problems` draws a figure with Agg (under the package's style, as
:func:`usblkit.figures._common.save_figure` saves it) and lists what keeps it from print:

* the width as saved is not one of the two column widths (7.0 in, 3.4 in);
* a visible text is smaller than 7 pt at that size (titles, labels, tick labels, legends,
  contour labels, annotations);
* a line, marker, patch or collection uses a colour outside the Okabe-Ito palette and the
  greys, or a colour map other than viridis or cividis;
* two entries of one legend differ only by colour (same line style, width, marker, marker
  fill and hatch);
* a visible axes (its tick labels, axis labels, title and legend) or a figure legend reaches
  beyond the canvas by more than :data:`EDGE_PX` (a layout squeezed by a legend too wide for
  it: cut labels, a legend running off the page), or the constrained layout gave up (its
  axes would have collapsed to zero).
"""

from __future__ import annotations

import warnings

import matplotlib
import matplotlib.colors as mcolors
import matplotlib.style
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.text import Text

from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, SINGLE_COLUMN, STYLE

MIN_FONT_PT = 7.0
#: How far [px at the saved dpi] an axes' tight box or a legend may reach beyond the canvas
#: (anti-aliasing of an edge; a cut letter is several px).
EDGE_PX = 1.5
_MAPS = ("viridis", "cividis")
_PALETTE = np.array([mcolors.to_rgb(c) for c in OKABE_ITO.values()])
# the colour maps' own colours (a colour bar's extension triangles are patches in them)
_MAP_COLOURS = np.concatenate(
    [matplotlib.colormaps[m](np.linspace(0, 1, 256))[:, :3] for m in _MAPS]
)


def _allowed(rgba: np.ndarray) -> bool:
    """Okabe-Ito, a grey (r = g = b, white and black included) or fully transparent."""
    r, g, b, a = (float(v) for v in rgba)
    if a == 0.0:
        return True
    if max(abs(r - g), abs(g - b)) < 1e-6:
        return True
    known = np.concatenate([_PALETTE, _MAP_COLOURS])
    return bool(np.any(np.all(np.abs(known - (r, g, b)) < 2e-3, axis=1)))


def _visible(artist: object) -> bool:
    a = artist
    while a is not None:
        if hasattr(a, "get_visible") and not a.get_visible():  # type: ignore[attr-defined]
            return False
        a = getattr(a, "axes", None) if a is not getattr(a, "axes", None) else None
    return True


def _legend_style(handle: object) -> tuple:
    if isinstance(handle, Line2D):
        drawn = handle.get_linewidth() > 0 and handle.get_linestyle() not in ("None", "", " ")
        dashes = str(getattr(handle, "_unscaled_dash_pattern", "")) if drawn else "None"
        face = handle.get_markerfacecolor()
        hollow = isinstance(face, str) and face == "none" or mcolors.same_color(face, "white")
        width = round(float(handle.get_linewidth()), 1) if drawn else 0.0
        return (dashes, str(handle.get_marker()), f"{width}/{'open' if hollow else 'full'}")
    if isinstance(handle, Patch):
        return ("patch", str(handle.get_hatch() or ""), str(handle.get_linestyle()))
    return (type(handle).__name__, "", "")


def print_problems(fig: Figure, *, name: str = "figure") -> list[str]:
    """What keeps ``fig`` from print (empty: print-ready); see the module docstring."""
    problems = []
    width = float(fig.get_size_inches()[0])
    if not any(abs(width - w) < 1e-9 for w in (DOUBLE_COLUMN, SINGLE_COLUMN)):
        problems.append(f"{name}: {width:g} in wide (allowed {DOUBLE_COLUMN}, {SINGLE_COLUMN})")
    with matplotlib.style.context(STYLE), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        FigureCanvasAgg(fig).draw()
    for w in caught:  # "constrained_layout not applied because axes sizes collapsed to zero"
        if "constrained_layout" in str(w.message):
            problems.append(f"{name}: {w.message}")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    box = fig.bbox
    for t in fig.findobj(Text):
        if not t.get_visible() or not t.get_text().strip() or not _visible(t):
            continue
        ext = t.get_window_extent()
        if ext.x1 < box.x0 or ext.x0 > box.x1 or ext.y1 < box.y0 or ext.y0 > box.y1:
            continue  # a tick label outside the view is not drawn
        if t.get_fontsize() < MIN_FONT_PT - 1e-9:
            problems.append(f"{name}: {t.get_fontsize():g} pt text {t.get_text()[:40]!r}")
    for artist in fig.findobj(lambda a: isinstance(a, Line2D | Patch | Collection)):
        if not _visible(artist):
            continue
        colours = []
        if isinstance(artist, Line2D):
            colours = [
                artist.get_color(),
                artist.get_markerfacecolor(),
                artist.get_markeredgecolor(),
            ]
        elif isinstance(artist, Patch):
            colours = [artist.get_facecolor(), artist.get_edgecolor()]
        else:
            cmap = artist.get_cmap() if artist.get_array() is not None else None
            if cmap is not None and cmap.name.removesuffix("_r") in _MAPS:
                continue
            if isinstance(cmap, mcolors.ListedColormap):  # contour lines of given colours
                colours = list(cmap.colors)  # type: ignore[arg-type]
            elif cmap is not None:
                problems.append(f"{name}: colour map {cmap.name}")
                continue
            else:
                colours = [*artist.get_facecolor(), *artist.get_edgecolor()]
        for c in colours:
            if isinstance(c, str) and c in ("none", "auto"):
                continue
            rgba = np.asarray(mcolors.to_rgba(c))
            if not _allowed(rgba):
                problems.append(f"{name}: colour {mcolors.to_hex(rgba)} of {type(artist).__name__}")
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [(f"axes {ax.get_title()[:30]!r}", ax.get_tightbbox(renderer)) for ax in fig.axes
             if ax.get_visible()]  # fmt: skip
    boxes += [("figure legend", lg.get_window_extent(renderer)) for lg in fig.legends]
    for what, ext in boxes:
        if ext is None:
            continue
        over = max(box.x0 - ext.x0, ext.x1 - box.x1, box.y0 - ext.y0, ext.y1 - box.y1)
        if over > EDGE_PX:
            problems.append(f"{name}: {what} reaches {over:.0f} px beyond the canvas")
    for legend in fig.findobj(Legend):
        handles = legend.legend_handles
        styles = [_legend_style(h) for h in handles]
        labels = [t.get_text() for t in legend.get_texts()]
        seen: dict[tuple, str] = {}
        for st, lab in zip(styles, labels, strict=False):
            if st in seen:
                problems.append(
                    f"{name}: legend entries {seen[st]!r} and {lab!r} differ by colour only"
                )
            seen.setdefault(st, lab)
    return sorted(set(problems))
