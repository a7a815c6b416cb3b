"""Progress of long work on stderr: a bar on a terminal, a plain line every few seconds in a log.

``with working("Monte Carlo", unit="samples") as progress:`` runs the block, which may report
``progress(done, total)``. Nothing is printed for short work, nothing before an input error and
nothing ever on stdout (stdout carries the command's output):

- stderr a terminal: after :func:`delay_s` (1 s; ``USBLKIT_PROGRESS_DELAY_S``) a transient
  Rich bar appears (a pulsing bar and the elapsed time while the total is unknown) and is erased
  when the block ends;
- stderr a file or a pipe: one plain line every :func:`interval_s` (5 s;
  ``USBLKIT_PROGRESS_INTERVAL_S``), e.g. ``usblkit: Monte Carlo: 1,200/3,200 samples, 41 s``;
  work under that interval prints nothing.

Staged work (``reproduce``) passes ``stages=n`` and calls :meth:`Working.begin` with each
stage's label; ``progress(done, total)`` then counts within the running stage, so the bar moves
within each stage: ``usblkit: reproduce: Fig 7: Monte Carlo vs CRLB (45 %), 4/10 stages, 41 s``.

Every display goes through :func:`progress_bar`, whose columns render whatever a task holds
(no total yet, no count, an empty description): a progress display must never end a run.
Rich is imported, and the bar built, in the calling thread before the display thread starts.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

from usblkit.cli import _output

__all__ = [
    "DELAY_ENV",
    "DELAY_S",
    "INTERVAL_ENV",
    "INTERVAL_S",
    "Working",
    "delay_s",
    "interval_s",
    "progress_bar",
    "progress_columns",
    "working",
]

#: Default wait before the terminal bar appears [s].
DELAY_S = 1.0
#: Default time between two plain progress lines when stderr is not a terminal [s].
INTERVAL_S = 5.0
#: Longest wait [s] for the display thread when the work ends (it never blocks; a bound all
#: the same, so that nothing keeps a Ctrl-C from ending the run).
CLOSE_WAIT_S = 2.0
#: Environment variables that override :data:`DELAY_S` and :data:`INTERVAL_S` [s].
DELAY_ENV = "USBLKIT_PROGRESS_DELAY_S"
INTERVAL_ENV = "USBLKIT_PROGRESS_INTERVAL_S"


def _seconds(name: str, default: float) -> float:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}={text!r}: expected a number of seconds >= 0")
    return value


def delay_s() -> float:
    """Wait before the terminal bar appears [s]: ``USBLKIT_PROGRESS_DELAY_S`` or 1."""
    return _seconds(DELAY_ENV, DELAY_S)


def interval_s() -> float:
    """Time between plain progress lines [s]: ``USBLKIT_PROGRESS_INTERVAL_S`` or 5."""
    return max(_seconds(INTERVAL_ENV, INTERVAL_S), 0.05)


def _number(value: Any) -> float | None:
    """``value`` as a finite float, or None (for a field that is missing, None or not a number)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _count(done: Any, total: Any, unit: str) -> str:
    """``"1,200/3,200 samples"``; ``"1,200 samples"`` without a total; ``""`` without a count."""
    d, t = _number(done), _number(total)
    if d is None:
        return ""
    text = f"{int(d):,}" if t is None else f"{int(d):,}/{int(t):,}"
    return f"{text} {unit}".rstrip()


def progress_columns(unit: str = "") -> tuple[Any, ...]:
    """The columns of every usblkit progress bar; each renders any task, even an empty one.

    Spinner, description, bar, count (``task.fields["count_done"]``/``["count_total"]`` if given,
    else
    ``task.completed``/``task.total``, with ``unit``) and elapsed time.
    """
    from rich.progress import BarColumn, ProgressColumn, SpinnerColumn, TimeElapsedColumn
    from rich.progress_bar import ProgressBar
    from rich.text import Text

    class DescriptionColumn(ProgressColumn):
        """The task's description, bold, as plain text (no markup parsed)."""

        def render(self, task: Any) -> Text:
            return Text(str(task.description or ""), style="bold")

    class SafeBarColumn(BarColumn):
        """Rich's bar; pulses while the total is unknown, empty while the count is."""

        def render(self, task: Any) -> ProgressBar:
            total, completed = _number(task.total), _number(task.completed)
            return ProgressBar(
                total=None if total is None else max(0.0, total),
                completed=0.0 if completed is None else max(0.0, completed),
                width=None if self.bar_width is None else max(1, self.bar_width),
                pulse=total is None or not task.started,
                animation_time=task.get_time(),
                style=self.style,
                complete_style=self.complete_style,
                finished_style=self.finished_style,
                pulse_style=self.pulse_style,
            )

    class CountColumn(ProgressColumn):
        """``done/total unit`` with thousands separators; whatever of it is known."""

        def __init__(self, unit: str) -> None:
            super().__init__()
            self.unit = unit

        def render(self, task: Any) -> Text:
            fields = task.fields if isinstance(task.fields, dict) else {}
            done = fields.get("count_done", task.completed)
            total = fields.get("count_total", task.total)
            return Text(_count(done, total, self.unit))

    return (
        SpinnerColumn(),
        DescriptionColumn(),
        SafeBarColumn(),
        CountColumn(unit),
        TimeElapsedColumn(),
    )


def progress_bar(console: Any, unit: str = "") -> Any:
    """A transient :class:`rich.progress.Progress` on ``console`` with :func:`progress_columns`.

    It never redirects stdout or stderr (the display runs in its own thread; stdout carries
    the command's output).
    """
    from rich.progress import Progress

    return Progress(
        *progress_columns(unit),
        console=console,
        transient=True,
        redirect_stdout=False,
        redirect_stderr=False,
    )


