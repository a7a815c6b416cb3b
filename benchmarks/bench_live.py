"""``usblkit live``: per-line processing time at 50 lines/s, and a 24-hour replay's memory.

1. **Latency.** The shipped NMEA example (3 AUVs, GNSS + heading, ~3.8 lines/s) replayed as a
   ``file://`` input at 13× real time (~50 lines/s) through the whole :class:`Session` (input
   thread, queue, recording with fsync, reader, placement, filter). Reported: the processing time
   per line (recording + reading + filter: :attr:`Session.latencies`) and the delay from a line's
   receive time to the end of its processing, median and 99th percentile; the anchor is
   ``track``'s batch reading of the same file (``fieldlog.read_log`` + ``usbl_fixes`` +
   ``track_series``) per line, in the same process. Targets: median ≤ 5 ms, p99 ≤ 50 ms.
2. **Memory.** A 24-hour log (the example repeated 288 times, its times shifted by 5 min each
   time, checksums recomputed; 325 k lines) replayed as fast as it can be read, with a
   recording. The resident set size is sampled every 2 s against the hours of data read: it
   must level off (bounded memory), not grow with the hours.

Run: ``.venv/bin/python benchmarks/bench_live.py`` (``--quick``: 2 hours instead of 24).
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
from collections import deque
from functools import reduce
from pathlib import Path

import numpy as np

from _report import write_section
from usblkit import tracking
from usblkit.formats import fieldlog
from usblkit.live import streams
from usblkit.live.engine import LiveTracker, TrackSettings
from usblkit.live.session import LATENCY_WINDOW, Session

ROOT = Path(__file__).resolve().parents[1]
NMEA = ROOT / "examples" / "field_survey.nmea"


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _checksum(body: str) -> str:
    return f"{reduce(lambda a, c: a ^ ord(c), body, 0):02X}"


def shifted(line: str, seconds: int) -> str:
    """An NMEA line with its time of day (field 1 of GGA/RMC/PSIMSSB) moved by ``seconds``."""
    if not line.startswith(("$GNGGA", "$GNRMC", "$PSIMSSB")) or "*" not in line:
        return line
    body = line[1:].split("*")[0]
    f = body.split(",")
    hh, mm, ss = int(f[1][:2]), int(f[1][2:4]), float(f[1][4:])
    t = (hh * 3600 + mm * 60 + ss + seconds) % 86400.0
    h, rem = divmod(t, 3600.0)
    m, s = divmod(rem, 60.0)
    f[1] = f"{int(h):02d}{int(m):02d}{s:05.2f}"
    body = ",".join(f)
    return f"${body}*{_checksum(body)}"


def day_log(path: Path, hours: float) -> int:
    lines = NMEA.read_text().splitlines()
    n = 0
    with path.open("w") as fh:
        for k in range(int(round(hours * 12))):
            for line in lines:
                fh.write(shifted(line, 300 * k) + "\n")
                n += 1
    return n


def run_session(
    url: str, record: Path, *, sample: bool
) -> tuple[Session, list[tuple[float, float, int]]]:
    parsed = streams.parse_input(url, default_format="nmea", formats=("nmea", "evologics"))
    tracker = LiveTracker([(parsed.name, "nmea")], TrackSettings())
    session = Session(tracker, [parsed])
    session.record = record.open("x", encoding="utf-8", buffering=1)
    samples: list[tuple[float, float, int]] = []
    done = threading.Event()

    def sampler() -> None:
        while not done.wait(2.0):
            samples.append((tracker.data_time(), rss_mb(), session.lines))

    th = threading.Thread(target=sampler, daemon=True)
    if sample:
        th.start()
    delays: deque[float] = deque(maxlen=100_000)
    feed = tracker.feed

    def timed(index: int, text: str, received: float) -> list[str]:
        out = feed(index, text, received)
        delays.append(time.time() - received)
        return out

    tracker.feed = timed  # type: ignore[method-assign]
    session.run()
    done.set()
    session.record.close()
    session.delays = delays  # type: ignore[attr-defined]
    return session, samples


def anchor_per_line() -> float:
    text = NMEA.read_text()
    n = len(text.splitlines())
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        flog = fieldlog.read_log(text, fmt="nmea")
        series, _, _, _ = fieldlog.usbl_fixes(flog)
        tracking.track_series(series, acceleration_psd=1e-3)
        best = min(best, time.perf_counter() - t0)
    return best / n


def main() -> None:
    quick = "--quick" in sys.argv
    hours = 2.0 if quick else 24.0
    load0 = os.getloadavg()[0]
    anchor = anchor_per_line()
    with tempfile.TemporaryDirectory() as tmp:
        rate = 13.0
        t0 = time.monotonic()
        s, _ = run_session(f"file://{NMEA}?rate={rate}", Path(tmp) / "a.log", sample=False)
        wall = time.monotonic() - t0
        lat = np.array(s.latencies) * 1e3
        delay = np.array(s.delays) * 1e3  # type: ignore[attr-defined]
        lines_per_s = s.lines / wall
        log = Path(tmp) / "day.nmea"
        n = day_log(log, hours)
        rss0 = rss_mb()
        t0 = time.monotonic()
        day, samples = run_session(f"file://{log}?rate=0", Path(tmp) / "b.log", sample=True)
        day_wall = time.monotonic() - t0
    load1 = os.getloadavg()[0]
    start = next((t for t, _, _ in samples if np.isfinite(t)), np.nan)
    rows = []
    for t, mb, lines in samples[:: max(1, len(samples) // 12)]:
        if np.isfinite(t):
            rows.append(f"| {(t - start) / 3600:.1f} | {lines:,} | {mb:.1f} |")
    full = [(t, mb) for t, mb, lines in samples if np.isfinite(t) and lines > LATENCY_WINDOW]
    flat_from = (full[0][0] - start) / 3600 if full else float("nan")
    growth = (max(m for _, m in full) - min(m for _, m in full)) if full else float("nan")
    day_lat = np.array(day.latencies) * 1e3
    row_processing = (
        f"| processing (record + read + filter) | **{np.median(lat):.3f} ms** | "
        f"**{np.percentile(lat, 99):.2f} ms** | {lat.max():.1f} ms | ≤ 5 ms median, ≤ 50 ms p99 |"
    )
    row_delay = (
        f"| receive → processed (queue included) | {np.median(delay):.3f} ms | "
        f"{np.percentile(delay, 99):.2f} ms | {delay.max():.1f} ms | |"
    )
    md = f"""
