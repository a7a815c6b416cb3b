"""Options and helpers shared by the field commands (geodetic origin, mission GIS and logs)."""

from __future__ import annotations

import csv
import datetime as dt
import io
import os
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.cli._common import PlotTarget, atomic_write_text
from usblkit.cli._options import bounded
from usblkit.vocab import (
    EXPORT_FORMATS,
    LOG_FORMATS,
    readable_log_formats,
    writable_log_formats,
)

__all__ = [
    "ClockOffsetOpt",
    "DefaultSigmaOpt",
    "LOG_READ_DEFAULT",
    "LogOriginLatOpt",
    "LogOriginLonOpt",
    "SpeedSigmaOpt",
    "log_origin",
    "LogReadChoice",
    "LogWriteChoice",
    "log_file_name",
    "ChordToleranceOpt",
    "OriginLatOpt",
    "OriginLonOpt",
    "commit_text",
    "export_help",
    "log_rng",
    "prepare_file",
    "require_origin",
    "resolve_origin",
    "write_mission_log",
]

OriginLatOpt = Annotated[
    float | None,
    typer.Option(
        "--origin-latitude-deg",
        min=-90.0,
        max=90.0,
        help="Latitude of the local frame's origin, WGS-84 [deg], in [-90, 90]. "
        "Default: the scenario's [origin].latitude_deg (paper: none).",
    ),
]
OriginLonOpt = Annotated[
    float | None,
    typer.Option(
        "--origin-longitude-deg",
        min=-180.0,
        max=180.0,
        help="Longitude of the local frame's origin, WGS-84 [deg], in [-180, 180]. "
        "Default: the scenario's [origin].longitude_deg (paper: none).",
    ),
]

#: The options of the field-log filter (``usblkit track`` and ``usblkit live``).
SpeedSigmaOpt = Annotated[
    float, bounded("--speed-sigma-m-s", "Prior σ of each velocity component", 0, 100, "m/s")
]
DefaultSigmaOpt = Annotated[
    float,
    bounded("--default-sigma-m", "σ per axis of fixes without an accuracy field", 1e-6, 1e4, "m"),
]
ClockOffsetOpt = Annotated[
    float | None,
    bounded(
        "--clock-offset-s",
        "Added to EvoLogics device times to get UTC seconds",
        -1e10,
        1e10,
        "s",
        "default: paired to the GNSS time automatically",
        show_default=False,
    ),
]
LogOriginLatOpt = Annotated[
    float | None,
    bounded(
        "--origin-latitude-deg",
        "Latitude of the local frame's origin",
        -90,
        90,
        "deg",
        "default: the first GNSS fix",
        show_default=False,
    ),
]
LogOriginLonOpt = Annotated[
    float | None,
    bounded(
        "--origin-longitude-deg",
        "Longitude of the local frame's origin",
        -180,
        180,
        "deg",
        "default: the first GNSS fix",
        show_default=False,
    ),
]


def log_origin(latitude_deg: float | None, longitude_deg: float | None) -> Any:
    """The origin of ``--origin-latitude-deg``/``--origin-longitude-deg`` (None: the log's first
    GNSS fix)."""
    from usblkit.geodesy import GeodeticOrigin

    if (latitude_deg is None) != (longitude_deg is None):
        raise ValueError("--origin-latitude-deg and --origin-longitude-deg go together; got one")
    if latitude_deg is None or longitude_deg is None:
        return None
    return GeodeticOrigin.from_degrees(latitude_deg, longitude_deg)


ChordToleranceOpt = Annotated[
    float,
    bounded(
        "--chord-tolerance-m",
        "Largest cross-track deviation of the mission waypoints from the route",
        1e-6,
        1e3,
        "m",
    ),
]

#: ``usblkit track --format`` and ``simulate --log-format`` choices: the registered log formats
#: with a reader, and with a writer (:data:`usblkit.vocab.LOG_FORMATS`), when the CLI is built.
LogReadChoice = StrEnum("LogReadChoice", {n: n for n in readable_log_formats()})  # type: ignore[misc]
LogWriteChoice = StrEnum("LogWriteChoice", {n: n for n in writable_log_formats()})  # type: ignore[misc]
#: The default of ``usblkit track --format``.
LOG_READ_DEFAULT = LogReadChoice("nmea")


def export_help() -> str:
    """``.plan (QGroundControl mission), .waypoints or .txt (...), ...`` of the export formats."""
    parts = [
        f"{' or '.join(EXPORT_FORMATS.get(n).suffixes)} ({EXPORT_FORMATS.entry(n).description})"
        for n in EXPORT_FORMATS
    ]
    return ", ".join(parts)


