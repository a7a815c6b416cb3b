r"""One log line -> one record or one skip reason: the line readers of every log format.

:func:`parse_line` is the whole per-line API (a live reader calls it line by line; the
post-processing reader :mod:`usblkit.formats.fieldlog` calls :func:`parse_lines`, the same on a
batch of lines with their checksums computed in one NumPy pass): it strips an optional
logger prefix (:func:`split_prefix`), checks the NMEA checksum by the sentence's rule, looks the
sentence up in the table of line readers registered in :data:`usblkit.vocab.LOG_FORMATS`
(entries with a ``line`` reader, keyed by ``sentence``: ``GGA`` from any talker,
``PSIMSSB``, ``USBLLONG`` ...) and returns that reader's record, or a :class:`Skip` with a
reason and a one-line detail in the units of the input (``latitude 91°00.0000' N is outside
0..90°``). It never raises on a bad line. Written here rather than through pynmea2 because
pynmea2 1.19's field access has a bare ``except:`` that swallows ``KeyboardInterrupt``
(a Ctrl-C during a large log was lost in about a quarter of the tries) and because the
range checks (minutes below 60, latitudes within ±90°, finite accuracies) have to be made on the
fields as written anyway. Per line it costs about what ``pynmea2.parse`` alone costs, and
:func:`parse_lines` less (``benchmarks/bench_fieldlog.py``): each reader checks its fields on
the way that a good line takes and builds the message of a bad one only when the line is bad.

Records (SI: radians, metres, seconds); ``clock`` says what ``time`` is:
``"day"`` seconds of the UTC day (a sentence with only a time of day), ``"utc"`` seconds since
the Unix epoch (a sentence with a date, or a prefix time stamp), ``"device"`` a device's own
clock (EvoLogics), ``"none"`` no time (``HDT``: the time of the line before it).

Checksums (``*hh``, the XOR of the characters between ``$`` and ``*``): a wrong checksum is
always rejected (``checksum``). A missing or empty checksum field is accepted only for the
sentences whose documentation allows it (``$PSIMSSB``: "Empty or checksum", Kongsberg doc.
850-160045); for the others NMEA 0183 requires it.

Prefixes (detected per line, before the first ``$``, ``+++AT`` or ``USBL``): a counter
(digits, ``0000863``), an ISO 8601 time stamp (``2026-01-01T06:00:00.25Z``,
``2026-01-01 06:00:00``, optionally in brackets, optionally with a UTC offset) or an epoch time
stamp (seconds since 1970 with 9-10 integer digits and no leading zero, ``1767247200.25``),
followed by a space, tab, comma or semicolon. A time stamp's date is given to the sentences that
carry only a time of day (the day nearest the time stamp), and its time to the sentences that
carry no time. A prefix without a time stamp (a counter) is dropped.
"""

from __future__ import annotations

import calendar
import dataclasses
import datetime as dt
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import accumulate
from typing import Any, NamedTuple, TypeVar

from usblkit.formats import evologics
from usblkit.formats.nmea import SentenceError

__all__ = [
    "Course",
    "DeviceAngles",
    "DeviceFix",
    "Fix",
    "Heading",
    "Position",
    "Record",
    "Skip",
    "gga",
    "hdt",
    "line_readers",
    "parse_line",
    "parse_lines",
    "psimssb",
    "psonlld",
    "ptsag",
    "rmc",
    "split_prefix",
    "ths",
    "usbl_notification",
    "vtg",
]

_DAY = 86400.0
_KNOT = 1852.0 / 3600.0
#: Largest relative USBL offset read [m] (the longest-range USBL systems reach ~10 km).
MAX_OFFSET_M = 20000.0
#: Depths read [m]: a transponder slightly above the surface (a negative depth) to full ocean.
DEPTH_RANGE_M = (-100.0, 12000.0)
#: Largest expected accuracy read [m].
MAX_ACCURACY_M = 10000.0

_isfinite = math.isfinite
_T = TypeVar("_T")
_radians = math.radians


