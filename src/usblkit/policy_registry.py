"""The registries of the mission's policies: USV guidance and the formation's response.

Each policy is registered once, here, by name with a one-line description and its factory:
a callable ``factory(setup) -> policy`` of a validated
:class:`usblkit.mission.config.MissionSetup`, given as the callable itself or as a
:class:`usblkit.registry.Ref` to it (imported on first use, so that this module,
:mod:`usblkit.vocab` and the CLI start-up import only the standard library). Both registries
are :class:`usblkit.registry.Registry` instances, like every other extension point.
Everything else is derived from them: :data:`usblkit.vocab.GUIDANCES` and
:data:`usblkit.vocab.FORMATION_POLICIES` (live views of the names), the scenario rules of
``[mission] guidance`` / ``formation_policy``, the CLI's ``--guidance`` /
``--formation-policy`` choices, and the dispatch of
:func:`usblkit.mission.simulate.guidance_for` /
:func:`usblkit.mission.simulate.formation_policy_for`.

A guidance factory returns a :class:`usblkit.mission.guidance.Guidance`; a formation factory
returns None (fixed bearings) or an object with ``best_rotation`` and ``turn``
(:class:`usblkit.mission.closed_loop.AdaptiveFormation`). A policy registered at run time is
known in the process that registered it: for a process-pool or cluster sweep, register it in a
module the workers import. See docs/architecture.md, "How to add a guidance policy".

Standard library only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from usblkit.registry import Ref, Registry

__all__ = ["FORMATION_POLICY_REGISTRY", "GUIDANCE_REGISTRY", "Factory"]

#: ``factory(setup: MissionSetup) -> policy``.
Factory = Callable[[Any], Any]

#: USV guidance of a mission (docs/guidance.md).
GUIDANCE_REGISTRY: Registry[Factory] = Registry("guidance")
GUIDANCE_REGISTRY.add(
    "tour", Ref("usblkit.mission.simulate:tour_planner"), description="the paper's closed tours"
)
GUIDANCE_REGISTRY.add(
    "station",
    Ref("usblkit.mission.simulate:station_keeper"),
    description="station keeping at the summed-FIM optimum",
)
GUIDANCE_REGISTRY.add(
    "info",
    Ref("usblkit.mission.simulate:info_seeker"),
    description="receding-horizon information seeking",
)

#: The formation's side of the loop (docs/guidance.md).
FORMATION_POLICY_REGISTRY: Registry[Factory] = Registry("formation_policy")
FORMATION_POLICY_REGISTRY.add(
    "fixed",
    Ref("usblkit.mission.simulate:fixed_formation"),
    description="fixed task-point bearings",
)
FORMATION_POLICY_REGISTRY.add(
    "adaptive",
    Ref("usblkit.mission.simulate:adaptive_formation"),
    description="rotated toward the optimal formation for the USV's position",
)
