"""Command-line interface: the Typer app ``usblkit`` (the top layer; models never import it)."""

from __future__ import annotations

from usblkit.cli import fim, link_budget, plan, reproduce, scenario_cmd, simulate  # noqa: F401
from usblkit.cli._app import app

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    app()
