"""The guidance and formation-policy registries (usblkit.policy_registry).

A dummy policy registered at run time is seen everywhere the names are used: the vocabulary,
the scenario rule of ``[mission] guidance``, the CLI's choices (``simulate --help``,
``compare-guidance --help``), the dispatch of a mission run (Python and CLI); unregistered,
it is gone from all of them. Plus the registry's own rules (duplicates, names, errors).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from numpy.testing import assert_array_equal
from typer.testing import CliRunner

from usblkit import mission, vocab
from usblkit.cli import app
from usblkit.mission.simulate import guidance_for, tour_planner
from usblkit.policy_registry import (
    FORMATION_POLICY_REGISTRY,
    GUIDANCE_REGISTRY,
    PolicyRegistry,
)
from usblkit.scenario import ScenarioError, field_rule, loads, preset_text

CALLS: list[str] = []


def _dummy_guidance(setup: Any) -> Any:
    """The paper's tours under another name (so the run can be checked against "tour")."""
    CALLS.append(setup.config.guidance)
    return tour_planner(setup)


def _dummy_formation(setup: Any) -> None:
    CALLS.append(setup.config.formation_policy)
    return None


@pytest.fixture
def dummies() -> Iterator[None]:
    GUIDANCE_REGISTRY.register("dummy", _dummy_guidance, description="a test's tours")
    FORMATION_POLICY_REGISTRY.register("still", _dummy_formation, description="a test's fixed")
    CALLS.clear()
    try:
        yield
    finally:
        GUIDANCE_REGISTRY.unregister("dummy")
        FORMATION_POLICY_REGISTRY.unregister("still")


def _scenario(**overrides: Any) -> Any:
    sc = loads(preset_text("paper-realistic-sl"))
    return sc.with_overrides(overrides) if overrides else sc


def _help(command: str) -> str:
    res = CliRunner().invoke(app, [command, "--help"], terminal_width=200)
    assert res.exit_code == 0, res.output
    return res.output


def test_builtin_policies_and_their_factories() -> None:
    assert tuple(vocab.GUIDANCES) == ("tour", "station", "info")
    assert tuple(vocab.FORMATION_POLICIES) == ("fixed", "adaptive")
    for registry in (GUIDANCE_REGISTRY, FORMATION_POLICY_REGISTRY):
        for entry in registry:
            assert callable(entry.load()), entry.name  # every import path resolves
            assert entry.description
    assert isinstance(guidance_for(mission.MissionSetup.from_scenario(_scenario())),
                      mission.TourPlanner)  # fmt: skip


def test_a_registered_policy_is_seen_everywhere_then_gone(dummies: None) -> None:
    # the vocabulary and the scenario rules
    assert "dummy" in vocab.GUIDANCES
    assert "still" in vocab.FORMATION_POLICIES
    assert "dummy" in field_rule("mission", "guidance").choices
    sc = _scenario(**{"mission.guidance": "dummy", "mission.formation_policy": "still"})
    # the CLI's choices
    assert "dummy" in _help("simulate")
    assert "still" in _help("simulate")
    text = _help("compare-guidance")
    assert "dummy" in text
    assert "a test's tours" in text
    assert "still" in text
    # a mission run dispatches to the factories, and flies the tours it returns
    r = mission.simulate_scenario(sc, duration=60.0, seed=1)
    assert CALLS == ["dummy", "still"]
    assert r.parameters["guidance"] == "dummy"
    tour = mission.simulate_scenario(_scenario(), duration=60.0, seed=1)
    assert_array_equal(r.usv_pose, tour.usv_pose)
    assert_array_equal(r.estimate, tour.estimate)
    # ... and from the CLI
    res = CliRunner().invoke(
        app,
        ["simulate", "--guidance", "dummy", "--formation-policy", "still", "--duration-s", "30",
         "--format", "table"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert CALLS[-2:] == ["dummy", "still"]


def test_an_unregistered_policy_is_rejected_everywhere() -> None:
    GUIDANCE_REGISTRY.register("dummy", _dummy_guidance, description="a test's tours")
    GUIDANCE_REGISTRY.unregister("dummy")
    assert "dummy" not in vocab.GUIDANCES
    assert "dummy" not in _help("simulate")
    assert "dummy" not in _help("compare-guidance")
    with pytest.raises(ScenarioError, match="guidance"):
        _scenario(**{"mission.guidance": "dummy"})
    res = CliRunner().invoke(app, ["simulate", "--guidance", "dummy", "--duration-s", "30"])
    assert res.exit_code == 2
    assert "dummy" in res.output


def test_registry_rules() -> None:
    reg = PolicyRegistry("guidance")
    reg.register("a", "usblkit.mission.simulate:tour_planner", description="first")
    reg.register("b", _dummy_guidance, description="second")
    assert tuple(reg.names) == ("a", "b")
    assert reg.summary() == "a (first), b (second)"
    assert reg["a"].load() is tour_planner
    assert reg["b"].load() is _dummy_guidance
    with pytest.raises(ValueError, match="already registered"):
        reg.register("a", _dummy_guidance, description="again")
    for bad in ("", "Tour", "two words"):
        with pytest.raises(ValueError, match="lower-case word"):
            reg.register(bad, _dummy_guidance, description="bad")
    with pytest.raises(ValueError, match="guidance must be one of 'a', 'b'; got 'c'"):
        reg["c"]
    names = reg.names
    reg.unregister("a")
    assert tuple(names) == ("b",)  # a live view
    with pytest.raises(KeyError):
        reg.unregister("a")