## Live streams (`usblkit live`)

`benchmarks/bench_live.py`. **Latency**: the NMEA example replayed through a `file://` input
at {rate:g}× real time, **{lines_per_s:.0f} lines/s**, through the whole session (input
thread, queue, recording with fsync every 0.5 s, reader, placement, filter):

| per line | median | p99 | max | target |
|---|---|---|---|---|
{row_processing}
{row_delay}
| anchor: `track`'s batch reading + filter, per line | {anchor * 1e3:.3f} ms | | | |

Processing / anchor (median): **{np.median(lat) / (anchor * 1e3):.1f}x**. The 99th percentile
is the lines that release a fix: `usbl_fixes` (PROJ transforms of the GNSS window) and the
filter step.

**Memory**: a {hours:g}-hour log ({n:,} lines, the example repeated with shifted times) read
as fast as it can be, with a recording: {day.lines:,} lines in {day_wall:.0f} s
({day.lines / day_wall:,.0f} lines/s; per line median {np.median(day_lat):.3f} ms, p99
{np.percentile(day_lat, 99):.2f} ms). Resident set size against the hours of data read
(before the run: {rss0:.0f} MB):

| data read [h] | lines | RSS [MB] |
|---|---|---|
{chr(10).join(rows)}

The RSS rises while the fixed-length buffers fill (the session keeps the last
{LATENCY_WINDOW:,} per-line times, full at {flat_from:.1f} h of this log) and then moves by
**{growth:.1f} MB** to the end: bounded. The reader keeps no record once taken, the GNSS and
heading windows keep {fieldlog.LATE_S:g} s, the histories are fixed-length, and the input
queue holds at most {streams.QUEUE_LINES:,} lines (a file read at once waits for the loop).
Load average {load0:.1f} → {load1:.1f}.
"""
    write_section("live", md)


if __name__ == "__main__":
    main()
