r"""Field logs in: NMEA 0183, vendor USBL sentences, EvoLogics notifications or CSV -> fixes.

:func:`read_log` reads a log line by line (streaming: an open file, any iterable of lines,
its whole text or its bytes) with :func:`usblkit.formats.sentences.parse_line`, which reads
every line format registered in :data:`usblkit.vocab.LOG_FORMATS` (``usblkit track
--list-formats``). Every line is either used or skipped and counted under a reason, with the
first example of each reason kept for the summary (:attr:`FieldLog.examples`); a bad line
never stops the reading and never reaches the filter:

* the line's own problems (:mod:`~usblkit.formats.sentences`): ``checksum``, ``malformed``,
  ``non-finite``, ``out of range`` (a latitude beyond 90°, minutes of 60 or more, an accuracy
  of 1e300 m ...), ``invalid`` (a fix its system flags not valid), ``not measured``,
  ``unsupported``, ``unused``, ``unknown``, ``length``;
* ``duplicate``: a record equal to one already read (same kind, time and values), as when a
  logger writes a line twice;
* ``jump``: a GNSS position that no USV can reach from both its neighbours (a speed over
  :data:`MAX_USV_SPEED` from the previous and to the next position while these two agree with
  each other), and the same for each target's fixes in :func:`usbl_fixes` (
  :data:`MAX_TARGET_SPEED` plus four standard deviations of the two fixes);
* ``filtered (measured present)``: a system's filtered fix (``$PSIMSSB`` filter ``F``) of a
  target that also has measured fixes (the measured ones are used; a target with only filtered
  fixes keeps them).

:func:`usbl_fixes` then puts the fixes in the local east-north frame, exactly
(:mod:`usblkit.geodesy`: every conversion keeps the 3-D topocentric transform):

* a relative fix (``$PSIMSSB`` ``C``/``P``, EvoLogics ``USBLLONG`` E/N) is an offset against
  true north at the USV, whose GNSS position is interpolated (linearly in latitude and
  longitude) at the fix time; the offset is applied in the USV's own topocentric frame
  (:func:`usblkit.geodesy.geodetic_offset`) and the result is put in the local frame
  (:func:`usblkit.geodesy.local_from_geodetic`). Head-up forms (``C,H`` starboard/forward,
  ``P,H`` bearing from the bow) are first turned by the true heading (``HDT``/``THS``,
  interpolated the same way): :math:`e = x\cos H + y\sin H`, :math:`n = -x\sin H + y\cos H`;
  polar forms are :math:`(e, n) = r(\sin\beta, \cos\beta)`. With ``heading="ship"`` the
  EvoLogics fixes are rebuilt from the transceiver-frame X (forward), Y (port) and the ship's
  true heading instead of the device's own AHRS: :math:`e = X\sin H - Y\cos H`,
  :math:`n = X\cos H + Y\sin H` (the transceiver taken level). The transducer lever arm and the
  GNSS antenna offset are zero (not in the logs).
* UTM fixes (``$PSIMSSB`` ``U``, either axis order) are converted in the UTM zone of the USV's
  first GNSS position; absolute fixes (``$PSONLLD``, ``$PTSAG``, CSV latitude/longitude) are
  put in the frame directly.

Times: NMEA sentences carry the UTC time of day; the date comes from the first sentence with a
date (``RMC``, ``$PTSAG``) or a logger prefix time stamp, else from an EvoLogics clock that
counts Unix seconds; otherwise the times are seconds since midnight of the first day. A time of
day that falls back by more than 12 h starts a new day. The EvoLogics device clock is paired to
GNSS time automatically (:func:`pair_clock`) unless ``clock_offset`` is given.

The CSV form has a header ``time_s,target,east_m,north_m,depth_m,sigma_m`` (local frame) or
``time_s,target,latitude_deg,longitude_deg,depth_m,sigma_m``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from itertools import chain, islice
from typing import Any, overload

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats import sentences as sn
from usblkit.registry import load
from usblkit.vocab import LOG_FORMATS, readable_log_formats

__all__ = [
    "LATE_S",
    "MAX_TARGET_SPEED",
    "MAX_USV_SPEED",
    "ClockPairing",
    "FieldLog",
    "FixSeries",
    "LineReader",
    "pair_clock",
    "read_csv",
    "read_evologics",
    "read_log",
    "read_nmea",
    "usbl_fixes",
]

_DAY = 86400.0
#: Fastest USV [m/s] (30 m/s, 58 kn): a GNSS position needing more from both neighbours is a jump.
MAX_USV_SPEED = 30.0
#: Fastest target [m/s] for the jump test of the fixes (plus 4 σ of the two fixes).
MAX_TARGET_SPEED = 10.0
#: Widest spread [s] of a clock pairing that is still used (:func:`pair_clock`).
MAX_CLOCK_SPREAD = 1.0


@dataclass(slots=True)
class _Fix:
    time: float
    target: str
    frame: str  # sentences.Fix frames, "EN" (EvoLogics, against true north), "LOCAL", "LATLON"
    a: float
    b: float
    depth: float
    accuracy: float
    measured: bool = True
    device_xy: tuple[float, float] | None = None  # EvoLogics X forward, Y port [m]


#: A USBL fix as read: time, absolute (else a time of day), target, frame, a, b, depth, accuracy,
#: measured (:class:`_Fix`).
_FixRow = tuple[float, bool, str, str, float, float, float, float, bool]


def _fix_of(row: _FixRow, time: float) -> _Fix:
    """The :class:`_Fix` of a row, at ``time``."""
    _, _, target, frame, a, b, depth, accuracy, measured = row
    return _Fix(time, target, frame, a, b, depth, accuracy, measured)


#: The fields of a :class:`_Fix` in order, as plain values.
_FixValues = tuple[float, str, str, float, float, float, float, bool, tuple[float, float] | None]


class _FixRows(Sequence[_Fix]):
    """The USBL fixes of a log kept as rows of plain values (the :class:`_Fix` fields in
    order), each made a :class:`_Fix` when it is asked for. A tuple of plain values is not
    tracked by the garbage collector: a log's tens of thousands of fixes as objects made every
    collection of the process walk them (a full collection while an 8 h log was read cost
    about as much as reading a tenth of it)."""

    __slots__ = ("rows",)

    def __init__(self, rows: list[_FixValues]) -> None:
        self.rows = rows

    def __len__(self) -> int:
        return len(self.rows)

    @overload
    def __getitem__(self, i: int) -> _Fix: ...

    @overload
    def __getitem__(self, i: slice) -> list[_Fix]: ...

    def __getitem__(self, i: int | slice) -> _Fix | list[_Fix]:
        if isinstance(i, slice):
            return [_Fix(*row) for row in self.rows[i]]
        return _Fix(*self.rows[i])

    def __iter__(self) -> Iterator[_Fix]:
        return (_Fix(*row) for row in self.rows)

    def __repr__(self) -> str:
        return f"_FixRows({len(self.rows)} fixes)"


def _fix_columns(fixes: Sequence[_Fix]) -> list[tuple[Any, ...]]:
    """The :class:`_Fix` fields of ``fixes`` as columns (one tuple per field, in order)."""
    if isinstance(fixes, _FixRows):
        rows: Iterable[tuple[Any, ...]] = fixes.rows
    else:
        rows = (
            (f.time, f.target, f.frame, f.a, f.b, f.depth, f.accuracy, f.measured, f.device_xy)
            for f in fixes
        )
    cols = list(zip(*rows, strict=True))
    return cols if cols else [()] * len(dataclasses.fields(_Fix))


@dataclass(frozen=True)
class ClockPairing:
    """The offset from a device clock to UTC, ``utc = device + offset`` [s].

    Attributes
    ----------
    offset, spread : float
        The estimate and its half-width [s] (:func:`pair_clock`).
    notifications : int
        Notifications used.
    method : str
        ``"given"`` (the user's), ``"bracket"`` or ``"median"`` (:func:`pair_clock`).
    """

    offset: float
    spread: float
    notifications: int
    method: str

    def describe(self) -> str:
        """One line for the summary."""
        if self.method == "given":
            return f"device clock offset {self.offset:+.3f} s (given)"
        return (
            f"device clock offset {self.offset:+.3f} s ± {self.spread:.3f} s "
            f"(paired to GNSS time from {self.notifications} notifications, {self.method})"
        )


@dataclass
class FieldLog:
    """What :func:`read_log` found (SI; times [s] since the Unix epoch, or of day 0).

    Attributes
    ----------
    gnss_time, gnss_latlon : (N,), (N, 2)
        USV GNSS fixes (latitude, longitude [rad]).
    heading_time, heading : (M,)
        True heading [rad].
    fixes : sequence
        USBL fixes (internal records; see :func:`usbl_fixes`).
    counts : Counter
        ``lines``, ``used:<type>`` and ``skipped:<reason>``.
    date_known : bool
        Whether the times are absolute (a date was found).
    angles : int
        EvoLogics ``USBLANGLES`` notifications (direction only; read, not used as fixes).
    examples : dict
        The first line of each skip reason, ``"line N: detail"``.
    clock : ClockPairing or None
        How the EvoLogics device clock was put on UTC (None: no device fixes).
    jump_test : bool
        Whether :func:`usbl_fixes` drops each target's jumps (False: read as a stream).
    """

    gnss_time: FloatArray
    gnss_latlon: FloatArray
    heading_time: FloatArray
    heading: FloatArray
    fixes: Sequence[_Fix]
    counts: Counter[str] = field(default_factory=Counter)
    date_known: bool = False
    angles: int = 0
    examples: dict[str, str] = field(default_factory=dict)
    clock: ClockPairing | None = None
    #: Whether :func:`usbl_fixes` drops each target's jumps (a test that needs the fixes after
    #: each one); False for a log read as it streamed (:class:`LineReader`).
    jump_test: bool = True

    def skip(self, reason: str, n: int = 1, example: str = "") -> None:
        """Count ``n`` skipped records under ``reason`` (and keep the first example)."""
        if n:
            self.counts[f"skipped:{reason}"] += n
            if example:
                self.examples.setdefault(reason, example)

    def summary(self) -> str:
        """One line: lines read, used by type, skipped by reason."""
        used = {k[5:]: v for k, v in sorted(self.counts.items()) if k.startswith("used:")}
        skipped = {k[8:]: v for k, v in sorted(self.counts.items()) if k.startswith("skipped:")}
        u = ", ".join(f"{v} {k}" for k, v in used.items()) or "none"
        s = ", ".join(f"{v} {k}" for k, v in skipped.items()) or "none"
        return f"{self.counts['lines']} lines: used {u}; skipped {s}"

    def skipped_lines(self) -> list[str]:
        """One line per skip reason: its count and its first example."""
        out = []
        for k, v in sorted(self.counts.items()):
            if k.startswith("skipped:"):
                reason = k[8:]
                ex = self.examples.get(reason, "")
                out.append(f"{v} {reason}" + (f" (first: {ex})" if ex else ""))
        return out


class _Clock:
    """NMEA time of day -> seconds since midnight of the first day, with day roll-over: the
    state (:meth:`_Reader._time` advances it)."""

    def __init__(self) -> None:
        self.day = 0
        self.last: float | None = None


def _midnight(t: float) -> float:
    return math.floor(t / _DAY) * _DAY


class _Reader:
    """The state of one reading: the records so far, the clocks and the counts."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self.examples: dict[str, str] = {}
        self.clock = _Clock()
        self.base: float | None = None  # epoch of midnight of day 0 of the relative times
        self.first_abs: float | None = None
        self.last: tuple[float, bool] | None = None  # (time, absolute)
        self.gnss: list[tuple[float, bool, float, float]] = []
        self.heading: list[tuple[float, bool, float]] = []
        # (time, absolute, then the _Fix fields after time): rows of plain values, which the
        # garbage collector does not track (a fix object a row would make every collection
        # during a long log slower)
        self.fixes: list[_FixRow] = []
        self.device: list[
            tuple[_Fix, float, int, float | None]
        ] = []  # fix, current, gnss index, prefix
        self.angles = 0
        self.seen: set[tuple[Any, ...]] = set()
        self.key: str | None = None  # the count key of the last line read
        # the handler of each record type (bound: a subclass's handler too)
        self._handlers = {kind: getattr(self, name) for kind, name in _HANDLERS.items()}

    # time of a record -------------------------------------------------------------------
    def _time(self, rec: Any, prefix: float | None) -> tuple[float, bool]:
        clock = rec.clock
        if clock == "day" or clock == "utc":  # a time of day: the day clock rolls over
            t = rec.time
            sod = t if clock == "day" else t - _midnight(t)
            ck = self.clock
            if ck.last is not None and sod < ck.last - 0.5 * _DAY:
                ck.day += 1
            ck.last = sod
            if clock == "utc":
                if self.base is None:
                    self.base = _midnight(t) - ck.day * _DAY
                return t, True
            if prefix is not None:  # the prefix's date, the day nearest the prefix time
                return _midnight(prefix - t + 0.5 * _DAY) + t, True
            return ck.day * _DAY + sod, False
        if prefix is not None:
            return prefix, True
        if self.last is None:
            return math.nan, False
        return self.last

    def _new(self, key: tuple[Any, ...], line: int, what: str) -> bool:
        """Whether ``key`` (a record's kind-specific values) is new; else a ``duplicate``. The
        keys of the kinds differ in length or first item: the GNSS rows (time, absolute,
        latitude, longitude) and heading rows (time, absolute, heading) are their own keys."""
        seen = self.seen
        n = len(seen)
        seen.add(key)
        if len(seen) == n:  # it was there already (one hash of the key, not two)
            self.skip("duplicate", f"line {line}: the same {what} as an earlier line")
            return False
        return True

    def skip(self, reason: str, example: str) -> None:
        self.key = f"skipped:{reason}"
        self.counts[self.key] += 1
        self.examples.setdefault(reason, example)

    def used(self, source: str) -> None:
        self.key = key = _USED.get(source) or _USED.setdefault(source, f"used:{source}")
        self.counts[key] += 1

    def read_line(self, raw: str | bytes, i: int) -> str | None:
        """Read line ``i``; its count key (``used:<type>``, ``skipped:<reason>``; None: empty)."""
        text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
        prefix, rec = sn.parse_line(text)
        return self.read_record(prefix, rec, i)

    def read_record(self, prefix: float | None, rec: sn.Record | sn.Skip, i: int) -> str | None:
        """Take line ``i``'s record (:func:`usblkit.formats.sentences.parse_line`); its count
        key, as :meth:`read_line`."""
        if type(rec) is _Skip:
            if rec.reason == "empty":
                return None
            self.counts["lines"] += 1
            self.skip(rec.reason, f"line {i}: {rec.detail}")
            return self.key
        self.counts["lines"] += 1
        self.key = None
        self._handlers[type(rec)](rec, prefix, i)
        return self.key

    def _note_abs(self, t: float, absolute: bool) -> None:
        if absolute and self.first_abs is None:
            self.first_abs = t
        self.last = (t, absolute)

    # record handlers ----------------------------------------------------------------------
    def position(self, rec: sn.Position, prefix: float | None, line: int) -> None:
        t, a = self._time(rec, prefix)
        row = (t, a, rec.latitude, rec.longitude)
        if not self._new(row, line, "GNSS position"):
            return
        if a and self.first_abs is None:  # (_note_abs, inline: one call a line less)
            self.first_abs = t
        self.last = (t, a)
        self.gnss.append(row)
        self.used(rec.source)

    def heading_(self, rec: sn.Heading, prefix: float | None, line: int) -> None:
        t, a = self._time(rec, prefix)
        if math.isnan(t):  # a heading before any time stamp cannot be placed
            self.skip("untimed", f"line {line}: {rec.source} before any time")
            return
        row = (t, a, rec.heading)
        if not self._new(row, line, "heading"):
            return
        self.heading.append(row)
        self.used(rec.source)

    def course(self, rec: sn.Course, prefix: float | None, line: int) -> None:
        self.key = f"read:{rec.source}"
        self.counts[self.key] += 1  # course and speed are not used by the tracks

    def fix(self, rec: sn.Fix, prefix: float | None, line: int) -> None:
        t, a = self._time(rec, prefix)
        if not self._new(("fix", rec.target, t, a, rec.frame, rec.a, rec.b), line, "fix"):
            return
        self._note_abs(t, a)
        self.fixes.append(
            (t, a, rec.target, rec.frame, rec.a, rec.b, rec.depth, rec.accuracy, rec.measured)
        )
        self.used(rec.source)

    def device_fix(self, rec: sn.DeviceFix, prefix: float | None, line: int) -> None:
        if not self._new(("fix", rec.target, rec.time, rec.current_time, rec.enu), line, "fix"):
            return
        e, n, u = rec.enu
        f = _Fix(rec.time, rec.target, "EN", e, n, -u, rec.accuracy, True, rec.xyz[:2])
        self.device.append((f, rec.current_time, len(self.gnss), prefix))
        self.used("USBLLONG")

    def device_angles(self, rec: sn.DeviceAngles, prefix: float | None, line: int) -> None:
        self.angles += 1
        self.used("USBLANGLES")


_Skip = sn.Skip
#: The count key of each record source (``used:GGA`` ...), made once.
_USED: dict[str, str] = {}
#: The handler (a method of :class:`_Reader`) of each record type, by name.
_HANDLERS: dict[type, str] = {
    sn.Position: "position",
    sn.Heading: "heading_",
    sn.Course: "course",
    sn.Fix: "fix",
    sn.DeviceFix: "device_fix",
    sn.DeviceAngles: "device_angles",
}


def pair_clock(current_time: FloatArray, earliest: FloatArray, latest: FloatArray) -> ClockPairing:
    r"""The offset from a device clock to UTC from notifications placed among GNSS sentences.

    A notification printed by the device at its time :math:`c_i` was logged after the GNSS
    sentence before it (UTC :math:`a_i`) and before the one after it (:math:`b_i`), so the
    offset lies in :math:`[a_i - c_i, b_i - c_i]` for every i. If these intervals share a
    common part :math:`[\max_i(a_i - c_i), \min_i(b_i - c_i)]`, the estimate is its middle
    and the spread its half-width (``bracket``), or 0 when that part contains 0 and the device
    times are Unix seconds (a modem clock set to UTC, the usual set-up); if they do not (a
    logger's latency, a clock that drifts), the estimate is the median of the intervals'
    middles and the spread 1.4826 × their median absolute deviation (``median``).

    Parameters
    ----------
    current_time : (K,)
        The notifications' device times [s].
    earliest, latest : (K,)
        UTC [s] of the GNSS sentences before and after each (``-inf``/``inf`` when none).

    Returns
    -------
    ClockPairing

    Raises
    ------
    ValueError
        When no notification is between GNSS sentences, or the spread exceeds
        :data:`MAX_CLOCK_SPREAD` (ambiguous): the line names ``--clock-offset-s``.
    """
    c = np.asarray(current_time, dtype=float)
    lo, hi = np.asarray(earliest, dtype=float) - c, np.asarray(latest, dtype=float) - c
    both = np.isfinite(lo) & np.isfinite(hi)
    if not np.any(both):  # no bracket at all
        raise ValueError(
            "cannot pair the EvoLogics device clock with GNSS time: no notification lies "
            "between two GNSS sentences; give --clock-offset-s"
        )
    lo, hi = lo[both], hi[both]
    a, b = float(np.max(lo)), float(np.min(hi))
    if a <= b:
        utc = a <= 0.0 <= b and float(np.min(c)) > 1e8  # a clock set to UTC: no offset
        pairing = ClockPairing(
            0.0 if utc else 0.5 * (a + b), 0.5 * (b - a), int(lo.size),
            "bracket, device clock on UTC" if utc else "bracket",
        )  # fmt: skip
    else:
        mid = 0.5 * (lo + hi)
        med = float(np.median(mid))
        pairing = ClockPairing(
            med, 1.4826 * float(np.median(np.abs(mid - med))), int(lo.size), "median"
        )
    if not pairing.spread <= MAX_CLOCK_SPREAD:
        raise ValueError(
            f"cannot pair the EvoLogics device clock with GNSS time: the offset "
            f"{pairing.offset:+.3f} s is ambiguous (spread ± {pairing.spread:.3f} s over "
            f"{pairing.notifications} notifications, more than {MAX_CLOCK_SPREAD:g} s; a clock "
            "reset or a logger delay?); give --clock-offset-s"
        )
    return pairing


def _spikes(
    t: FloatArray, xy: FloatArray, limit: Callable[[FloatArray, np.ndarray, np.ndarray], FloatArray]
) -> np.ndarray:
    """Isolated points no vehicle can reach from both neighbours (module docstring)."""
    n = t.size
    bad = np.zeros(n, dtype=bool)
    if n < 3:
        return bad
    for _ in range(2):  # twice: a second pass sees the neighbours of a removed point
        idx = np.flatnonzero(~bad)
        if idx.size < 3:
            break
        tt, pp = t[idx], xy[idx]
        d = np.hypot(*(pp[1:] - pp[:-1]).T)
        dt = np.diff(tt)
        far = d > limit(dt, idx[:-1], idx[1:])
        d2 = np.hypot(*(pp[2:] - pp[:-2]).T)
        near2 = d2 <= limit(tt[2:] - tt[:-2], idx[:-2], idx[2:])
        inner = far[:-1] & far[1:] & near2
        new = np.zeros(idx.size, dtype=bool)
        new[1:-1] = inner
        new[0] = far[0] and not far[1]
        new[-1] = far[-1] and not far[-2]
        if not np.any(new):
            break
        bad[idx[new]] = True
    return bad


#: Lines read at a time by :func:`read_log` (their checksums in one NumPy call).
_BATCH = 4096


def _read_lines(
    lines: Iterable[str | bytes], *, clock_offset: float | None, heading: str = "device"
) -> FieldLog:
    """Every line through :func:`usblkit.formats.sentences.parse_lines`, :data:`_BATCH` at a
    time (module docstring)."""
    st = _Reader()
    read = st.read_record
    it = iter(lines)
    i = 1
    while batch := list(islice(it, _BATCH)):
        texts = [r.decode("utf-8", "replace") if isinstance(r, bytes) else r for r in batch]
        for prefix, rec in sn.parse_lines(texts):
            read(prefix, rec, i)
            i += 1
    return _finish(st, clock_offset=clock_offset)


def _finish(st: _Reader, *, clock_offset: float | None) -> FieldLog:
    base = st.base
    if base is None and st.first_abs is not None:
        base = _midnight(st.first_abs)
    dev_times = [f.time for f, *_ in st.device]
    if (
        base is None
        and dev_times
        and clock_offset is not None
        and min(dev_times) + clock_offset > 1e8
    ):
        base = _midnight(min(dev_times) + clock_offset)
    shift = float(base) if base is not None else 0.0

    g = _resolved(st.gnss, 4, shift)
    h = _resolved(st.heading, 3, shift)
    # arrays now: a garbage collection while the fixes are made need not walk them again
    st.gnss, st.heading, st.seen = [], [], set()
    log = FieldLog(
        gnss_time=g[:, 0],
        gnss_latlon=g[:, 1:],
        heading_time=h[:, 0],
        heading=h[:, 1],
        fixes=[],
        counts=st.counts,
        date_known=base is not None,
        angles=st.angles,
        examples=st.examples,
    )
    # GNSS jumps
    if g.shape[0] >= 3:
        order = np.argsort(g[:, 0], kind="stable")
        o = geodesy.GeodeticOrigin(float(g[order[0], 1]), float(g[order[0], 2]))
        en = geodesy.local_from_geodetic(g[order, 1], g[order, 2], origin=o)
        bad = _spikes(g[order, 0], en, lambda dt, i, j: MAX_USV_SPEED * dt + 5.0)
        if np.any(bad):
            k = int(order[np.flatnonzero(bad)[0]])
            log.skip(
                "jump",
                int(np.sum(bad)),
                f"GNSS position at {g[k, 1] * 180 / math.pi:.6f}°, "
                f"{g[k, 2] * 180 / math.pi:.6f}° (faster than {MAX_USV_SPEED:g} m/s)",
            )
            keep = np.ones(g.shape[0], dtype=bool)
            keep[order[bad]] = False
            log.gnss_time, log.gnss_latlon = log.gnss_time[keep], log.gnss_latlon[keep]
    rows: list[_FixValues] = [
        (t if a else t + shift, target, frame, x, y, depth, acc, measured, None)
        for t, a, target, frame, x, y, depth, acc, measured in st.fixes
    ]
    if st.device:
        log.clock = _device_clock(st, g[:, 0], clock_offset)
        offset = log.clock.offset
        device: list[_FixValues] = [
            (f.time + offset, f.target, f.frame, f.a, f.b, f.depth, f.accuracy, f.measured,
             f.device_xy)
            for f, *_ in st.device
        ]  # fmt: skip
        rows.extend(device)
        if base is None and min(r[0] for r in device) > 1e8:
            log.date_known = True
    # filtered fixes of targets that have measured ones
    measured_targets = {r[1] for r in rows if r[7]}
    dropped = [r for r in rows if not r[7] and r[1] in measured_targets]
    if dropped:
        log.skip(
            "filtered (measured present)",
            len(dropped),
            f"target {dropped[0][1]}: its measured fixes are used",
        )
        rows = [r for r in rows if r[7] or r[1] not in measured_targets]
    log.fixes = _FixRows(rows)
    return log


def _resolved(rows: list[tuple[Any, ...]], width: int, shift: float) -> FloatArray:
    """Rows ``(time, absolute, values...)`` -> an array ``(time since the epoch, values...)``:
    a time of day (not absolute) plus ``shift``, the epoch of midnight of day 0."""
    a = np.fromiter(chain.from_iterable(rows), dtype=float, count=len(rows) * width)
    a = a.reshape(-1, width)
    t = a[:, 0]
    out = np.delete(a, 1, axis=1)
    out[:, 0] = np.where(a[:, 1] != 0.0, t, t + shift)
    return out


def _device_clock(st: _Reader, gnss_time: FloatArray, clock_offset: float | None) -> ClockPairing:
    if clock_offset is not None:
        return ClockPairing(float(clock_offset), 0.0, len(st.device), "given")
    cur = np.array([c for _, c, _, _ in st.device], dtype=float)
    k = np.array([j for _, _, j, _ in st.device], dtype=int)
    # the GNSS sentences before (k - 1) and after (k) each notification, in reading order
    gt = np.concatenate([[-np.inf], gnss_time, [np.inf]])
    before = np.maximum.accumulate(gt)[k]  # times of day roll over: the latest so far
    after = np.minimum.accumulate(gt[::-1])[::-1][k + 1]
    return pair_clock(cur, before, after)


def _csv_log(lines: Iterable[str], counts: Counter[str]) -> FieldLog:
    reader = csv.reader(lines)
    header = next(reader, None)
    local = ["time_s", "target", "east_m", "north_m", "depth_m", "sigma_m"]
    geo = ["time_s", "target", "latitude_deg", "longitude_deg", "depth_m", "sigma_m"]
    cols = [c.strip() for c in header] if header else []
    if cols not in (local, geo):
        raise ValueError(
            f"CSV log header must be {','.join(local)} or {','.join(geo)}; got {','.join(cols)!r}"
        )
    frame = "LOCAL" if cols == local else "LATLON"
    empty = np.zeros(0)
    log = FieldLog(empty, np.zeros((0, 2)), empty, empty, [], counts, False)
    fixes = []
    seen: set[tuple[Any, ...]] = set()
    counts["lines"] += 1
    for i, row in enumerate(reader, 2):
        counts["lines"] += 1
        if not row:
            continue
        try:
            t, a, b, d, sg = (float(row[i]) for i in (0, 2, 3, 4, 5))
            ok = len(row) == 6
        except (ValueError, IndexError):
            ok = False
        if not ok:
            log.skip("malformed", 1, f"line {i}: not 6 numbers and a name")
            continue
        if not all(math.isfinite(v) for v in (t, a, b, d, sg)):
            log.skip("non-finite", 1, f"line {i}: a value is not finite")
            continue
        if not 0.0 < sg <= sn.MAX_ACCURACY_M:
            log.skip(
                "out of range",
                1,
                f"line {i}: sigma_m {row[5].strip()} m is outside (0, {sn.MAX_ACCURACY_M:g}] m",
            )
            continue
        if frame == "LATLON":
            if not (-90 <= a <= 90 and -180 <= b <= 180):
                log.skip(
                    "out of range",
                    1,
                    f"line {i}: latitude/longitude {a:g}°, {b:g}° outside ±90°, ±180°",
                )
                continue
            a, b = math.radians(a), math.radians(b)
        key = (row[1].strip(), t, a, b)
        if key in seen:
            log.skip("duplicate", 1, f"line {i}: the same fix as an earlier line")
            continue
        seen.add(key)
        fixes.append(_Fix(t, row[1].strip(), frame, a, b, d, sg))
        counts["used:csv"] += 1
    log.fixes = fixes
    return log


def _lines(source: Any) -> Iterator[str | bytes]:
    """The lines of ``source``: text, bytes, or an iterable of str/bytes lines."""
    if isinstance(source, str):
        return iter(source.splitlines())
    if isinstance(source, (bytes, bytearray, memoryview)):
        return iter(bytes(source).decode("utf-8", "replace").splitlines())
    if isinstance(source, os.PathLike):
        raise TypeError(
            "read_log reads a log's text, bytes or lines, not a path; "
            "pass open(path, encoding='utf-8', errors='replace') or Path(path).read_text()"
        )
    if isinstance(source, Iterable):
        return iter(source)
    raise TypeError(
        f"read_log reads a log's text (str), bytes or an iterable of lines; "
        f"got {type(source).__name__}"
    )


def read_log(
    lines: Iterable[str | bytes] | str | bytes,
    *,
    fmt: str,
    clock_offset: float | None = None,
) -> FieldLog:
    """Read a log (module docstring) with the reader of ``fmt``.

    Parameters
    ----------
    lines : str, bytes, or iterable of str or bytes
        The log's whole text or bytes (UTF-8, undecodable bytes replaced), or its lines (an
        open file: read as it streams).
    fmt : str
        A log format with a reader (:data:`usblkit.vocab.LOG_FORMATS`): ``nmea``
        (:func:`read_nmea`), ``evologics`` (:func:`read_evologics`), ``csv`` (:func:`read_csv`).
    clock_offset : float, optional
        Seconds added to device times (EvoLogics) to make them UTC since the epoch [s];
        default: paired to GNSS time automatically (:func:`pair_clock`).

    Returns
    -------
    FieldLog

    Raises
    ------
    TypeError
        ``lines`` is none of these (the message says what is read).
    """
    readable = readable_log_formats()
    if fmt not in readable:
        raise ValueError(f"log format must be one of {', '.join(readable)}; got {fmt!r}")
    source = _lines(lines)
    reader = load(LOG_FORMATS.get(fmt).reader)
    log: FieldLog = reader(source, clock_offset=clock_offset)
    return log


def read_csv(lines: Iterable[str | bytes] | str, *, clock_offset: float | None = None) -> FieldLog:
    """A CSV table of fixes (module docstring); ``clock_offset`` is not used."""
    it = _lines(lines)
    text = (r.decode("utf-8", "replace") if isinstance(r, bytes) else r for r in it)
    return _csv_log(text, Counter())


def read_nmea(lines: Iterable[str | bytes] | str, *, clock_offset: float | None = None) -> FieldLog:
    """A text log of the registered line formats (NMEA sentences, vendor sentences and device
    notifications, each line with an optional prefix)."""
    return _read_lines(_lines(lines), clock_offset=clock_offset)


def read_evologics(
    lines: Iterable[str | bytes] | str, *, clock_offset: float | None = None
) -> FieldLog:
    """The same reader as :func:`read_nmea`, for a log written by an EvoLogics set-up
    (``USBLLONG`` with NMEA GNSS/heading); ``clock_offset`` [s] is added to the device times
    (default: paired automatically)."""
    return _read_lines(_lines(lines), clock_offset=clock_offset)


#: A USBL fix this much older than the last GNSS fix when it arrives is ``skipped:late`` [s]
#: (a stream keeps this much GNSS history to place a fix; :class:`LineReader`).
LATE_S = 60.0
#: Notifications a stream pairs the EvoLogics device clock with (at the first of these counts
#: of bracketed notifications at which :func:`pair_clock` is not ambiguous).
PAIRING_COUNTS = (3, 6, 12, 24, 48, 96)
_Timed = tuple[float, bool]  # a time as read, and whether it is absolute (UTC)


class LineReader(_Reader):
    """The reader of ``track`` fed one line at a time, lines admitted in arrival order.

    What ``usblkit live`` reads its streams with, and what a recording of it is read back with
    (:func:`usblkit.formats.recording.read_recording`): :meth:`feed` reads a line with
    :func:`usblkit.formats.sentences.parse_line` and the records of :func:`read_log`, and
    returns its count key. A stream cannot wait for the end of the log, so on top of
    :func:`read_log`'s rules (a record equal to an earlier one is a ``duplicate``, the keys
    kept for :data:`LATE_S`):

    * a GNSS fix earlier than the last one is ``out of order``;
    * a USBL fix waits (pending) until the GNSS (and, for a head-up form, the heading) has a
      sample after it, which fixes its interpolation; it is then *released* (:meth:`take`). A
      fix of a target at or before the last released fix of that target is ``duplicate``
      (same time) or ``out of order`` (earlier), as is one at the time of a pending fix of its
      target; one more than :data:`LATE_S` older than the last GNSS fix is ``late``; a filtered
      fix of a target that had a measured one is ``filtered (measured present)``;
    * the EvoLogics device clock is paired with GNSS time (:func:`pair_clock`) on the first
      notifications that give an unambiguous offset (:data:`PAIRING_COUNTS`), or is
      ``clock_offset``; the device fixes wait for it;
    * no GNSS or target jump test (it needs the next fix): :attr:`FieldLog.jump_test` False.

    A log in time order with no jump is read as :func:`read_log` reads it.

    Parameters
    ----------
    clock_offset : float, optional
        Seconds added to the EvoLogics device times [s] (default: paired, above).
    keep : bool
        Keep every released record for :meth:`finish` (a file); False: until :meth:`take`.
    """

    def __init__(self, *, clock_offset: float | None = None, keep: bool = False) -> None:
        super().__init__()
        self.clock_offset = clock_offset
        self.pairing: ClockPairing | None = (
            None if clock_offset is None else ClockPairing(float(clock_offset), 0.0, 0, "given")
        )
        self.keep = keep
        self.lines_read = 0
        self.released: list[tuple[float, bool, _Fix]] = []
        self._taken = [0, 0, 0]
        self._pending: list[tuple[float, bool, _Fix]] = []
        self._last_released: dict[str, _Timed] = {}
        self._tries = 0
        self._measured: set[str] = set()
        self._gnss_last: _Timed | None = None
        self._heading_last: _Timed | None = None
        self._notes: list[tuple[_Fix, float, float]] = []  # device fix, current, GNSS before
        self._brackets: list[tuple[float, float, float]] = []  # current, before, after
        #: The time of the last line's record as read (:data:`_Timed`), None for no record.
        self.line_time: _Timed | None = None

    # ---- lines and time -----------------------------------------------------------------

    def feed(self, raw: str | bytes) -> str | None:
        """Read one line; its count key (``used:<type>``, ``skipped:<reason>``; None: empty)."""
        self.lines_read += 1
        self.line_time = None
        return self.read_line(raw, self.lines_read)

    @property
    def time_base(self) -> float | None:
        """Midnight of the first day [s since the epoch] (the first dated sentence's, else the
        first time stamp's), added to the times of day; None while unknown."""
        if self.base is not None:
            return self.base
        return None if self.first_abs is None else _midnight(self.first_abs)

    def resolve(self, t: float, absolute: bool) -> float | None:
        """A time as read, since the epoch (None: a time of day before the date is known)."""
        if absolute:
            return t
        base = self.time_base
        return None if base is None else t + base

    def _minus(self, a: _Timed, b: _Timed) -> float | None:
        """a − b [s] (None: cannot tell yet, one of them is a time of day before the date)."""
        if a[1] == b[1]:
            return a[0] - b[0]
        ra, rb = self.resolve(*a), self.resolve(*b)
        return None if ra is None or rb is None else ra - rb

    def _later(self, a: _Timed, b: _Timed) -> bool:
        d = self._minus(a, b)
        return d is not None and d > 0.0

    # ---- records ------------------------------------------------------------------------

    def position(self, rec: sn.Position, prefix: float | None, line: int) -> None:
        t, a = self._time(rec, prefix)
        if self._gnss_last is not None and self._later(self._gnss_last, (t, a)):
            self.skip("out of order", f"line {line}: a GNSS fix earlier than the last one")
            return
        n = len(self.gnss)
        super().position(rec, prefix, line)
        if len(self.gnss) > n:
            self._gnss_last = self.line_time = (t, a)
            self._bracket()
            self._release()

    def heading_(self, rec: sn.Heading, prefix: float | None, line: int) -> None:
        n = len(self.heading)
        super().heading_(rec, prefix, line)
        if len(self.heading) > n:
            t, a, _ = self.heading[-1]
            self._heading_last = self.line_time = (t, a)
            self._release()

    def fix(self, rec: sn.Fix, prefix: float | None, line: int) -> None:
        n = len(self.fixes)
        t, a = self._time(rec, prefix)
        why = self._refused(rec.target, (t, a), rec.measured)
        if why:
            self.skip(why, f"line {line}: target {rec.target}")
            return
        super().fix(rec, prefix, line)
        if len(self.fixes) > n:
            self.line_time = (t, a)
            row = self.fixes.pop()
            self._pending.append((row[0], row[1], _fix_of(row, row[0])))
            self._release()

    def device_fix(self, rec: sn.DeviceFix, prefix: float | None, line: int) -> None:
        if not self._new(("fix", rec.target, rec.time, rec.current_time, rec.enu), line, "fix"):
            return
        e, n, u = rec.enu
        f = _Fix(rec.time, rec.target, "EN", e, n, -u, rec.accuracy, True, rec.xyz[:2])
        self.used("USBLLONG")
        before = self._gnss_last
        b = -math.inf if before is None else (self.resolve(*before) or -math.inf)
        self._notes.append((f, rec.current_time, b))
        self.line_time = (rec.time, True)
        self._pair()

    def _refused(self, target: str, t: _Timed, measured: bool) -> str:
        """Why a fix of ``target`` at ``t`` is not admitted ("" when it is)."""
        if not measured and target in self._measured:
            return "filtered (measured present)"
        if self._gnss_last is not None:
            d = self._minus(t, self._gnss_last)
            if d is not None and d < -LATE_S:
                return "late"
        last = self._last_released.get(target)
        if last is not None:
            d = self._minus(t, last)
            if d is not None and d <= 0.0:
                return "duplicate" if d == 0.0 else "out of order"
        if any(f.target == target and (pt, pa) == t for pt, pa, f in self._pending):
            return "duplicate"
        return ""

    # ---- the device clock ---------------------------------------------------------------

    def _bracket(self) -> None:
        """A GNSS fix arrived: it is the GNSS after the notifications waiting for one."""
        after = self.resolve(*self._gnss_last) if self._gnss_last is not None else None
        if after is None:
            return
        waiting = [n for n in self._notes if len(n) == 3]
        for note in waiting:
            if len(self._brackets) < PAIRING_COUNTS[-1]:
                self._brackets.append((note[1], note[2], after))
        self._notes = [(*n, after) if len(n) == 3 else n for n in self._notes]  # type: ignore[misc]
        self._pair()

    def _pair(self) -> None:
        if (
            self.pairing is None
            and self._tries < len(PAIRING_COUNTS)
            and len(self._brackets) >= PAIRING_COUNTS[self._tries]
        ):
            self._tries += 1
            cur, lo, hi = (np.array(v, dtype=float) for v in zip(*self._brackets, strict=True))
            try:
                self.pairing = pair_clock(cur, lo, hi)
            except ValueError:
                pass
        if self.pairing is None:
            return
        for note in self._notes:
            f = note[0]
            f.time += self.pairing.offset
            why = self._refused(f.target, (f.time, True), True)
            if why:
                self.counts["used:USBLLONG"] -= 1
                self.skip(why, f"target {f.target}")
            else:
                self._pending.append((f.time, True, f))
        self._notes = []
        self._release()

    # ---- release ------------------------------------------------------------------------

    def _ready(self, t: float, a: bool, fix: _Fix) -> bool:
        if self._gnss_last is None or not self._later(self._gnss_last, (t, a)):
            return False
        if fix.frame in _HEAD_UP:
            return self._heading_last is not None and self._later(self._heading_last, (t, a))
        return True

    def _release(self, everything: bool = False) -> None:
        if not self._pending:
            return
        go = [p for p in self._pending if everything or self._ready(*p)]
        if not go:
            return
        self._pending = [p for p in self._pending if not (everything or self._ready(*p))]
        base = self.time_base
        go.sort(key=lambda p: p[0] if p[1] or base is None else p[0] + base)
        for t, a, f in go:
            last = self._last_released.get(f.target)
            if last is None or self._later((t, a), last):
                self._last_released[f.target] = (t, a)
            if f.measured:
                self._measured.add(f.target)
        self.released.extend(go)

    def pending_since(self) -> float | None:
        """The earliest time [s since the epoch] a pending or unpaired fix may still need
        (-inf: not known yet), None without one."""
        times = [self.resolve(t, a) for t, a, _ in self._pending]
        if self._notes:
            times.append(None)
        if not times:
            return None
        known = [v for v in times if v is not None]
        return -math.inf if len(known) < len(times) else min(known)

    # ---- records out --------------------------------------------------------------------

    def take(self) -> tuple[
        list[tuple[float, bool, float, float]], list[tuple[float, bool, float]],
        list[tuple[float, bool, _Fix]],
    ]:  # fmt: skip
        """The GNSS fixes, headings and released USBL fixes since the last call, times as read
        (:meth:`resolve`); without ``keep`` they are dropped here, and the duplicate keys older
        than :data:`LATE_S` are forgotten (bounded memory)."""
        i, j, k = self._taken
        out = (self.gnss[i:], self.heading[j:], self.released[k:])
        if self.keep:
            self._taken = [len(self.gnss), len(self.heading), len(self.released)]
        else:
            self.gnss, self.heading, self.released = [], [], []
            if len(self.seen) > 4096 and self._gnss_last is not None:
                now = self.resolve(*self._gnss_last)
                if now is not None:
                    self.seen = {key for key in self.seen if self._recent(key, now)}
        return out

    def _recent(self, key: tuple[Any, ...], now: float) -> bool:
        t = next((v for v in key if isinstance(v, float)), None)  # the first float is its time
        if t is None:
            return True
        absolute = next((v for v in key if isinstance(v, bool)), True)
        rt = self.resolve(t, absolute)
        return rt is None or rt >= now - 2.0 * LATE_S

    def end(self) -> None:
        """The end of the log: every pending fix released (an unpaired device clock is paired
        on what there is, as :func:`read_log` does)."""
        if self.pairing is None and self._notes:
            cur = np.array([n[1] for n in self._notes], dtype=float)
            lo = np.array([n[2] for n in self._notes], dtype=float)
            hi = np.array([n[3] if len(n) > 3 else np.inf for n in self._notes], dtype=float)
            self.pairing = pair_clock(cur, lo, hi)
            self._pair()
        self._release(everything=True)

    def finish(self) -> FieldLog:
        """The end of the log: the :class:`FieldLog` of everything read (``keep``)."""
        self.end()
        base = self.time_base
        shift = 0.0 if base is None else float(base)

        def at(t: float, a: bool) -> float:
            return t if a else t + shift

        g = np.array([(at(t, a), la, lo) for t, a, la, lo in self.gnss], float).reshape(-1, 3)
        h = np.array([(at(t, a), v) for t, a, v in self.heading], float).reshape(-1, 2)
        fixes = [
            _Fix(at(t, a), f.target, f.frame, f.a, f.b, f.depth, f.accuracy, f.measured,
                 f.device_xy)
            for t, a, f in self.released
        ]  # fmt: skip
        return FieldLog(
            gnss_time=g[:, 0], gnss_latlon=g[:, 1:], heading_time=h[:, 0], heading=h[:, 1],
            fixes=fixes, counts=self.counts, date_known=base is not None, angles=self.angles,
            examples=self.examples, clock=self.pairing, jump_test=False,
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class FixSeries:
    """The USBL fixes of one target in the local frame, time-ordered.

    Attributes
    ----------
    target : str
    time : (N,) [s]
    east_north : (N, 2) [m]
    depth : (N,) [m] (NaN if not given)
    sigma : (N,) standard deviation per horizontal axis [m]
    """

    target: str
    time: FloatArray
    east_north: FloatArray
    depth: FloatArray
    sigma: FloatArray


def _interp(
    t: FloatArray, tt: FloatArray, v: FloatArray, gap: float
) -> tuple[FloatArray, np.ndarray]:
    """Linear interpolation of v (K, d) at t, and where t is within ``gap`` of the samples."""
    order = np.argsort(tt, kind="stable")
    tt, v = tt[order], v[order]
    out = np.stack([np.interp(t, tt, v[:, j]) for j in range(v.shape[1])], axis=-1)
    ok = (t >= tt[0] - gap) & (t <= tt[-1] + gap)
    return out, ok


_RELATIVE = ("NE", "EN", "SF", "POLAR_N", "POLAR_H")
_HEAD_UP = ("SF", "POLAR_H")


def _default_origin(log: FieldLog) -> geodesy.GeodeticOrigin:
    if log.gnss_latlon.shape[0]:
        lat0, lon0 = log.gnss_latlon[np.argmin(log.gnss_time)]
        return geodesy.GeodeticOrigin(float(lat0), float(lon0))
    f0 = next((f for f in log.fixes if f.frame == "LATLON"), None)
    if f0 is None:
        raise ValueError("the log has no GNSS position; give the origin (--origin-*)")
    return geodesy.GeodeticOrigin(f0.a, f0.b)


def usbl_fixes(
    log: FieldLog,
    *,
    origin: geodesy.GeodeticOrigin | None = None,
    default_sigma: float = 2.0,
    max_gap: float = 5.0,
    heading: str = "device",
) -> tuple[list[FixSeries], geodesy.GeodeticOrigin, FloatArray, FloatArray]:
    """The USBL fixes of ``log`` per target in the local frame (module docstring).

    Parameters
    ----------
    log : FieldLog
    origin : GeodeticOrigin, optional
        The local frame's origin; default the first GNSS fix (else the first absolute fix).
    default_sigma : float
        Standard deviation per axis [m] of fixes without an accuracy field.
    max_gap : float
        Largest distance in time [s] from a fix to the GNSS (and heading) samples.
    heading : {"device", "ship"}
        EvoLogics fixes: the device's own AHRS-compensated east/north (``device``) or its
        transceiver-frame X, Y turned by the ship's true heading (``ship``).

    Returns
    -------
    series : list of FixSeries
        Per target, sorted by name.
    origin : GeodeticOrigin
    usv_time, usv_east_north : (N,), (N, 2)
        The USV's GNSS track in the frame.
    """
    if heading not in ("device", "ship"):
        raise ValueError(f"heading must be 'device' or 'ship'; got {heading!r}")
    if origin is None:
        origin = _default_origin(log)
    usv = np.zeros((0, 2))
    if log.gnss_latlon.shape[0]:
        usv = geodesy.local_from_geodetic(
            log.gnss_latlon[:, 0], log.gnss_latlon[:, 1], origin=origin
        )
    c_time, c_target, c_frame, c_a, c_b, c_depth, c_acc, _, c_xy = _fix_columns(log.fixes)
    t = np.array(c_time, dtype=float)
    frame = np.array(c_frame, dtype=object)
    ab = np.array([c_a, c_b], dtype=float).reshape(2, -1).T
    en = np.full_like(ab, np.nan)
    if heading == "ship":
        dev = np.array([v is not None for v in c_xy], dtype=bool)
        xy = np.array([v or (math.nan, math.nan) for v in c_xy], dtype=float).reshape(-1, 2)
        frame = np.where(dev, "XY_DEVICE", frame)
        ab = np.where(dev[:, None], xy, ab)
    relative = np.isin(frame, [*_RELATIVE, "XY_DEVICE"])
    if np.any(relative):
        if usv.shape[0] == 0:
            raise ValueError("the log's USBL fixes are relative to the USV but it has no GNSS fix")
        ll, ok = _interp(t, log.gnss_time, log.gnss_latlon, max_gap)
        x, y = ab[:, 0], ab[:, 1]
        polar = np.isin(frame, ["POLAR_N", "POLAR_H"])
        # (east, north) against true north, or against the bow for the head-up forms
        off = np.where((frame == "NE")[:, None], ab[:, ::-1], ab)
        off = np.where(polar[:, None], np.stack([y * np.sin(x), y * np.cos(x)], -1), off)
        head_up = np.isin(frame, [*_HEAD_UP, "XY_DEVICE"])
        if np.any(head_up):
            if log.heading.size == 0:
                raise ValueError(
                    "head-up fixes (PSIMSSB H, or --heading ship) need a true heading (HDT/THS); "
                    "the log has none"
                )
            hdg, ok_h = _interp(t, log.heading_time, np.unwrap(log.heading)[:, None], max_gap)
            H = hdg[:, 0]
            c, s = np.cos(H), np.sin(H)
            # (starboard, forward) -> (east, north); the polar head-up form is one already
            sf = np.where((frame == "POLAR_H")[:, None], off, np.stack([x, y], -1))
            sf = np.where((frame == "XY_DEVICE")[:, None], np.stack([-y, x], -1), sf)
            turned = np.stack([sf[:, 0] * c + sf[:, 1] * s, -sf[:, 0] * s + sf[:, 1] * c], -1)
            off = np.where(head_up[:, None], turned, off)
            ok &= ~head_up | ok_h
        idx = np.flatnonzero(relative & ok)
        if idx.size:
            off3 = np.column_stack([off[idx], np.zeros(idx.size)])
            llh = geodesy.geodetic_offset(ll[idx, 0], ll[idx, 1], origin.height, off3)
            en[idx] = geodesy.local_from_geodetic(llh[:, 0], llh[:, 1], origin=origin)
        gap = relative & ~ok
        log.skip(
            "no GNSS at fix time",
            int(np.sum(gap)),
            f"a relative fix more than {max_gap:g} s from the GNSS (or heading) samples",
        )
    utm = np.isin(frame, ["UTM_EN", "UTM_NE"])
    if np.any(utm):
        if log.gnss_latlon.shape[0] == 0:
            raise ValueError("UTM PSIMSSB fixes need a GNSS position to know the zone")
        epsg = geodesy.utm_epsg(*log.gnss_latlon[np.argmin(log.gnss_time)])
        enu_utm = np.where((frame == "UTM_NE")[:, None], ab[:, ::-1], ab)[utm]
        ll = geodesy.geodetic_from_utm(enu_utm, epsg=epsg)
        en[utm] = geodesy.local_from_geodetic(ll[:, 0], ll[:, 1], origin=origin)
    local = frame == "LOCAL"
    en[local] = ab[local]
    geo = frame == "LATLON"
    if np.any(geo):
        en[geo] = geodesy.local_from_geodetic(ab[geo, 0], ab[geo, 1], origin=origin)
    acc = np.array(c_acc, dtype=float)
    sigma = np.where(np.isfinite(acc) & (acc > 0), acc, default_sigma)
    depth = np.array(c_depth, dtype=float)
    target = np.array(c_target, dtype=object)
    placed = np.all(np.isfinite(en), axis=-1)
    series = []
    for name in sorted({str(v) for v in target[placed]}):  # a short loop over the targets
        idx = np.flatnonzero(placed & (target == name))
        idx = idx[np.argsort(t[idx], kind="stable")]
        sg = sigma[idx]

        def limit(dt: FloatArray, i: np.ndarray, j: np.ndarray, sg: FloatArray = sg) -> FloatArray:
            return MAX_TARGET_SPEED * dt + 4.0 * np.hypot(sg[i], sg[j]) * math.sqrt(2.0)

        bad = _spikes(t[idx], en[idx], limit) if log.jump_test else np.zeros(idx.size, bool)
        if np.any(bad):
            log.skip(
                "jump",
                int(np.sum(bad)),
                f"target {name}: a fix farther than {MAX_TARGET_SPEED:g} m/s + 4σ from both "
                "neighbours",
            )
            idx = idx[~bad]
        series.append(FixSeries(name, t[idx], en[idx], depth[idx], sigma[idx]))
    return series, origin, log.gnss_time, usv
