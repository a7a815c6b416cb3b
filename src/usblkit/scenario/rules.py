"""The rule of one scenario key, and the checks that apply it.

A :class:`FieldRule` says what one TOML key accepts (kind, range, choices, unit, default); the
rules themselves are written once, on the fields of the dataclasses in
:mod:`usblkit.scenario.model` (``key("frequency_khz", number(...), si=...)``). This module only
knows how to check a value or a table against rules and how to word the error: one line naming
the key, the value and the allowed range (the CLI prints it and exits 2).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["REQUIRED", "FieldRule", "ScenarioError", "check_value", "fail", "validate_keys"]


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the key and allowed range."""


REQUIRED: Any = object()
"""Default of a key that must be given."""


@dataclass(frozen=True)
class FieldRule:
    """The validation rule of one scenario key (public, for other spec files to reuse).

    ``kind`` is ``"float"``, ``"int"``, ``"str"``, ``"float_list"`` or ``"int_list"``;
    ``default`` is the value when the key is absent (:data:`REQUIRED`: it must be given);
    numbers must lie in ``[lo, hi]`` (``lo_open``/``hi_open`` exclude an end), strings in
    ``choices`` when given. ``optional`` keys may be absent with no value (``None``, or ``""``
    for a string); they are then left out of the scenario's :meth:`~Scenario.to_dict`.
    """

    kind: str
    default: Any = None
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    choices: Sequence[str] = ()  # a tuple, or a registry's live names (vocab.GUIDANCES)
    unit: str = ""
    optional: bool = False

    def describe(self) -> str:
        """The allowed values, as error messages word them."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        left = "(" if self.lo_open or math.isinf(self.lo) else "["
        right = ")" if self.hi_open or math.isinf(self.hi) else "]"
        what = {"int": "an integer", "int_list": "a list of integers"}.get(self.kind, "a number")
        if self.kind == "float_list":
            what = "a list of numbers"
        unit = f" {self.unit}" if self.unit else ""
        return f"{what} in {left}{self.lo:g}, {self.hi:g}{right}{unit}"

    def check(self, where: str, value: Any) -> Any:
        """Validate ``value`` (reported as ``where``); return it as int, float, str or list."""
        return check_value(where, value, self)


def fail(where: str, value: Any, rule: FieldRule | str) -> ScenarioError:
    """The error for ``where = value``: ``expected <rule.describe() or the given text>``."""
    allowed = rule if isinstance(rule, str) else rule.describe()
    return ScenarioError(f"{where} = {value!r} is invalid: expected {allowed}")


def _check_number(where: str, value: Any, rule: FieldRule, integer: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(where, value, rule)
    if integer and not isinstance(value, int):
        raise fail(where, value, rule)
    if isinstance(value, float) and not math.isfinite(value):
        raise fail(where, value, rule)
    lo_bad = value <= rule.lo if rule.lo_open else value < rule.lo
    hi_bad = value >= rule.hi if rule.hi_open else value > rule.hi
    if lo_bad or hi_bad:
        raise fail(where, value, rule)
    return value


def check_value(where: str, value: Any, rule: FieldRule) -> Any:
    """Validate one value against ``rule``; return it as int, float, str or list."""
    if rule.kind == "str":
        if not isinstance(value, str):
            raise fail(where, value, "a string" if not rule.choices else rule)
        if rule.choices and value not in rule.choices:
            raise fail(where, value, rule)
        return value
    if rule.kind in ("float", "int"):
        v = _check_number(where, value, rule, integer=rule.kind == "int")
        return float(v) if rule.kind == "float" else int(v)
    if rule.kind in ("float_list", "int_list"):
        if not isinstance(value, list) or not value:
            raise fail(where, value, rule)
        integer = rule.kind == "int_list"
        out = [_check_number(f"{where}[{i}]", v, rule, integer) for i, v in enumerate(value)]
        return [int(v) for v in out] if integer else [float(v) for v in out]
    raise AssertionError(rule.kind)  # pragma: no cover


def validate_keys(where: str, table: Any, rules: Mapping[str, FieldRule]) -> dict[str, Any]:
    """Validate a table against ``rules``: no unknown key, required keys given, defaults filled.

    Returns every key of ``rules`` in rule order (absent ones with a copy of their default).
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table; got {table!r}")
    unknown = sorted(set(table) - set(rules))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key {unknown[0]!r}; allowed keys: {', '.join(sorted(rules))}"
        )
    out: dict[str, Any] = {}
    for key, rule in rules.items():
        if key in table:
            out[key] = check_value(f"{where}.{key}", table[key], rule)
        elif rule.default is REQUIRED:
            raise ScenarioError(f"{where}.{key} is required ({rule.describe()})")
        else:
            out[key] = copy.deepcopy(rule.default)
    return out
