"""Command-line interface: the Typer app ``usblkit`` (the top layer; models never import it)."""

from __future__ import annotations

from usblkit.cli import (  # noqa: F401  (register the commands)
    explore,
    fim,
    link_budget,
    montecarlo_cmd,
    plan,
    reproduce,
    scenario_cmd,
    simulate,
    sweep_cmd,
)
from usblkit.cli._app import app

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    app()
