"""Console-script entry point ``usblkit``: imports the CLI only when called.

The installed ``usblkit`` script is the ``__main__`` of the process, and the worker processes
that ``multiprocessing`` spawns (Dask's ``processes`` scheduler) re-import the parent's
``__main__``; pointing the script here instead of at :mod:`usblkit.cli` keeps that re-import
to this file, so a sweep worker imports only the sweep engine (~0.3 s), not the whole CLI with
Typer, Rich and Matplotlib (~2.5 s of CPU per worker).
"""

from __future__ import annotations


def main() -> None:
    """Run the Typer app (:func:`usblkit.cli.main`)."""
    from usblkit.cli import main as cli_main

    cli_main()
