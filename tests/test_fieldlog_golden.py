"""The field-log reader returns the records it returned before it was made faster.

``tests/oracles/fieldlog_records.json`` (captured by ``tests/oracles/fieldlog_records.py`` from
the reader before the change) holds the shipped example logs, the vendors' printed test vectors
and seeded mutations of them, with each line's ``parse_line`` result and each whole log's
``read_log`` and live ``LineReader`` results. Compared exactly: record types, strings, skip
reasons and details, counts, and every float bit for bit (``float.hex``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from tests.oracles import fieldlog_records as capture

HERE = Path(__file__).resolve().parent / "oracles"


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((HERE / "fieldlog_records.json").read_text())
    return data


def test_every_line_gives_the_same_record_or_skip(golden: dict[str, Any]) -> None:
    wrong = [
        (line, want, got) for line, want in golden["lines"] if (got := capture.record(line)) != want
    ]
    assert not wrong, f"{len(wrong)} of {len(golden['lines'])} lines differ; first: {wrong[0]}"


@pytest.mark.parametrize("k", range(4))
def test_whole_logs_give_the_same_field_log(golden: dict[str, Any], k: int) -> None:
    from usblkit.formats import fieldlog

    log = golden["logs"][k]
    got = capture.read_whole(log["lines"])
    for key in ("read_log", "line_keys", "line_reader"):
        assert got[key] == log[key], key
    text = "\n".join(log["lines"])
    for whole in (text, text.encode()):  # the whole text or bytes, not its lines
        assert capture.field_log(fieldlog.read_log(whole, fmt="nmea")) == log["read_log"]


@pytest.mark.parametrize("name", ["Position", "Heading", "Course", "Fix"])
def test_records_stay_frozen_dataclasses(name: str) -> None:
    import dataclasses

    from usblkit.formats import sentences as sn

    cls = getattr(sn, name)
    fields = [f.name for f in dataclasses.fields(cls)]
    values = [
        float(k) if f.type == "float" else f"v{k}" for k, f in enumerate(dataclasses.fields(cls))
    ]
    rec = cls(*values)
    assert dataclasses.astuple(rec) == tuple(values)
    assert cls(**dict(zip(fields, values, strict=True))) == rec
    assert hash(rec) == hash(cls(*values))
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.time = 0.0
    with pytest.raises(TypeError):
        cls(*values[:-1])


def test_the_fixes_of_a_log_are_a_sequence_of_fix_records(golden: dict[str, Any]) -> None:
    from usblkit.formats import fieldlog

    log = fieldlog.read_log(golden["logs"][0]["lines"], fmt="nmea")
    fixes = list(log.fixes)
    assert len(log.fixes) == len(fixes) == 234
    assert log.fixes[0] == fixes[0]
    assert log.fixes[-1] == fixes[-1]
    assert log.fixes[3:7] == fixes[3:7]
    assert all(type(f) is fieldlog._Fix for f in log.fixes)
    assert bool(log.fixes)
    assert not fieldlog.read_log(golden["logs"][0]["lines"][:3], fmt="nmea").fixes
