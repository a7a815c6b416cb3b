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

__all__ = ["LoggedFix", "write_log"]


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
    fmt: str,
    start: dt.datetime,
    usv_time: FloatArray,
    usv_latlon: FloatArray,
    usv_heading: FloatArray,
    usv_speed: float,
    fixes: Sequence[LoggedFix],
    rng: np.random.Generator,
    drop_fraction: float = 0.01,
    corrupt_fraction: float = 0.01,
    sound_speed: float = 1500.0,
) -> list[str]:
    """The lines of a synthetic log (module docstring).

    Parameters
    ----------
    fmt : str
        ``nmea`` or ``evologics``.
    start : datetime
        UTC time of ``usv_time = 0`` (timezone-aware).
    usv_time : (N,) [s]
    usv_latlon : (N, 2) [rad]
    usv_heading : (N,)
        True heading [rad].
    usv_speed : float
        Written in RMC [m/s].
    fixes : sequence of LoggedFix
    rng : numpy.random.Generator
        Draws the dropped and corrupted lines.
    drop_fraction, corrupt_fraction : float
        In [0, 1).
    sound_speed : float
        For the EvoLogics propagation time [m/s].
    """
    if fmt not in ("nmea", "evologics"):
        raise ValueError(f"log format must be 'nmea' or 'evologics'; got {fmt!r}")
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
    for f in fixes:
        if fmt == "nmea":
            line = nmea.psimssb(
                sod0 + f.time, f"B{f.address:02d}", north=f.north, east=f.east, depth=f.depth,
                accuracy=f.accuracy,
            )  # fmt: skip
            timed.append((f.time, 3, line))
        else:
            h = float(np.interp(f.time, usv_time, np.unwrap(usv_heading)))
            report = 0.35  # the notification leaves the modem this long after reception [s]
            line = evologics.usbllong(
                current_time=t0 + f.time + report,
                measurement_time=t0 + f.time,
                remote_address=f.address,
                enu=(f.east, f.north, -f.depth),
                heading=h,
                propagation_time=f.slant_range / sound_speed,
                rssi=-40.0 - 20.0 * math.log10(max(f.slant_range, 1.0) / 100.0),
                integrity=300.0,
                accuracy=f.accuracy,
            )
            timed.append((f.time + report, 3, line))
    timed.sort(key=lambda r: (r[0], r[1]))
    keep = rng.random(len(timed)) >= drop
    spoil = rng.random(len(timed)) < bad
    out = []
    for (_, _, line), k, s in zip(timed, keep, spoil, strict=True):
        if k:
            out.append(_corrupt(line, rng) if s else line)
    return out
