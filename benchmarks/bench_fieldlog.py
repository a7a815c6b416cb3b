"""Reading a field log: ``track``'s reader against the ``pynmea2.parse`` floor, on an 8 h log.

The log is the shipped NMEA example (3 AUVs, GNSS + heading, 5 min) repeated 96 times with its
times shifted by 5 min each time and the checksums recomputed (``bench_live.day_log``): 8 hours,
~108 k lines. Measured in one process, CPU time of the process (``time.process_time``: a shared
machine's load stretches wall clock, not this), the floor and the reader alternating, best of 5
each:

* the floor: ``pynmea2.parse`` on every line, in a Python loop (what any reader built on
  pynmea2 pays per line before it does anything with the sentence; a sentence type pynmea2
  does not know is counted and skipped);
* ``fieldlog.read_log(text, fmt="nmea")``: usblkit's reader, the whole log (parse, checksum,
  prefix and skip bookkeeping, duplicate and jump checks, the arrays of the log);
* for the record: ``fieldlog.LineReader`` fed the same lines one at a time (what ``usblkit
  live`` and a recording's reader do, each line parsed on its own), and ``track``'s remaining work
  on the same log, ``usbl_fixes`` and ``track_series`` (filter + smoother).

Target: the reader ≤ 1.5× the floor per line.

Run: ``.venv/bin/python benchmarks/bench_fieldlog.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import pynmea2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import status, write_section  # noqa: E402
from bench_live import day_log  # noqa: E402 - the same multi-hour log as the live benchmark
from usblkit import tracking  # noqa: E402
from usblkit.formats import fieldlog  # noqa: E402

HOURS = 8.0
TARGET = 1.5
REPEATS = 5


def cpu(fn) -> float:  # type: ignore[no-untyped-def]
    """CPU seconds of one call of ``fn``."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def best_of(n: int, fn) -> float:  # type: ignore[no-untyped-def]
    return float(min(cpu(fn) for _ in range(n)))


def floor_run(lines: list[str]) -> int:
    """``pynmea2.parse`` over every line; the lines it could not parse."""
    failed = 0
    for line in lines:
        try:
            pynmea2.parse(line)
        except pynmea2.ParseError:
            failed += 1
    return failed


def fed(lines: list[str]) -> None:
    """The live reader fed every line, then the log of what it read."""
    reader = fieldlog.LineReader(keep=True)
    for line in lines:
        reader.feed(line)
    reader.finish()


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "day.nmea"
        n = day_log(path, HOURS)
        text = path.read_text()
    lines = text.splitlines()
    failed = floor_run(lines)
    floors, reads = [], []
    for _ in range(REPEATS):  # alternating: a change of the load touches both alike
        floors.append(cpu(lambda: floor_run(lines)))
        reads.append(cpu(lambda: fieldlog.read_log(text, fmt="nmea")))
    t_floor, t_read = min(floors), min(reads)
    pairs = sorted(r / f for r, f in zip(reads, floors, strict=True))
    t_live = best_of(3, lambda: fed(lines))
    log = fieldlog.read_log(text, fmt="nmea")
    series, _, _, _ = fieldlog.usbl_fixes(log)
    fixes = sum(len(s.time) for s in series)
    t_place = best_of(3, lambda: fieldlog.usbl_fixes(log))
    t_track = best_of(3, lambda: tracking.track_series(series, acceleration_psd=1e-3))
    ratio = t_read / t_floor
    us = 1e6 / n
    met = ratio <= TARGET
    status("fieldlog", f"read_log vs pynmea2.parse, {HOURS:g} h log", f"{ratio:.2f}×",
           f"≤ {TARGET}×", met)  # fmt: skip
    write_section(
        "fieldlog",
        f"""## Reading a field log (`bench_fieldlog.py`)

An {HOURS:g} h NMEA log ({n:,} lines, {fixes:,} USBL fixes of 3 AUVs; the shipped example
repeated with shifted times), one process, CPU time, best of {REPEATS} (the floor and the reader
alternating; the live reader and the tracking best of 3):

| step | total [s] | per line [µs] |
|---|---:|---:|
| `pynmea2.parse` on every line (the floor; {failed:,} unparsed) \
| {t_floor:.2f} | {t_floor * us:.1f} |
| `fieldlog.read_log` (usblkit's reader) | {t_read:.2f} | {t_read * us:.1f} |
| `fieldlog.LineReader.feed` line by line (the live reader) \
| {t_live:.2f} | {t_live * us:.1f} |
| `fieldlog.usbl_fixes` (placement) | {t_place:.2f} | {t_place * us:.1f} |
| `tracking.track_series` (filter + smoother) | {t_track:.2f} | {t_track * us:.1f} |

The reader is **{ratio:.2f}×** the `pynmea2.parse` floor per line (target ≤ {TARGET}×:
{"meets" if met else "misses"}); the {REPEATS} alternating pairs gave \
{pairs[0]:.2f}–{pairs[-1]:.2f}×, median {pairs[len(pairs) // 2]:.2f}×.
`read_log` reads the lines {fieldlog._BATCH:,} at a time: their checksums in one NumPy pass
(an XOR prefix over the batch's characters), then each line's fields by the line reader of its
sentence.""",
    )


if __name__ == "__main__":
    main()
