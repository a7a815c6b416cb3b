"""The progress display: every column renders any task; plain lines when stderr is no terminal."""

from __future__ import annotations

import io
import re
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console
from rich.progress import Progress, Task

from usblkit.cli import _progress
from usblkit.cli._progress import Working, progress_bar, progress_columns, working

SRC = Path(_progress.__file__).resolve().parents[1]


#: what the end of a transient bar leaves: show the cursor, up one line, erase it
_ERASED = "\x1b[?25h\r\x1b[1A\x1b[2K"


def _console() -> Console:
    return Console(file=io.StringIO(), force_terminal=True, width=100, color_system="truecolor")


def _tasks(progress: Progress) -> list[Task]:
    """Tasks in every state a display can meet, including fields that are None or missing."""
    specs: list[dict[str, Any]] = [
        {"description": "no total yet", "total": None},
        {"description": "counted", "total": 10, "completed": 3, "count_done": 3, "count_total": 10},
        {"description": "count None", "total": 10, "count_done": None, "count_total": None},
        {"description": "", "total": 0},
        {"description": "not started", "total": 5, "start": False},
        {"description": "finished", "total": 4, "completed": 4},
    ]
    ids = [progress.add_task(**spec) for spec in specs]
    tasks = [progress._tasks[i] for i in ids]
    broken = progress._tasks[progress.add_task("completed None", total=None)]
    broken.completed = None  # type: ignore[assignment]  # what no caller should do, and still
    broken.description = None  # type: ignore[assignment]
    broken.total = float("nan")
    return [*tasks, broken]


@pytest.mark.parametrize("unit", ["", "samples", "stages"])
def test_every_column_renders_every_task(unit: str) -> None:
    console = _console()
    progress = progress_bar(console, unit)
    for task in _tasks(progress):
        for column in progress.columns:
            console.print(column(task))  # no exception, whatever the task holds
    console.print(progress)  # the whole table, as the refresh thread draws it


@pytest.mark.parametrize("unit", ["", "missions"])
def test_an_empty_display_renders(unit: str) -> None:
    console = _console()
    progress = progress_bar(console, unit)
    console.print(progress)
    progress.start()
    progress.stop()


def test_the_count_column_says_what_is_known() -> None:
    progress = Progress(*progress_columns("samples"), console=_console())
    count: Any = progress.columns[3]

    def text(**spec: Any) -> str:
        return count(progress._tasks[progress.add_task("x", **spec)]).plain

    assert text(total=3200, completed=1200) == "1,200/3,200 samples"
    assert text(total=None, completed=7) == "7 samples"
    assert text(total=10, count_done=None) == ""
    assert text(total=10, count_done=4, count_total=9) == "4/9 samples"


def test_every_progress_display_goes_through_the_helper() -> None:
    # one place builds Rich progress bars, so one test covers every command's columns
    offenders = [
        str(path.relative_to(SRC))
        for path in SRC.rglob("*.py")
        if path.name != "_progress.py"
        and re.search(r"rich\.progress|\bProgress\(", path.read_text(encoding="utf-8"))
    ]
    assert offenders == []


# --------------------------------------------------------------------------------------------
# Working: the terminal bar
# --------------------------------------------------------------------------------------------
@pytest.fixture
def terminal(monkeypatch: pytest.MonkeyPatch) -> Console:
    """stderr's console replaced by a terminal that writes into a buffer."""
    from usblkit.cli import _common

    console = _console()
    monkeypatch.setattr(_common.stderr, "_console", console)
    monkeypatch.setenv(_progress.DELAY_ENV, "0")
    return console


def _wait_for_bar(w: Working) -> None:
    for _ in range(200):
        if w._bar is not None:
            return
        time.sleep(0.01)
    raise AssertionError("the bar did not start")


def test_the_bar_draws_before_any_count_and_is_erased(terminal: Console) -> None:
    with working("simulating", unit="steps") as w:
        _wait_for_bar(w)
        terminal.print(w._bar)  # total still None: pulses, no count
        w(10, 100)
        terminal.print(w._bar)
    assert w._bar is None
    out = terminal.file.getvalue()  # type: ignore[attr-defined]
    assert "simulating" in out
    assert "10/100 steps" in out


