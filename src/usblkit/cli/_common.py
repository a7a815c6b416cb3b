"""Pieces shared by the CLI commands: options, error handling, output and provenance.

Every command body runs inside :func:`guarded`: a :class:`ValueError` (which includes
:class:`usblkit.scenario.ScenarioError`) or :class:`OSError` becomes one line on stderr and exit
status 2, never a traceback; Ctrl-C becomes one line and exit status 130. Output folders follow
the one rule of :mod:`usblkit.cli._output` (only usblkit's own files, atomically, never over a
file it did not write), checked by :func:`prepare_output` before any work. :class:`Run` is the
output step every such command shares: the folder checked, the provenance stamped, the files and
the JSON summary written all or none. A command module imports this module whole
(``from usblkit.cli import _common as c``) and names what it uses (``c.ScenarioOpt``, ``c.Run``).

Start-up time: this module and the command modules import only the standard library, Typer and
:mod:`usblkit.vocab` at module level; NumPy, SciPy, Matplotlib, Rich and Dask are imported inside
the commands that use them, so ``usblkit --help`` starts in a fraction of a second.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ParamSpec, TypeVar

import typer

from usblkit._files import replacing
from usblkit.cli import _output
from usblkit.cli._output import (
    InterruptedAfterWrite,
    OutputTarget,
    PlotTarget,
    prepare_output,
    prepare_plot,
)

if TYPE_CHECKING:
    from usblkit.scenario import Scenario

__all__ = [
    "FormatOpt",
    "InterruptedAfterWrite",
    "OutOpt",
    "OutputFormat",
    "OutputTarget",
    "PlotTarget",
    "Run",
    "ScenarioOpt",
    "SeedOpt",
    "atomic_write_text",
    "dumps",
    "emit",
    "fail",
    "guarded",
    "prepare_output",
    "prepare_plot",
    "print_table",
    "provenance",
    "scenario_with",
    "stderr",
    "stdout",
]

P = ParamSpec("P")
R = TypeVar("R")

EXIT_INTERRUPTED = 130


class OutputFormat(StrEnum):
    """How a command prints its result."""

    table = "table"
    json = "json"


ScenarioOpt = Annotated[
    str,
    typer.Option(
        "--scenario", "-s", help="Preset name (see `usblkit scenario list`) or TOML file."
    ),
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out",
        "-o",
        help="Folder for the output files: new, empty or made by usblkit (see --force).",
    ),
]
ForceOpt = Annotated[
    bool,
    typer.Option(
        "--force",
        help="Go on past a cost limit, and write into a non-empty folder usblkit did not "
        "create (your files there are never replaced or deleted).",
    ),
]
SeedOpt = Annotated[
    int | None,
    typer.Option(
        "--seed",
        min=0,
        max=2**63 - 1,
        help="Seed of numpy's SeedSequence, 0..2^63-1 (default: the scenario's).",
    ),
]
FormatOpt = Annotated[OutputFormat, typer.Option("--format", "-f", help="Print a table or JSON.")]


class _LazyConsole:
    """A Rich console created on first use (Rich is not imported at start-up)."""

    def __init__(self, *, stderr: bool) -> None:
        self._stderr = stderr
        self._console: Any = None

    def get(self) -> Any:
        """The :class:`rich.console.Console` itself (for Rich objects that need the real one)."""
        if self._console is None:
            from rich.console import Console

            self._console = Console(stderr=self._stderr, soft_wrap=True)
        return self._console

    def __getattr__(self, name: str) -> Any:
        return getattr(self.get(), name)


stdout: Any = _LazyConsole(stderr=False)
stderr: Any = _LazyConsole(stderr=True)


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``message`` as a single error line on stderr; return the Exit(code) to raise."""
    text = " ".join(str(message).split())
    sys.stderr.write(f"usblkit: error: {text}\n")
    sys.stderr.flush()
    return typer.Exit(code=code)


def interrupted(message: str = "interrupted; the previous output is unchanged") -> typer.Exit:
    """One line for Ctrl-C; return the Exit(130) to raise."""
    from usblkit.cli._app import say_interrupted

    say_interrupted(message)
    return typer.Exit(code=EXIT_INTERRUPTED)


_AFTER_WRITE = "interrupted after the output was complete and in place"


