"""Reading a field log: ``track``'s reader against the ``pynmea2.parse`` floor, on an 8 h log.

The log is the shipped NMEA example (3 AUVs, GNSS + heading, 5 min) repeated 96 times with its
times shifted by 5 min each time and the checksums recomputed (``bench_live.day_log``): 8 hours,
~108 k lines. Measured in one process, best of 3 each:

* the floor: ``pynmea2.parse`` on every line, in a Python loop (what any reader built on
  pynmea2 pays per line before it does anything with the sentence; a sentence type pynmea2
  does not know is counted and skipped);
* ``fieldlog.read_log(text, fmt="nmea")``: usblkit's reader, the whole log (parse, checksum,
  prefix and skip bookkeeping, duplicate and jump checks, the arrays of the log);
* for the record, ``track``'s remaining work on the same log: ``usbl_fixes`` and
  ``track_series`` (filter + smoother).

Target: the reader ≤ 1.5× the floor per line.

Run: ``.venv/bin/python benchmarks/bench_fieldlog.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pynmea2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import status, write_section  # noqa: E402
from bench_live import day_log  # noqa: E402 - the same multi-hour log as the live benchmark
from usblkit import tracking  # noqa: E402
from usblkit.formats import fieldlog  # noqa: E402

HOURS = 8.0
TARGET = 1.5


def best_of(n: int, fn) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def floor(lines: list[str]) -> tuple[float, int]:
    """Seconds for ``pynmea2.parse`` over every line, and the lines it could not parse."""
    failed = 0

    def run() -> None:
        nonlocal failed
        failed = 0
        for line in lines:
            try:
                pynmea2.parse(line)
            except pynmea2.ParseError:
                failed += 1

    return best_of(3, run), failed


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "day.nmea"
        n = day_log(path, HOURS)
        text = path.read_text()
    lines = text.splitlines()
    t_floor, failed = floor(lines)
    t_read = best_of(3, lambda: fieldlog.read_log(text, fmt="nmea"))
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
repeated with shifted times), best of 3, one process:

| step | total [s] | per line [µs] |
|---|---:|---:|
| `pynmea2.parse` on every line (the floor; {failed:,} unparsed) \
| {t_floor:.2f} | {t_floor * us:.1f} |
| `fieldlog.read_log` (usblkit's reader) | {t_read:.2f} | {t_read * us:.1f} |
| `fieldlog.usbl_fixes` (placement) | {t_place:.2f} | {t_place * us:.1f} |
| `tracking.track_series` (filter + smoother) | {t_track:.2f} | {t_track * us:.1f} |

The reader is **{ratio:.2f}×** the `pynmea2.parse` floor per line (target ≤ {TARGET}×:
{"meets" if met else "misses"}).""",
    )


if __name__ == "__main__":
    main()
