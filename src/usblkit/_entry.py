"""Console-script entry point of ``usblkit``: Ctrl-C handling from the first moment.

The handler is installed before the CLI (Typer, the command modules) is imported: a Ctrl-C
during start-up prints one line and exits 130 at once; from the moment the app runs, Ctrl-C
raises :class:`KeyboardInterrupt`, which the commands turn into one line (removing their
staging folders on the way) and exit status 130. The process then ends with ``os._exit`` so that
worker threads still finishing a chunk cannot keep it alive.

This module imports only the standard library and imports the CLI inside :func:`main`: the
installed ``usblkit`` script is the ``__main__`` of the process, and the worker processes that
``multiprocessing`` spawns (Dask's ``processes`` scheduler) re-import the parent's ``__main__``
without calling :func:`main`, so a sweep worker imports only the sweep engine (~0.3 s), not the
whole CLI with Typer, Rich and Matplotlib (~2.5 s of CPU per worker).
"""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["main"]

EXIT_INTERRUPTED = 130


def _interrupted_at_start(signum: int, frame: object) -> None:
    os.write(2, b"usblkit: interrupted\n")
    os._exit(EXIT_INTERRUPTED)


def _leave(code: int) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def main() -> None:
    """Run the ``usblkit`` command line."""
    signal.signal(signal.SIGINT, _interrupted_at_start)
    from usblkit.cli._app import app, run_app

    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        code = run_app(app)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sys.stderr.write("usblkit: interrupted\n")
        _leave(EXIT_INTERRUPTED)
    if code == EXIT_INTERRUPTED:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _leave(code)
    sys.exit(code)