def test_the_staged_bar_moves_within_a_stage(terminal: Console) -> None:
    with working("reproduce", stages=4) as w:
        _wait_for_bar(w)
        w.begin("Fig 7: Monte Carlo vs CRLB")
        w(50, 100)
        task = w._bar.tasks[0]
        assert task.completed == pytest.approx(0.5)  # half of the first of 4 stages
        assert task.description == "Fig 7: Monte Carlo vs CRLB"
        w.begin("Fig 8")
        assert w._bar.tasks[0].completed == pytest.approx(1.0)
        terminal.print(w._bar)
    assert "1/4 stages" in terminal.file.getvalue()  # type: ignore[attr-defined]


def test_close_twice_and_before_the_bar(terminal: Console, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_progress.DELAY_ENV, "60")
    w = Working("quick")
    w.start()
    w.close()
    w.close()
    assert w._bar is None
    assert not w._thread.is_alive()
    assert terminal.file.getvalue() == ""  # type: ignore[attr-defined]


def test_a_ctrl_c_while_the_display_starts_leaves_no_bar(
    terminal: Console, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A Ctrl-C can land in ``Thread.start`` (it waits for the new thread): the display thread
    runs, and the bar it draws must still be erased before the one "interrupted" line (a bar
    left on the terminal put that line at its end)."""
    start = threading.Thread.start

    def start_then_interrupt(self: threading.Thread) -> None:
        start(self)
        if self.name == "usblkit-progress":
            time.sleep(0.3)  # the display thread draws its bar meanwhile
            raise KeyboardInterrupt

    monkeypatch.setattr(threading.Thread, "start", start_then_interrupt)
    with pytest.raises(KeyboardInterrupt), working("lg det map", unit="rows"):
        pass  # pragma: no cover (the interrupt comes first)
    monkeypatch.setattr(threading.Thread, "start", start)
    bars = [t for t in threading.enumerate() if t.name == "usblkit-progress"]
    for t in bars:
        t.join(timeout=2.0)
    assert not any(t.is_alive() for t in bars)
    out = terminal.file.getvalue()  # type: ignore[attr-defined]
    assert "lg det map" in out  # it was drawn ...
    assert out.endswith(_ERASED), repr(out[-80:])  # ... and erased


# --------------------------------------------------------------------------------------------
# Working: plain lines in logs and pipes
# --------------------------------------------------------------------------------------------
class _Log:
    """What the command wrote to stderr, captured as a log file or a pipe (not a terminal)."""

    def __init__(self, capsys: pytest.CaptureFixture[str]) -> None:
        self.capsys = capsys

    def getvalue(self) -> str:
        out, err = self.capsys.readouterr()
        assert out == ""  # progress never writes to stdout
        return err


@pytest.fixture
def log(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> _Log:
    from usblkit.cli import _common

    monkeypatch.setattr(_common.stderr, "_console", None)  # a fresh console on that stderr
    assert not sys.stderr.isatty()
    return _Log(capsys)


def test_plain_lines_every_interval(log: _Log, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_progress.INTERVAL_ENV, "0.05")
    with working("Monte Carlo", unit="samples") as w:
        w(1200, 3200)
        time.sleep(0.4)
    lines = log.getvalue().splitlines()
    assert len(lines) >= 2
    assert all(re.fullmatch(r"usblkit: Monte Carlo: 1,200/3,200 samples, \d+ s", x) for x in lines)


def test_plain_lines_of_staged_work(log: _Log, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_progress.INTERVAL_ENV, "0.05")
    with working("reproduce", stages=10) as w:
        for _ in range(4):
            w.begin("a stage")
        w.begin("Fig 7: Monte Carlo vs CRLB")
        w(45, 100)
        time.sleep(0.2)
    last = log.getvalue().splitlines()[-1]
    assert re.fullmatch(r"usblkit: reproduce: Fig 7: Monte Carlo vs CRLB \(45 %\), 4/10 stages, "
                        r"\d+ s", last), last  # fmt: skip


def test_no_line_for_short_work(log: _Log, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(_progress.INTERVAL_ENV, raising=False)  # the default, 5 s
    with working("Monte Carlo", unit="samples") as w:
        w(1, 2)
    assert log.getvalue() == ""


def test_a_bad_interval_is_an_input_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_progress.INTERVAL_ENV, "soon")
    with pytest.raises(ValueError, match="USBLKIT_PROGRESS_INTERVAL_S='soon': expected a number"):
        Working("x")
    monkeypatch.setenv(_progress.INTERVAL_ENV, "")
    monkeypatch.setenv(_progress.DELAY_ENV, "-1")
    with pytest.raises(ValueError, match="USBLKIT_PROGRESS_DELAY_S='-1'"):
        Working("x")
