"""Pieces shared by the CLI commands: options, error handling, output and provenance.

Every command body runs inside :func:`guarded`: a :class:`ValueError` (which includes
:class:`usblkit.scenario.ScenarioError`) or :class:`OSError` becomes one line on stderr and exit
status 2, never a traceback. Output files are written atomically (temporary name, then rename),
and only after all inputs have been validated.
"""

from __future__ import annotations

import functools
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, ParamSpec, TypeVar

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from usblkit.figures._common import public_mode
from usblkit.report import provenance as provenance  # re-export for command modules
from usblkit.scenario import Scenario, load_scenario

P = ParamSpec("P")
R = TypeVar("R")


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
    Path | None, typer.Option("--out", "-o", help="Directory for output files (created).")
]
SeedOpt = Annotated[
    int | None,
    typer.Option("--seed", min=0, help="Seed of numpy's SeedSequence (default: the scenario's)."),
]
FormatOpt = Annotated[OutputFormat, typer.Option("--format", "-f", help="Print a table or JSON.")]

stdout = Console(soft_wrap=True)
stderr = Console(stderr=True, soft_wrap=True)


def fail(message: str) -> typer.Exit:
    """Print ``message`` as a single error line on stderr; return the Exit(2) to raise."""
    text = " ".join(str(message).split())
    sys.stderr.write(f"usblkit: error: {text}\n")
    return typer.Exit(code=2)


def guarded(func: Callable[P, R]) -> Callable[P, R]:
    """Turn model and I/O errors into one line on stderr and exit status 2."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except (ValueError, OSError) as exc:
            raise fail(str(exc)) from None
        except KeyboardInterrupt:
            raise fail("interrupted; no output was written") from None

    return wrapper


def scenario_with(name: str, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a scenario and apply CLI overrides (re-validated by the scenario rules)."""
    sc = load_scenario(name)
    return sc.with_overrides(overrides) if overrides else sc


def to_jsonable(value: Any) -> Any:
    """Recursively convert NumPy scalars/arrays and paths for :func:`json.dumps`."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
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
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, public_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@contextmanager
def atomic_directory(target: Path) -> Iterator[Path]:
    """Yield a fresh temporary folder that replaces ``target`` only if the block succeeds.

    An existing ``target`` is swapped out and removed after the new one is in place, so an
    interrupted run leaves either the old outputs or the new ones, never a mixture.
    """
    target = target.resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    os.chmod(tmp, public_mode(directory=True))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, old / "x")
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def print_table(
    title: str, rows: list[tuple[str, str]], *, headers: tuple[str, str] = ("quantity", "value")
) -> None:
    """Print a two-column Rich table."""
    table = Table(title=escape(title), title_justify="left")
    table.add_column(escape(headers[0]), style="bold")
    table.add_column(escape(headers[1]), justify="right")
    for key, value in rows:
        table.add_row(escape(key), escape(value))
    stdout.print(table)


def emit(data: Mapping[str, Any], fmt: OutputFormat, table: Callable[[], None]) -> None:
    """Print ``data`` as JSON, or call ``table`` to print it for people."""
    if fmt is OutputFormat.json:
        typer.echo(dumps(data))
    else:
        table()
