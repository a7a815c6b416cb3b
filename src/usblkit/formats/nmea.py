r"""NMEA 0183 sentences of a USBL survey, through :mod:`pynmea2`: read and write.

Sentences (field lists from NMEA 0183 v4.10 and the manufacturers' public documentation):

* ``$--GGA`` (GNSS fix: UTC time, latitude, longitude, quality, satellites, HDOP, altitude) and
  ``$--RMC`` (time, status, position, speed, course, **date**): the USV's position. pynmea2's
  own sentence classes.
* ``$--HDT`` (true heading, degrees) and ``$--THS`` (true heading and mode indicator A/E/M/S/V,
  NMEA 0183 v3.0+, not in pynmea2: a custom :class:`THS` sentence type here).
* ``$--TTM`` (tracked target: number, distance and bearing from own ship, speed and course,
  name, status, UTC time, acquisition) and ``$--TLL`` (target number, latitude, longitude,
  name, UTC time, status): the ARPA target sentences a chart plotter shows (NMEA 0183 v4.10;
  pynmea2's own classes); written by ``usblkit live`` for the AUVs.
* ``$PSIMSSB`` (Kongsberg/Simrad HiPAP/HPR "SSB" USBL position, Kongsberg doc. 850-160045):
  ``hhmmss.ss, Tp code (B01..), status A/V, error code, coordinate system (C Cartesian,
  P polar, U UTM, R radians), orientation (H vessel head-up, N north, E east), SW filter
  (M measured, F filtered, P predicted), X, Y, depth [m], expected accuracy [m], additional info
  (N none, C compass, I inclinometer, D depth, T time), first and second additional values``.
  Read as a custom proprietary type (:class:`SIMSSB`, manufacturer ``SIM``). The axis order of
  the relative forms follows the HiPAP interface tables: orientation ``H`` gives (starboard,
  forward), ``N`` gives (north, east), ``E`` gives (east, north).

Checksums are required and verified (``*hh``, the XOR of the characters between ``$`` and
``*``): a sentence without one, or with a wrong one, is rejected with a reason.
"""

from __future__ import annotations

import datetime as dt
import math

import pynmea2
from pynmea2.nmea_utils import timestamp as _nmea_time

__all__ = [
    "SIM",
    "SIMSSB",
    "THS",
    "SentenceError",
    "gga",
    "hdt",
    "parse",
    "psimssb",
    "rmc",
    "seconds_of_day",
    "ths",
    "tll",
    "ttm",
]

#: Metres per international nautical mile, and metres per second per knot.
NAUTICAL_MILE = 1852.0
KNOT = NAUTICAL_MILE / 3600.0


