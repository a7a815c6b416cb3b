"""The registries of the mission's policies: USV guidance and the formation's response.

Each policy is registered once, here, by name with a one-line description and its factory:
a callable ``factory(setup) -> policy`` of a validated
:class:`usblkit.mission.config.MissionSetup`, given as the callable itself or as its import
path ``"module:function"`` (resolved on first use, so that this module, :mod:`usblkit.vocab`
and the CLI start-up import only the standard library). Everything else is derived from the
registry: :data:`usblkit.vocab.GUIDANCES` and :data:`usblkit.vocab.FORMATION_POLICIES` (live
views of the names), the scenario rules of ``[mission] guidance`` / ``formation_policy``, the
CLI's ``--guidance`` / ``--formation-policy`` choices, and the dispatch of
:func:`usblkit.mission.simulate.guidance_for` / :func:`~usblkit.mission.simulate.
formation_policy_for`.

A guidance factory returns a :class:`usblkit.mission.guidance.Guidance`; a formation factory
returns None (fixed bearings) or an object with ``best_rotation`` and ``turn``
(:class:`usblkit.mission.closed_loop.AdaptiveFormation`). A policy registered at run time is
known in the process that registered it: for a process-pool or cluster sweep, register it in a
module the workers import. See docs/architecture.md, "How to add a guidance policy".

Standard library only.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

__all__ = [
    "FORMATION_POLICY_REGISTRY",
    "GUIDANCE_REGISTRY",
    "PolicyEntry",
    "PolicyNames",
    "PolicyRegistry",
]

Factory = Callable[[Any], Any]


@dataclass(frozen=True)
class PolicyEntry:
    """One registered policy: its name, a one-line description and its factory."""

    name: str
    description: str
    factory: Factory | str

    def load(self) -> Factory:
        """The factory (an import path ``"module:function"`` is imported now)."""
        if not isinstance(self.factory, str):
            return self.factory
        module, _, attr = self.factory.partition(":")
        found: Factory = getattr(importlib.import_module(module), attr)
        return found


class PolicyNames(Sequence[str]):
    """The names of a registry in registration order, read live (a view, not a copy)."""

    def __init__(self, registry: PolicyRegistry) -> None:
        self._registry = registry

    @overload
    def __getitem__(self, i: int) -> str: ...

    @overload
    def __getitem__(self, i: slice) -> Sequence[str]: ...

    def __getitem__(self, i: int | slice) -> str | Sequence[str]:
        return tuple(self._registry.entries)[i]

    def __len__(self) -> int:
        return len(self._registry.entries)

    def __repr__(self) -> str:
        return f"PolicyNames({tuple(self)!r})"


class PolicyRegistry:
    """Ordered name -> :class:`PolicyEntry`; a name is registered once (duplicates refused).

    Parameters
    ----------
    kind : str
        What the names choose (``"guidance"``), for error messages.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.entries: dict[str, PolicyEntry] = {}
        self.names = PolicyNames(self)

    def register(self, name: str, factory: Factory | str, *, description: str) -> PolicyEntry:
        """Add a policy; ValueError if ``name`` is taken or not a plain lower-case word."""
        if not name or name != name.strip().lower() or " " in name:
            raise ValueError(f"a {self.kind} name is a lower-case word; got {name!r}")
        if name in self.entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        entry = PolicyEntry(name, description, factory)
        self.entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove a policy (KeyError if it is not registered)."""
        del self.entries[name]

    def __getitem__(self, name: str) -> PolicyEntry:
        try:
            return self.entries[name]
        except KeyError:
            choices = ", ".join(map(repr, self.entries))
            raise ValueError(f"{self.kind} must be one of {choices}; got {name!r}") from None

    def __iter__(self) -> Iterator[PolicyEntry]:
        return iter(tuple(self.entries.values()))

    def __len__(self) -> int:
        return len(self.entries)

    def summary(self) -> str:
        """``"a (description), b (description)"`` of every policy, for help texts."""
        return ", ".join(f"{e.name} ({e.description})" for e in self)


#: USV guidance of a mission (docs/guidance.md).
GUIDANCE_REGISTRY = PolicyRegistry("guidance")
GUIDANCE_REGISTRY.register(
    "tour", "usblkit.mission.simulate:tour_planner", description="the paper's closed tours"
)
GUIDANCE_REGISTRY.register(
    "station",
    "usblkit.mission.simulate:station_keeper",
    description="station keeping at the summed-FIM optimum",
)
GUIDANCE_REGISTRY.register(
    "info",
    "usblkit.mission.simulate:info_seeker",
    description="receding-horizon information seeking",
)

#: The formation's side of the loop (docs/guidance.md).
FORMATION_POLICY_REGISTRY = PolicyRegistry("formation_policy")
FORMATION_POLICY_REGISTRY.register(
    "fixed", "usblkit.mission.simulate:fixed_formation", description="fixed task-point bearings"
)
FORMATION_POLICY_REGISTRY.register(
    "adaptive",
    "usblkit.mission.simulate:adaptive_formation",
    description="rotated toward the optimal formation for the USV's position",
)