def _stop_if_interrupted() -> None:
    """Raise KeyboardInterrupt in the main thread if a Ctrl-C arrived that the work did not stop
    for (a finalizer swallowed it: see ``usblkit.cli._output._SIGINTS``): the next progress
    report stops the run, not only the commit of its output."""
    if _output.interrupts() and threading.current_thread() is threading.main_thread():
        raise KeyboardInterrupt


class Working:
    """Callable ``progress(done, total)`` that shows the progress of long work on stderr.

    Parameters
    ----------
    label
        What is being done (``"Monte Carlo"``); the first word of every plain line.
    unit
        Unit of ``done``/``total`` (``"samples"``), or ``""`` for a bare count.
    stages
        For staged work: the number of stages; :meth:`begin` starts each one and
        ``progress(done, total)`` then counts within it.
    """

    def __init__(self, label: str, unit: str = "", *, stages: int | None = None) -> None:
        from usblkit.cli._common import stderr

        self.label = label
        self.unit = unit
        self.done = 0
        self.total: int | None = None
        self.stages = stages
        self.stage = -1  # index of the running stage
        self.stage_label = ""
        self._counted = False  # whether the work has reported a count yet
        self._delay = delay_s()
        self._interval = interval_s()
        self._console = stderr.get()  # created here, not in the display thread
        self._terminal = bool(self._console.is_terminal)
        self._file: TextIO = sys.stderr
        # built here, so that the display thread imports nothing: it only adds the task and
        # starts the bar (Rich's own refresh thread then draws it)
        unit_shown = "stages" if stages is not None else unit
        self._pending: Any = progress_bar(self._console, unit_shown) if self._terminal else None
        self._bar: Any = None
        self._task: Any = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="usblkit-progress", daemon=True)
        self._t0 = time.monotonic()
        self._closed = False

    # -- reported by the work (calling thread) ------------------------------------------------
    def __call__(self, done: int, total: int | None) -> None:
        _stop_if_interrupted()
        with self._lock:
            self.done = int(done)
            self.total = None if total is None else int(total)
            self._counted = True
            self._refresh()

    def begin(self, label: str) -> None:
        """Start the next stage of staged work, called ``label``."""
        _stop_if_interrupted()
        with self._lock:
            self.stage += 1
            self.stage_label = label
            self.done, self.total = 0, None
            self._refresh()

    # -- what is shown -------------------------------------------------------------------------
    def _fraction(self) -> float | None:
        if self.total is None or self.total <= 0:
            return None
        return min(max(self.done / self.total, 0.0), 1.0)

    def _fields(self) -> dict[str, Any]:
        """Description, bar position and count of the Rich task."""
        if self.stages is None:
            return {"description": self.label, "completed": self.done, "total": self.total,
                    "count_done": self.done if self._counted else None,
                    "count_total": self.total}  # fmt: skip
        stage = max(self.stage, 0)
        return {
            "description": self.stage_label or self.label,
            "completed": min(stage + (self._fraction() or 0.0), self.stages),
            "total": self.stages,
            "count_done": min(stage, self.stages),
            "count_total": self.stages,
        }

    def line(self) -> str:
        """The plain progress line (without the newline)."""
        elapsed = f"{time.monotonic() - self._t0:.0f} s"
        if self.stages is None:
            count = _count(self.done, self.total, self.unit) if self._counted else ""
            parts = [count, elapsed]
            return f"usblkit: {self.label}: " + ", ".join(p for p in parts if p)
        fraction = self._fraction()
        within = "" if fraction is None else f" ({100.0 * fraction:.0f} %)"
        stages = f"{min(max(self.stage, 0), self.stages)}/{self.stages} stages"
        what = self.stage_label or self.label
        return f"usblkit: {self.label}: {what}{within}, {stages}, {elapsed}"

    def _refresh(self) -> None:
        if self._bar is not None:
            f = self._fields()
            self._bar.update(self._task, **f)

    # -- the display thread --------------------------------------------------------------------
    def _run(self) -> None:
        try:
            if self._terminal:
                if not self._stop.wait(self._delay):
                    self._start_bar()
            else:
                while not self._stop.wait(self._interval):
                    self._say()
        except Exception:  # a progress display never ends the run
            if os.environ.get("USBLKIT_DEBUG"):
                traceback.print_exc()

    def _start_bar(self) -> None:
        with self._lock:
            if self._closed:
                return
            bar = self._pending
            f = self._fields()
            self._task = bar.add_task(**f)
            self._bar = bar
            bar.start()

    def _say(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._file.write(self.line() + "\n")
            self._file.flush()

    # -- lifetime (calling thread) -------------------------------------------------------------
    def start(self) -> None:
        """Start the clock and the display thread."""
        self._t0 = time.monotonic()
        self._thread.start()

    def close(self) -> None:
        """Stop the display and erase the bar; safe to call more than once.

        Every wait is bounded (:data:`CLOSE_WAIT_S`): a display thread that does not answer
        (it should never block, see ``__init__``) cannot keep a Ctrl-C from ending the run.
        """
        locked = self._lock.acquire(timeout=CLOSE_WAIT_S)
        self._closed = True
        if locked:
            self._lock.release()
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=CLOSE_WAIT_S)
        if self._lock.acquire(timeout=CLOSE_WAIT_S):
            try:
                if self._bar is not None:
                    bar, self._bar = self._bar, None
                    bar.stop()
            finally:
                self._lock.release()


@contextmanager
def working(label: str, unit: str = "", *, stages: int | None = None) -> Iterator[Working]:
    """Show the progress of the block on stderr (see the module docstring)."""
    w = Working(label, unit, stages=stages)
    try:
        w.start()  # inside: a Ctrl-C can land in Thread.start, after the thread runs
        yield w
    finally:
        w.close()
