"""Serve the explorer with a Bokeh server (``usblkit explore``); imported only by that command."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.server.server import Server

from usblkit import _kernels
from usblkit.explorer.app import Explorer
from usblkit.explorer.live import LiveView
from usblkit.explorer.state import load_state

#: Say that the kernels are being compiled when loading them takes longer than this [s].
SLOW_START_S = 1.0


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now (the OS picks it)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def serve(
    scenario: str,
    *,
    host: str = "127.0.0.1",
    port: int = 5006,
    stop_after: float | None = None,
    show: bool = False,
    on_ready: Callable[[str], None] | None = None,
    on_slow_start: Callable[[], None] | None = None,
    live: Path | None = None,
) -> None:
    """Run the server until interrupted (or ``stop_after`` seconds); ``port=0`` picks a free one.

    The scenario is loaded (and validated) before the server starts, so a bad one fails at
    once; each browser session gets its own copy of the state. The compiled kernels are loaded
    once here (~0.6 s; ~10 s the first time after an install), so the Monte Carlo button does
    not pay for them. ``on_slow_start`` is called (from a timer thread) if that takes over
    :data:`SLOW_START_S`, so the first start after an install does not look hung.
    """
    if live is not None:  # the live view (explorer.live): a page of its own, no kernels
        _serve(
            lambda doc: LiveView(doc, live), host=host, port=port, stop_after=stop_after,
            show=show, on_ready=on_ready,
        )  # fmt: skip
        return
    initial = load_state(scenario)
    note = threading.Timer(SLOW_START_S, on_slow_start) if on_slow_start else None
    if note is not None:
        note.daemon = True
        note.start()
    try:
        _kernels.compile_all()
    finally:
        if note is not None:
            note.cancel()

    def make(doc: Document) -> None:
        Explorer(doc, initial)

    _serve(make, host=host, port=port, stop_after=stop_after, show=show, on_ready=on_ready)


def _serve(
    make: Callable[[Document], object],
    *,
    host: str,
    port: int,
    stop_after: float | None,
    show: bool,
    on_ready: Callable[[str], None] | None,
) -> None:
    """Serve the page ``make`` builds at ``/`` (until interrupted or ``stop_after`` [s])."""
    if port == 0:
        port = free_port(host)
    origins = {f"{h}:{port}" for h in (host, "localhost", "127.0.0.1")}
    server = Server(
        {"/": Application(FunctionHandler(make))},
        address=host,
        port=port,
        # a wildcard bind accepts any page origin (the CLI has warned about it)
        allow_websocket_origin=["*"] if host in ("0.0.0.0", "::", "") else sorted(origins),
        num_procs=1,
    )
    server.start()
    url = f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{server.port}/"
    if on_ready is not None:
        on_ready(url)
    loop: Any = server.io_loop
    if stop_after is not None:
        loop.call_later(stop_after, loop.stop)
    if show:
        loop.add_callback(server.show, "/")
    try:
        loop.start()
    finally:
        server.stop()
