"""Which dependency lock an installation matches, for the provenance of every output.

A source checkout carries ``requirements/lock.txt``: the exact versions of every dependency
(CPython 3.11 on Linux x86_64), written by ``make lock`` and installed by ``make demo`` /
``make test``. An installed wheel carries no lock. :func:`lock_record` finds the lock of the
checkout this package is imported from (an editable install or ``src/`` on the path), hashes
it and compares its pins with the installed distributions; :func:`dependency_versions` gives
the installed version of each dependency usblkit declares.

Standard library only, no subprocess, nothing done at import: the installed versions are
read once per process, when first asked, from the names of the installers' metadata folders.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["LOCK_FILE", "checkout_root", "dependency_versions", "lock_record", "read_pins"]

LOCK_FILE = "requirements/lock.txt"
"""The lock's path relative to the checkout's root."""

MAX_DIFFERENCES = 10
"""At most this many differing packages are listed in a record (all are counted)."""

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(?:\[[^\]]*\])?\s*==\s*([^\s;\\]+)")
_NAME = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def canonical_name(name: str) -> str:
    """A distribution name normalised as PEP 503 does (``Jinja2``, ``tomli_w`` -> ``tomli-w``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_pins(text: str) -> dict[str, str]:
    """The ``name==version`` pins of a requirements file, by canonical name.

    Comments, hash continuation lines, options and environment markers are ignored.
    """
    pins: dict[str, str] = {}
    for line in text.splitlines():
        m = _PIN.match(line)
        if m:
            pins[canonical_name(m.group(1))] = m.group(2)
    return pins


def checkout_root() -> Path | None:
    """The source checkout this package is imported from, or None (an installed wheel).

    A checkout is the folder holding ``src/usblkit`` (this package) and usblkit's
    ``pyproject.toml``.
    """
    package = Path(__file__).resolve().parent
    root = package.parent.parent
    if package.parent.name != "src":
        return None
    try:
        text = (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return None
    return root if re.search(r'(?m)^name\s*=\s*"usblkit"\s*$', text) else None


@lru_cache(maxsize=1)
def installed_versions() -> dict[str, str]:
    """Version of every distribution on ``sys.path``, by canonical name.

    Read from the names of the ``NAME-VERSION.dist-info`` (and ``NAME-VERSION[-pyX.Y].egg-info``)
    folders that installers write, not by parsing each METADATA file: 1 ms instead of ~100 ms.
    The first of two same-named distributions on ``sys.path`` wins, as for imports.
    """
    versions: dict[str, str] = {}
    for entry in sys.path:
        try:
            names = sorted(os.listdir(entry or "."))
        except OSError:  # a zip file, a missing folder
            continue
        for folder in names:
            stem, dot, kind = folder.rpartition(".")
            if kind not in ("dist-info", "egg-info") or not dot:
                continue
            name, _, version = stem.partition("-")
            version = version.split("-")[0]
            if name and version:
                versions.setdefault(canonical_name(name), version)
    return versions


def lock_record(
    root: Path | None = None, *, installed: dict[str, str] | None = None
) -> dict[str, Any]:
    """Which lock produced this environment, for provenance.

    Parameters
    ----------
    root : the checkout whose ``requirements/lock.txt`` is read; default :func:`checkout_root`.
    installed : installed versions by canonical name; default :func:`installed_versions`.

    Returns
    -------
    ``{"file": "requirements/lock.txt", "sha256": hex digest of the file, "packages": number of
    pins, "matches_installed": True when every pinned package is installed at its pinned
    version, "n_differences": how many are not, "differences": {name: {"locked", "installed"}}
    for the first ten by name}``; packages installed beyond the lock do not count. Without a
    lock (an installed wheel, or a checkout without the file) ``{"file": "none", "sha256": None,
    "matches_installed": None, "reason": ...}``.
    """
    if root is None:
        root = checkout_root()
    if root is None:
        return _no_lock("installed from a wheel or an sdist, which carry no lock")
    try:
        data = (root / LOCK_FILE).read_bytes()
    except OSError:
        return _no_lock(f"the checkout has no {LOCK_FILE}")
    pins = read_pins(data.decode("utf-8", errors="replace"))
    have = installed_versions() if installed is None else installed
    differ = {
        name: {"locked": version, "installed": have.get(name)}
        for name, version in sorted(pins.items())
        if have.get(name) != version
    }
    return {
        "file": LOCK_FILE,
        "sha256": hashlib.sha256(data).hexdigest(),
        "packages": len(pins),
        "matches_installed": bool(pins) and not differ,
        "n_differences": len(differ),
        "differences": dict(list(differ.items())[:MAX_DIFFERENCES]),
    }


def _no_lock(reason: str) -> dict[str, Any]:
    return {"file": "none", "sha256": None, "matches_installed": None, "reason": reason}


def dependency_versions(installed: dict[str, str] | None = None) -> dict[str, str]:
    """Installed version of each dependency usblkit declares (extras included) and llvmlite.

    Packages not installed (an extra left out) are omitted; empty when usblkit itself is not
    installed (its metadata lists the dependencies).
    """
    have = installed_versions() if installed is None else installed
    try:
        requirements = metadata.requires("usblkit") or []
    except metadata.PackageNotFoundError:
        return {}
    names = {canonical_name(m.group(1)) for r in requirements if (m := _NAME.match(r))}
    names.add("llvmlite")  # numba's compiler: the compiled kernels' code depends on it
    return {name: have[name] for name in sorted(names) if name in have}
