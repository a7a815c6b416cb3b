"""Console-script entry point of ``usblkit``: Ctrl-C handling from the first moment.

The handler is installed before the CLI (Typer, the command modules) is imported: a Ctrl-C
during start-up prints one line and exits 130 at once; from the moment the app runs, Ctrl-C
raises :class:`KeyboardInterrupt` (:func:`usblkit.cli._output.raise_interrupt`, which also
counts it, so that a Ctrl-C swallowed by a finalizer still keeps the output out), which the
commands turn into one line (removing their staging folders on the way) and exit status 130.
The process then ends with ``os._exit`` so that worker threads still finishing a chunk cannot
keep it alive (multiprocessing's exit function runs first: see :func:`_leave`). A Ctrl-C after
the command has returned (while Python exits) is one line and exit 130 too
(:func:`_report_late`).

This module imports only the standard library and imports the CLI inside :func:`main`: the
installed ``usblkit`` script is the ``__main__`` of the process, and the worker processes that
``multiprocessing`` spawns (Dask's ``processes`` scheduler) re-import the parent's ``__main__``
without calling :func:`main`, so a sweep worker imports only the sweep engine (~0.3 s), not the
whole CLI with Typer, Rich and Matplotlib (~2.5 s of CPU per worker).
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
import sys

__all__ = ["main"]

EXIT_INTERRUPTED = 130


def _interrupted_at_start(signum: int, frame: object) -> None:
    os.write(2, b"usblkit: interrupted\n")
    os._exit(EXIT_INTERRUPTED)


def _leave(code: int) -> None:
    # os._exit skips atexit: multiprocessing's exit function (what atexit would run) runs its
    # finalizers first, after freeing what the interrupted run left unreachable, so a terminated
    # process pool's named semaphores are unlinked (else multiprocessing's resource tracker
    # warns of "leaked semaphore objects" after the one line)
    gc.collect()
    mp_util = sys.modules.get("multiprocessing.util")
    exit_function = getattr(mp_util, "_exit_function", None)
    if callable(exit_function):
        try:
            exit_function()
        except BaseException:  # a second Ctrl-C or a dead child: leave anyway
            pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _unraisable(info: sys.UnraisableHookArgs) -> None:
    """``sys.unraisablehook``: a Ctrl-C raised inside a finalizer is not printed (it was
    counted, and the run stops before its output is committed), nor an error it caused there,
    nor any finalizer's error once a Ctrl-C has arrived (an object whose ``__init__`` the
    interrupt cut short fails in its ``__del__``: pyparsing's ``Forward``, say); anything else
    is."""
    output = sys.modules.get("usblkit.cli._output")
    if output is not None and output.interrupts():
        return
    link: BaseException | None = info.exc_value
    for _ in range(16):  # the chain of causes, to a depth no real chain reaches
        if link is None:
            break
        if isinstance(link, KeyboardInterrupt):
            return
        link = link.__cause__ or link.__context__
    if info.exc_type is not None and issubclass(info.exc_type, KeyboardInterrupt):
        return
    sys.__unraisablehook__(info)


#: Ctrl-C that arrived after the command had returned (recorded by :func:`main`), and the
#: command's exit status once it has returned: read by :func:`_report_late`.
_LATE: list[int] = []
_CODE: list[int] = []


def _report_late() -> None:
    """The last exit function, after the command returned: a Ctrl-C that came meanwhile (the
    output complete) is one line and exit status 130; then the process ends at once with the
    command's status. Python's own finalization would reset usblkit's SIGINT handler to the
    default action, and a Ctrl-C during it (it takes a few hundred ms with Matplotlib loaded)
    would end the process by the signal without a word (seen: exit -2 after ``fim-map`` had
    written); every exit function has run by now, and the streams are flushed here. What is
    left after the last check is the kernel's tear-down of the process after ``os._exit``
    (~10-20 ms for a process with Matplotlib and Numba mapped): a signal then finds a process
    that has already ended its program."""
    if not _CODE:  # main did not return normally (an internal error): Python exits as usual
        return
    # blocked, not ignored: a Ctrl-C from here on stays pending and is seen below (ignoring it
    # lost one that came during the flushes: exit 0 without a word, 10-20 ms before the end)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    if signal.SIGINT in signal.sigpending():
        _LATE.append(signal.SIGINT)
    if _LATE and _CODE[0] == 0:
        os.write(2, b"usblkit: interrupted after the output was complete and in place\n")
        os._exit(EXIT_INTERRUPTED)
    os._exit(_CODE[0])


def main() -> None:
    """Run the ``usblkit`` command line."""
    signal.signal(signal.SIGINT, _interrupted_at_start)
    sys.unraisablehook = _unraisable
    atexit.register(_report_late)  # registered first, so it runs last
    from usblkit.cli._app import app, run_app
    from usblkit.cli._output import interrupts, raise_interrupt

    try:
        signal.signal(signal.SIGINT, raise_interrupt)
        code = run_app(app)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sys.stderr.write("usblkit: interrupted\n")
        _leave(EXIT_INTERRUPTED)
    signal.signal(signal.SIGINT, lambda signum, frame: _LATE.append(signum))  # the run is over
    if interrupts() and code == 0:
        # a Ctrl-C the command never saw: raised inside a finalizer (a figure freed by the
        # garbage collector) after the output was in place, and printed nowhere (_unraisable)
        _LATE.append(signal.SIGINT)
    _CODE.append(code)
    if code == EXIT_INTERRUPTED:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _leave(code)
    sys.exit(code)
