"""How a model dataclass field names its TOML key(s), rule(s) and SI conversion.

Each field of a scenario dataclass is declared with one of these helpers; its
``dataclasses.field`` metadata holds a :class:`Spec`, which :mod:`usblkit.scenario.load`
reads to validate a table and build the dataclass. So a key is written once, next to the
attribute it becomes:

* :func:`key` -- one key, one rule, an optional SI conversion (``si=khz_to_hz``);
* :func:`keys` -- several keys that together make one attribute (``waypoints`` from
  ``waypoints_east_m`` and ``waypoints_north_m``): ``si`` takes their values in order;
* :func:`one_of` -- either/or forms of one attribute (``heading_deg`` or ``course_deg``);
  exactly one must be given, each alternative may be several keys (``x_m, y_m`` or
  ``lat_deg, lon_deg``), each has its own conversion;
* :func:`table` -- a nested table parsed into another dataclass (``[usv.start]``);
* :func:`tables` -- an array of tables (``[[auv]]``) parsed into a tuple of dataclasses;
* :func:`section` -- a top-level ``[section]`` of the scenario.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from usblkit.scenario.rules import FieldRule

__all__ = ["Alternative", "Spec", "key", "keys", "one_of", "section", "specs", "table", "tables"]


def _identity(value: Any) -> Any:
    return value


@dataclass(frozen=True)
class Alternative:
    """One form of a :func:`one_of` field: its keys, its conversion and what it means."""

    keys: tuple[tuple[str, FieldRule], ...]
    si: Callable[..., Any]
    meaning: str = ""


@dataclass(frozen=True)
class Spec:
    """Where a dataclass field comes from in the TOML file (see the module docstring).

    ``kind`` is ``"keys"`` (one or more keys, converted by ``si``), ``"one_of"``
    (``alternatives``), ``"table"`` / ``"tables"`` / ``"section"`` (``name`` and ``cls``).
    """

    kind: str
    keys: tuple[tuple[str, FieldRule], ...] = ()
    si: Callable[..., Any] = _identity
    alternatives: tuple[Alternative, ...] = ()
    name: str = ""
    cls: type | None = None
    label: str = ""

    @property
    def rules(self) -> tuple[tuple[str, FieldRule], ...]:
        """Every (key, rule) pair this field reads, in file order."""
        if self.kind == "one_of":
            return tuple(kr for alt in self.alternatives for kr in alt.keys)
        return self.keys


def _field(spec: Spec, default: Any = dataclasses.MISSING) -> Any:
    return dataclasses.field(default=default, metadata={"scenario": spec})


def key(name: str, rule: FieldRule, *, si: Callable[[Any], Any] = _identity) -> Any:
    """A field read from one key ``name`` under ``rule``, converted to SI by ``si``."""
    return _field(Spec("keys", keys=((name, rule),), si=si))


def keys(*pairs: tuple[str, FieldRule], si: Callable[..., Any]) -> Any:
    """A field made of several keys; ``si(*values)`` builds it (values in ``pairs`` order)."""
    return _field(Spec("keys", keys=tuple(pairs), si=si))


def one_of(*alternatives: Alternative) -> Any:
    """A field given in exactly one of several forms (their keys are ``optional`` rules)."""
    return _field(Spec("one_of", alternatives=tuple(alternatives)))


def table(name: str, cls: type) -> Any:
    """An optional nested table ``[parent.name]`` parsed into ``cls`` (``None`` when absent)."""
    return _field(Spec("table", name=name, cls=cls))


def tables(name: str, cls: type, label: str) -> Any:
    """An array of tables ``[[name]]`` parsed into a tuple of ``cls`` (``label`` for errors)."""
    return _field(Spec("tables", name=name, cls=cls, label=label))


def section(name: str, cls: type) -> Any:
    """A top-level table ``[name]`` parsed into ``cls`` (all defaults when absent)."""
    return _field(Spec("section", name=name, cls=cls))


def specs(cls: type) -> Iterator[tuple[str, Spec]]:
    """(attribute, spec) of the fields of ``cls`` that come from the file, in field order."""
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("scenario")
        if spec is not None:
            yield f.name, spec
