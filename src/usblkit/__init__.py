"""usblkit: cooperative USBL positioning of AUV formations by a surface vehicle.

Reference [1]: "Fisher-Information-Matrix-Based USBL Cooperative Location in USV-AUV Networks"
(the paper in ``shared/seed``). Equation numbers in docstrings are that paper's; where the code
departs from a printed equation the docstring carries a ``.. note:: Erratum``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("usblkit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
