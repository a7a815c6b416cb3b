"""Command-line interface: the Typer app ``usblkit`` (the top layer; models never import it).

The commands are registered in one place, :data:`COMMANDS` (``cli/_app.py``), and put on the
app by :func:`install` when this package is imported. The command modules import only Typer
and the standard library at module level (the models, NumPy, Matplotlib, Rich and Dask are
imported inside the commands), so that ``usblkit --help`` starts fast; :func:`main` installs
the Ctrl-C handler before anything else is imported.
"""

from __future__ import annotations

from usblkit._entry import main
from usblkit.cli._app import COMMANDS, app, install

install()

__all__ = ["COMMANDS", "app", "install", "main"]
