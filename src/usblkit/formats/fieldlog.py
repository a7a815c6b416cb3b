r"""Field logs in: NMEA 0183 (GNSS, heading, ``$PSIMSSB``), EvoLogics S2C or CSV -> USBL fixes.

:func:`read_log` reads a text log line by line. Every line is either used, or skipped and
counted under a reason (``checksum``, ``malformed``, ``unknown``, ``length``, ``invalid``: a fix
flagged not OK, ``not measured``: a HiPAP filtered/predicted output, ``unsupported``: a
coordinate system this reader does not convert); a bad line never stops the reading.
:func:`usbl_fixes` then puts the fixes in the local east-north frame:

* relative fixes (``$PSIMSSB`` ``C`` with orientation ``N``/``E``/``H``, EvoLogics ``USBLLONG``
  E/N) are added to the USV's GNSS position interpolated (linearly, in the local frame) at the
  fix time. Orientation ``H`` (starboard, forward) is first rotated by the true heading
  (``HDT``/``THS``, interpolated the same way): :math:`e = x\cos H + y\sin H`,
  :math:`n = -x\sin H + y\cos H`. Every relative offset is against true north at the USV; it
  is turned into the frame's axes by the convergence γ there
  (:func:`usblkit.geodesy.true_to_frame`, :func:`usblkit.geodesy.enu_convergence`; 1.6e-4 rad
  1 km east of an origin at 45° N). The transducer lever arm and the GNSS antenna offset are
  taken as zero (not in the logs).
* ``$PSIMSSB`` ``U`` fixes (UTM easting, northing) are converted with the UTM zone of the USV's
  first GNSS position.

Times: NMEA sentences carry the UTC time of day; the date comes from the first ``RMC``, else
from an EvoLogics clock that counts Unix seconds, else the times are seconds since midnight of
the first day. A time of day that falls back by more than 12 h starts a new day. EvoLogics fixes
are at their measurement time (plus ``clock_offset``).

The CSV form has a header ``time_s,target,east_m,north_m,depth_m,sigma_m`` (local frame) or
``time_s,target,latitude_deg,longitude_deg,depth_m,sigma_m``.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats import evologics, nmea
from usblkit.registry import load
from usblkit.vocab import LOG_FORMATS, line_log_formats, readable_log_formats

__all__ = [
    "FieldLog",
    "FixSeries",
    "LineHandler",
    "LineReader",
    "evologics_line",
    "line_handler",
    "nmea_line",
    "read_csv",
    "read_evologics",
    "read_log",
    "read_nmea",
    "usbl_fixes",
]

_DAY = 86400.0
#: A USBL fix this much older than the last GNSS fix when it arrives is ``skipped:late`` [s]
#: (a stream keeps this much GNSS history to place a fix, and a file is read the same way).
LATE_S = 60.0


@dataclass
class _Fix:
    time: float
    target: str
    frame: str  # "NE", "EN", "SF" (starboard, forward), "UTM", "LOCAL", "LATLON"
    a: float
    b: float
    depth: float
    accuracy: float


@dataclass
class FieldLog:
    """What :func:`read_log` found (SI; times [s] since the Unix epoch, or of day 0).

    Attributes
    ----------
    gnss_time, gnss_latlon : (N,), (N, 2)
        USV GNSS fixes (latitude, longitude [rad]).
    heading_time, heading : (M,)
        True heading [rad].
    fixes : list
        USBL fixes (internal records; see :func:`usbl_fixes`).
    counts : Counter
        ``lines``, ``used:<type>`` and ``skipped:<reason>``.
    date_known : bool
        Whether the times are absolute (a date was found).
    angles : int
        EvoLogics ``USBLANGLES`` notifications (direction only; read, not used as fixes).
    """

    gnss_time: FloatArray
    gnss_latlon: FloatArray
    heading_time: FloatArray
    heading: FloatArray
    fixes: list[_Fix]
    counts: Counter[str] = field(default_factory=Counter)
    date_known: bool = False
    angles: int = 0

    def summary(self) -> str:
        """One line: lines read, used by type, skipped by reason."""
        used = {k[5:]: v for k, v in sorted(self.counts.items()) if k.startswith("used:")}
        skipped = {k[8:]: v for k, v in sorted(self.counts.items()) if k.startswith("skipped:")}
        u = ", ".join(f"{v} {k}" for k, v in used.items()) or "none"
        s = ", ".join(f"{v} {k}" for k, v in skipped.items()) or "none"
        return f"{self.counts['lines']} lines: used {u}; skipped {s}"


_Gnss = tuple[float, float, float]  # (time as read [s], latitude, longitude [rad])
_Heading = tuple[float, float]  # (time as read [s], true heading [rad])


class _Clock:
    """NMEA time of day -> seconds since midnight of the first day, with day roll-over (the
    first day's date is added once it is known). The clock never runs back within a day: a
    time of day earlier than the last (an out-of-order line) is placed on the same day and
    leaves the clock where it was."""

    def __init__(self) -> None:
        self.day = 0
        self.last: float | None = None

    def time(self, sod: float) -> float:
        """The time a time of day ``sod`` [s] maps to, without moving the clock."""
        rolls = self.last is not None and sod < self.last - 0.5 * _DAY
        return (self.day + rolls) * _DAY + sod

    def __call__(self, sod: float) -> float:
        if self.last is not None and sod < self.last - 0.5 * _DAY:
            self.day += 1
            self.last = sod
        else:
            self.last = sod if self.last is None else max(self.last, sod)
        return self.day * _DAY + sod  # + base, added at the end

    def now(self) -> float:
        """The clock's time (the last time of day seen, on its day)."""
        assert self.last is not None
        return self.day * _DAY + self.last


class LineReader:
    """A log read one line at a time: the state every reader of NMEA-based formats shares.

    :meth:`feed` reads one line with a format's line handler (``LOG_FORMATS.get(fmt).lines``:
    :func:`nmea_line`, :func:`evologics_line`) and returns its count key (``used:<type>`` or
    ``skipped:<reason>``, also added to :attr:`counts`); :meth:`finish` gives the
    :class:`FieldLog` of everything read. :func:`read_log` is a loop over :meth:`feed`, and so
    is the live reader (:mod:`usblkit.live`), which takes each line's records with
    :meth:`take` as they come: both read the same lines into the same records.

    Lines are admitted in the order they arrive (the rules make a stream and its file agree):

    * a GNSS fix earlier than the last one is ``skipped:out of order``; one of the same type at
      the same time as the last of its type is ``skipped:duplicate``;
    * a USBL fix waits (pending) until the GNSS (and, for a head-up fix, the heading) has a
      sample later than the fix, which fixes its interpolation; it is then *released*. A fix
      of a target at or before the last released fix of that target is ``skipped:duplicate``
      (same time) or ``skipped:out of order`` (earlier), as is one at the time of a pending fix
      of its target. At the end of the log every pending fix is released.

    Parameters
    ----------
    clock_offset : float
        Seconds added to device times (EvoLogics) to make them UTC since the epoch [s].
    keep : bool
        Keep every record for :meth:`finish` (a file); False: only until :meth:`take` (a
        stream, bounded memory).
    """

    def __init__(self, *, clock_offset: float = 0.0, keep: bool = True) -> None:
        self.clock_offset = float(clock_offset)
        self.keep = keep
        self.clock = _Clock()
        self.counts: Counter[str] = Counter()
        self.angles = 0
        self.date: float | None = None  # the first day's midnight, from the first RMC
        self.gnss: list[_Gnss] = []
        self.heading: list[_Heading] = []
        self.fixes: list[_Fix] = []  # released, in release order
        self._taken = [0, 0, 0]
        self._pending: list[_Fix] = []
        self._released: dict[str, float] = {}
        self._last_of: dict[str, float] = {}
        self._gnss_last: float | None = None
        self._heading_last: float | None = None
        self._evo_min = math.inf
        self._assumed: float | None = None
        #: The time of the last line's record as read, and whether it is a device (epoch) time.
        self.line_time: tuple[float, bool] | None = None

    # ---- lines --------------------------------------------------------------------------

    def feed(self, raw: str, handler: LineHandler) -> str | None:
        """Read one line with ``handler``; its count key (None for a blank line)."""
        text = raw.strip()
        if not text:
            return None
        self.counts["lines"] += 1
        self.line_time = None
        try:
            key = handler(self, text)
        except nmea.SentenceError as exc:
            key = f"skipped:{exc.reason}"
        self.counts[key] += 1
        return key

    # ---- records (called by the line handlers) -------------------------------------------

    def add_gnss(self, kind: str, sod: float, latitude: float, longitude: float) -> str:
        """A GNSS fix at time of day ``sod`` [s] (latitude, longitude [rad])."""
        t = self.clock.time(sod)
        if self._gnss_last is not None and t < self._gnss_last:
            return "skipped:out of order"
        if self._last_of.get(kind) == t:
            return "skipped:duplicate"
        self.clock(sod)
        self._gnss_last = self._last_of[kind] = t
        self.line_time = (t, False)
        self.gnss.append((t, latitude, longitude))
        self._release()
        return f"used:{kind}"

    def add_date(self, date: dt.date) -> None:
        """The UTC date of the last GNSS fix (the first one given fixes the time base)."""
        if self.date is None:
            day0 = dt.datetime.combine(date, dt.time(), tzinfo=dt.UTC).timestamp()
            self.date = day0 - self.clock.day * _DAY
            self._release()

    def add_heading(self, kind: str, heading: float) -> str:
        """A true heading [rad], placed at the clock's time."""
        if self.clock.last is None:  # a heading before any time stamp cannot be placed
            return "skipped:untimed"
        self._heading_last = t = self.clock.now()
        self.line_time = (t, False)
        self.heading.append((t, heading))
        self._release()
        return f"used:{kind}"

    def add_fix(self, kind: str, fix: _Fix) -> str:
        """A USBL fix (admitted, then pending until released; class docstring)."""
        absolute = fix.frame == "EN_ABS_TIME"
        self.line_time = (fix.time, absolute)
        shift = (self.base if absolute else 0.0) if self._gnss_last is not None else None
        if shift is not None and self._gnss_last is not None:
            if fix.time < self._gnss_last + shift - LATE_S:
                return "skipped:late"
        last = self._released.get(fix.target)
        if last is not None and fix.time <= last:
            return "skipped:duplicate" if fix.time == last else "skipped:out of order"
        if any(p.target == fix.target and p.time == fix.time for p in self._pending):
            return "skipped:duplicate"
        if fix.frame == "EN_ABS_TIME":
            self._evo_min = min(self._evo_min, fix.time)
        self._pending.append(fix)
        self._release()
        return f"used:{kind}"

    # ---- release, time base ---------------------------------------------------------------

    @property
    def base(self) -> float | None:
        """The time base added to NMEA times [s since the epoch]: midnight of the first day
        (from the first RMC; :meth:`assume_base` when a stream never gives one), None while
        unknown."""
        return self.date if self.date is not None else self._assumed

    def _fallback_base(self) -> float | None:
        """Without an RMC date: midnight of the day of the earliest EvoLogics Unix time."""
        if math.isfinite(self._evo_min) and self._evo_min > 1e8:
            first = dt.datetime.fromtimestamp(self._evo_min, tz=dt.UTC)
            return dt.datetime.combine(first.date(), dt.time(), tzinfo=dt.UTC).timestamp()
        return None

    def assume_base(self) -> float:
        """Fix the time base now, as :meth:`finish` would without an RMC: the day of the
        earliest EvoLogics Unix time so far, else 0 (times of day). For a stream that gives
        no date; a later RMC is then not used."""
        if self.base is None:
            fallback = self._fallback_base()
            self._assumed = 0.0 if fallback is None else fallback
            self._release()
        base = self.base
        assert base is not None
        return base

    def _ready(self, fix: _Fix) -> bool:
        if self._gnss_last is None:
            return False
        shift = 0.0
        if fix.frame == "EN_ABS_TIME":  # device time against the GNSS: needs the date
            if self.base is None:
                return False
            shift = self.base
        if not self._gnss_last + shift > fix.time:
            return False
        if fix.frame == "SF":
            return self._heading_last is not None and self._heading_last > fix.time
        return True

    def _release(self, everything: bool = False) -> None:
        if not self._pending:
            return
        out = [f for f in self._pending if everything or self._ready(f)]
        if not out:
            return
        self._pending = [f for f in self._pending if not (everything or self._ready(f))]
        out.sort(key=lambda f: f.time)
        for f in out:
            self._released[f.target] = max(self._released.get(f.target, -math.inf), f.time)
        self.fixes.extend(out)

    def absolute(self, fix: _Fix, base: float) -> _Fix:
        """A released fix at its time since the epoch (device times carry their own)."""
        if fix.frame == "EN_ABS_TIME":  # the device clock: epoch seconds (+ clock_offset)
            return _Fix(fix.time, fix.target, "EN", fix.a, fix.b, fix.depth, fix.accuracy)
        return _Fix(fix.time + base, fix.target, fix.frame, fix.a, fix.b, fix.depth, fix.accuracy)

    def take(self) -> tuple[list[_Gnss], list[_Heading], list[_Fix]]:
        """The GNSS fixes, headings and released USBL fixes since the last call (times as
        read: add :attr:`base` to the NMEA times, or use :meth:`absolute`). Without ``keep``
        they are dropped here."""
        i, j, k = self._taken
        out = (self.gnss[i:], self.heading[j:], self.fixes[k:])
        if self.keep:
            self._taken = [len(self.gnss), len(self.heading), len(self.fixes)]
        else:
            self.gnss, self.heading, self.fixes = [], [], []
        return out

    def pending_since(self) -> float | None:
        """The earliest pending fix's time on the NMEA clock (as read) [s]; -inf when a device
        time cannot be placed on it yet (no time base), None without a pending fix."""
        if not self._pending:
            return None
        times = []
        for f in self._pending:
            if f.frame != "EN_ABS_TIME":
                times.append(f.time)
            elif self.base is None:
                return -math.inf
            else:
                times.append(f.time - self.base)
        return min(times)

    def end(self) -> None:
        """The end of the log: release every pending fix."""
        self._release(everything=True)

    def finish(self) -> FieldLog:
        """The end of the log: every pending fix released, the times made absolute."""
        self.end()
        base = self.base if self.base is not None else self._fallback_base()
        shift = float(base) if base is not None else 0.0
        g = np.array(self.gnss, dtype=float).reshape(-1, 3)
        h = np.array(self.heading, dtype=float).reshape(-1, 2)
        return FieldLog(
            gnss_time=g[:, 0] + shift,
            gnss_latlon=g[:, 1:],
            heading_time=h[:, 0] + shift,
            heading=h[:, 1],
            fixes=[self.absolute(f, shift) for f in self.fixes],
            counts=self.counts,
            date_known=base is not None,
            angles=self.angles,
        )


#: A format's reader of one line: ``handler(reader, text) -> count key`` (the records go to
#: the :class:`LineReader`); may raise :class:`usblkit.formats.nmea.SentenceError`.
LineHandler = Callable[[LineReader, str], str]


def _nmea_sentence(text: str, r: LineReader) -> str:
    s = nmea.parse(text)
    kind = type(s).__name__
    if kind in ("GGA", "RMC"):
        if kind == "GGA" and (not s.gps_qual or not s.lat or not s.lon or s.timestamp is None):
            return "skipped:invalid"
        if kind == "RMC" and (
            s.status != "A" or not s.lat or s.timestamp is None or s.datestamp is None
        ):
            return "skipped:invalid"
        sod = nmea.seconds_of_day(s.timestamp)
        key = r.add_gnss(kind, sod, math.radians(s.latitude), math.radians(s.longitude))
        if kind == "RMC" and key.startswith("used:"):
            r.add_date(s.datestamp)
        return key
    if kind in ("HDT", "THS"):
        if s.heading is None or (kind == "THS" and s.mode == "V"):
            return "skipped:invalid"
        return r.add_heading(kind, math.radians(float(s.heading)))
    if kind == "SIMSSB":
        return _ssb(s, r)
    return "skipped:unused"


def _ssb(s: nmea.SIMSSB, r: LineReader) -> str:
    if s.status != "A" or s.timestamp is None or s.x is None or s.y is None:
        return "skipped:invalid"
    if s.sw_filter not in ("M", ""):
        return "skipped:not measured"
    system, orient = s.coordinate_system, s.orientation
    frame = {("C", "N"): "NE", ("C", "E"): "EN", ("C", "H"): "SF", ("U", "E"): "UTM"}.get(
        (system, orient)
    )
    if frame is None:
        return "skipped:unsupported"
    try:
        acc = float(s.accuracy) if s.accuracy else math.nan
        depth = float(s.depth) if s.depth is not None else math.nan
    except ValueError:
        return "skipped:malformed"
    t = r.clock(nmea.seconds_of_day(s.timestamp))
    return r.add_fix("PSIMSSB", _Fix(t, s.tp_code, frame, float(s.x), float(s.y), depth, acc))


def _evologics_notification(text: str, r: LineReader) -> str:
    n = evologics.parse(text)
    if isinstance(n, evologics.UsblAngles):
        r.angles += 1
        return "used:USBLANGLES"
    e, nn, u = n.enu
    t = n.measurement_time + r.clock_offset
    return r.add_fix(
        "USBLLONG", _Fix(t, f"{n.remote_address}", "EN_ABS_TIME", e, nn, -u, n.accuracy)
    )


def _csv_log(text: str, counts: Counter[str]) -> FieldLog:
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    local = ["time_s", "target", "east_m", "north_m", "depth_m", "sigma_m"]
    geo = ["time_s", "target", "latitude_deg", "longitude_deg", "depth_m", "sigma_m"]
    cols = [c.strip() for c in header] if header else []
    if cols not in (local, geo):
        raise ValueError(
            f"CSV log header must be {','.join(local)} or {','.join(geo)}; got {','.join(cols)!r}"
        )
    frame = "LOCAL" if cols == local else "LATLON"
    fixes = []
    counts["lines"] += 1
    for row in reader:
        counts["lines"] += 1
        if not row:
            continue
        try:
            t, a, b, d, sg = (float(row[i]) for i in (0, 2, 3, 4, 5))
            ok = all(math.isfinite(v) for v in (t, a, b, d, sg)) and sg > 0 and len(row) == 6
        except (ValueError, IndexError):
            ok = False
        if not ok:
            counts["skipped:malformed"] += 1
            continue
        if frame == "LATLON":
            if not (-90 <= a <= 90 and -180 <= b <= 180):
                counts["skipped:malformed"] += 1
                continue
            a, b = math.radians(a), math.radians(b)
        fixes.append(_Fix(t, row[1].strip(), frame, a, b, d, sg))
        counts["used:csv"] += 1
    empty = np.zeros(0)
    return FieldLog(empty, np.zeros((0, 2)), empty, empty, fixes, counts, False)


def read_log(lines: Iterable[str] | str, *, fmt: str, clock_offset: float = 0.0) -> FieldLog:
    """Read a log (module docstring) with the reader of ``fmt``.

    Parameters
    ----------
    lines : iterable of str, or str
        The log's lines (or its whole text).
    fmt : str
        A log format with a reader (:data:`usblkit.vocab.LOG_FORMATS`): ``nmea``
        (:func:`read_nmea`), ``evologics`` (:func:`read_evologics`), ``csv`` (:func:`read_csv`),
        ``recording`` (:func:`usblkit.formats.recording.read_recording`).
    clock_offset : float
        Seconds added to device times (EvoLogics) to make them UTC since the epoch [s].

    Returns
    -------
    FieldLog
    """
    readable = readable_log_formats()
    if fmt not in readable:
        raise ValueError(f"log format must be one of {', '.join(readable)}; got {fmt!r}")
    reader = load(LOG_FORMATS.get(fmt).reader)
    log: FieldLog = reader(lines, clock_offset=clock_offset)
    return log


def line_handler(fmt: str) -> LineHandler:
    """The line handler of a format read line by line (``LOG_FORMATS.get(fmt).lines``)."""
    names = line_log_formats()
    if fmt not in names:
        raise ValueError(f"a log read line by line must be one of {', '.join(names)}; got {fmt!r}")
    handler: LineHandler = load(LOG_FORMATS.get(fmt).lines)
    return handler


def read_csv(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """A CSV table of fixes (module docstring); ``clock_offset`` is not used."""
    text = lines if isinstance(lines, str) else "".join(lines)
    return _csv_log(text, Counter())


def _read_lines(
    lines: Iterable[str] | str, handler: LineHandler, *, clock_offset: float
) -> FieldLog:
    reader = LineReader(clock_offset=clock_offset)
    for raw in lines.splitlines() if isinstance(lines, str) else lines:
        reader.feed(raw, handler)
    return reader.finish()


def read_nmea(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """NMEA 0183 sentences only; ``clock_offset`` is not used (NMEA times are UTC)."""
    return _read_lines(lines, nmea_line, clock_offset=clock_offset)


def read_evologics(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """EvoLogics notifications mixed with NMEA GNSS/heading sentences; other AT output is
    counted as unused. ``clock_offset`` is added to the device times [s]."""
    return _read_lines(lines, evologics_line, clock_offset=clock_offset)


def nmea_line(reader: LineReader, text: str) -> str:
    """The line handler of ``nmea``: an NMEA sentence (anything else is malformed)."""
    if text.startswith("$"):
        return _nmea_sentence(text, reader)
    return "skipped:malformed"


def evologics_line(reader: LineReader, text: str) -> str:
    """The line handler of ``evologics``: NMEA sentences and the modem's notifications."""
    if text.startswith("$"):
        return _nmea_sentence(text, reader)
    if "USBLLONG" in text or "USBLANGLES" in text:
        return _evologics_notification(text, reader)
    if text.startswith(("+++AT", "RECV", "SEND", "DELIVERED")):
        return "skipped:unused"
    return "skipped:malformed"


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


def usbl_fixes(
    log: FieldLog,
    *,
    origin: geodesy.GeodeticOrigin | None = None,
    default_sigma: float = 2.0,
    max_gap: float = 5.0,
) -> tuple[list[FixSeries], geodesy.GeodeticOrigin, FloatArray, FloatArray]:
    """The USBL fixes of ``log`` per target in the local frame (module docstring).

    Parameters
    ----------
    log : FieldLog
    origin : GeodeticOrigin, optional
        The local frame's origin; default the first GNSS fix.
    default_sigma : float
        Standard deviation per axis [m] of fixes without an accuracy field.
    max_gap : float
        Largest distance in time [s] from a fix to the GNSS (and heading) samples.

    Returns
    -------
    series : list of FixSeries
        Per target, sorted by name.
    origin : GeodeticOrigin
    usv_time, usv_east_north : (N,), (N, 2)
        The USV's GNSS track in the frame.
    """
    if origin is None:
        if log.gnss_latlon.shape[0]:
            lat0, lon0 = log.gnss_latlon[0]
            origin = geodesy.GeodeticOrigin(float(lat0), float(lon0))
        elif any(f.frame == "LATLON" for f in log.fixes):
            f0 = next(f for f in log.fixes if f.frame == "LATLON")
            origin = geodesy.GeodeticOrigin(f0.a, f0.b)
        else:
            raise ValueError("the log has no GNSS position; give the origin (--origin-*)")
    usv = np.zeros((0, 2))
    if log.gnss_latlon.shape[0]:
        usv = geodesy.enu_from_geodetic(
            log.gnss_latlon[:, 0], log.gnss_latlon[:, 1], origin.height, origin=origin
        )[:, :2]
    counts = log.counts
    fx = log.fixes
    t = np.array([f.time for f in fx], dtype=float)
    frame = np.array([f.frame for f in fx], dtype=object)
    ab = np.array([[f.a, f.b] for f in fx], dtype=float).reshape(-1, 2)
    en = np.full_like(ab, np.nan)
    relative = np.isin(frame, ["NE", "EN", "SF"])
    if np.any(relative):
        if usv.shape[0] == 0:
            raise ValueError("the log's USBL fixes are relative to the USV but it has no GNSS fix")
        pos, ok = _interp(t, log.gnss_time, usv, max_gap)
        ll, _ = _interp(t, log.gnss_time, log.gnss_latlon, max_gap)
        gamma = geodesy.enu_convergence(ll[:, 0], ll[:, 1], origin=origin)  # at the USV
        off = np.where((frame == "NE")[:, None], ab[:, ::-1], ab)  # (east, north), true north
        sf = frame == "SF"
        if np.any(sf):
            if log.heading.size == 0:
                raise ValueError("head-up PSIMSSB fixes need a heading (HDT/THS); the log has none")
            hdg, ok_h = _interp(t, log.heading_time, np.unwrap(log.heading)[:, None], max_gap)
            H = hdg[:, 0]  # true heading: (starboard, forward) -> (east, north) of true north
            x, y = ab[:, 0], ab[:, 1]
            off = np.where(
                sf[:, None],
                np.stack([x * np.cos(H) + y * np.sin(H), -x * np.sin(H) + y * np.cos(H)], -1),
                off,
            )
            ok &= ~sf | ok_h
        off = geodesy.true_to_frame(off, gamma)
        en = np.where(relative[:, None], pos + off, en)
        gap = relative & ~ok
        if np.any(gap):
            counts["skipped:no GNSS at fix time"] += int(np.sum(gap))
        en[gap] = np.nan
    utm = frame == "UTM"
    if np.any(utm):
        if log.gnss_latlon.shape[0] == 0:
            raise ValueError("UTM PSIMSSB fixes need a GNSS position to know the zone")
        epsg = geodesy.utm_epsg(*log.gnss_latlon[0])
        ll = geodesy.geodetic_from_utm(ab[utm], epsg=epsg)
        en[utm] = geodesy.enu_from_geodetic(ll[:, 0], ll[:, 1], origin.height, origin=origin)[:, :2]
    local = frame == "LOCAL"
    en[local] = ab[local]
    geo = frame == "LATLON"
    if np.any(geo):
        en[geo] = geodesy.enu_from_geodetic(ab[geo, 0], ab[geo, 1], origin.height, origin=origin)[
            :, :2
        ]
    acc = np.array([f.accuracy for f in fx], dtype=float)
    sigma = np.where(np.isfinite(acc) & (acc > 0), acc, default_sigma)
    depth = np.array([f.depth for f in fx], dtype=float)
    target = np.array([f.target for f in fx], dtype=object)
    placed = np.all(np.isfinite(en), axis=-1)
    series = []
    for name in sorted({str(v) for v in target[placed]}):  # a short loop over the targets
        idx = np.flatnonzero(placed & (target == name))
        idx = idx[np.argsort(t[idx], kind="stable")]
        series.append(FixSeries(name, t[idx], en[idx], depth[idx], sigma[idx]))
    return series, origin, log.gnss_time, usv
