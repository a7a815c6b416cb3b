"""Golden outputs: what the package computed before the restructuring of issue 14.

Each test recomputes an output and compares it with the file captured by
``tests/golden/capture.py`` *before* the code moved: exactly (floats as ``float.hex``, CSV text
byte for byte). A later issue may add keys to results.json; every captured key must still be
there with the same value. Regenerate only for an intended, explained change of numbers.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"

_spec = importlib.util.spec_from_file_location("golden_capture", GOLDEN / "capture.py")
assert _spec is not None
assert _spec.loader is not None
capture = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(capture)


def _contains(expected: Any, actual: Any, path: str = "") -> list[str]:
    """Paths where ``actual`` differs from ``expected`` (extra keys in ``actual`` allowed)."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return [f"{path}: expected a mapping, got {actual!r}"]
        out: list[str] = []
        for k, v in expected.items():
            if k not in actual:
                out.append(f"{path}/{k}: missing")
            else:
                out.extend(_contains(v, actual[k], f"{path}/{k}"))
        return out
    if expected != actual:
        return [f"{path}: {expected!r} != {actual!r}"]
    return []


def test_reproduce_quick_results_unchanged(tmp_path: Path) -> None:
    expected = json.loads((GOLDEN / "reproduce_quick_results.json").read_text())
    actual = capture.reproduce_results(tmp_path)
    assert _contains(expected, actual) == []


def test_simulate_csvs_unchanged(tmp_path: Path) -> None:
    actual = capture.simulate_csvs(tmp_path)
    for name in ("mission_slots.csv", "mission_tracks.csv", "mission_usv.csv"):
        assert actual[name] == (GOLDEN / f"simulate_{name}").read_text(), name


def test_sweep_results_csv_unchanged(tmp_path: Path) -> None:
    assert capture.sweep_csv(tmp_path) == (GOLDEN / "sweep_results.csv").read_text()


@pytest.mark.parametrize("key", ["paper_avoid", "paper_touch"])
def test_paper_example_routes_unchanged(key: str) -> None:
    expected = json.loads((GOLDEN / "plan_routes.json").read_text())
    assert capture.plan_records()[key] == expected[key]


def test_random_routes_unchanged() -> None:
    expected = json.loads((GOLDEN / "plan_routes.json").read_text())["random"]
    assert capture.random_instances() == [e["problem"] for e in expected]
    assert capture.plan_records()["random"] == expected
