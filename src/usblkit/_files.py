"""Atomic file replacement: the one place that writes a temporary file and renames it.

Every file usblkit writes (command outputs, figures, manifests, sweep task files) is first
written to a temporary file in the target's folder and then renamed over the target, so that
the target is always either its old or its new version, never half written; on any error
(Ctrl-C included) the temporary file is removed and the target is untouched.

Standard library only: imported at start-up by the CLI.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["public_mode", "replacing"]


def public_mode(directory: bool = False) -> int:
    """The permission bits a plain ``open``/``mkdir`` would give under the current umask.

    ``tempfile`` creates private files (0600) and folders (0700); outputs are meant to be shared.
    """
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


@contextlib.contextmanager
def replacing(
    target: Path, *, prefix: str | None = None, suffix: str = "", public: bool = True
) -> Iterator[str]:
    """Yield the name of a new, empty temporary file next to ``target``; rename it over
    ``target`` when the block ends without an error, remove it otherwise.

    Parameters
    ----------
    target : Path
        The file to replace (its folder must exist).
    prefix : str, optional
        Prefix of the temporary file's name (default: ``"." + target.name + "."``, hidden).
    suffix : str
        Suffix of the temporary file's name (writers that choose the format by it need it).
    public : bool
        Give the file the mode of a plain ``open`` (:func:`public_mode`) before the rename;
        ``False`` keeps ``tempfile``'s private 0600.
    """
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}." if prefix is None else prefix, suffix=suffix, dir=target.parent
    )
    os.close(fd)
    try:
        yield tmp
        if public:
            os.chmod(tmp, public_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
