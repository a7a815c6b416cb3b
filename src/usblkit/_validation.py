"""Argument checks shared by the model functions.

Every check raises :class:`ValueError` whose message names the argument, the allowed range and
the offending value, so that the CLI can print it as a single line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray


def _fmt_interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    left = "(" if lo_open or math.isinf(lo) else "["
    right = ")" if hi_open or math.isinf(hi) else "]"
    return f"{left}{lo:g}, {hi:g}{right}"


def as_float_array(name: str, value: ArrayLike) -> FloatArray:
    """Convert to a float array; reject NaN and infinities."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric; got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].flat[0]
        raise ValueError(f"{name} must be finite; got {bad}")
    return arr


def check_range(
    name: str,
    value: ArrayLike,
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> FloatArray:
    """Return ``value`` as a finite float array, raising if any element is outside the range."""
    arr = as_float_array(name, value)
    below = arr <= lo if lo_open else arr < lo
    above = arr >= hi if hi_open else arr > hi
    bad = below | above
    if np.any(bad):
        offending = arr[bad].flat[0]
        unit_s = f" {unit}" if unit else ""
        raise ValueError(
            f"{name} must be in {_fmt_interval(lo, hi, lo_open, hi_open)}{unit_s}; "
            f"got {offending:g}"
        )
    return arr


def check_positive(name: str, value: ArrayLike, *, unit: str = "") -> FloatArray:
    """Strictly positive, finite."""
    return check_range(name, value, lo=0.0, lo_open=True, unit=unit)


def check_nonnegative(name: str, value: ArrayLike, *, unit: str = "") -> FloatArray:
    """Non-negative, finite."""
    return check_range(name, value, lo=0.0, unit=unit)


def freeze_checked(
    obj: object, checks: Mapping[str, Mapping[str, Any]], *, prefix: str = ""
) -> None:
    """Store each named field of the frozen dataclass ``obj`` as a float checked on its range.

    ``checks`` maps a field name to the keywords of :func:`check_range` (``lo``, ``hi``,
    ``unit``, ...); an error names the field ``prefix + name``. For ``__post_init__``.
    """
    for name, kw in checks.items():
        value = float(check_range(f"{prefix}{name}", getattr(obj, name), **kw))
        object.__setattr__(obj, name, value)


def freeze_nonnegative(obj: object, units: Mapping[str, str], *, prefix: str = "") -> None:
    """:func:`freeze_checked` with every named field non-negative; ``units`` maps name to unit."""
    checks = {name: {"lo": 0.0, "unit": unit} for name, unit in units.items()}
    freeze_checked(obj, checks, prefix=prefix)


def check_last_axis(name: str, arr: FloatArray, size: int) -> FloatArray:
    """Require ``arr.shape[-1] == size``."""
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}); got shape {arr.shape}")
    return arr