class SentenceError(ValueError):
    """A line that is not a usable sentence; ``reason`` is one of a few short labels."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class THS(pynmea2.TalkerSentence):
    """``$--THS``: true heading [deg] and mode indicator (A autonomous ... V invalid)."""

    fields = (("Heading", "heading", float), ("Mode indicator", "mode"))


class SIM(pynmea2.ProprietarySentence):
    """Kongsberg/Simrad proprietary sentences ``$PSIMxxx``, dispatched on ``xxx``."""

    sentence_types: dict[str, type] = {}

    def __new__(cls, manufacturer: str, data: list[str]) -> SIM:  # noqa: D102
        sub = cls.sentence_types.get(manufacturer + (data[0] if data else ""), cls)
        return super().__new__(sub)

    def __init__(self, manufacturer: str, data: list[str]) -> None:
        self.sentence_type = data[0] if data else ""
        super().__init__(manufacturer, data)


class SIMSSB(SIM):
    """``$PSIMSSB``: HiPAP/HPR USBL position of one transponder (module docstring)."""

    fields = (
        ("Sentence type", "kind"),
        ("Time", "timestamp", _nmea_time),
        ("Transponder code", "tp_code"),
        ("Status", "status"),
        ("Error code", "error_code"),
        ("Coordinate system", "coordinate_system"),
        ("Orientation", "orientation"),
        ("Software filter", "sw_filter"),
        ("X coordinate", "x", float),
        ("Y coordinate", "y", float),
        ("Depth", "depth", float),
        ("Expected accuracy", "accuracy"),
        ("Additional info", "additional"),
        ("First additional value", "add1"),
        ("Second additional value", "add2"),
    )


def seconds_of_day(t: dt.time) -> float:
    """Seconds since midnight of a :class:`datetime.time`."""
    return t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6


def parse(line: str) -> pynmea2.NMEASentence:
    """One sentence, checksum required and verified.

    Raises
    ------
    SentenceError
        ``reason`` ``checksum`` (missing or wrong), ``unknown`` (a sentence type pynmea2 and
        this module do not know) or ``malformed`` (anything else).
    """
    text = line.strip()
    try:
        return pynmea2.parse(text, check=True)
    except pynmea2.ChecksumError as exc:
        raise SentenceError("checksum", f"checksum: {exc.args[0][0]}") from None
    except pynmea2.SentenceTypeError:
        raise SentenceError("unknown", "unknown sentence type") from None
    except (pynmea2.ParseError, ValueError, TypeError, IndexError) as exc:
        raise SentenceError("malformed", f"malformed sentence ({type(exc).__name__})") from None


# --------------------------------------------------------------------------------------------
# Writers (pynmea2 renders the checksum)
# --------------------------------------------------------------------------------------------


def _hhmmss(seconds: float) -> str:
    s = seconds % 86400.0
    h, rem = divmod(s, 3600.0)
    m, sec = divmod(rem, 60.0)
    text = f"{int(h):02d}{int(m):02d}{sec:05.2f}"
    return text if not text.endswith("60.00") else _hhmmss(round(seconds, 2) + 1e-3)


def _lat(deg: float) -> tuple[str, str]:
    a = abs(deg)
    d = int(a)
    return f"{d:02d}{(a - d) * 60.0:09.6f}", "N" if deg >= 0 else "S"


def _lon(deg: float) -> tuple[str, str]:
    a = abs(deg)
    d = int(a)
    return f"{d:03d}{(a - d) * 60.0:09.6f}", "E" if deg >= 0 else "W"


def gga(
    talker: str, seconds: float, latitude: float, longitude: float, *, satellites: int = 12,
    hdop: float = 0.8, quality: int = 4,
) -> str:  # fmt: skip
    """A ``$--GGA`` sentence; latitude/longitude [rad], ``seconds`` of the UTC day.

    Quality 4 is RTK fixed (a survey USV); the altitude is 0 m (the antenna on the sea
    surface), the geoid separation empty.
    """
    la, ns = _lat(math.degrees(latitude))
    lo, ew = _lon(math.degrees(longitude))
    data = [_hhmmss(seconds), la, ns, lo, ew, str(quality), f"{satellites:02d}", f"{hdop:.1f}",
            "0.0", "M", "", "M", "", ""]  # fmt: skip
    return str(pynmea2.GGA(talker, "GGA", data))


def rmc(
    talker: str, when: dt.datetime, latitude: float, longitude: float, *, speed: float,
    course: float,
) -> str:  # fmt: skip
    """A ``$--RMC`` sentence: ``speed`` [m/s] written in knots, ``course`` [rad] true."""
    la, ns = _lat(math.degrees(latitude))
    lo, ew = _lon(math.degrees(longitude))
    sod = when.hour * 3600 + when.minute * 60 + when.second + when.microsecond * 1e-6
    knots = speed / 0.514444
    course_deg = math.degrees(course) % 360.0
    data = [_hhmmss(sod), "A", la, ns, lo, ew, f"{knots:.2f}", f"{course_deg:.1f}",
            when.strftime("%d%m%y"), "", "", "D"]  # fmt: skip
    return str(pynmea2.RMC(talker, "RMC", data))


def hdt(talker: str, heading: float) -> str:
    """A ``$--HDT`` sentence, true heading [rad]."""
    return str(pynmea2.HDT(talker, "HDT", [f"{math.degrees(heading) % 360.0:.2f}", "T"]))


def ths(talker: str, heading: float, mode: str = "A") -> str:
    """A ``$--THS`` sentence, true heading [rad] and mode indicator."""
    return str(THS(talker, "THS", [f"{math.degrees(heading) % 360.0:.2f}", mode]))


def psimssb(
    seconds: float, code: str, *, north: float, east: float, depth: float, accuracy: float
) -> str:
    """A ``$PSIMSSB`` relative north-up Cartesian fix (``C,N,M``: x north, y east) [m]."""
    data = ["SSB", _hhmmss(seconds), code, "A", "", "C", "N", "M", f"{north:.2f}", f"{east:.2f}",
            f"{depth:.2f}", f"{accuracy:.2f}", "N", "", ""]  # fmt: skip
    return str(SIM("SIM", data))


def ttm(
    talker: str, number: int, seconds: float, *, distance: float, bearing: float, speed: float,
    course: float, name: str, status: str = "T",
) -> str:  # fmt: skip
    """A ``$--TTM`` tracked target: ``distance`` [m] (written in nautical miles) and true
    ``bearing`` [rad] from own ship, ``speed`` [m/s] (knots) and true ``course`` [rad] over
    ground, ``status`` T (tracking), Q (acquiring) or L (lost); acquisition A (automatic), the
    CPA fields empty. ``seconds`` of the UTC day."""
    data = [f"{int(number):02d}", f"{distance / NAUTICAL_MILE:.4f}",
            f"{math.degrees(bearing) % 360.0:.1f}", "T", f"{speed / KNOT:.2f}",
            f"{math.degrees(course) % 360.0:.1f}", "T", "", "", "N", name, status, "",
            _hhmmss(seconds), "A"]  # fmt: skip
    return str(pynmea2.TTM(talker, "TTM", data))


def tll(
    talker: str, number: int, seconds: float, *, latitude: float, longitude: float, name: str,
    status: str = "T",
) -> str:  # fmt: skip
    """A ``$--TLL`` target position: latitude, longitude [rad], name, UTC time, status."""
    la, ns = _lat(math.degrees(latitude))
    lo, ew = _lon(math.degrees(longitude))
    data = [f"{int(number):02d}", la, ns, lo, ew, name, _hhmmss(seconds), status, ""]
    return str(pynmea2.TLL(talker, "TLL", data))
