r"""The live estimator: lines in, one after another, per-target tracks out (no I/O).

:class:`LiveTracker` reads every line with the readers of ``usblkit track`` — one
:class:`usblkit.formats.fieldlog.LineReader` for all inputs, each line through its input's
format handler (:data:`usblkit.vocab.LOG_FORMATS` ``lines``) — so the lines are admitted,
skipped (by reason) and released exactly as ``track`` reads the same lines from a file. Each
released USBL fix is placed in the local frame by :func:`usblkit.formats.fieldlog.usbl_fixes`
itself, on the GNSS and heading samples around it (the first GNSS fix, which fixes the UTM zone,
and the last :data:`~usblkit.formats.fieldlog.LATE_S` seconds), and given to its target's
:class:`usblkit.tracking.OnlineTrack`, the filter of ``track`` one fix at a time.

Why the placement is ``track``'s to rounding: :func:`numpy.interp` at a fix time t uses the last
sample at or before t and the first after it, and the reader releases a fix only once a sample
after it has arrived (GNSS samples out of order are skipped), so the window holds both; the
heading is unwrapped incrementally with :func:`numpy.unwrap`'s own formula
(:math:`\Delta = \mathrm{mod}(d + \pi, 2\pi) - \pi`, corrected only where :math:`|d| \ge \pi`,
the corrections summed in order, as its cumulative sum), so every unwrapped value is the one
``track`` computes over the whole log; the time base (midnight of the first RMC's date) is
waited for before the first fix is placed. The filter then sees the same fixes, in the same
order, with the same arithmetic: the final live track equals ``track``'s filtered output
(tests/test_live.py, to 1e-9 m).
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
from usblkit.tracking import OnlineTrack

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
        q [m²/s³] (``--acceleration-psd``).
    speed_sigma : float
        Prior σ of each velocity component [m/s] (``--speed-sigma-m-s``).
    default_sigma : float
        σ per axis of fixes without an accuracy [m] (``--default-sigma-m``).
    clock_offset : float
        Added to EvoLogics device times [s] (``--clock-offset-s``).
    origin : GeodeticOrigin, optional
        The local frame's origin (default: the first GNSS fix, as ``track``).
    lag : float
        Fixed-lag smoother L [s] (0: none; ``usblkit live --lag-s``).
    """

    acceleration_psd: float = 1e-3
    speed_sigma: float = 2.0
    default_sigma: float = 2.0
    clock_offset: float = 0.0
    origin: geodesy.GeodeticOrigin | None = None
    lag: float = 0.0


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
        The inputs, numbered from 0 in :meth:`feed`; each format has a line handler.
    settings : TrackSettings
    """

    def __init__(self, inputs: Sequence[tuple[str, str]], settings: TrackSettings) -> None:
        self.settings = settings
        self.reader = LineReader(clock_offset=settings.clock_offset, keep=False)
        self.handlers = [fieldlog.line_handler(fmt) for _, fmt in inputs]
        self.inputs = [InputStats(url, fmt) for url, fmt in inputs]
        self.origin = settings.origin
        self.tracks: dict[str, OnlineTrack] = {}
        self.history: dict[str, deque[tuple[float, float, float]]] = {}
        self.placed_counts: Counter[str] = Counter()
        self._first: tuple[float, float, float] | None = None  # the first GNSS fix (UTM zone)
        self._gnss: list[tuple[float, float, float]] = []  # the retained GNSS fixes
        self._heading: list[tuple[float, float]] = []  # unwrapped
        self._unwrap = _Unwrap()
        self._queue: list[fieldlog._Fix] = []  # released, not yet placed (no time base)
        self.usv: tuple[float, float, float] | None = None  # (time [s], lat, lon [rad]) last
        self.usv_heading: float = math.nan
        self.usv_previous: tuple[float, float, float] | None = None
        self.last_fix_receive: dict[str, float] = {}
        self.gnss_receive = math.nan  # receive time of the last GNSS fix [s]

    # ---- input ----------------------------------------------------------------------------

    def feed(self, index: int, text: str, receive_time: float) -> list[str]:
        """Read one line of input ``index`` received at ``receive_time`` [s]; the targets whose
        track moved."""
        stats = self.inputs[index]
        key = self.reader.feed(text, self.handlers[index])
        if key is None:
            return []
        stats.lines += 1
        stats.last_receive = receive_time
        if key.startswith("skipped:"):
            stats.skipped[key[8:]] += 1
        stamp = self.reader.line_time
        base = self.reader.base
        if stamp is not None and key.startswith("used:") and (stamp[1] or base is not None):
            stats.offsets.append(
                receive_time - (stamp[0] + (0.0 if stamp[1] else float(base or 0)))
            )
            while len(stats.offsets) > OFFSET_WINDOW:
                stats.offsets.popleft()
        return self._advance(receive_time)

    def assume_base(self, receive_time: float) -> list[str]:
        """Give up waiting for a date (an RMC): times of day, or the EvoLogics clock's day
        (:meth:`usblkit.formats.fieldlog.LineReader.assume_base`)."""
        self.reader.assume_base()
        return self._advance(receive_time)

    def end(self, receive_time: float) -> list[str]:
        """The end of the streams: every pending fix released and placed (as ``track`` at the
        end of the file; without a date, the time base ``track`` would take)."""
        self.reader.end()
        if self.reader.base is None:
            self.reader.assume_base()
        return self._advance(receive_time)

    @property
    def waiting_for_date(self) -> bool:
        """Whether released fixes wait for the time base (the first RMC's date)."""
        return bool(self._queue) and self.reader.base is None

    # ---- the pipeline ---------------------------------------------------------------------

    def _advance(self, receive_time: float) -> list[str]:
        gnss, heading, fixes = self.reader.take()
        if gnss:
            self.gnss_receive = receive_time
        for g in gnss:
            if self._first is None:
                self._first = g
            self._gnss.append(g)
            self.usv_previous, self.usv = self.usv, g
        for t, h in heading:
            self._heading.append((t, self._unwrap(h)))
            self.usv_heading = h
        self._queue.extend(fixes)
        moved = self._place(receive_time)
        self._prune()
        return moved

    def _place(self, receive_time: float) -> list[str]:
        base = self.reader.base
        if base is None or not self._queue or self._first is None:
            return []
        if self.origin is None:
            _, lat0, lon0 = self._first
            self.origin = geodesy.GeodeticOrigin(float(lat0), float(lon0))
        rows = self._gnss if self._gnss[0] is self._first else [self._first, *self._gnss]
        g = np.array(rows, dtype=float).reshape(-1, 3)
        h = np.array(self._heading, dtype=float).reshape(-1, 2)
        log = FieldLog(
            gnss_time=g[:, 0] + base,
            gnss_latlon=g[:, 1:],
            heading_time=h[:, 0] + base,
            heading=h[:, 1],
            fixes=[self.reader.absolute(f, base) for f in self._queue],
            counts=self.placed_counts,
        )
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
                    fs.target, s.acceleration_psd, s.speed_sigma, lag=s.lag
                )
                self.history[fs.target] = deque(maxlen=HISTORY)
            for i in range(fs.time.size):  # one target's new fixes, in time order
                tr.update(
                    float(fs.time[i]), fs.east_north[i], float(fs.sigma[i]), float(fs.depth[i])
                )
                self.history[fs.target].append(
                    (float(fs.time[i]), float(tr.mean[0]), float(tr.mean[1]))
                )
            self.last_fix_receive[fs.target] = receive_time
            moved.append(fs.target)
        return moved

    def _prune(self) -> None:
        """Keep the GNSS and heading samples a fix still to come may need (module docstring)."""
        if len(self._gnss) < 2 or self._queue:
            return  # (with a queue: waiting for the time base, everything is kept)
        horizon = self._gnss[-1][0] - LATE_S
        pending = self.reader.pending_since()
        if pending is not None:
            horizon = min(horizon, pending)
        self._gnss = _since(self._gnss, horizon)
        self._heading = _since(self._heading, horizon)

    # ---- views ------------------------------------------------------------------------------

    def usv_east_north(self) -> FloatArray | None:
        """The USV's last GNSS position in the local frame [m] (None before one)."""
        if self.usv is None or self.origin is None:
            return None
        enu = geodesy.enu_from_geodetic(
            self.usv[1], self.usv[2], self.origin.height, origin=self.origin
        )
        return np.asarray(enu, dtype=float).reshape(3)[:2]

    def data_time(self) -> float:
        """The latest GNSS time since the epoch [s] (NaN before a GNSS fix and a date)."""
        base = self.reader.base
        if self.usv is None or base is None:
            return math.nan
        return self.usv[0] + base


def _since(rows: list[Any], horizon: float) -> list[Any]:
    """``rows`` (time-sorted) from the last one at or before ``horizon`` on."""
    i = 0
    for k in range(len(rows) - 1, -1, -1):
        if rows[k][0] <= horizon:
            i = k
            break
    return rows[i:]
