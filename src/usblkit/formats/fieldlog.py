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
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import FloatArray
from usblkit.formats import evologics, nmea
from usblkit.registry import load
from usblkit.vocab import LOG_FORMATS, readable_log_formats

__all__ = [
    "FieldLog",
    "FixSeries",
    "read_csv",
    "read_evologics",
    "read_log",
    "read_nmea",
    "usbl_fixes",
]

_DAY = 86400.0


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


class _Clock:
    """NMEA time of day -> seconds since midnight of the first day, with day roll-over (the
    first day's date is added once it is known)."""

    def __init__(self) -> None:
        self.day = 0
        self.last: float | None = None

    def __call__(self, sod: float) -> float:
        if self.last is not None and sod < self.last - 0.5 * _DAY:
            self.day += 1
        self.last = sod
        return self.day * _DAY + sod  # + base, added at the end


def _nmea_line(text: str, clock: _Clock, out: dict[str, Any], counts: Counter[str]) -> None:
    s = nmea.parse(text)
    kind = type(s).__name__
    if kind == "GGA":
        if not s.gps_qual or not s.lat or not s.lon or s.timestamp is None:
            counts["skipped:invalid"] += 1
            return
        t = clock(nmea.seconds_of_day(s.timestamp))
        out["gnss"].append((t, math.radians(s.latitude), math.radians(s.longitude)))
    elif kind == "RMC":
        if s.status != "A" or not s.lat or s.timestamp is None or s.datestamp is None:
            counts["skipped:invalid"] += 1
            return
        t = clock(nmea.seconds_of_day(s.timestamp))
        if out["date"] is None:
            day0 = dt.datetime.combine(s.datestamp, dt.time(), tzinfo=dt.UTC).timestamp()
            out["date"] = day0 - clock.day * _DAY
        out["gnss"].append((t, math.radians(s.latitude), math.radians(s.longitude)))
    elif kind in ("HDT", "THS"):
        if s.heading is None or (kind == "THS" and s.mode == "V"):
            counts["skipped:invalid"] += 1
            return
        if clock.last is None:  # a heading before any time stamp cannot be placed
            counts["skipped:untimed"] += 1
            return
        out["heading"].append((clock.day * _DAY + clock.last, math.radians(float(s.heading))))
    elif kind == "SIMSSB":
        _ssb(s, clock, out, counts)
        return
    else:
        counts["skipped:unused"] += 1
        return
    counts[f"used:{kind}"] += 1


def _ssb(s: nmea.SIMSSB, clock: _Clock, out: dict[str, Any], counts: Counter[str]) -> None:
    if s.status != "A" or s.timestamp is None or s.x is None or s.y is None:
        counts["skipped:invalid"] += 1
        return
    if s.sw_filter not in ("M", ""):
        counts["skipped:not measured"] += 1
        return
    system, orient = s.coordinate_system, s.orientation
    frame = {("C", "N"): "NE", ("C", "E"): "EN", ("C", "H"): "SF", ("U", "E"): "UTM"}.get(
        (system, orient)
    )
    if frame is None:
        counts["skipped:unsupported"] += 1
        return
    try:
        acc = float(s.accuracy) if s.accuracy else math.nan
        depth = float(s.depth) if s.depth is not None else math.nan
    except ValueError:
        counts["skipped:malformed"] += 1
        return
    t = clock(nmea.seconds_of_day(s.timestamp))
    out["fixes"].append(_Fix(t, s.tp_code, frame, float(s.x), float(s.y), depth, acc))
    counts["used:PSIMSSB"] += 1


def _evologics_line(
    text: str, out: dict[str, Any], counts: Counter[str], clock_offset: float
) -> int:
    n = evologics.parse(text)
    if isinstance(n, evologics.UsblAngles):
        counts["used:USBLANGLES"] += 1
        return 1
    e, nn, u = n.enu
    t = n.measurement_time + clock_offset
    out["fixes"].append(_Fix(t, f"{n.remote_address}", "EN_ABS_TIME", e, nn, -u, n.accuracy))
    counts["used:USBLLONG"] += 1
    return 0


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
        (:func:`read_nmea`), ``evologics`` (:func:`read_evologics`), ``csv`` (:func:`read_csv`).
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


