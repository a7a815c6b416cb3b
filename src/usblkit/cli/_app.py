"""The Typer application object; command modules register themselves on it."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import typer
from typer.core import TyperGroup

from usblkit.cli import _output

try:  # Typer >= 0.20 vendors its own copy of click
    from typer._click import exceptions as _cx
except ImportError:  # pragma: no cover - older Typer on real click
    from click import exceptions as _cx  # type: ignore[no-redef]


EXIT_INTERRUPTED = 130
_reported: list[str] = []


def say_interrupted(message: str = "interrupted") -> None:
    """Print the one line of a Ctrl-C (once per run, however many layers see it)."""
    if not _reported:
        _reported.append(message)
        sys.stderr.write(f"usblkit: {' '.join(message.split())}\n")
        sys.stderr.flush()


class _OneLineErrors(TyperGroup):
    """A group whose usage errors are one line on stderr (exit 2), as are the model errors.

    Ctrl-C anywhere (parsing, a command, printing) is one line and exit 130: the commands say
    what happened to their output (``guarded``); elsewhere this group says "interrupted".
    """

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            say_interrupted()
            raise typer.Exit(EXIT_INTERRUPTED) from None

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        try:
            rv = super().main(
                args=args,
                prog_name=prog_name,
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
        except _cx.NoArgsIsHelpError as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except _cx.ClickException as exc:
            hint = ""
            ctx = getattr(exc, "ctx", None)
            if ctx is not None:
                hint = f" (see '{ctx.command_path} --help')"
            message = " ".join(exc.format_message().split()).replace("Value error, ", "")
            sys.stderr.write(f"usblkit: error: {message}{hint}\n")
            sys.exit(exc.exit_code)
        except (typer.Abort, KeyboardInterrupt):
            say_interrupted()
            sys.exit(EXIT_INTERRUPTED)
        except Exception as exc:
            # a Ctrl-C while Typer parses (it may import pydantic then) can come out as another
            # error: "Error calling __set_name__" (RuntimeError), a module's ImportError
            if not _output.caused_by_interrupt(exc):
                raise
            say_interrupted()
            sys.exit(EXIT_INTERRUPTED)
        finally:
            reported = bool(_reported)
            _reported.clear()
        if rv == EXIT_INTERRUPTED and not reported:
            say_interrupted()  # Typer turned a Ctrl-C while parsing into a silent Exit(130)
            _reported.clear()
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)  # Exit(code) comes back as its code


def run_app(application: typer.Typer, args: Sequence[str] | None = None) -> int:
    """Run the app; return its exit status (0, 2 for bad input, 130 after Ctrl-C)."""
    try:
        application(args=args)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


app = typer.Typer(
    name="usblkit",
    cls=_OneLineErrors,
    help=(
        "Cooperative USBL positioning of AUV formations by a surface vehicle: link budget, "
        "Fisher information, optimal formations, Dubins route planning, Monte Carlo."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

scenario_app = typer.Typer(
    help="List, show and validate scenario files.", no_args_is_help=True, rich_markup_mode=None
)
app.add_typer(scenario_app, name="scenario")
