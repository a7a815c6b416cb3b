"""One live run: the inputs' threads, the line loop, the recording, the outputs and the status.

:class:`Session` takes every line from the one queue of the inputs (:mod:`usblkit.live.streams`)
in the order they arrived and, per line: appends it to the recording (``receive time, input,
line``: :mod:`usblkit.formats.recording`, written at once, fsynced at least every
:data:`SYNC_S`), reads it (:class:`usblkit.live.engine.LiveTracker`) and marks the targets it
moved for the plotter. Between lines (at least every :data:`TICK_S`): the status, the GeoJSON,
the plotter sentences, the guidance decision and the autopilot's heartbeat. Nothing in the loop
waits for an input: a stalled input only shows as such in the status (no line for
``stall`` [s]).

The recording is the run's ground truth: ``usblkit track --format recording`` reads the same
lines in the same order with the same reader and filter, and so gives the live track. A line
is written (an unbuffered ``write``, in the kernel's page cache: a SIGKILL of the process loses
nothing written) before it is read, and the file is fsynced every :data:`SYNC_S`, so a crash of
the machine loses at most that last second.

The per-line processing time (recording and reading, the filter included) is measured for every
line: :attr:`Session.latencies` (the last :data:`LATENCY_WINDOW`), summarised in
:meth:`Session.summary`.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from usblkit.formats import recording
from usblkit.live import streams
from usblkit.live.autopilot import Autopilot, Decision, LiveGuidance
from usblkit.live.engine import LiveTracker
from usblkit.live.outputs import PlotterOutput

__all__ = ["LATENCY_WINDOW", "SYNC_S", "TICK_S", "Session", "status_lines"]

#: Longest time between two fsyncs of the recording [s].
SYNC_S = 0.5
#: Longest time between two ticks of the outputs and the status [s].
TICK_S = 0.1
#: Per-line processing times kept for the summary [lines].
LATENCY_WINDOW = 100_000
#: How long released fixes may wait for a date (an RMC) before the time base is assumed [s].
DATE_WAIT_S = 30.0


@dataclass
class Session:
    """A live run (module docstring).

    Attributes
    ----------
    tracker : LiveTracker
    urls : sequence of InputUrl
    record : file or None
        The open recording (its header is written by :meth:`run`).
    plotter : PlotterOutput or None
    geojson : callable or None
        ``geojson(tracker, goal)`` writes the live GeoJSON file.
    guidance, autopilot : LiveGuidance, Autopilot or None
    decisions : callable or None
        ``decisions(record)``: each guidance decision (JSON-ready).
    status : callable or None
        ``status(lines)``: the status block, every ``status_interval`` [s].
    stall : float
        An input without a line for this long is shown stalled [s].
    reconnect_max : float
        Longest wait between two TCP connection attempts [s].
    """

    tracker: LiveTracker
    urls: Sequence[streams.InputUrl]
    record: TextIO | None = None
    plotter: PlotterOutput | None = None
    geojson: Callable[[LiveTracker, Any], None] | None = None
    guidance: LiveGuidance | None = None
    autopilot: Autopilot | None = None
    decisions: Callable[[dict[str, Any]], None] | None = None
    status: Callable[[list[str]], None] | None = None
    status_interval: float = 1.0
    geojson_interval: float = 1.0
    stall: float = 5.0
    reconnect_max: float = 10.0
    latencies: deque[float] = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))
    events: Counter[str] = field(default_factory=Counter)
    state: dict[int, str] = field(default_factory=dict)
    decision: Decision | None = None
    errors: dict[str, int] = field(default_factory=dict)
    lines: int = 0
    started: float = field(default_factory=time.time)

    def run(self, *, until: Callable[[], bool] | None = None) -> None:
        """Read until every input has ended (files), ``until()`` is true, or Ctrl-C (which
        propagates after :meth:`close`)."""
        q = streams.LineQueue()
        sources = [
            streams.start_source(streams.Source(i, u, q.put, reconnect_max=self.reconnect_max))
            for i, u in enumerate(self.urls)
        ]
        if self.record is not None:
            self.record.write(recording.header([(u.name, u.fmt) for u in self.urls]))
            self._sync()
        ended: set[int] = set()
        last_sync = last_status = last_geojson = time.monotonic()
        date_wait: float | None = None
        try:
            while len(ended) < len(sources) and not (until is not None and until()):
                item = q.get(timeout=TICK_S)
                if item is not None:
                    kind, index, text, received = item
                    if kind == streams.LINE:
                        self._line(index, text, received)
                    else:
                        self._event(index, text)
                        if text == "ended":
                            ended.add(index)
                    if q.q.qsize() > 0 and time.monotonic() - last_sync < TICK_S:
                        continue  # drain a burst before the periodic work
                mono, wall = time.monotonic(), time.time()
                if self.tracker.waiting_for_date:
                    date_wait = date_wait or mono
                    if mono - date_wait > DATE_WAIT_S:
                        self._moved(self.tracker.assume_base(wall))
                if self.record is not None and mono - last_sync >= SYNC_S:
                    self._sync()
                    last_sync = mono
                if self.plotter is not None:
                    self._output("nmea-out", self.plotter.publish, self.tracker, wall)
                self._output("guidance", self._guide, wall)
                if self.geojson is not None and mono - last_geojson >= self.geojson_interval:
                    self._output("geojson", self.geojson, self.tracker, self._goal())
                    last_geojson = mono
                if self.status is not None and mono - last_status >= self.status_interval:
                    self.status(status_lines(self, wall, stall=self.stall))
                    last_status = mono
        finally:
            for s in sources:
                s.stop.set()
            self.close()

    def _output(self, name: str, write: Callable[..., object], *args: Any) -> None:
        """Run one output; its error goes to the status (once per kind), never stops the run
        (the recording's does: it is written in :meth:`_line`)."""
        try:
            write(*args)
        except (OSError, ValueError) as exc:
            key = f"{name}: {type(exc).__name__}: {exc}"
            if key not in self.errors:
                self.errors[key] = 0
                if self.status is not None:
                    self.status([f"error in {key} (the run goes on)"])
            self.errors[key] += 1

    def _line(self, index: int, text: str, received: float) -> None:
        if not text.strip():
            return
        t0 = time.perf_counter()
        if self.record is not None:
            self.record.write(recording.line(received, index + 1, text))
        self._moved(self.tracker.feed(index, text, received))
        self.latencies.append(time.perf_counter() - t0)
        self.lines += 1

    def _moved(self, targets: list[str]) -> None:
        if self.plotter is not None and targets:
            self.plotter.moved(targets)

    def _event(self, index: int, text: str) -> None:
        self.state[index] = text
        word = text.split(";")[0].split(" (")[0]
        self.events[f"{index}:{word}"] += 1

    def _goal(self) -> Any:
        return None if self.decision is None else self.decision.goal

    def _guide(self, wall: float) -> None:
        if self.guidance is None:
            return
        if self.guidance.due(self.tracker):
            decision = self.guidance.decide(self.tracker)
            if decision is not None:
                self.decision = decision
                if self.decisions is not None:
                    self.decisions(decision.record())
                if self.autopilot is not None:
                    self.autopilot.goal(decision, self.tracker, wall)
        if self.autopilot is not None:
            self.autopilot.tick(wall)

    def _sync(self) -> None:
        assert self.record is not None
        self.record.flush()
        os.fsync(self.record.fileno())

    def close(self) -> None:
        """Release every pending fix (as ``track`` at the end of its file), flush the
        recording, write the last GeoJSON."""
        self._moved(self.tracker.end(time.time()))
        if self.record is not None and not self.record.closed:
            self._sync()
        if self.plotter is not None:
            self.plotter.publish(self.tracker, math.inf)
        if self.geojson is not None:
            self._output("geojson", self.geojson, self.tracker, self._goal())

    def summary(self) -> dict[str, Any]:
        """Lines, inputs, targets and the per-line processing time (JSON-ready)."""
        lat = np.array(self.latencies, dtype=float) * 1e3
        tr = self.tracker
        out: dict[str, Any] = {
            "lines": self.lines,
            "reading": _reading(tr),
            "counts": dict(tr.reader.counts),
            "inputs": [
                {
                    "url": s.url,
                    "format": s.fmt,
                    "lines": s.lines,
                    "skipped": dict(s.skipped),
                    "clock_offset_s": s.clock_offset,
                    "events": {
                        k.split(":", 1)[1]: v
                        for k, v in self.events.items()
                        if k.split(":", 1)[0] == str(i)
                    },
                }  # fmt: skip
                for i, s in enumerate(tr.inputs)
            ],
            "targets": [
                {
                    "target": name,
                    "fixes": t.fixes,
                    "time_s": t.time,
                    "east_m": float(t.mean[0]),
                    "north_m": float(t.mean[1]),
                    "sigma_m": float(math.sqrt(t.covariance[0, 0] + t.covariance[1, 1])),
                    "mean_nis": t.consistency()[0],
                }  # fmt: skip
                for name, t in sorted(tr.tracks.items())
            ],
            "output_errors": dict(self.errors),
            "processing_ms": {
                "median": float(np.median(lat)) if lat.size else None,
                "p99": float(np.percentile(lat, 99)) if lat.size else None,
                "max": float(lat.max()) if lat.size else None,
            },
        }
        if tr.origin is not None:
            out["origin"] = {
                "latitude_deg": math.degrees(tr.origin.latitude),
                "longitude_deg": math.degrees(tr.origin.longitude),
            }
        if self.autopilot is not None:
            out["mavlink_messages"] = self.autopilot.sent
        return out


def _reading(tr: LiveTracker) -> str:
    counts = tr.reader.counts
    used = {k[5:]: v for k, v in sorted(counts.items()) if k.startswith("used:")}
    skipped = {k[8:]: v for k, v in sorted(counts.items()) if k.startswith("skipped:")}
    u = ", ".join(f"{v} {k}" for k, v in used.items()) or "none"
    s = ", ".join(f"{v} {k}" for k, v in skipped.items()) or "none"
    return f"{counts['lines']} lines: used {u}; skipped {s}"


def _age(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "-"
    return f"{seconds:.1f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def status_lines(session: Session, wall: float, *, stall: float) -> list[str]:
    """The status block: one line per input, one for the GNSS, one per target, the guidance."""
    tr = session.tracker
    out = []
    for i, s in enumerate(tr.inputs):
        quiet = wall - (s.last_receive if math.isfinite(s.last_receive) else session.started)
        state = session.state.get(i, "starting")
        flag = "STALLED " if quiet > stall and state not in ("end of file", "ended") else ""
        skipped = ", ".join(f"{v} {k}" for k, v in s.skipped.most_common(3))
        offset = s.clock_offset
        clock = f", clock {offset:+.2f} s" if math.isfinite(offset) else ""
        out.append(
            f"{flag}{s.url} [{s.fmt}] {state}: {s.lines} lines"
            + (f", last {_age(quiet)} ago" if s.lines else "")
            + clock
            + (f"; skipped {sum(s.skipped.values())} ({skipped})" if skipped else "")
        )
    now = tr.data_time()
    if tr.usv is None:
        out.append("GNSS: no fix yet")
    else:
        quiet = wall - tr.gnss_receive
        flag = "STALLED " if quiet > stall else ""
        out.append(f"{flag}GNSS: last fix {_age(quiet)} ago")
    if tr.waiting_for_date:
        out.append("waiting for the date (an RMC sentence) to place the USBL fixes")
    for name, t in sorted(tr.tracks.items()):
        sigma = math.sqrt(t.covariance[0, 0] + t.covariance[1, 1])
        mean, lo, hi = t.consistency()
        if math.isfinite(mean):
            verdict = "ok" if lo <= mean <= hi else ("over-confident" if mean > hi else "cautious")
            cons = f"NIS {mean:.2f} in [{lo:.2f}, {hi:.2f}] {verdict}"
        else:
            cons = "NIS -"
        age = now - t.time if math.isfinite(now) else math.nan
        out.append(f"{name}: age {_age(age)}, σ {sigma:.2f} m, {cons}, {t.fixes} fixes")
    if session.decision is not None:
        d = session.decision
        ap = session.autopilot
        sent = (
            ""
            if ap is None
            else f"; {ap.sent} messages "
            + ("logged, none sent (dry run)" if ap.dry_run else "sent")
        )
        seen = (
            ""
            if ap is None or ap.dry_run
            else (
                f"; autopilot {ap.target[0]} in mode {ap.autopilot_mode}"
                if ap.autopilot_seen
                else "; no autopilot heartbeat yet"
            )
        )
        out.append(
            f"guidance {d.policy}: {d.kind} ({d.reason}) at {math.degrees(d.latitude):.6f}, "
            f"{math.degrees(d.longitude):.6f}{sent}{seen}"
        )
    return out


class TerminalStatus:
    """The status block on a terminal (redrawn in place) or a log (printed as it is)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.drawn = 0

    def note(self, line: str) -> None:
        """One line above the status block (which is drawn again at the next update)."""
        if self.tty and self.drawn:
            self.stream.write(f"\x1b[{self.drawn}F\x1b[J")
            self.drawn = 0
        self.stream.write(f"usblkit: {line}\n")
        self.stream.flush()

    def __call__(self, lines: list[str]) -> None:
        text = "\n".join(lines) + "\n"
        if self.tty:
            if self.drawn:
                self.stream.write(f"\x1b[{self.drawn}F\x1b[J")
            self.drawn = len(lines)
        else:
            text = "".join(f"usblkit: {line}\n" for line in lines)
        self.stream.write(text)
        self.stream.flush()
