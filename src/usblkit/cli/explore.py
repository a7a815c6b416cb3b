"""``usblkit explore``: the interactive browser app (Bokeh server; the ``[explore]`` extra).

Bokeh is imported inside the command only, so ``usblkit --help`` stays fast without it.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from usblkit.cli import _common as c

_LOCAL = ("127.0.0.1", "localhost", "::1")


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
    """Interactive explorer in the browser: drag the AUVs, see the route and the bound."""
    try:
        from usblkit.explorer.server import serve
    except ImportError as exc:
        raise ValueError(
            f"usblkit explore needs the [explore] extra (pip install 'usblkit[explore]'): {exc}"
        ) from None
    if host not in _LOCAL:
        sys.stderr.write(
            f"usblkit: warning: --host {host} makes the explorer reachable from other machines; "
            "it has no authentication and can write .toml files where the server runs\n"
        )

    def ready(url: str) -> None:
        sys.stdout.write(f"usblkit explore: serving {url} (Ctrl-C stops)\n")
        sys.stdout.flush()

    def slow_start() -> None:
        sys.stderr.write(
            "usblkit explore: compiling the numerical kernels (once after an install, ~10 s)\n"
        )
        sys.stderr.flush()

    try:
        serve(
            scenario, host=host, port=port, stop_after=stop_after, show=show, on_ready=ready,
            on_slow_start=slow_start, live=live,
        )  # fmt: skip
    except KeyboardInterrupt:
        pass
