"""Command-line interface: the Typer app ``usblkit`` (the top layer; models never import it).

The command modules import only Typer and the standard library at module level (the models,
NumPy, Matplotlib, Rich and Dask are imported inside the commands), so that ``usblkit --help``
starts fast; :func:`main` installs the Ctrl-C handler before anything else is imported.
"""

from __future__ import annotations

from usblkit._entry import main
from usblkit.cli import (  # noqa: F401  (register the commands)
    calibrate_cmd,
    error_budget_cmd,
    explore,
    fim,
    guidance_cmd,
    link_budget,
    montecarlo_cmd,
    plan,
    reproduce,
    scenario_cmd,
    simulate,
    sweep_cmd,
    track,
)
from usblkit.cli._app import app

__all__ = ["app", "main"]
