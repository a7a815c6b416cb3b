"""A Rich progress display that appears only when work lasts more than a second.

``with working("Monte Carlo", unit="samples") as progress:`` runs the block; after
:data:`DELAY_S` a progress line appears on stderr (a bar when the work reports
``progress(done, total)``, a spinner with the elapsed time otherwise) and disappears when the
block ends. Short runs print nothing, and nothing is printed before an input error.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["DELAY_S", "Working", "working"]

DELAY_S = 1.0


class Working:
    """Callable ``progress(done, total)`` that starts a Rich progress line after a delay."""

    def __init__(self, label: str, unit: str = "") -> None:
        self.label = label
        self.unit = unit
        self.done = 0
        self.total: int | None = None
        self._bar: Any = None
        self._task: Any = None
        self._lock = threading.Lock()
        self._timer = threading.Timer(DELAY_S, self._start)
        self._timer.daemon = True
        self._closed = False

    def _start(self) -> None:
        from rich.progress import (
            BarColumn,
            Progress,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
        )

        from usblkit.cli._common import stderr

        with self._lock:
            if self._closed or not stderr.get().is_terminal:
                return  # no progress lines in logs and pipes
            count = "{task.completed:,}/{task.total:,} " + self.unit if self.unit else ""
            self._bar = Progress(
                SpinnerColumn(),
                TextColumn(f"[bold]{self.label}"),
                BarColumn(),
                TextColumn(count),
                TimeElapsedColumn(),
                console=stderr.get(),
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total, completed=self.done)

    def __call__(self, done: int, total: int) -> None:
        with self._lock:
            self.done, self.total = int(done), int(total)
            if self._bar is not None:
                self._bar.update(self._task, completed=self.done, total=self.total)

    def start(self) -> None:
        self._timer.start()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._timer.cancel()
            if self._bar is not None:
                self._bar.stop()
                self._bar = None


@contextmanager
def working(label: str, unit: str = "") -> Iterator[Working]:
    """Show progress of the block after :data:`DELAY_S` (see the module docstring)."""
    w = Working(label, unit)
    w.start()
    try:
        yield w
    finally:
        w.close()
