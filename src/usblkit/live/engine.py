r"""The live estimator: lines in, one after another, per-target tracks out (no I/O).

:class:`LiveTracker` reads every line with ``usblkit track``'s reader, one line at a time:
one :class:`usblkit.formats.fieldlog.LineReader` for all inputs (the GNSS of one stream places
the USBL fixes of another), so the lines are parsed, admitted, skipped (by reason) and released
as ``track`` reads them. Each released USBL fix is placed in the local frame by
:func:`usblkit.formats.fieldlog.usbl_fixes` itself, on the GNSS and heading samples around it
(the first GNSS fix, which gives the origin and the UTM zone, and the last
:data:`~usblkit.formats.fieldlog.LATE_S` seconds), and given to its target's
:class:`usblkit.tracking.OnlineTrack`, the filter of ``track`` one fix at a time.

Why the placement is ``track``'s to rounding: :func:`numpy.interp` at a fix time t uses the last
sample at or before t and the first after it, and the reader releases a fix only once a sample
after it has arrived (GNSS samples out of order are skipped), so the window holds both; the
heading is unwrapped incrementally with :func:`numpy.unwrap`'s own formula
(:math:`\Delta = \mathrm{mod}(d + \pi, 2\pi) - \pi`, corrected only where :math:`|d| \ge \pi`,
the corrections summed in order, as its cumulative sum), so every unwrapped value is the one
``track`` computes over the whole log; the fixes wait for the time base (midnight of the first
dated sentence's day). The filter then sees the same fixes, in the same order, with the same
arithmetic: the final live track equals ``track``'s filtered output with the same q
(tests/test_live.py, to 1e-9 m), and ``track --format recording`` on the recording reads it with
this same reader.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats import fieldlog
from usblkit.formats.fieldlog import LATE_S, FieldLog, LineReader
from usblkit.tracking import GATE, OnlineTrack

__all__ = ["InputStats", "LiveTracker", "TrackSettings"]

#: Receive-clock offsets kept per input for the median [lines].
OFFSET_WINDOW = 64
#: Positions kept per target for the live track line [fixes].
HISTORY = 600


@dataclass(frozen=True)
class TrackSettings:
    """The settings of ``usblkit track`` that the live filter shares (its option names).

    Attributes
    ----------
    acceleration_psd : float
        q [m²/s³] (``--acceleration-psd``; given: a filter in real time cannot estimate it
        from the whole log, as ``track`` does by default).
    speed_sigma : float
        Prior σ of each velocity component [m/s] (``--speed-sigma-m-s``).
    default_sigma : float
        σ per axis of fixes without an accuracy [m] (``--default-sigma-m``).
    clock_offset : float, optional
        Added to EvoLogics device times [s] (``--clock-offset-s``; default: paired).
    origin : GeodeticOrigin, optional
        The local frame's origin (default: the first GNSS fix, as ``track``).
    lag : float
        Fixed-lag smoother L [s] (0: none; ``usblkit live --lag-s``).
    gate : float or None
        The innovation gate (``track``'s :data:`usblkit.tracking.GATE`).
    """

    acceleration_psd: float = 0.3
    speed_sigma: float = 2.0
    default_sigma: float = 2.0
    clock_offset: float | None = None
    origin: geodesy.GeodeticOrigin | None = None
    lag: float = 0.0
    gate: float | None = GATE


@dataclass
class InputStats:
    """What one input delivered: lines, skipped lines by reason, and its clock.

    ``offsets`` are receive time − the time in the line [s] (latency plus the difference of the
    clocks), the last :data:`OFFSET_WINDOW` of them; :attr:`clock_offset` is their median.
    """

    url: str
    fmt: str
    lines: int = 0
    skipped: Counter[str] = field(default_factory=Counter)
    last_receive: float = math.nan
    offsets: deque[float] = field(default_factory=deque)

    @property
    def clock_offset(self) -> float:
        """Median receive − line time of the recent lines [s] (NaN before one)."""
        return float(np.median(self.offsets)) if self.offsets else math.nan


class _Unwrap:
    """:func:`numpy.unwrap` (period 2π) one sample at a time, bit for bit (module docstring)."""

    def __init__(self) -> None:
        self.prev: np.float64 | None = None
        self.correction = np.float64(0.0)

    def __call__(self, value: float) -> float:
        p = np.float64(value)
        if self.prev is not None:
            dd = p - self.prev
            ddmod = np.mod(dd + np.pi, 2.0 * np.pi) + (-np.pi)
            if ddmod == -np.pi and dd > 0:
                ddmod = np.float64(np.pi)
            if not abs(dd) < np.pi:
                self.correction = self.correction + (ddmod - dd)
        self.prev = p
        return float(p + self.correction)


class LiveTracker:
    """Lines of several inputs in, per-target online tracks out (module docstring).

    Parameters
    ----------
    inputs : sequence of (url, format)
        The inputs, numbered from 0 in :meth:`feed`.
    settings : TrackSettings
    """

    def __init__(self, inputs: Sequence[tuple[str, str]], settings: TrackSettings) -> None:
        self.settings = settings
        self.reader = LineReader(clock_offset=settings.clock_offset, keep=False)
        self.inputs = [InputStats(url, fmt) for url, fmt in inputs]
        self.origin = settings.origin
        self.tracks: dict[str, OnlineTrack] = {}
        self.history: dict[str, deque[tuple[float, float, float]]] = {}
        self.placed_counts: Counter[str] = Counter()
        self.errors: list[str] = []
        self._first: tuple[float, bool, float, float] | None = None  # the first GNSS fix
        self._gnss: list[tuple[float, bool, float, float]] = []  # the retained GNSS fixes
        self._heading: list[tuple[float, bool, float]] = []  # unwrapped
        self._unwrap = _Unwrap()
        self._queue: list[tuple[float, bool, Any]] = []  # released, not yet placed
        self.usv: tuple[float, float, float] | None = None  # (time [s], lat, lon [rad]) last
        self.usv_heading: float = math.nan
        self.usv_previous: tuple[float, float, float] | None = None
        self.gnss_receive = math.nan  # receive time of the last GNSS fix [s]
        self._usv_raw: tuple[float, bool] | None = None

    # ---- input ----------------------------------------------------------------------------

    def feed(self, index: int, text: str, receive_time: float) -> list[str]:
        """Read one line of input ``index`` received at ``receive_time`` [s]; the targets whose
        track moved."""
        stats = self.inputs[index]
        key = self.reader.feed(text)
        if key is None:
            return []
        stats.lines += 1
        stats.last_receive = receive_time
        if key.startswith("skipped:"):
            stats.skipped[key[8:]] += 1
        stamp = self.reader.line_time
        if stamp is not None and key.startswith("used:"):
            t = self.reader.resolve(*stamp)
            if t is not None:
                stats.offsets.append(receive_time - t)
                while len(stats.offsets) > OFFSET_WINDOW:
                    stats.offsets.popleft()
        return self._advance(receive_time)

    def assume_base(self, receive_time: float) -> list[str]:
        """Give up waiting for a date: the times of day are taken as of day 0 (as ``track``
        does for a log without one)."""
        if self.reader.time_base is None:
            self.reader.base = 0.0
        return self._advance(receive_time)

    def end(self, receive_time: float) -> list[str]:
        """The end of the streams: every pending fix released and placed (as ``track`` at the
        end of the file)."""
        try:
            self.reader.end()
        except ValueError as exc:  # the device clock could not be paired: say why
            self.errors.append(str(exc))
        if self.reader.time_base is None:
            self.reader.base = 0.0
        return self._advance(receive_time)

    @property
    def waiting_for_date(self) -> bool:
        """Whether released fixes wait for the time base (the first dated sentence)."""
        return bool(self._queue) and self.reader.time_base is None

    # ---- the pipeline ---------------------------------------------------------------------

    def _advance(self, receive_time: float) -> list[str]:
        gnss, heading, fixes = self.reader.take()
        if gnss:
            self.gnss_receive = receive_time
        for g in gnss:
            if self._first is None:
                self._first = g
            self._gnss.append(g)
        for t, a, h in heading:
            self._heading.append((t, a, self._unwrap(h)))
            self.usv_heading = h
        self._queue.extend(fixes)
        self._usv_now()
        moved = self._place(receive_time)
        self._prune()
        return moved

    def _usv_now(self) -> None:
        if not self._gnss:
            return
        t, a, lat, lon = self._gnss[-1]
        rt = self.reader.resolve(t, a)
        if rt is None or (t, a) == self._usv_raw:
            return
        self._usv_raw = (t, a)
        self.usv_previous, self.usv = self.usv, (rt, lat, lon)

    def _place(self, receive_time: float) -> list[str]:
        base = self.reader.time_base
        if base is None or not self._queue or self._first is None:
            return []
        if self.origin is None:
            _, _, lat0, lon0 = self._first
            self.origin = geodesy.GeodeticOrigin(float(lat0), float(lon0))

        def at(t: float, a: bool) -> float:  # LineReader.finish's own resolution
            return t if a else t + base

        rows = self._gnss if self._gnss[0] is self._first else [self._first, *self._gnss]
        g = np.array([(at(t, a), la, lo) for t, a, la, lo in rows], float).reshape(-1, 3)
        h = np.array([(at(t, a), v) for t, a, v in self._heading], float).reshape(-1, 2)
        log = FieldLog(
            gnss_time=g[:, 0], gnss_latlon=g[:, 1:], heading_time=h[:, 0], heading=h[:, 1],
            fixes=[fieldlog._Fix(at(t, a), f.target, f.frame, f.a, f.b, f.depth, f.accuracy,
                                 f.measured, f.device_xy) for t, a, f in self._queue],
            counts=self.placed_counts, jump_test=False,
        )  # fmt: skip
        self._queue = []
        s = self.settings
        series, _, _, _ = fieldlog.usbl_fixes(
            log, origin=self.origin, default_sigma=s.default_sigma
        )
        moved = []
        for fs in series:
            tr = self.tracks.get(fs.target)
            if tr is None:
                tr = self.tracks[fs.target] = OnlineTrack(
                    fs.target, s.acceleration_psd, s.speed_sigma, lag=s.lag, gate=s.gate
                )
                self.history[fs.target] = deque(maxlen=HISTORY)
            for i in range(fs.time.size):  # one target's new fixes, in time order
                tr.update(
                    float(fs.time[i]), fs.east_north[i], float(fs.sigma[i]), float(fs.depth[i])
                )
                self.history[fs.target].append(
                    (float(fs.time[i]), float(tr.mean[0]), float(tr.mean[1]))
                )
            moved.append(fs.target)
        return moved

    def _prune(self) -> None:
        """Keep the GNSS and heading samples a fix still to come may need (module docstring)."""
        if len(self._gnss) < 2 or self._queue:
            return  # (with a queue: waiting for the time base, everything is kept)
        last = self.reader.resolve(*self._gnss[-1][:2])
        if last is None:
            return
        horizon = last - LATE_S
        pending = self.reader.pending_since()
        if pending is not None:
            horizon = min(horizon, pending)
        if not math.isfinite(horizon):
            return
        base = self.reader.time_base or 0.0
        self._gnss = _since(self._gnss, horizon, base)
        self._heading = _since(self._heading, horizon, base)

    # ---- views ------------------------------------------------------------------------------

    def usv_east_north(self) -> FloatArray | None:
        """The USV's last GNSS position in the local frame [m] (None before one)."""
        if self.usv is None or self.origin is None:
            return None
        en = geodesy.local_from_geodetic(self.usv[1], self.usv[2], origin=self.origin)
        return np.asarray(en, dtype=float).reshape(2)

    def data_time(self) -> float:
        """The latest GNSS time since the epoch [s] (NaN before a GNSS fix and a date)."""
        return math.nan if self.usv is None else self.usv[0]


def _since(rows: list[Any], horizon: float, base: float) -> list[Any]:
    """``rows`` (time-sorted, ``(time, absolute, ...)``) from the last at or before ``horizon``
    [s since the epoch] on."""
    for k in range(len(rows) - 1, -1, -1):
        t, a = rows[k][0], rows[k][1]
        if (t if a else t + base) <= horizon:
            return rows[k:]
    return rows
