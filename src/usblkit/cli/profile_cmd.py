"""``usblkit profile show``: what a sound-speed profile (a file or a named one) holds."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from usblkit.cli import _common as c
from usblkit.vocab import profile_help

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


@c.guarded
def profile_show(
    profile: Annotated[str, typer.Argument(help=f"The profile: {profile_help()}.")],
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="Also draw c(z) as read into this file (.png, .svg or .pdf)."),
    ] = None,
    fmt: c.FormatOpt = c.OutputFormat.table,
) -> None:
    """Print (and plot) a sound-speed profile as usblkit reads it: for a Sea-Bird .cnv cast the
    position, the columns used, the downcast, the pressure reversals removed and the bins."""
    if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f"--plot {str(plot)!r}: the file must end in .png, .svg or .pdf")
    target = c.prepare_plot(plot)

    from usblkit.profiles import describe_profile

    water, rows = describe_profile(profile)
    data = {
        "profile": water.name,
        "read": dict(rows),
        "depth_m": water.depth,
        "speed_m_s": water.speed,
    }
    if target is not None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.profile import plot_profile

        fig = plot_profile(water, title=f"{water.name}: sound speed as read")
        target.write(lambda path: save_figure(fig, path))
    c.emit(data, fmt, lambda: c.print_table(f"Sound-speed profile {water.name}", rows))