def _quick_init(cls: type[_T]) -> type[_T]:
    """Give a frozen slots dataclass (fields without defaults) an ``__init__`` that sets each
    slot through its descriptor: the object and its fields as the dataclass's own ``__init__``
    makes them (which goes through ``object.__setattr__`` and looks each name up again), in
    about half the time (a log makes one record a line). The class stays frozen."""
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    scope = {f"_set_{name}": getattr(cls, name).__set__ for name in names}
    body = "".join(f"    _set_{name}(self, {name})\n" for name in names)
    exec(f"def __init__(self, {', '.join(names)}):\n{body}", scope)  # our field names only
    init = scope["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    setattr(cls, "__init__", init)  # noqa: B010 - a method replaced, not an attribute set
    return cls


class Skip(NamedTuple):
    """A line not used: ``reason`` (a short label counted in the summary) and ``detail``."""

    reason: str
    detail: str


@_quick_init
@dataclass(frozen=True, slots=True)
class Position:
    """A GNSS position of the USV: latitude, longitude [rad]."""

    time: float
    clock: str
    latitude: float
    longitude: float
    source: str


@_quick_init
@dataclass(frozen=True, slots=True)
class Heading:
    """A true heading of the USV [rad], clockwise from true north."""

    time: float
    clock: str
    heading: float
    source: str


@_quick_init
@dataclass(frozen=True, slots=True)
class Course:
    """Course [rad, true] and speed [m/s] over ground of the USV (``VTG``)."""

    time: float
    clock: str
    course: float
    speed: float
    source: str


@_quick_init
@dataclass(frozen=True, slots=True)
class Fix:
    """A USBL fix of one transponder.

    ``frame`` says what (a, b) are: ``NE``/``EN`` relative (north, east)/(east, north) [m]
    against true north at the USV, ``SF`` relative (starboard, forward) [m], ``POLAR_N``/
    ``POLAR_H`` relative (bearing [rad] from true north/from the bow, horizontal range [m]),
    ``UTM_EN``/``UTM_NE`` UTM (easting, northing)/(northing, easting) [m] in the zone of the
    USV, ``LATLON`` absolute (latitude, longitude) [rad], ``LOCAL`` (east, north) [m] in the
    local frame. ``measured`` is False for a system's own filtered output.
    """

    time: float
    clock: str
    target: str
    frame: str
    a: float
    b: float
    depth: float
    accuracy: float
    measured: bool
    source: str


@dataclass(frozen=True, slots=True)
class DeviceFix:
    """An EvoLogics ``USBLLONG`` fix: ``time`` the measurement time on the device clock [s],
    ``current_time`` the notification's; ``enu`` the AHRS-compensated offset and ``xyz`` the
    offset in the transceiver's frame (X forward, Y port, Z up) [m]; ``yaw`` [rad]."""

    time: float
    current_time: float
    target: str
    enu: tuple[float, float, float]
    xyz: tuple[float, float, float]
    yaw: float
    accuracy: float
    source: str
    clock: str = "device"


@dataclass(frozen=True, slots=True)
class DeviceAngles:
    """An EvoLogics ``USBLANGLES`` notification (a direction only; counted, not a fix)."""

    time: float
    current_time: float
    target: str
    source: str
    clock: str = "device"


Record = Position | Heading | Course | Fix | DeviceFix | DeviceAngles


class _Bad(Exception):
    """A field that makes the line unusable (internal: caught in :func:`parse_line`)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


# ------------------------------------------------------------------------------ field readers


def _float(text: str, what: str, unit: str = "") -> float:
    try:
        v = float(text)
    except ValueError:
        raise _Bad("malformed", f"{what} {text[:20]!r} is not a number") from None
    if not _isfinite(v):
        raise _Bad("non-finite", f"{what} is {text[:20]}{unit}")
    return v


def _in_range(v: float, lo: float, hi: float, what: str, unit: str, text: str) -> float:
    if not lo <= v <= hi:
        raise _Bad("out of range", f"{what} {text[:24]}{unit} is outside {lo:g}..{hi:g}{unit}")
    return v


def _time_of_day(text: str) -> float:
    """``hhmmss[.ss]`` -> seconds of the day; minutes < 60 and seconds < 61 (a leap second)."""
    if len(text) < 6 or not text[:6].isdigit():
        raise _Bad("malformed", f"time {text[:20]!r} is not hhmmss.ss")
    h, m = int(text[0:2]), int(text[2:4])
    try:
        s = float(text[4:])
    except ValueError:
        raise _Bad("malformed", f"time seconds {text[4:24]!r} is not a number") from None
    if h > 23 or m > 59 or not 0.0 <= s < 61.0:
        _float(text[4:], "time seconds")  # a non-finite second is named as such
        raise _Bad("out of range", f"time {text} is not a time of day (hh < 24, mm < 60, ss < 61)")
    return h * 3600.0 + m * 60.0 + s


#: Per axis: the positive and negative hemisphere letters and the largest value [deg].
_AXES = {"latitude": ("N", "S", 90), "longitude": ("E", "W", 180)}


def _angle_dm(text: str, hemi: str, degrees: int, axis: str) -> float:
    """NMEA ``(d)ddmm.mmmm`` + hemisphere -> radians, minutes < 60, within the axis's range."""
    pos, neg, limit = _AXES[axis]
    if hemi != pos and hemi != neg:
        raise _Bad("malformed", f"{axis} hemisphere {hemi[:5]!r} is not {pos} or {neg}")
    head = text[:degrees]
    if len(text) < degrees + 2 or not head.isdigit():
        raise _Bad("malformed", f"{axis} {text[:20]!r} is not {'d' * degrees}mm.mmmm")
    d = int(head)
    minutes = text[degrees:]
    try:
        m = float(minutes)
    except ValueError:
        raise _Bad("malformed", f"{axis} minutes {minutes[:20]!r} is not a number") from None
    if not 0.0 <= m < 60.0:
        _float(minutes, f"{axis} minutes")  # a non-finite value is named as such
        raise _Bad(
            "out of range",
            f"{axis} {d}°{minutes}' {hemi}: minutes {minutes} are not below 60",
        )
    value = d + m / 60.0
    if value > limit:
        raise _Bad("out of range", f"{axis} {d}°{minutes}' {hemi} is outside 0..{limit}°")
    return _radians(-value if hemi == neg else value)


def _degrees(text: str, lo: float, hi: float, what: str) -> float:
    return math.radians(_in_range(_float(text, what, "°"), lo, hi, what, "°", text))


def _heading(text: str) -> float:
    """A true heading [deg] in 0..360 -> radians (:func:`_degrees`, its happy path first)."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan  # _degrees names the problem
    if 0.0 <= v <= 360.0:
        return _radians(v)
    return _degrees(text, 0.0, 360.0, "heading")


def _depth(text: str) -> float:
    if not text:
        return math.nan
    return _in_range(_float(text, "depth", " m"), *DEPTH_RANGE_M, "depth", " m", text)


def _accuracy(text: str, what: str = "expected accuracy") -> float:
    if not text:
        return math.nan
    v = _float(text, what, " m")
    if not 0.0 < v <= MAX_ACCURACY_M:
        raise _Bad("out of range", f"{what} {text[:24]} m is outside (0, {MAX_ACCURACY_M:g}] m")
    return v


def _need(fields: list[str], n: int, what: str) -> None:
    if len(fields) < n:
        raise _Bad("malformed", f"{what} has {len(fields)} fields; expected at least {n}")


def _epoch(year: int, month: int, day: int) -> float:
    try:
        dt.date(year, month, day)
    except ValueError:
        raise _Bad("out of range", f"date {day:02d}/{month:02d}/{year} is not a date") from None
    return float(calendar.timegm((year, month, day, 0, 0, 0)))


#: Midnight [s since the epoch] of the ``RMC`` dates read (a log has few; bounded).
_RMC_DAYS: dict[str, float] = {}


def _rmc_day(d: str) -> float:
    """``RMC`` date ``ddmmyy`` -> its midnight [s since the epoch] (:func:`rmc`)."""
    day0 = _RMC_DAYS.get(d)
    if day0 is None:
        if len(d) != 6 or not d.isdigit():
            raise _Bad("malformed", f"RMC date {d[:10]!r} is not ddmmyy")
        yy = int(d[4:6])
        day0 = _epoch(yy + (2000 if yy < 69 else 1900), int(d[2:4]), int(d[0:2]))
        if len(_RMC_DAYS) >= 4096:
            _RMC_DAYS.clear()
        _RMC_DAYS[d] = day0
    return day0


# ------------------------------------------------------------------------------ line readers
# Each takes the sentence's fields after the address (a list of str) and the source label, and
# returns a record, or raises _Bad.


def gga(f: list[str], src: str) -> Record:
    """``$--GGA``: time, latitude, N/S, longitude, E/W, quality (0 = no fix), ... (NMEA 0183)."""
    if len(f) < 6:
        _need(f, 6, "GGA")
    if not f[5] or f[5] == "0":
        raise _Bad("invalid", "GGA fix quality 0 (no fix)")
    if not (f[0] and f[1] and f[3]):
        raise _Bad("invalid", "GGA without time or position")
    t = _time_of_day(f[0])
    return Position(t, "day", _angle_dm(f[1], f[2], 2, "latitude"),
                    _angle_dm(f[3], f[4], 3, "longitude"), src)  # fmt: skip


def rmc(f: list[str], src: str) -> Record:
    """``$--RMC``: time, status A/V, latitude, N/S, longitude, E/W, speed [kn], course, date
    ``ddmmyy`` (NMEA 0183; a two-digit year 69-99 is 1969-1999, 00-68 is 2000-2068, the POSIX
    ``%y`` rule)."""
    if len(f) < 9:
        _need(f, 9, "RMC")
    if f[1] != "A":
        raise _Bad("invalid", f"RMC status {f[1][:3]!r} (not A, valid)")
    t = _time_of_day(f[0])
    day0 = _rmc_day(f[8])
    return Position(day0 + t, "utc", _angle_dm(f[2], f[3], 2, "latitude"),
                    _angle_dm(f[4], f[5], 3, "longitude"), src)  # fmt: skip


def hdt(f: list[str], src: str) -> Record:
    """``$--HDT``: true heading [deg], ``T``."""
    if not f or not f[0]:
        _need(f, 1, "HDT")
        raise _Bad("invalid", "HDT without a heading")
    return Heading(math.nan, "none", _heading(f[0]), src)


def ths(f: list[str], src: str) -> Record:
    """``$--THS``: true heading [deg] and mode A/E/M/S/V (V: not valid; NMEA 0183 v3.0)."""
    if len(f) < 2:
        _need(f, 2, "THS")
    if f[1] == "V" or not f[0]:
        raise _Bad("invalid", "THS mode V (not valid)")
    return Heading(math.nan, "none", _heading(f[0]), src)


def vtg(f: list[str], src: str) -> Record:
    """``$--VTG``: course true [deg], T, course magnetic, M, speed [kn], N, speed [km/h], K,
    mode (N: not valid)."""
    _need(f, 7, "VTG")
    if (len(f) > 8 and f[8] == "N") or not f[0]:
        raise _Bad("invalid", "VTG not valid")
    course = _degrees(f[0], 0.0, 360.0, "course")
    if f[4]:
        speed = _in_range(_float(f[4], "speed", " kn"), 0.0, 100.0, "speed", " kn", f[4]) * _KNOT
    else:
        speed = _in_range(_float(f[6], "speed", " km/h"), 0.0, 185.0, "speed", " km/h", f[6]) / 3.6
    return Course(math.nan, "none", course, speed, src)


#: ``$PSIMSSB`` coordinate system and orientation -> the frame of (X, Y) (:class:`Fix`).
_SSB_FRAMES = {
    ("C", "N"): "NE", ("C", "E"): "EN", ("C", "H"): "SF",
    ("U", "E"): "UTM_EN", ("U", "N"): "UTM_NE",
    ("P", "N"): "POLAR_N", ("P", "H"): "POLAR_H",
}  # fmt: skip
_CARTESIAN = ("NE", "EN", "SF")


def psimssb(f: list[str], src: str) -> Record:
    """``$PSIMSSB`` (Kongsberg HiPAP/HPR, doc. 850-160045): time, Tp code, status A/V, error
    code, coordinate system C/P/U/R, orientation H/N/E, software filter M/F/P, X, Y, depth [m],
    expected accuracy [m], additional info, two additional values.

    Coordinate systems read (the orientation gives the axis order or the bearing's reference):
    ``C,N`` (north, east), ``C,E`` (east, north), ``C,H`` (starboard, forward) [m]; ``U,E``
    (easting, northing), ``U,N`` (northing, easting) [m]; ``P,N``/``P,H`` (bearing [deg] from
    north/from the bow, horizontal range [m]). ``R`` and the other pairs are ``unsupported``.
    Filter ``M`` is a measurement, ``F`` the system's filtered position (read, flagged not
    measured), ``P`` a prediction (skipped, ``not measured``).
    """
    if len(f) < 11:
        _need(f, 11, "PSIMSSB")
    if f[2] != "A":
        raise _Bad("invalid", f"PSIMSSB status {f[2][:3]!r} (not A){' ' + f[3] if f[3] else ''}")
    if f[6] == "P":
        raise _Bad("not measured", "PSIMSSB predicted position (filter P)")
    if f[6] not in ("M", "F", ""):
        raise _Bad("malformed", f"PSIMSSB software filter {f[6][:3]!r} is not M, F or P")
    frame = _SSB_FRAMES.get((f[4], f[5]))
    if frame is None:
        raise _Bad("unsupported", f"PSIMSSB coordinate system {f[4][:3]},{f[5][:3]}")
    if not (f[7] and f[8]):
        raise _Bad("invalid", "PSIMSSB without coordinates")
    t = _time_of_day(f[0])
    x, y = _float(f[7], "X", " m"), _float(f[8], "Y", " m")
    if frame in _CARTESIAN:
        if not (-MAX_OFFSET_M <= x <= MAX_OFFSET_M and -MAX_OFFSET_M <= y <= MAX_OFFSET_M):
            _in_range(x, -MAX_OFFSET_M, MAX_OFFSET_M, "X", " m", f[7])
            _in_range(y, -MAX_OFFSET_M, MAX_OFFSET_M, "Y", " m", f[8])
    elif frame.startswith("UTM"):
        e, n = (x, y) if frame == "UTM_EN" else (y, x)
        _in_range(e, 100000.0, 900000.0, "UTM easting", " m", f"{e:.2f}")
        _in_range(n, 0.0, 10000000.0, "UTM northing", " m", f"{n:.2f}")
    else:  # polar
        x = math.radians(_in_range(x, -360.0, 360.0, "bearing", "°", f[7]))
        _in_range(y, 0.0, MAX_OFFSET_M, "horizontal range", " m", f[8])
    return Fix(t, "day", f[1], frame, x, y, _depth(f[9]), _accuracy(f[10]), f[6] != "F", src)


def psonlld(f: list[str], src: str) -> Record:
    """``$PSONLLD`` (Sonardyne Ranger 2 LLD telegram): time, beacon id, status A/V, latitude,
    longitude [decimal deg], depth [m], error ellipse semi-major and semi-minor axes [m],
    its orientation [deg], depth standard deviation [m], reserved fields.

    The accuracy per axis is the RMS of the two semi-axes, :math:`\\sqrt{(a^2 + b^2)/2}` (the
    ellipse's σ per axis averaged over directions), empty when they are.
    """
    _need(f, 6, "PSONLLD")
    if f[2] != "A":
        raise _Bad("invalid", f"PSONLLD status {f[2][:3]!r} (not A)")
    if not (f[1] and f[3] and f[4]):
        raise _Bad("invalid", "PSONLLD without beacon or position")
    t = _time_of_day(f[0])
    lat = _degrees(f[3], -90.0, 90.0, "latitude")
    lon = _degrees(f[4], -180.0, 180.0, "longitude")
    acc = math.nan
    if len(f) > 7 and f[6] and f[7]:
        a, b = (
            _accuracy(f[6], "error ellipse semi-major axis"),
            _accuracy(f[7], "error ellipse semi-minor axis"),
        )
        acc = math.sqrt(0.5 * (a * a + b * b))
    return Fix(t, "day", f[1], "LATLON", lat, lon, _depth(f[5]), acc, True, src)


def ptsag(f: list[str], src: str) -> Record:
    """``$PTSAG`` (iXblue GAPS, MU-GAPS-AN-005): frame number ``#NNNNN``, time, day, month,
    year, transponder (0: the GAPS antenna, i.e. the USV; 1-128 a transponder; negative
    unknown), latitude ``ddmm.mmmmm``, N/S, longitude ``dddmm.mmmmm``, E/W, hydrophone validity,
    calculated depth [m], depth validity (0 none, 1 calculated, 2 sensor), sensor depth [m]
    (9999: no sensor). No accuracy field (the default σ is used)."""
    _need(f, 12, "PTSAG")
    t = _time_of_day(f[1])
    try:
        day, month, year = int(f[2]), int(f[3]), int(f[4])
        beacon = int(f[5])
    except ValueError:
        raise _Bad("malformed", "PTSAG date or transponder is not an integer") from None
    when = _epoch(year, month, day) + t
    lat = _angle_dm(f[6], f[7], 2, "latitude")
    lon = _angle_dm(f[8], f[9], 3, "longitude")
    if beacon == 0:
        return Position(when, "utc", lat, lon, src)
    if beacon < 0 or beacon > 128:
        raise _Bad("invalid", f"PTSAG transponder {beacon} (unknown)")
    depth = _depth(f[11]) if f[11] and (len(f) < 13 or f[12] != "0") else math.nan
    return Fix(when, "utc", str(beacon), "LATLON", lat, lon, depth, math.nan, True, src)


def usbl_notification(text: str, src: str) -> Record:
    """EvoLogics ``USBLLONG`` / ``USBLANGLES`` (:mod:`usblkit.formats.evologics`)."""
    try:
        n = evologics.parse(text)
    except SentenceError as exc:
        raise _Bad(exc.reason, str(exc)) from None
    if isinstance(n, evologics.UsblAngles):
        return DeviceAngles(n.measurement_time, n.current_time, str(n.remote_address), src)
    if n.accuracy > MAX_ACCURACY_M:
        raise _Bad(
            "out of range", f"accuracy {n.accuracy:g} m is outside (0, {MAX_ACCURACY_M:g}] m"
        )
    _in_range(math.hypot(*n.enu[:2]), 0.0, MAX_OFFSET_M, "horizontal offset", " m",
              f"{math.hypot(*n.enu[:2]):.2f}")  # fmt: skip
    return DeviceFix(n.measurement_time, n.current_time, str(n.remote_address), n.enu, n.xyz,
                     n.attitude[2], n.accuracy if n.accuracy > 0 else math.nan, src)  # fmt: skip


# ------------------------------------------------------------------------------ dispatch

#: A line reader: ``read(fields, source) -> Record`` for NMEA sentences (the fields after the
#: address), or ``read(text, source)`` for a device's own lines (``nmea=False``).
LineReader = Callable[[Any, str], Record]


@dataclass(frozen=True)
class _Table:
    nmea: dict[str, tuple[LineReader, bool]]  # key -> (reader, checksum optional)
    device: dict[str, LineReader]  # leading word -> reader


_TABLE: _Table | None = None


def line_readers() -> _Table:
    """The dispatch table of the registered line readers (built once from LOG_FORMATS)."""
    global _TABLE
    if _TABLE is None:
        from usblkit.registry import load
        from usblkit.vocab import LOG_FORMATS

        nmea: dict[str, tuple[LineReader, bool]] = {}
        device: dict[str, LineReader] = {}
        for e in LOG_FORMATS.entries():
            spec = e.value.load() if hasattr(e.value, "load") else e.value
            if getattr(spec, "line", None) is None:
                continue
            fn = load(spec.line)
            for key in spec.sentence.split("|"):
                if spec.nmea:
                    nmea[key] = (fn, spec.checksum == "optional")
                else:
                    device[key] = fn
        _TABLE = _Table(nmea, device)
    return _TABLE


def _reset_table() -> None:
    """Forget the dispatch table (after a line format is added to or removed from
    LOG_FORMATS)."""
    global _TABLE
    _TABLE = None


_ISO = re.compile(
    r"\[?(\d{4})-(\d\d)-(\d\d)[T ](\d\d):(\d\d):(\d\d(?:\.\d*)?)(Z|[+-]\d\d:?\d\d)?\]?[ \t,;]+"
)
_NUM = re.compile(r"(\d+(?:\.\d*)?)[ \t,;]+")
_UNUSED_DEVICE = ("+++AT", "RECV", "SEND", "DELIVERED", "FAILED", "OK", "ERROR")


def split_prefix(text: str) -> tuple[float | None, str]:
    """``(prefix time [s since the epoch] or None, the line without its prefix)``.

    Module docstring; a line without a prefix is returned as it is.
    """
    if not text or text[0] in "$+U!":
        return None, text
    m = _ISO.match(text)
    if m:
        y, mo, d, hh, mi, ss, tz = m.groups()
        try:
            base = calendar.timegm((int(y), int(mo), int(d), int(hh), int(mi), 0))
            dt.date(int(y), int(mo), int(d))
        except ValueError:
            return None, text
        off = 0.0
        if tz and tz != "Z":
            sign = -1.0 if tz[0] == "-" else 1.0
            z = tz[1:].replace(":", "")
            off = sign * (int(z[:2]) * 3600 + int(z[2:]) * 60)
        return base + float(ss) - off, text[m.end() :]
    m = _NUM.match(text)
    if m:
        num = m.group(1)
        integer = num.split(".")[0]
        rest = text[m.end() :]
        if 9 <= len(integer) <= 10 and integer[0] != "0":
            return float(num), rest
        return None, rest
    return None, text


#: The checksum field as written for each value (upper-case hex, the form NMEA 0183 gives).
_HEX2 = tuple(f"{v:02X}" for v in range(256))


def _checksum(data: str) -> int:
    """The NMEA 0183 checksum of ``data``: the XOR of its characters' codes (Latin-1)."""
    c = 0
    for ch in data.encode("latin-1", "replace"):
        c ^= ch
    return c


def _checksum_matches(c: int, given: str) -> bool:
    """Whether the checksum field ``given`` is two hex digits of the value ``c``."""
    if given == _HEX2[c]:
        return True
    try:
        return int(given, 16) == c and len(given) == 2
    except ValueError:
        return False


def _xor_prefix(texts: list[str]) -> tuple[bytes, list[int]] | None:
    """The XOR of the characters of ``"\\n".join(texts)`` up to each position, and where each
    text starts in it (``prefix[a] ^ prefix[b]`` is the XOR of characters a..b-1): the checksums
    of a batch of lines in one NumPy call. None when the Latin-1 form is not one byte a
    character (then each line's checksum is computed on its own)."""
    import numpy as np

    joined = "\n".join(texts).encode("latin-1", "replace")
    codes = np.frombuffer(joined, dtype=np.uint8)
    if codes.size != sum(map(len, texts)) + max(len(texts) - 1, 0):
        return None
    prefix = np.zeros(codes.size + 1, dtype=np.uint8)
    np.bitwise_xor.accumulate(codes, out=prefix[1:])
    return prefix.tobytes(), list(accumulate((len(t) + 1 for t in texts), initial=0))


def parse_lines(lines: list[str]) -> Iterator[tuple[float | None, Record | Skip]]:
    """:func:`parse_line` of each of ``lines`` in turn, the checksums of all computed at once.

    What a reader of a whole log calls (the same records and skips as :func:`parse_line`, line
    by line; the XOR of the characters is one NumPy accumulation over the batch). Each record
    is made when it is asked for (a batch of records kept alive at once would cost the garbage
    collector more than the records themselves).
    """
    texts = [line.strip() for line in lines]
    batch = _xor_prefix(texts)
    if batch is None:
        for text in texts:
            yield _parse(text, None, 0)
        return
    prefix, starts = batch
    for text, start in zip(texts, starts, strict=False):
        yield _parse(text, prefix, start)


def parse_line(line: str) -> tuple[float | None, Record | Skip]:
    """One log line -> ``(prefix time or None, record or Skip)`` (module docstring).

    Never raises for a bad line: every problem is a :class:`Skip` (``checksum``,
    ``malformed``, ``non-finite``, ``out of range``, ``invalid``, ``not measured``,
    ``unsupported``, ``unused``, ``unknown``, ``length``, ``empty``).
    """
    return _parse(line.strip(), None, 0)


_EMPTY = Skip("empty", "empty line")


def _parse(text: str, xor: bytes | None, start: int) -> tuple[float | None, Record | Skip]:
    """:func:`parse_line` of a stripped line; ``xor`` and ``start``: the XOR prefix of the
    batch it is in and its place there (:func:`_xor_prefix`), or None."""
    if not text:
        return None, _EMPTY
    if text[0] == "$":
        prefix, body = None, text
    else:
        prefix, body = split_prefix(text)
    try:
        if body[:1] != "$":
            return prefix, _device(body)
        star = body.rfind("*")
        data = body[1:star] if star >= 0 else body[1:]
        fields = data.split(",")
        address = fields[0]
        key = address if address[:1] == "P" else address[2:]
        entry = (_TABLE or line_readers()).nmea.get(key)
        given = body[star + 1 :].strip() if star >= 0 else ""
        if given:
            if xor is None:
                c = _checksum(data)
            else:  # data starts one character after the "$" of the body
                a = start + len(text) - len(body) + 1
                c = xor[a] ^ xor[a + len(data)]
            if given != _HEX2[c] and not _checksum_matches(c, given):
                return prefix, Skip("checksum", f"{address[:10]}: checksum {given[:4]!r} is wrong")
        elif entry is None or not entry[1]:
            return prefix, Skip("checksum", f"{address[:10]}: no checksum")
        if entry is None:
            ok = len(address) == 5 and address.isalnum()
            return prefix, Skip("unused" if ok else "unknown", f"sentence {address[:10]!r}")
        return prefix, entry[0](fields[1:], key)
    except _Bad as exc:
        return prefix, Skip(exc.reason, exc.detail)
    except (ValueError, IndexError) as exc:  # a field reader's own slip: the line is malformed
        return prefix, Skip("malformed", f"{type(exc).__name__}: {str(exc)[:60]}")


def _device(body: str) -> Record | Skip:
    """A device's own line (not ``$``): its record, or why not."""
    head = body[6:] if body.startswith("+++AT:") else body
    word = head[head.find(":") + 1 :] if body.startswith("+++AT:") else head
    word = word.split(",", 1)[0]
    reader = (_TABLE or line_readers()).device.get(word)
    if reader is not None:
        return reader(body, word)
    if body.startswith(_UNUSED_DEVICE):
        return Skip("unused", f"device output {body[:12]!r}")
    return Skip("malformed", f"not a sentence: {body[:20]!r}")
