"""The field-log reader's records as it returned them before it was made faster (the oracle of
``tests/test_fieldlog_golden.py``), and the script that captured them.

Run ``python tests/oracles/fieldlog_records.py`` only when a change of the records is intended and
explained in the commit message: the file pins what the line readers returned *before* the
reader was made faster, so that the faster reader is checked to return the same records, field
for field and bit for bit (every float as ``float.hex``), the same skip reasons and details, and
the same :class:`~usblkit.formats.fieldlog.FieldLog` for whole logs (``read_log`` and the live
``LineReader``).

The lines: the two shipped example logs, the vendors' and the standards' printed test vectors
(``tests/test_sentences.py``, ``tests/test_fieldlog.py``), and seeded mutations of these (a field
replaced by an empty, non-numeric, non-finite or out-of-range value, a field dropped or doubled,
a character deleted or inserted, a logger prefix added; the checksum recomputed for most, so the
line reaches its reader). The mutated lines are stored with their records (the corpus does not
depend on this script staying the same). To capture from another version of the reader, put its
sources first: ``PYTHONPATH=<that checkout>/src python tests/oracles/fieldlog_records.py``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Iterable
from functools import reduce
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
OUT = HERE / "fieldlog_records.json"
EXAMPLES = ("field_survey.nmea", "field_survey_evologics.log")

#: Printed test vectors (the sources are cited where these lines are tested).
VECTORS = (
    "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47",
    "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A",
    "$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48",
    "$PSIMSSB,085405.61,B42,A,,C,H,M,134.5,114.5,120.0,,,,*20",
    "$PSIMSSB,085405.61,B42,A,,C,H,M,134.5,114.5,120.0,,,,*0C",
    "$PSONLLD,133707.52,2401,A,51.3315406,-0.83563975,999.916,5.33,5.33,0.00,0.62,,,,*2A",
    "$PSONLLD,153005.253,24,A,50.02495,8.873323,425.3,,,,,,,,*3e",
    "$PTSAG,#2374110,055648.831,05,04,2018,0,2718.19917,N,01747.61373,W,F,0005.8,1,9999.0*39",
    "+++AT:124:USBLLONG,10446.991981,10446.534643,3,-0.0604,-1.0888,-0.5851,-0.4233,-1.0020,"
    "-0.5901,0.0063,0.0269,-0.3295,825,-36,77,1.2375",
    "USBLANGLES,10447.112233,10446.534643,3,0.1000,-0.5000,0.2000,-0.4500,0.0063,0.0269,"
    "-0.3295,-36,77,1.2375",
)
#: Bodies written from the vendors' field tables (the checksum added by :func:`ck`).
BODIES = (
    "HEHDT,359.99,T",
    "INTHS,123.45,A",
    "INTHS,123.45,V",
    "GPVTG,,T,,M,,N,12.0,K,A",
    "GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,N",
    "PSIMSSB,123519.00,B01,A,,C,N,M,10.0,20.0,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,C,E,F,10.0,20.0,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,C,H,P,10.0,20.0,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,U,E,M,500010.00,4770020.00,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,U,N,M,4770020.00,500010.00,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,P,N,M,45.00,20.00,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,P,H,M,45.00,20.00,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,A,,R,G,M,1,2,100.0,0.5,N,,",
    "PSIMSSB,123519.00,B01,V,E12,C,N,M,1,2,100.0,0.5,N,,",
    "PSONLLD,153005.253,24,V,50.02495,8.873323,425.3,,,,,,,,",
    "PTSAG,#16069,124544.449,18,12,2017,3,4306.00000,N,00524.00000,E,F,1013.1,1,9999.0",
    "PTSAG,#1,124544.449,18,12,2017,-3,4306.0,N,00524.0,E,F,1.0,1,9999.0",
    "PTSAG,#1,124544.449,31,02,2017,3,4306.0,N,00524.0,E,F,1.0,0,9999.0",
    "GPGGA,060010.50,9100.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,",
    "GPGGA,060010.50,4375.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,",
    "GPGGA,066110.50,4306.000100,N,00524.000000,E,4,12,0.8,0.0,M,,M,,",
    "GPGGA,060010.50,4306.000100,N,00524.000000,E,0,12,0.8,0.0,M,,M,,",
    "GPRMC,060000.00,V,4306.0,N,00524.0,E,0.1,0.0,010126,,,D",
    "GPRMC,060000.00,A,4306.0,N,00524.0,E,0.1,0.0,310226,,,D",
    "GPRMC,060000.00,A,4306.0,N,00524.0,E,0.1,0.0,010170,,,D",
    "GPGGA,0600,4306.000100,N",
    "GPXXX,1,2,3",
    "GPGGAX,1,2,3",
    "GPGGA,²10000.00,4306.0,N,00524.0,E,1,08,0.9,0,M,,M,,",
    "GPGGA,٠٦٠٠٠١.00,4306.0,N,00524.0,E,1,08,0.9,0,M,,M,,",
    "GPGGA,060001.00,٤٣06.0,N,00524.0,E,1,08,0.9,0,M,,M,,",
    "GPGGA,060001.00,4306.0,N,00524.0,E,1,08,0.9,0,M,,M,,é€",
    "GPGGA,12e999,4306.0,N,00524.0,E,1,08,0.9,0,M,,M,,",
    "GPGGA,060001.00,43e999,N,00524.0,E,1,08,0.9,0,M,,M,,",
)
PREFIXES = (
    "0000863 ",
    "2026-01-01T06:00:00.25Z ",
    "2026-01-01 06:00:00,",
    "[2026-01-01T08:00:00+02:00] ",
    "1767247200.25\t",
    "2026-02-30T06:00:00Z ",
    "0123456789 ",
)
VALUES = ("", "nan", "inf", "-inf", "1e300", "-0", "abc", "99999999", "0", "-1", "60.0",
          "9100.0", "18100.0", "A", "V", "N", "S", "E", "W", "M", "F", "P", "C", "U", "H",
          "246060.00", "235960.00", "000000", "1a2b", " 1.5", "+3", "0x10", "1_0", "12e999",
          "4306.0e999", "²1", "٠٦٠٠٠١.00", "06٠٠٠١.00", "é")  # fmt: skip


def ck(body: str) -> str:
    """``$body*hh`` with the NMEA 0183 checksum (XOR of the characters between $ and *; a
    character outside Latin-1 counts as ``?``, as the reader counts it)."""
    return f"${body}*{reduce(lambda a, c: a ^ c, body.encode('latin-1', 'replace'), 0):02X}"


def _body(line: str) -> str | None:
    if not line.startswith("$"):
        return None
    star = line.rfind("*")
    return line[1:star] if star >= 0 else line[1:]


def mutations(lines: list[str], rng: np.random.Generator, n: int) -> list[str]:
    """``n`` seeded mutations of ``lines`` (module docstring)."""
    out = []
    chars = ",.-*$0123456789ANEWx \x00é"
    for _ in range(n):
        line = lines[int(rng.integers(len(lines)))]
        body = _body(line)
        op = int(rng.integers(8))
        if body is None or op == 7:  # a character deleted or inserted, checksum kept
            k = int(rng.integers(len(line) + 1))
            if rng.random() < 0.5:
                out.append(line[:k] + line[k + 1 :])
            else:
                out.append(line[:k] + chars[int(rng.integers(len(chars)))] + line[k:])
            continue
        f = body.split(",")
        k = int(rng.integers(1, len(f))) if len(f) > 1 else 0
        if op <= 3:
            f[k] = VALUES[int(rng.integers(len(VALUES)))]
        elif op == 4:
            del f[k]
        elif op == 5:
            f.insert(k, f[k])
        else:
            f = f[: int(rng.integers(1, len(f) + 1))]
        new = ck(",".join(f))
        if rng.random() < 0.15:
            new = PREFIXES[int(rng.integers(len(PREFIXES)))] + new
        if rng.random() < 0.05:
            new = new[:-2] + ("00" if not new.endswith("00") else "11")
        out.append(new)
    return out


def corpus() -> tuple[list[str], list[list[str]]]:
    """The lines read one by one, and the logs read whole (each a list of lines)."""
    examples = [(ROOT / "examples" / name).read_text().splitlines() for name in EXAMPLES]
    base = [*VECTORS, *(ck(b) for b in BODIES)]
    rng = np.random.default_rng(20261224)
    mutated = mutations(base + examples[0][:200] + examples[1][:120], rng, 2500)
    prefixed = [p + line for p in PREFIXES for line in (base[0], base[1], ck(BODIES[0]))]
    singles = [*base, *prefixed, *mutated, "", "   ", "\t$GPGGA", "OK", "RECV,1,2", "garbage"]
    # the examples with the mutated lines interleaved (one bad line among good ones)
    spiced = []
    for i, line in enumerate(examples[0]):
        spiced.append(line)
        if i % 3 == 1:
            spiced.append(mutated[(i // 3) % len(mutated)])
    return singles, [examples[0], examples[1], spiced, examples[0] + examples[0]]


def _value(v: Any) -> Any:
    if isinstance(v, bool) or v is None or isinstance(v, (int, str)):
        return v
    if isinstance(v, float):
        return float.hex(v) if math.isfinite(v) else repr(v)
    if isinstance(v, (tuple, list)):
        return [_value(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_value(float(x)) for x in v.ravel()]
    if dataclasses.is_dataclass(v):
        return [type(v).__name__, *(_value(getattr(v, f.name)) for f in dataclasses.fields(v))]
    raise TypeError(type(v))


def record(line: str) -> Any:
    """``parse_line`` of one line as JSON values."""
    from usblkit.formats import sentences as sn

    prefix, rec = sn.parse_line(line)
    if isinstance(rec, sn.Skip):
        return [_value(prefix), "Skip", rec.reason, rec.detail]
    return [_value(prefix), *_value(rec)]


def field_log(log: Any) -> dict[str, Any]:
    """A :class:`FieldLog` as JSON values (every attribute)."""
    return {
        "gnss_time": _value(log.gnss_time),
        "gnss_latlon": _value(log.gnss_latlon),
        "heading_time": _value(log.heading_time),
        "heading": _value(log.heading),
        "fixes": [_value(f) for f in log.fixes],
        "counts": dict(sorted(log.counts.items())),
        "date_known": log.date_known,
        "angles": log.angles,
        "examples": dict(sorted(log.examples.items())),
        "clock": _value(log.clock),
        "jump_test": log.jump_test,
    }


def read_whole(lines: Iterable[str]) -> dict[str, Any]:
    """``read_log`` (text and lines) and the live ``LineReader`` of one log."""
    from usblkit.formats import fieldlog

    lines = list(lines)
    out: dict[str, Any] = {}
    try:
        out["read_log"] = field_log(fieldlog.read_log(lines, fmt="nmea"))
    except ValueError as exc:
        out["read_log"] = f"ValueError: {exc}"
    reader = fieldlog.LineReader(keep=True)
    keys = [reader.feed(line) for line in lines]
    out["line_keys"] = keys
    try:
        out["line_reader"] = field_log(reader.finish())
    except ValueError as exc:
        out["line_reader"] = f"ValueError: {exc}"
    return out


def capture() -> dict[str, Any]:
    singles, logs = corpus()
    return {
        "lines": [[line, record(line)] for line in singles],
        "logs": [{"lines": log, **read_whole(log)} for log in logs],
    }


def main() -> None:
    OUT.write_text(json.dumps(capture(), ensure_ascii=True, separators=(",", ":")) + "\n")
    sys.stdout.write(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.1f} MB)\n")


if __name__ == "__main__":
    main()
