"""Synthetic field logs: a mission written as NMEA 0183 or EvoLogics S2C text, with faults.

The writer takes the USV's GNSS track and heading and the USBL fixes (already in the units of
the sentences) and returns the log's lines in time order, as a survey logger would record
them: ``GNGGA`` + ``GNRMC`` from the GNSS receiver at every USV sample, ``HEHDT`` (or ``HETHS``)
from the gyro, and per fix a ``$PSIMSSB`` (``nmea``) or a ``+++AT:<len>:USBLLONG`` line
(``evologics``). Faults drawn from the given :class:`numpy.random.Generator`: a fraction of the
lines dropped, and a fraction corrupted as a serial line error does: one character replaced in
an NMEA sentence (its checksum rejects it) or lost from an EvoLogics frame (its length does).
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usblkit._types import FloatArray
from usblkit._validation import check_range
from usblkit.formats import evologics, nmea
from usblkit.registry import load
from usblkit.vocab import LOG_FORMATS, writable_log_formats

__all__ = [
    "LogContext",
    "LogSettings",
    "LoggedFix",
    "UsvTrack",
    "evologics_fix_line",
    "nmea_fix_line",
    "write_log",
]


@dataclass(frozen=True)
class LogSettings:
    """How a synthetic log is written: its format, its start time and its line faults.

    Attributes
    ----------
    fmt : str
        A log format with a writer (:data:`usblkit.vocab.LOG_FORMATS`): ``nmea``
        (:func:`nmea_fix_line`), ``evologics`` (:func:`evologics_fix_line`).
    start : datetime
        UTC time of ``usv_time = 0`` (timezone-aware).
    drop_fraction, corrupt_fraction : float
        Fractions of the lines dropped and corrupted, in [0, 1).
    sound_speed : float
        For the EvoLogics propagation time [m/s].
    """

    fmt: str
    start: dt.datetime
    drop_fraction: float = 0.01
    corrupt_fraction: float = 0.01
    sound_speed: float = 1500.0


@dataclass(frozen=True)
class UsvTrack:
    """The USV's logged GNSS track and heading, one row per sample.

    Attributes
    ----------
    time : (N,) ndarray
        Sample times [s from the log's start].
    latlon : (N, 2) ndarray
        Geodetic latitude and longitude [rad].
    heading : (N,) ndarray
        True heading [rad].
    speed : float
        Speed over ground written in RMC [m/s].
    """

    time: FloatArray
    latlon: FloatArray
    heading: FloatArray
    speed: float


@dataclass(frozen=True)
class LoggedFix:
    """One USBL fix to log: time [s from the start], target address, offset from the USV
    (east, north) [m], depth [m], the accuracy written [m] and the slant range [m]."""

    time: float
    address: int
    east: float
    north: float
    depth: float
    accuracy: float
    slant_range: float


@dataclass(frozen=True, eq=False)
class LogContext:
    """What a fix line needs besides the fix: the log's clock, the USV's heading, the names.

    Attributes
    ----------
    epoch : float
        UTC of ``usv_time = 0`` [s since the Unix epoch].
    second_of_day : float
        Its UTC time of day [s].
    usv_time, usv_heading : (N,)
        The USV's samples [s] and true heading [rad].
    sound_speed : float
        For a propagation time [m/s].
    target : str
        The transponder's name, a format string of ``address`` (the format's ``target``).
    """

    epoch: float
    second_of_day: float
    usv_time: FloatArray
    usv_heading: FloatArray
    sound_speed: float
    target: str


def nmea_fix_line(f: LoggedFix, context: LogContext) -> tuple[float, str]:
    """A fix as ``$PSIMSSB`` (north, east, depth, accuracy), at the fix time [s]."""
    line = nmea.psimssb(
        context.second_of_day + f.time,
        context.target.format(address=f.address),
        north=f.north,
        east=f.east,
        depth=f.depth,
        accuracy=f.accuracy,
    )
    return f.time, line


def evologics_fix_line(f: LoggedFix, context: LogContext) -> tuple[float, str]:
    """A fix as an EvoLogics ``USBLLONG`` notification, logged when the modem reports it."""
    h = float(np.interp(f.time, context.usv_time, np.unwrap(context.usv_heading)))
    report = 0.35  # the notification leaves the modem this long after reception [s]
    line = evologics.usbllong(
        current_time=context.epoch + f.time + report,
        measurement_time=context.epoch + f.time,
        remote_address=f.address,
        enu=(f.east, f.north, -f.depth),
        heading=h,
        propagation_time=f.slant_range / context.sound_speed,
        rssi=-40.0 - 20.0 * math.log10(max(f.slant_range, 1.0) / 100.0),
        integrity=300.0,
        accuracy=f.accuracy,
    )
    return f.time + report, line


def _corrupt(line: str, rng: np.random.Generator) -> str:
    """A serial-line error: a character replaced (NMEA: the checksum catches it) or, in an
    EvoLogics frame, which has no checksum, a character lost (the frame length catches it)."""
    if line.startswith("$"):
        i = int(rng.integers(1, len(line) - 3))
        return line[:i] + ("7" if line[i] != "7" else "3") + line[i + 1 :]
    i = int(rng.integers(0, len(line)))
    return line[:i] + line[i + 1 :]


def write_log(
    *,
    settings: LogSettings,
    usv: UsvTrack,
    fixes: Sequence[LoggedFix],
    rng: np.random.Generator,
) -> list[str]:
    """The lines of a synthetic log (module docstring).

    Parameters
    ----------
    settings : LogSettings
        Format, start time (UTC of ``usv.time = 0``), dropped and corrupted fractions and the
        sound speed of the EvoLogics propagation time [m/s].
    usv : UsvTrack
        The USV's GNSS track [rad], true heading [rad] and speed [m/s].
    fixes : sequence of LoggedFix
    rng : numpy.random.Generator
        Draws the dropped and corrupted lines.
    """
    fmt, start = settings.fmt, settings.start
    usv_time, usv_latlon, usv_heading, usv_speed = usv.time, usv.latlon, usv.heading, usv.speed
    drop_fraction, corrupt_fraction = settings.drop_fraction, settings.corrupt_fraction
    sound_speed = settings.sound_speed
    writable = writable_log_formats()
    if fmt not in writable:
        allowed = ", ".join(map(repr, writable))
        raise ValueError(f"log format must be one of {allowed}; got {fmt!r}")
    spec = LOG_FORMATS.get(fmt)
    fix_line = load(spec.writer)
    drop = float(check_range("drop_fraction", drop_fraction, lo=0.0, hi=1.0, hi_open=True))
    bad = float(check_range("corrupt_fraction", corrupt_fraction, lo=0.0, hi=1.0, hi_open=True))
    t0 = start.timestamp()
    sod0 = start.hour * 3600.0 + start.minute * 60.0 + start.second + start.microsecond * 1e-6
    timed: list[tuple[float, int, str]] = []
    for k, (t, (lat, lon), h) in enumerate(zip(usv_time, usv_latlon, usv_heading, strict=True)):
        when = start + dt.timedelta(seconds=float(t))
        timed.append((float(t), 0, nmea.gga("GN", sod0 + float(t), lat, lon)))
        timed.append((float(t), 1, nmea.rmc("GN", when, lat, lon, speed=usv_speed, course=h)))
        timed.append((float(t), 2, nmea.hdt("HE", h) if k % 2 == 0 else nmea.ths("HE", h)))
    context = LogContext(t0, sod0, usv_time, usv_heading, sound_speed, spec.target)
    for f in fixes:
        when_logged, line = fix_line(f, context)
        timed.append((when_logged, 3, line))
    timed.sort(key=lambda r: (r[0], r[1]))
    keep = rng.random(len(timed)) >= drop
    spoil = rng.random(len(timed)) < bad
    out = []
    for (_, _, line), k, s in zip(timed, keep, spoil, strict=True):
        if k:
            out.append(_corrupt(line, rng) if s else line)
    return out