def guarded(func: Callable[P, R]) -> Callable[P, R]:
    """Turn model and I/O errors into one line on stderr and exit 2; Ctrl-C into exit 130."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        commits_before = _output.commits()
        try:
            try:
                return func(*args, **kwargs)
            except (typer.Exit, KeyboardInterrupt):
                raise
            except Exception as exc:  # a Ctrl-C turned into another error is a Ctrl-C
                if _output.caused_by_interrupt(exc):
                    raise KeyboardInterrupt from exc
                raise
        except (ValueError, OSError) as exc:
            raise fail(str(exc)) from None
        except MemoryError:
            raise fail("out of memory; reduce the problem size") from None
        except KeyboardInterrupt as exc:
            # after the outputs were moved into place, the previous output is gone: say so
            if isinstance(exc, InterruptedAfterWrite) or _output.commits() != commits_before:
                raise interrupted(_AFTER_WRITE) from None
            raise interrupted() from None
        except typer.Exit:
            raise
        except Exception as exc:
            if os.environ.get("USBLKIT_DEBUG"):
                raise
            raise fail(
                f"internal error ({type(exc).__name__}: {exc}); please report it "
                "(USBLKIT_DEBUG=1 shows the traceback)"
            ) from None

    return wrapper


def scenario_with(name: str, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a scenario and apply CLI overrides (re-validated by the scenario rules)."""
    from usblkit.scenario import load_scenario

    sc = load_scenario(name)
    if not overrides:
        return sc
    try:
        return sc.with_overrides(overrides)
    except ValueError as exc:
        from usblkit.cli._options import flag_for_key

        message = str(exc)
        for key in overrides:
            section, _, field = key.partition(".")
            flag = flag_for_key(key)
            if flag is not None and f"[{section}].{field}" in message:
                raise ValueError(f"{flag}: {message}") from None
        raise


def provenance(scenario: Scenario | None, *, seed: int | None, command: str) -> dict[str, Any]:
    """Package version, scenario, seed and time of an output (:func:`usblkit.report.provenance`)."""
    from usblkit.report import provenance as _provenance

    return _provenance(scenario, seed=seed, command=command)


@dataclass(frozen=True)
class Run:
    """The outputs of one command: its name and the ``--out`` folder, checked before any work.

    Every command that writes an output folder does the same steps: check the folder
    (:func:`prepare_output`), stamp its summary with the provenance, then write the files and
    the JSON summary into the folder, all or none (:meth:`write`).
    """

    command: str
    target: OutputTarget | None

    @classmethod
    def prepare(cls, command: str, out: Path | None, *, force: bool, files: Iterable[str]) -> Run:
        """Check ``--out`` (``None``: the command writes no files) for the ``files`` it writes."""
        return cls(command, prepare_output(out, command=command, force=force, expected=files))

    def provenance(self, scenario: Scenario | None, *, seed: int | None) -> dict[str, Any]:
        """The provenance of this command's output (:func:`provenance`)."""
        return provenance(scenario, seed=seed, command=self.command)

    def write(
        self,
        files: Callable[[Path], object],
        json_name: str,
        data: Any,
        *,
        label: str | None = None,
    ) -> None:
        """Write ``files(folder)`` and ``data`` as ``json_name`` into the folder, all or none.

        Nothing without ``--out``; ``label`` shows the writing on stderr (``working``).
        """
        if self.target is None:
            return
        from usblkit.cli._progress import working

        with working(label) if label else contextlib.nullcontext(), self.target.staging() as tmp:
            files(tmp)
            atomic_write_text(tmp / json_name, dumps(data) + "\n")


def to_jsonable(value: Any) -> Any:
    """Recursively convert NumPy scalars/arrays and paths for :func:`json.dumps`."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    np = sys.modules.get("numpy")
    if np is not None:
        if isinstance(value, np.ndarray):
            return to_jsonable(value.tolist())
        if isinstance(value, np.generic):
            return to_jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(data: Any) -> str:
    """JSON text of ``data`` (NumPy-aware, indented)."""
    return json.dumps(to_jsonable(data), indent=2, ensure_ascii=False)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path


def print_table(
    title: str,
    rows: Sequence[tuple[str, ...]],
    *,
    headers: tuple[str, ...] = ("quantity", "value"),
    caption: str | None = None,
) -> None:
    """Print a Rich table: the first column bold, the others right-aligned; ``caption``
    (lines of text) below it."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(
        title=escape(title),
        title_justify="left",
        caption=escape(caption) if caption else None,
        caption_justify="left",
    )
    table.add_column(escape(headers[0]), style="bold")
    for h in headers[1:]:
        table.add_column(escape(h), justify="right")
    for row in rows:
        table.add_row(*(escape(v) for v in row))
    stdout.print(table)


def emit(data: Mapping[str, Any], fmt: OutputFormat, table: Callable[[], None]) -> None:
    """Print ``data`` as JSON, or call ``table`` to print it for people."""
    if fmt is OutputFormat.json:
        typer.echo(dumps(data))
    else:
        table()
