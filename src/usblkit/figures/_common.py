"""Helpers shared by the figure modules: figure creation and atomic saving."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from matplotlib.figure import Figure

__all__ = ["new_figure", "public_mode", "save_figure"]


def public_mode(directory: bool = False) -> int:
    """The permission bits a normal ``open``/``mkdir`` would give under the current umask.

    ``tempfile`` creates private files (0600) and folders (0700); outputs are meant to be shared.
    """
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def new_figure(*, width: float = 7.0, height: float = 4.5, **subplots_kw: object) -> Figure:
    """A pyplot-free Figure with a constrained layout."""
    fig = Figure(figsize=(width, height), layout="constrained")
    fig.set_dpi(110)
    return fig


def save_figure(
    fig: Figure, path: str | os.PathLike[str], *, formats: Iterable[str] | None = None
) -> list[Path]:
    """Save ``fig`` atomically (temporary file + rename).

    ``path`` with a suffix is written in that format; without one, once per entry of
    ``formats`` (default PNG and SVG) with that suffix. Returns the paths written.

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
    for n, t in enumerate(targets):
        t.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{t.name}.", suffix=t.suffix, dir=t.parent)
        os.close(fd)
        try:
            _save_one(fig, tmp, t.suffix, relayout=n == 0 or engine is None)
            os.chmod(tmp, public_mode())
            os.replace(tmp, t)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(t)
    return written


def _save_one(fig: Figure, path: str, suffix: str, *, relayout: bool) -> None:
    """``fig.savefig`` in the format of ``suffix``; without ``relayout``, the layout engine is
    off for this save (the last save's layout is kept) and set back afterwards."""
    fmt, dpi = suffix.lstrip("."), 150 if suffix == ".png" else None
    if relayout:
        fig.savefig(path, format=fmt, dpi=dpi)
        return
    engine = fig.get_layout_engine()
    fig.set_layout_engine("none")
    try:
        fig.savefig(path, format=fmt, dpi=dpi)
    finally:
        fig.set_layout_engine(engine)