def log_file_name(fmt: str) -> str:
    """The file a simulated log of ``fmt`` is written to."""
    name: str = LOG_FORMATS.get(fmt).file_name
    return name


#: UTC time of the first line of a simulated log (fixed: the same seed gives the same file).
LOG_START = dt.datetime(2026, 1, 1, 6, 0, 0, tzinfo=dt.UTC)


def resolve_origin(scenario: Any, latitude_deg: float | None, longitude_deg: float | None) -> Any:
    """The local frame's origin: the CLI's, else the scenario's ``[origin]``, else None."""
    from usblkit.geodesy import GeodeticOrigin

    if (latitude_deg is None) != (longitude_deg is None):
        raise ValueError(
            "--origin-latitude-deg and --origin-longitude-deg must be given together; got one"
        )
    if latitude_deg is not None and longitude_deg is not None:
        return GeodeticOrigin.from_degrees(latitude_deg, longitude_deg)
    return getattr(scenario, "geodetic_origin", None) if scenario is not None else None


def require_origin(origin: Any, what: str) -> Any:
    """``origin`` or a one-line error naming what needed it."""
    if origin is None:
        raise ValueError(
            f"{what} needs the local frame's origin: give [origin] latitude_deg and "
            "longitude_deg in the scenario or --origin-latitude-deg/--origin-longitude-deg"
        )
    return origin


def prepare_file(path: Path | None, *, flag: str, command: str) -> PlotTarget | None:
    """Check a single output file (``--export FILE``) before any work, as ``--plot`` is.

    The file follows the rule of :mod:`usblkit.cli._output`: an existing file is replaced only
    when the folder's manifest says usblkit wrote it and it is unchanged since.
    """
    if path is None:
        return None
    target = PlotTarget(Path(os.path.abspath(path)), flag=flag, command=command)
    target.check()
    return target


def commit_text(target: PlotTarget, text: str) -> None:
    """Write ``text`` next to the target, then move it into place (recorded in the manifest)."""
    target.write(lambda path: path.write_text(text, encoding="utf-8"))


def log_rng(seed: int) -> Any:
    """The log's own random stream under the run's seed (fix errors, drops, corruption): a
    :class:`numpy.random.Generator`."""
    import numpy as np

    from usblkit.formats.missionlog import LOG_SPAWN_KEY

    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=LOG_SPAWN_KEY))


def write_mission_log(
    folder: Path, result: Any, scenario: Any, *, origin: Any, fmt: str, seed: int
) -> list[str]:
    """Write the simulated field log and its truth table into ``folder``; return the names."""
    from usblkit.formats.logwriter import LogSettings
    from usblkit.formats.missionlog import CORRUPT_FRACTION, mission_fixes, mission_log

    array = scenario.array()
    c = array.sound_speed
    timing = scenario.usbl.timing_noise
    rng = log_rng(seed)
    fixes = mission_fixes(
        result,
        array=array,
        range_noise=0.5 * c * timing if timing > 0 else None,
        rng=rng,
    )
    settings = LogSettings(fmt, LOG_START, corrupt_fraction=CORRUPT_FRACTION, sound_speed=c)
    lines = mission_log(
        result, fixes, settings=settings, origin=origin, usv_speed=scenario.usv.speed, rng=rng
    )
    name = log_file_name(fmt)
    atomic_write_text(folder / name, "\r\n".join(lines) + "\r\n")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s", "time_utc", "target", "auv", "true_east_m", "true_north_m",
                "fix_east_m", "fix_north_m", "fix_sigma_m", "depth_m"])  # fmt: skip
    t0 = LOG_START.timestamp()
    for i in range(fixes.time.size):
        k = int(fixes.auv[i])
        tag = LOG_FORMATS.get(fmt).target.format(address=k + 1)
        fix = fixes.usv_xy[i] + fixes.offset[i]
        utc = dt.datetime.fromtimestamp(t0 + fixes.time[i], tz=dt.UTC)
        w.writerow([f"{t0 + fixes.time[i]:.3f}", utc.isoformat(timespec="milliseconds"), tag,
                    result.names[k], f"{fixes.true_xy[i, 0]:.4f}", f"{fixes.true_xy[i, 1]:.4f}",
                    f"{fix[0]:.4f}", f"{fix[1]:.4f}", f"{fixes.accuracy[i]:.4f}",
                    f"{fixes.depth[i]:.3f}"])  # fmt: skip
    atomic_write_text(folder / "mission_log_truth.csv", buf.getvalue())
    return [name, "mission_log_truth.csv"]
