"""Serve the explorer with a Bokeh server (``usblkit explore``); imported only by that command."""

from __future__ import annotations

import errno
import os
import socket
import time
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.server.server import Server

from usblkit import _kernels
from usblkit.explorer.app import Explorer
from usblkit.explorer.files import FileSink, Workspace
from usblkit.explorer.live import LiveView
from usblkit.explorer.state import load_state

__all__ = ["bind_error", "check_bind", "free_port", "serve"]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now (the OS picks it)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def bind_error(exc: OSError, *, host: str, port: int) -> ValueError:
    """The one line for a server that cannot listen on ``host:port``, naming the option."""
    if isinstance(exc, socket.gaierror):
        return ValueError(
            f"--host {host!r}: not an address of this machine ({exc.strerror or exc}); give an "
            "IP address or name it can listen on, such as 127.0.0.1"
        )
    code = exc.errno
    if code == errno.EADDRINUSE:
        return ValueError(
            f"--port {port}: the port is in use on {host}; choose another, or --port 0 for a "
            "free one"
        )
    if code in (errno.EACCES, errno.EPERM):
        return ValueError(
            f"--port {port}: not allowed to listen on it here (ports below 1024 need "
            "privileges); choose a port from 1024 on, or --port 0"
        )
    if code in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT):
        return ValueError(
            f"--host {host!r}: not an address of this machine; give one it can listen on, such "
            "as 127.0.0.1"
        )
    return ValueError(f"--host {host!r} --port {port}: cannot listen ({exc.strerror or exc})")


def check_bind(host: str, port: int) -> None:
    """Bind (and close) every address of ``host`` on ``port`` as the server will, or raise the
    one-line :func:`bind_error` (before the server is built: its failed bind leaks a socket)."""
    try:
        infos = socket.getaddrinfo(
            host or None, port, socket.AF_UNSPEC, socket.SOCK_STREAM, 0, socket.AI_PASSIVE
        )
        for family, kind, proto, _name, address in infos:
            with socket.socket(family, kind, proto) as s:
                if os.name != "nt":
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if family == socket.AF_INET6:
                    s.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
                s.bind(address[:2] if family == socket.AF_INET else address)
    except OSError as exc:
        raise bind_error(exc, host=host, port=port) from None


def serve(
    scenario: str,
    *,
    host: str = "127.0.0.1",
    port: int = 5006,
    stop_after: float | None = None,
    show: bool = False,
    sink: FileSink | None = None,
    folder: Path | None = None,
    on_ready: Callable[[str], None] | None = None,
    on_compile: Callable[[], None] | None = None,
    on_compiled: Callable[[float], None] | None = None,
    live: Path | None = None,
) -> None:
    """Run the server until interrupted (or ``stop_after`` seconds); ``port=0`` picks a free one.

    The scenario is loaded (and validated) and the port bound before anything slow, so a bad
    scenario, a port in use or a bad host fail at once (``ValueError``, one line naming the
    option). Each browser session gets its own copy of the state; with a ``sink`` (the CLI's
    output rule) the page saves and exports in ``folder`` (default: the current folder). The
    compiled kernels are loaded here once (the Monte Carlo button's): ``on_compile`` is called
    only when Numba really compiles one (the first start after an install), ``on_compiled``
    then with the seconds it took. ``live``: serve the live view of that GeoJSON file instead
    (:mod:`usblkit.explorer.live`: no scenario, no kernels).
    """
    sessions: weakref.WeakSet[Explorer] = weakref.WeakSet()
    if live is not None:

        def make(doc: Document) -> None:
            LiveView(doc, live)

    else:
        initial = load_state(scenario)
        root = Path(folder if folder is not None else Path.cwd()).resolve()
        workspace = Workspace(root, sink) if sink is not None else None

        def make(doc: Document) -> None:
            sessions.add(Explorer(doc, initial, workspace=workspace))

    if port == 0:
        try:
            port = free_port(host)
        except OSError as exc:
            raise bind_error(exc, host=host, port=port) from None
    check_bind(host, port)
    origins = {f"{h}:{port}" for h in (host, "localhost", "127.0.0.1")}
    try:
        server = Server(
            {"/": Application(FunctionHandler(make))},
            address=host,
            port=port,
            # a wildcard bind accepts any page origin (the CLI has warned about it)
            allow_websocket_origin=["*"] if host in ("0.0.0.0", "::", "") else sorted(origins),
            num_procs=1,
        )
    except OSError as exc:
        raise bind_error(exc, host=host, port=port) from None
    try:
        t0 = time.perf_counter()
        compiled: list[bool] = []

        def compiling() -> None:
            compiled.append(True)
            if on_compile is not None:
                on_compile()

        if live is None:
            _kernels.compile_all(on_compile=compiling)
        if compiled and on_compiled is not None:
            on_compiled(time.perf_counter() - t0)
        server.start()
        url = f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{server.port}/"
        if on_ready is not None:
            on_ready(url)
        loop: Any = server.io_loop
        if stop_after is not None:
            loop.call_later(stop_after, loop.stop)
        if show:
            loop.add_callback(server.show, "/")
        loop.start()
    finally:
        for explorer in list(sessions):
            explorer.close()  # a running Monte Carlo or plan stops: the process can exit
        server.stop()
