"""The Typer application and its commands, registered in one place (:data:`COMMANDS`).

A command is a function in a command module (``cli/<name>.py``, importing only Typer, the
standard library and :mod:`usblkit.vocab` at module level); :data:`COMMANDS` names it with a
one-line description (the line ``usblkit --help`` lists) and :func:`install` puts the
registered commands on :data:`app`, in order. A name ``"scenario list"`` is the command
``list`` of the group ``scenario`` (:data:`GROUPS`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import typer
from typer.core import TyperGroup

from usblkit.cli import _output
from usblkit.registry import Ref, Registry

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
profile_app = typer.Typer(
    help="Show sound-speed profiles as usblkit reads them.", no_args_is_help=True,
    rich_markup_mode=None,
)  # fmt: skip
app.add_typer(profile_app, name="profile")

#: Command groups by name: ``usblkit scenario ...``, ``usblkit profile ...``.
GROUPS: dict[str, typer.Typer] = {"scenario": scenario_app, "profile": profile_app}

#: The CLI's commands, in the order ``usblkit --help`` lists them (module docstring).
COMMANDS: Registry[Callable[..., Any]] = Registry("command")
for _name, _target, _text in (
    ("calibrate", "calibrate_cmd:calibrate_cmd",
     "The array's installation from records, or a pattern's bound"),
    ("error-budget", "error_budget_cmd:error_budget_cmd",
     "Position error per source at sea (beyond the paper)"),
    ("explore", "explore:explore", "Interactive explorer in the browser"),
    ("fim-map", "fim:fim_map", "lg det J_m over horizontal distance and depth (Fig. 5)"),
    ("formation", "fim:formation_cmd", "Optimal formation of m AUVs (§3.3, Fig. 3)"),
    ("compare-guidance", "guidance_cmd:compare_guidance",
     "Missions per guidance and formation policy"),
    ("live", "live:live",
     "Live streams in: real-time tracks, a recording, plotter and autopilot out"),
    ("link-budget", "link_budget:link_budget",
     "Detection range, noise and losses of the link (Eqs. 1-9)"),
    ("montecarlo", "montecarlo_cmd:montecarlo_cmd",
     "Monte Carlo point error next to its bound (Fig. 7)"),
    ("plan", "plan:plan", "Shortest Dubins route past every AUV circle (Fig. 6)"),
    ("rays", "rays_cmd:rays_cmd",
     "Rays of the water: profile, ray fan, eigenrays vs straight lines (beyond the paper)"),
    ("replay", "live:replay", "Send a log to UDP or TCP in real time (drives usblkit live)"),
    ("reproduce", "reproduce:reproduce", "Every figure of the paper, with the report"),
    ("simulate", "simulate:simulate",
     "A whole mission in time: guidance, TDMA fixes, EKF, PCRLB"),
    ("sweep", "sweep_cmd:sweep", "The bound (and Monte Carlo) over a grid of axes, on Dask"),
    ("track", "track:track", "Filter and smooth the tracks of a USBL/GNSS field log"),
    ("scenario list", "scenario_cmd:scenario_list",
     "List the scenario presets shipped with usblkit"),
    ("scenario show", "scenario_cmd:scenario_show", "Print a scenario (TOML, or validated JSON)"),
    ("scenario validate", "scenario_cmd:scenario_validate", "Check a scenario file"),
    ("profile show", "profile_cmd:profile_show",
     "Print and plot a sound-speed profile or CTD cast as read"),
):  # fmt: skip
    COMMANDS.add(_name, Ref(f"usblkit.cli.{_target}"), description=_text)
del _name, _target, _text


def install() -> None:
    """Put the commands of :data:`COMMANDS` on :data:`app` and its groups, in order.

    Idempotent: the app's commands become exactly the registered ones (a command added to or
    removed from the registry after start-up takes effect at the next call).
    """
    for typer_app in (app, *GROUPS.values()):
        typer_app.registered_commands.clear()
    for name in COMMANDS:
        group, _, command = name.rpartition(" ")
        target = GROUPS[group] if group else app
        short = COMMANDS.entry(name).description + "."
        target.command(command, short_help=short)(COMMANDS.get(name))


def _print_version(value: bool) -> None:
    if value:
        from usblkit import __version__  # the installed distribution's (pyproject.toml)

        sys.stdout.write(f"usblkit {__version__}\n")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_print_version,
        is_eager=True,
        help="Print the version of usblkit and exit.",
    ),
) -> None:
    """The options of ``usblkit`` itself, before the command (the help text is the app's)."""
