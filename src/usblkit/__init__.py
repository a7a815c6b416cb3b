"""usblkit: cooperative USBL positioning of AUV formations by a surface vehicle.

A docstring's [1] is the paper below (its reference is given here, not in each module) unless
the module's own References name another [1]. Equation numbers in docstrings are that paper's;
where the code departs from a printed equation the docstring carries a ``.. note:: Erratum``.

References
----------
[1] Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks (shared/seed).
"""

from __future__ import annotations

__all__ = ["__version__"]

__version__: str  # set by __getattr__ on first use (no import here: the CLI's first moments are
# before its Ctrl-C handler, and ``typing`` alone takes ~10 ms to import)


def __getattr__(name: str) -> str:
    # the version is looked up on first use: importlib.metadata costs ~50 ms of CLI start-up
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("usblkit")
        except PackageNotFoundError:  # pragma: no cover - a source tree without install
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module 'usblkit' has no attribute {name!r}")
