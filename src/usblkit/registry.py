"""Registries: the named entries of an extension point, listed in one place.

A :class:`Registry` maps a name to an entry (a function, or a small frozen dataclass naming
the functions of the entry) with a one-line description, in the order the entries were
added, which is the order shown to users (CLI choices, help texts, docs). A name is
registered once: a duplicate is refused, so two modules cannot silently replace each other.

An entry may be a :class:`Ref` (``"package.module:attribute"``) that is imported on first
use, so that a registry can be declared in a light module (the CLI reads the names and
descriptions at start-up without importing NumPy) and still point at the implementation.

The extension points and where their registries live (each has a recipe in
docs/architecture.md, "How to add a ..."):

* :data:`usblkit.vocab.PROFILE_SOURCES` and :data:`usblkit.vocab.PROFILE_FILES`,
  :data:`usblkit.vocab.LOG_FORMATS`, :data:`usblkit.vocab.EXPORT_FORMATS` and
  :data:`usblkit.vocab.ESTIMATOR_MODELS` (the Monte Carlo's models) (names and references,
  standard library only);
* :data:`usblkit.policy_registry.GUIDANCE_REGISTRY` and
  :data:`usblkit.policy_registry.FORMATION_POLICY_REGISTRY` (the mission's policies);
* :data:`usblkit.reproduce.REPORT_STAGES` (the report's stages);
* :data:`usblkit.cli.COMMANDS` (the CLI's commands).

Imports only the standard library.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Generic, TypeVar, cast, overload

__all__ = ["Entry", "Names", "Ref", "Registry", "load"]

T = TypeVar("T")
F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Ref:
    """A reference ``"package.module:attribute"`` to an object, imported by :meth:`load`."""

    target: str

    def __post_init__(self) -> None:
        module, sep, attr = self.target.partition(":")
        if not (module and sep and attr):
            raise ValueError(f"a reference is 'package.module:attribute'; got {self.target!r}")

    def load(self) -> Any:
        """Import the module and return the attribute (dotted attributes are followed)."""
        module, _, attr = self.target.partition(":")
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
        return obj


def load(obj: Any) -> Any:
    """``obj``, or the object it refers to when it is a :class:`Ref`."""
    return obj.load() if isinstance(obj, Ref) else obj


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered name: its value (or a :class:`Ref` to it) and a one-line description."""

    name: str
    value: T | Ref
    description: str


class Registry(Generic[T]):
    """Named entries of one extension point, in registration order (module docstring).

    Parameters
    ----------
    kind : str
        What an entry is, for messages (``"log format"``).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry[T]] = {}

    def add(self, name: str, value: T | Ref, *, description: str) -> T | Ref:
        """Register ``value`` under ``name``; refuse a name that is taken. Returns ``value``."""
        if not isinstance(name, str) or not name or name != name.strip():
            raise ValueError(f"a {self.kind} name is a non-empty word; got {name!r}")
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered already")
        text = " ".join(description.split())
        if not text or text != description.strip() or "\n" in description:
            raise ValueError(f"{self.kind} {name!r}: the description is one non-empty line")
        self._entries[name] = Entry(name, value, text)
        return value

    def register(self, name: str, *, description: str) -> Callable[[F], F]:
        """Decorator form of :meth:`add` for a function entry."""

        def deco(fn: F) -> F:
            self.add(name, cast(T, fn), description=description)
            return fn

        return deco

    def remove(self, name: str) -> None:
        """Unregister ``name`` (which must be registered)."""
        self.entry(name)
        del self._entries[name]

    @contextmanager
    def added(self, name: str, value: T | Ref, *, description: str) -> Iterator[T | Ref]:
        """Register an entry for the duration of a ``with`` block (tests, temporary plug-ins)."""
        self.add(name, value, description=description)
        try:
            yield value
        finally:
            self._entries.pop(name, None)

    def entry(self, name: str) -> Entry[T]:
        """The entry of ``name``; a one-line ``ValueError`` naming the choices if unknown."""
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            allowed = ", ".join(map(repr, self._entries))
            raise ValueError(f"{self.kind} must be one of {allowed}; got {name!r}") from None

    def get(self, name: str) -> T:
        """The value of ``name`` (a :class:`Ref` is imported now)."""
        return cast(T, load(self.entry(name).value))

    def names(self) -> tuple[str, ...]:
        """The registered names, in order."""
        return tuple(self._entries)

    def view(self, where: Callable[[Entry[T]], bool] | None = None) -> Names:
        """The registered names as a live sequence (it follows later additions and removals):
        what a vocabulary constant such as :data:`usblkit.vocab.GUIDANCES` holds. With
        ``where``, only the names of the entries it accepts (it reads the entry as registered:
        a :class:`Ref` is not imported)."""
        return Names(self, where)

    def entries(self) -> tuple[Entry[T], ...]:
        """The entries, in order."""
        return tuple(self._entries.values())

    def describe(self, names: Iterable[str] | None = None, *, last: str = "or") -> str:
        """``"a (what a is), b (what b is) or c (what c is)"`` for help texts: every entry, or
        those of ``names``."""
        chosen = self._entries.values() if names is None else [self.entry(n) for n in names]
        parts = [f"{e.name} ({e.description})" for e in chosen]
        if len(parts) < 2:
            return "".join(parts)
        return f"{', '.join(parts[:-1])} {last} {parts[-1]}"

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"


class Names(Sequence[str]):
    """The names of a :class:`Registry` in order, read live (a view, not a copy)."""

    def __init__(
        self, registry: Registry[Any], where: Callable[[Entry[Any]], bool] | None = None
    ) -> None:
        self._registry = registry
        self._where = where

    def _names(self) -> tuple[str, ...]:
        if self._where is None:
            return self._registry.names()
        return tuple(e.name for e in self._registry.entries() if self._where(e))

    @overload
    def __getitem__(self, i: int) -> str: ...

    @overload
    def __getitem__(self, i: slice) -> Sequence[str]: ...

    def __getitem__(self, i: int | slice) -> str | Sequence[str]:
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __contains__(self, name: object) -> bool:
        return name in self._names()

    def __repr__(self) -> str:
        return f"Names({self._names()!r})"
