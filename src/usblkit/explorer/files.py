"""Where the explorer may write: one folder, and a writer that follows the CLI's output rule.

The page saves the scenario and exports the route as files on the machine that runs the
server. Two rules apply, checked before anything is written:

* **Only inside the explorer's folder** (the folder ``usblkit explore`` was started in, shown
  on the page). A typed name is relative to it; a name that resolves outside it (``..``, an
  absolute path elsewhere, a symbolic link out of it) is refused. A missing sub-folder of it is
  created (usblkit made it); no folder is ever created outside it.
* **Never replace what usblkit did not write.** The writer is the CLI's (``usblkit.cli.
  _output``, passed in by ``usblkit explore`` as a :class:`FileSink`; the explorer never
  imports the CLI): a new name is written, a file that usblkit wrote and that is unchanged
  since is replaced only after the page has asked (a confirmation dialog), anything else is
  refused with the CLI's one-line message.

Plain Python (no Bokeh): tested without a browser, and in the browser through the real CLI.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

__all__ = ["FileSink", "Workspace"]


class FileSink(Protocol):
    """Writes one text file under the CLI's output rule (``usblkit.cli._output``)."""

    def check(self, path: Path) -> bool:
        """Raise ``ValueError`` (one line) if ``path`` may not be written; else True when it
        exists (a file usblkit wrote: ask before replacing it), False when it is new."""

    def write(self, path: Path, text: str) -> None:
        """Check again, then write ``text`` to ``path`` atomically (and record it as usblkit's)."""


@dataclass(frozen=True)
class Workspace:
    """The explorer's folder (``root``, absolute) and the :class:`FileSink` that writes in it."""

    root: Path
    sink: FileSink

    def resolve(self, typed: str, *, suffixes: Sequence[str], what: str) -> Path:
        """The absolute path of the typed name, or ``ValueError`` saying why it is refused.

        ``suffixes`` are the allowed file suffixes (lower case, with the dot); ``what`` names the
        file in messages ("scenario file").
        """
        name = typed.strip()
        if not name:
            raise ValueError(f"{what}: give a file name (in {str(self.root)!r})")
        path = Path(os.path.expanduser(name))
        if not path.is_absolute():
            path = self.root / path
        path = Path(os.path.normpath(path))
        if path.suffix.lower() not in suffixes:
            allowed = " or ".join(suffixes)
            raise ValueError(f"{what} {name!r}: the name must end in {allowed}")
        root = Path(os.path.realpath(self.root))
        # the real location of the nearest existing ancestor: a link cannot lead out of root
        existing = next(p for p in [path.parent, *path.parent.parents] if p.exists())
        real = Path(os.path.realpath(existing)) / path.parent.relative_to(existing) / path.name
        if real != root and root not in real.parents:
            raise ValueError(
                f"{what} {name!r} lies outside the explorer's folder {str(root)!r}; the page "
                "writes only inside it (start `usblkit explore` in another folder to write there)"
            )
        if path.is_symlink():
            raise ValueError(f"{what} {name!r} is a symbolic link; choose another name")
        return path

    def exists_as_ours(self, path: Path) -> bool:
        """The sink's check: ``ValueError`` if refused, True if it replaces a file of usblkit."""
        return self.sink.check(path)

    def write(self, path: Path, text: str) -> Path:
        """Check, create the missing folders (inside :attr:`root`), write through the sink.

        Folders created for a write that then fails are removed again.
        """
        self.sink.check(path)
        missing = [p for p in [path.parent, *path.parent.parents] if not p.exists()]
        try:
            for folder in reversed(missing):
                folder.mkdir()
            self.sink.write(path, text)
        except BaseException:
            for folder in missing:  # deepest first
                try:
                    folder.rmdir()
                except OSError:
                    break
            raise
        return path