def read_csv(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """A CSV table of fixes (module docstring); ``clock_offset`` is not used."""
    text = lines if isinstance(lines, str) else "".join(lines)
    return _csv_log(text, Counter())


def read_nmea(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """NMEA 0183 sentences only; ``clock_offset`` is not used (NMEA times are UTC)."""
    return _read_sentences(lines, device=None, clock_offset=clock_offset)


def read_evologics(lines: Iterable[str] | str, *, clock_offset: float = 0.0) -> FieldLog:
    """EvoLogics notifications mixed with NMEA GNSS/heading sentences; other AT output is
    counted as unused. ``clock_offset`` is added to the device times [s]."""
    return _read_sentences(lines, device=_evologics_device, clock_offset=clock_offset)


#: A reader of a device's own (non-NMEA) lines: ``device(text, out, counts, clock_offset)``
#: returns the number of direction-only notifications, or None if the line is not its own.
_Device = Callable[[str, dict[str, Any], Counter[str], float], "int | None"]


def _evologics_device(
    text: str, out: dict[str, Any], counts: Counter[str], clock_offset: float
) -> int | None:
    if "USBLLONG" in text or "USBLANGLES" in text:
        return _evologics_line(text, out, counts, clock_offset)
    if text.startswith(("+++AT", "RECV", "SEND", "DELIVERED")):
        counts["skipped:unused"] += 1
        return 0
    return None


def _read_sentences(
    lines: Iterable[str] | str, *, device: _Device | None, clock_offset: float
) -> FieldLog:
    """NMEA sentences, and the lines of ``device`` (others are counted malformed)."""
    counts: Counter[str] = Counter()
    it = lines.splitlines() if isinstance(lines, str) else lines
    clock = _Clock()
    out: dict[str, Any] = {"gnss": [], "heading": [], "fixes": [], "date": None}
    angles = 0
    for raw in it:
        text = raw.strip()
        if not text:
            continue
        counts["lines"] += 1
        try:
            if text.startswith("$"):
                _nmea_line(text, clock, out, counts)
                continue
            own = device(text, out, counts, clock_offset) if device is not None else None
            if own is None:
                counts["skipped:malformed"] += 1
            else:
                angles += own
        except nmea.SentenceError as exc:
            counts[f"skipped:{exc.reason}"] += 1
    base = out["date"]
    evo_times = [f.time for f in out["fixes"] if f.frame == "EN_ABS_TIME"]
    if base is None and evo_times and min(evo_times) > 1e8:
        first = dt.datetime.fromtimestamp(min(evo_times), tz=dt.UTC)
        base = dt.datetime.combine(first.date(), dt.time(), tzinfo=dt.UTC).timestamp()
    shift = float(base) if base is not None else 0.0
    g = np.array(out["gnss"], dtype=float).reshape(-1, 3)
    h = np.array(out["heading"], dtype=float).reshape(-1, 2)
    fixes = []
    for f in out["fixes"]:
        if f.frame == "EN_ABS_TIME":  # the device clock: epoch seconds (+ clock_offset)
            fixes.append(_Fix(f.time, f.target, "EN", f.a, f.b, f.depth, f.accuracy))
        else:
            fixes.append(_Fix(f.time + shift, f.target, f.frame, f.a, f.b, f.depth, f.accuracy))
    return FieldLog(
        gnss_time=g[:, 0] + shift,
        gnss_latlon=g[:, 1:],
        heading_time=h[:, 0] + shift,
        heading=h[:, 1],
        fixes=fixes,
        counts=counts,
        date_known=base is not None,
        angles=angles,
    )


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
