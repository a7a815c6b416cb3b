"""The suite's own scheduling list names files that exist (tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

from conftest import LONGEST_FIRST

ROOT = Path(__file__).resolve().parents[1]


def test_every_longest_first_entry_is_a_test_file() -> None:
    assert len(set(LONGEST_FIRST)) == len(LONGEST_FIRST)
    assert [f for f in LONGEST_FIRST if not (ROOT / f).is_file()] == []
