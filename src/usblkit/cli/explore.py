"""``usblkit explore``: the interactive browser app (Bokeh server; the ``[explore]`` extra).

Bokeh is imported inside the command only, so ``usblkit --help`` stays fast without it. The
page writes files (Save, the route exports) through :class:`OutputRuleSink`, the CLI's own
output rule (:mod:`usblkit.cli._output`), handed to the explorer (which never imports the CLI).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from usblkit.cli import _common as c
from usblkit.cli._output import PlotTarget

_LOCAL = ("127.0.0.1", "localhost", "::1")


class OutputRuleSink:
    """The explorer's writer: one file at a time under :class:`usblkit.cli._output.PlotTarget`.

    A new file is written; a file that the folder's manifest says usblkit wrote, unchanged
    since, may be replaced (the page asks first); anything else is refused with the rule's
    one-line message. Writes are atomic and recorded in the folder's manifest.
    """

    def _target(self, path: Path) -> PlotTarget:
        return PlotTarget(Path(os.path.abspath(path)), flag="file", command="explore")

    def check(self, path: Path) -> bool:
        target = self._target(path)
        target.check()
        return target.path.exists()

    def write(self, path: Path, text: str) -> None:
        target = self._target(path)
        target.check()  # again: the file may have changed while the page asked
        target.write(lambda staged: staged.write_text(text, encoding="utf-8"))


@c.guarded
def explore(
    scenario: c.ScenarioOpt = "paper",
    port: Annotated[
        int, typer.Option("--port", min=0, max=65535, help="TCP port, 0..65535 (0: a free one).")
    ] = 5006,
    host: Annotated[
        str, typer.Option("--host", help="Address to bind (other than 127.0.0.1: a warning).")
    ] = "127.0.0.1",
    show: Annotated[bool, typer.Option("--show", help="Open the page in a browser.")] = False,
    stop_after: Annotated[
        float | None,
        typer.Option(
            "--stop-after",
            min=0.0,
            max=1e7,
            help="Stop the server after this many seconds, 0..1e7 (default: run until Ctrl-C).",
        ),
    ] = None,
    live: Annotated[
        Path | None,
        typer.Option(
            "--live",
            help="Show a live run instead: the GeoJSON file of `usblkit live --geojson FILE`, "
            "re-read every second (docs/live.md).",
        ),
    ] = None,
) -> None:
    """Interactive explorer in the browser: drag the AUVs, see the route and the bound.

    The page saves scenarios and exports routes only inside the current folder, and never
    replaces a file that usblkit did not write.
    """
    try:
        from usblkit.explorer.server import serve
    except ImportError as exc:
        raise ValueError(
            f"usblkit explore needs the [explore] extra (pip install 'usblkit[explore]'): {exc}"
        ) from None
    if host not in _LOCAL:
        sys.stderr.write(
            f"usblkit: warning: --host {host} makes the explorer reachable from other machines; "
            "it has no authentication and can write files in the folder where the server runs\n"
        )

    def ready(url: str) -> None:
        sys.stdout.write(f"usblkit explore: serving {url} (Ctrl-C stops)\n")
        sys.stdout.flush()

    def compiling() -> None:
        sys.stderr.write(
            "usblkit explore: compiling the numerical kernels, once after an install "
            "(15-60 s on 2 cores, longer on a busy machine)...\n"
        )
        sys.stderr.flush()

    def compiled(seconds: float) -> None:
        sys.stderr.write(f"usblkit explore: kernels compiled in {seconds:.0f} s\n")
        sys.stderr.flush()

    try:
        serve(
            scenario, host=host, port=port, stop_after=stop_after, show=show,
            sink=OutputRuleSink(), on_ready=ready, on_compile=compiling, on_compiled=compiled,
            live=live,
        )  # fmt: skip
    except KeyboardInterrupt:
        raise c.interrupted(
            "interrupted; the explorer stopped (files it saved are complete)"
        ) from None
