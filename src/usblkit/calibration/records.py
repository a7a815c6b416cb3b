"""Calibration records: the per-ping data of a calibration run, and their CSV form.

One record per ping: the time, the GNSS antenna position, the vessel attitude reported by the
AHRS / GNSS compass, the array's measured phase differences (or the direction cosines the
processor derived from them) and the one-way travel time to the transponder. The array and
the water are described once per run (:class:`RunSetup`): frequency, spacing, the nominal
lever arm, the sound-speed profile and the noise levels that weight the least squares.

The CSV layout (docs/calibration.md) is one header row of column names with the unit in the
name, optional ``# key: value`` comment lines before it for the run set-up, and one row per
ping. Written here rather than with pandas: the format is a dozen columns of floats, the
checks (names, units, NaN, too few pings) need messages naming the column and row, and the
reader must stay free of an optional heavy dependency.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit._validation import freeze_checked
from usblkit.ocean import SoundSpeedProfile
from usblkit.profiles import csv_columns, load_profile, split_commented_csv
from usblkit.usbl import Attitude, Installation, UsblArray, array_pose

__all__ = [
    "MIN_PINGS",
    "CalibrationNoise",
    "CalibrationRecords",
    "RunSetup",
    "format_records_csv",
    "parse_records_csv",
    "read_records_csv",
]

MIN_PINGS = 10  # fewer than this cannot carry a 7-10 parameter fit with any redundancy


@dataclass(frozen=True)
class CalibrationNoise:
    """Noise of one ping's data, the weights of the least squares and of the bound.

    Attributes
    ----------
    phase : float
        Standard deviation of each phase difference [rad] (> 0).
    travel_time : float
        Standard deviation of the one-way travel time [s] (> 0).
    roll_pitch : float
        Standard deviation of the reported roll and of the reported pitch [rad].
    heading : float
        Standard deviation of the reported heading [rad].
    gnss_horizontal : float
        Standard deviation of each horizontal antenna coordinate [m].
    gnss_vertical : float
        Standard deviation of the antenna's vertical coordinate [m].
    """

    phase: float = 0.01
    travel_time: float = 2.0e-5
    roll_pitch: float = math.radians(0.02)
    heading: float = math.radians(0.05)
    gnss_horizontal: float = 0.02
    gnss_vertical: float = 0.04

    def __post_init__(self) -> None:
        positive, nonnegative = {"lo": 0.0, "lo_open": True}, {"lo": 0.0}
        checks = {"phase": positive, "travel_time": positive}
        checks |= dict.fromkeys(
            ("roll_pitch", "heading", "gnss_horizontal", "gnss_vertical"), nonnegative
        )
        freeze_checked(self, checks, prefix="noise.")


@dataclass(frozen=True)
class RunSetup:
    """What is known of the array and the water for a whole run.

    Attributes
    ----------
    frequency : float
        Signal frequency f [Hz].
    spacing : float
        Element-pair spacing d [m] (< half a wavelength at the array).
    profile : SoundSpeedProfile
        The sound-speed profile the processor believes (the scale factor is estimated on it).
    lever_arm : tuple of float
        Nominal lever arm antenna -> array, body frame (forward, port, up) [m].
    noise : CalibrationNoise
    transponder_depth : float or None
        Known transponder depth [m] (used when the depth is not solved for).
    """

    frequency: float
    spacing: float
    profile: SoundSpeedProfile
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise: CalibrationNoise = field(default_factory=CalibrationNoise)
    transponder_depth: float | None = None

    def __post_init__(self) -> None:
        freeze_checked(self, dict.fromkeys(("frequency", "spacing"), {"lo": 0.0, "lo_open": True}))
        lever = np.asarray(self.lever_arm, dtype=float)
        if lever.shape != (3,) or not np.all(np.isfinite(lever)):
            raise ValueError(f"lever_arm must be 3 finite numbers [m]; got {self.lever_arm!r}")
        object.__setattr__(self, "lever_arm", tuple(float(x) for x in lever))
        if self.transponder_depth is not None:
            z = float(self.transponder_depth)
            if not (math.isfinite(z) and z > 0.0):
                raise ValueError(f"transponder_depth must be in (0, inf) m; got {z:g}")
            object.__setattr__(self, "transponder_depth", z)

    @property
    def array(self) -> UsblArray:
        """The array (f, d) with the profile's surface speed as its nominal c.

        The models at sea take c at the array's depth from the profile
        (:meth:`UsblArray.wavenumber_spacing_at`), not the nominal c.
        """
        return UsblArray(self.frequency, self.spacing, float(self.profile.speed_at(0.0)))


@dataclass(frozen=True)
class CalibrationRecords:
    """The pings of one calibration run (N pings), SI and radians.

    Attributes
    ----------
    time : ndarray, (N,)
        Ping time [s] (from any origin).
    antenna : ndarray, (N, 3)
        Reported GNSS antenna (east, north, depth) [m]; depth negative above the water.
    attitude : ndarray, (N, 3)
        Reported (roll, pitch, heading) [rad], conventions of :mod:`usblkit.usbl`.
    phase_differences : ndarray, (N, 2)
        Measured (Delta phi_x, Delta phi_y) in the array frame [rad].
    travel_time : ndarray, (N,)
        One-way travel time T [s] (round trip minus the turnaround delay, halved).
    setup : RunSetup
    """

    time: FloatArray
    antenna: FloatArray
    attitude: FloatArray
    phase_differences: FloatArray
    travel_time: FloatArray
    setup: RunSetup

    def __post_init__(self) -> None:
        shapes = {
            "time": (-1,),
            "antenna": (-1, 3),
            "attitude": (-1, 3),
            "phase_differences": (-1, 2),
            "travel_time": (-1,),
        }
        n = None
        for name, shape in shapes.items():
            a = np.array(getattr(self, name), dtype=float)
            if a.ndim != len(shape) or a.shape[1:] != shape[1:]:
                raise ValueError(
                    f"records.{name} must have shape (N, ...{shape[1:]}); got {a.shape}"
                )
            n = a.shape[0] if n is None else n
            if a.shape[0] != n:
                raise ValueError(f"records.{name} has {a.shape[0]} pings, expected {n}")
            bad = ~np.isfinite(a)
            if np.any(bad):
                row = int(np.argwhere(bad)[0][0])
                raise ValueError(f"records.{name}: ping {row + 1} is not finite ({a[row]!r})")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if n is None or n < MIN_PINGS:
            raise ValueError(f"records: need at least {MIN_PINGS} pings; got {n}")
        if np.any(self.travel_time <= 0.0):
            row = int(np.argmax(self.travel_time <= 0.0))
            raise ValueError(
                f"records.travel_time must be in (0, inf) s; ping {row + 1} has "
                f"{self.travel_time[row]:g}"
            )
        if not isinstance(self.setup, RunSetup):
            raise ValueError(f"records.setup must be a RunSetup; got {type(self.setup).__name__}")

    @property
    def n_pings(self) -> int:
        """Number of pings N."""
        return int(self.time.shape[0])

    def subset(self, index: Any) -> CalibrationRecords:
        """The records at ``index`` (a slice, a mask or integer indices)."""
        return replace(
            self,
            time=self.time[index],
            antenna=self.antenna[index],
            attitude=self.attitude[index],
            phase_differences=self.phase_differences[index],
            travel_time=self.travel_time[index],
        )


# ------------------------------------------------------------------------------------------
# CSV
# ------------------------------------------------------------------------------------------
_ANGLE_COLUMNS = ("roll", "pitch")
#: heading columns: counter-clockwise from east (the project's) or clockwise from north (a
#: gyro compass, a course); the name says which, one of them per file
_HEADING_CCW = ("heading_rad", "heading_deg")
_HEADING_CW = ("gyro_heading_deg", "course_deg")
_REQUIRED = ("antenna_east_m", "antenna_north_m", "antenna_depth_m", "travel_time_s")
_META_FLOATS = {
    "frequency_hz": "frequency",
    "spacing_m": "spacing",
    "transponder_depth_m": "transponder_depth",
}
_NOISE_KEYS = {
    "phase_noise_rad": ("phase", 1.0),
    "travel_time_noise_s": ("travel_time", 1.0),
    "roll_pitch_noise_deg": ("roll_pitch", math.pi / 180.0),
    "heading_noise_deg": ("heading", math.pi / 180.0),
    "gnss_horizontal_noise_m": ("gnss_horizontal", 1.0),
    "gnss_vertical_noise_m": ("gnss_vertical", 1.0),
}


def _parse_time(values: list[str], source: str) -> FloatArray:
    """``time_s`` numbers, or ISO 8601 stamps -> seconds since the first."""
    try:
        return np.array([float(v) for v in values])
    except ValueError:
        pass
    out = []
    for n, v in enumerate(values, start=1):
        try:
            out.append(datetime.fromisoformat(v.replace("Z", "+00:00")).timestamp())
        except ValueError:
            raise ValueError(
                f"{source}: column 'time', data row {n}: {v!r} is neither seconds nor ISO 8601"
            ) from None
    t = np.array(out)
    return t - t[0]


def _columns(body: list[str], source: str) -> dict[str, list[str]]:
    cols = csv_columns(body, source)
    rows = len(next(iter(cols.values()), []))
    if rows < MIN_PINGS:
        raise ValueError(f"{source}: need at least {MIN_PINGS} pings (data rows); got {rows}")
    return cols


def _numbers(cols: dict[str, list[str]], name: str, source: str) -> FloatArray:
    if name not in cols:
        raise ValueError(f"{source}: missing column {name!r} (have {', '.join(cols)})")
    out = np.empty(len(cols[name]))
    for n, v in enumerate(cols[name]):
        try:
            out[n] = float(v)
        except ValueError:
            raise ValueError(
                f"{source}: column {name!r}, data row {n + 1}: {v!r} is not a number"
            ) from None
        if not math.isfinite(out[n]):
            raise ValueError(f"{source}: column {name!r}, data row {n + 1}: {v!r} is not finite")
    return out


#: Largest reported roll and pitch [deg] of a record (a vessel that rolls further is not
#: running a calibration; the scenario's wave motion has the same bound).
MAX_TILT_DEG = 45.0


def _angle(cols: dict[str, list[str]], name: str, source: str) -> FloatArray:
    """Roll or pitch in radians, range-checked in the file's own unit."""
    for unit, to_rad, bound in (("rad", 1.0, math.radians(MAX_TILT_DEG)),
                                ("deg", math.pi / 180.0, MAX_TILT_DEG)):  # fmt: skip
        column = f"{name}_{unit}"
        if column not in cols:
            continue
        values = _numbers(cols, column, source)
        bad = np.flatnonzero(np.abs(values) > bound)
        if bad.size:
            n = int(bad[0])
            raise ValueError(
                f"{source}: column {column!r}, data row {n + 1}: {cols[column][n]} is "
                f"outside [{-bound:.6g}, {bound:.6g}] {unit}"
            )
        return values * to_rad
    raise ValueError(
        f"{source}: missing column '{name}_rad' or '{name}_deg' (have {', '.join(cols)})"
    )


def _check_array_in_water(
    setup: RunSetup, antenna: FloatArray, attitude: FloatArray, source: str
) -> None:
    """The array of every ping (antenna + lever arm) inside the profile's depths, else a line
    naming the row."""
    pose = array_pose(
        antenna,
        attitude=Attitude(roll=attitude[:, 0], pitch=attitude[:, 1], heading=attitude[:, 2]),
        installation=Installation(lever_arm=setup.lever_arm),
    )
    z = pose.position[:, 2]
    top, bottom = float(setup.profile.depth[0]), float(setup.profile.depth[-1])
    bad = np.flatnonzero((z < top) | (z > bottom))
    if bad.size:
        n = int(bad[0])
        raise ValueError(
            f"{source}: data row {n + 1}: the array (antenna_depth_m {antenna[n, 2]:g} m and "
            f"the lever arm) is at {z[n]:.3g} m depth, outside the sound-speed profile "
            f"{setup.profile.name!r} ({top:g}-{bottom:g} m)"
        )


def _heading(cols: dict[str, list[str]], source: str) -> FloatArray:
    """The heading [rad, CCW from east] from whichever heading column the file has."""
    given = [c for c in (*_HEADING_CCW, *_HEADING_CW) if c in cols]
    if len(given) > 1:
        raise ValueError(
            f"{source}: columns {' and '.join(map(repr, given))} both give the heading; keep one "
            "(heading_rad/heading_deg: counter-clockwise from east; gyro_heading_deg/course_deg: "
            "clockwise from north)"
        )
    if not given:
        names = ", ".join(map(repr, (*_HEADING_CCW, *_HEADING_CW)))
        raise ValueError(f"{source}: missing a heading column, one of {names} "
                         f"(have {', '.join(cols)})")  # fmt: skip
    name = given[0]
    values = _numbers(cols, name, source)
    if name in _HEADING_CW:
        return np.radians(90.0 - values)  # compass (clockwise from north) -> CCW from east
    return values if name.endswith("_rad") else np.radians(values)


def _setup(meta: dict[str, str], source: str, profile: SoundSpeedProfile | None) -> RunSetup:
    def num(key: str) -> float:
        try:
            return float(meta[key])
        except ValueError:
            raise ValueError(f"{source}: comment {key}: {meta[key]!r} is not a number") from None

    kw: dict[str, Any] = {}
    for key, attr in _META_FLOATS.items():
        if key in meta:
            kw[attr] = num(key)
    for key in ("frequency_hz", "spacing_m"):
        if key not in meta:
            raise ValueError(f"{source}: the array is needed: a '# {key}: ...' comment line")
    if "lever_arm_m" in meta:
        try:
            kw["lever_arm"] = tuple(float(x) for x in meta["lever_arm_m"].split(","))
        except ValueError:
            raise ValueError(
                f"{source}: comment lever_arm_m: {meta['lever_arm_m']!r} is not 3 numbers"
            ) from None
    noise = {attr: num(key) * scale for key, (attr, scale) in _NOISE_KEYS.items() if key in meta}
    kw["noise"] = CalibrationNoise(**noise)
    if profile is None:
        if "profile" not in meta:
            raise ValueError(f"{source}: the water is needed: a '# profile: ...' comment line")
        profile = load_profile(meta["profile"])
    try:
        return RunSetup(profile=profile, **kw)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def parse_records_csv(
    text: str, *, source: str = "records", profile: SoundSpeedProfile | None = None
) -> CalibrationRecords:
    """Calibration records from CSV text (layout in docs/calibration.md).

    Columns: ``time_s`` (seconds) or ``time`` (ISO 8601); ``antenna_east_m``,
    ``antenna_north_m``, ``antenna_depth_m``; ``roll_rad|roll_deg``, ``pitch_rad|pitch_deg``,
    one heading column: ``heading_rad|heading_deg`` (counter-clockwise from east) or
    ``gyro_heading_deg|course_deg`` (clockwise from north, as a gyro compass); either
    ``phase_x_rad`` and ``phase_y_rad`` or ``dcos_x`` and
    ``dcos_y`` (direction cosines, converted with K at the array of the nominal profile);
    ``travel_time_s`` (one-way). Comments: ``frequency_hz``, ``spacing_m``, ``profile``
    (a name or a CSV path, unless ``profile`` is passed), optional ``lever_arm_m`` (three
    numbers, body forward, port, up), ``transponder_depth_m`` and the noise keys of
    :data:`_NOISE_KEYS`.

    Raises
    ------
    ValueError
        Naming the column, the row and the value: a missing column, a field that is not a
        finite number, fewer than :data:`MIN_PINGS` pings.
    """
    meta, body = split_commented_csv(text)
    cols = _columns(body, source)
    setup = _setup(meta, source, profile)
    if "time_s" in cols:
        time = _numbers(cols, "time_s", source)
    elif "time" in cols:
        time = _parse_time(cols["time"], source)
    else:
        raise ValueError(f"{source}: missing column 'time_s' or 'time' (have {', '.join(cols)})")
    ant = np.stack([_numbers(cols, c, source) for c in _REQUIRED[:3]], axis=-1)
    att = np.stack([*(_angle(cols, c, source) for c in _ANGLE_COLUMNS), _heading(cols, source)], -1)
    _check_array_in_water(setup, ant, att, source)
    if "phase_x_rad" in cols or "phase_y_rad" in cols:
        dphi = np.stack([_numbers(cols, c, source) for c in ("phase_x_rad", "phase_y_rad")], -1)
    elif "dcos_x" in cols or "dcos_y" in cols:
        a = np.stack([_numbers(cols, c, source) for c in ("dcos_x", "dcos_y")], axis=-1)
        dphi = a * _nominal_wavenumber(setup, ant, att)[:, None]
    else:
        raise ValueError(
            f"{source}: missing columns 'phase_x_rad', 'phase_y_rad' (or 'dcos_x', 'dcos_y'); "
            f"have {', '.join(cols)}"
        )
    try:
        return CalibrationRecords(
            time=time,
            antenna=ant,
            attitude=att,
            phase_differences=dphi,
            travel_time=_numbers(cols, "travel_time_s", source),
            setup=setup,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _nominal_wavenumber(setup: RunSetup, antenna: FloatArray, attitude: FloatArray) -> FloatArray:
    """K = 2 pi f d / c(z_array) with the nominal lever arm [rad], (N,)."""
    pose = array_pose(
        antenna,
        attitude=Attitude(roll=attitude[:, 0], pitch=attitude[:, 1], heading=attitude[:, 2]),
        installation=Installation(lever_arm=setup.lever_arm),
    )
    return setup.array.wavenumber_spacing_at(setup.profile.speed_at(pose.position[:, 2]))


def read_records_csv(
    path: str | Path, *, profile: SoundSpeedProfile | None = None
) -> CalibrationRecords:
    """Read a calibration records CSV file (:func:`parse_records_csv`)."""
    p = Path(path)
    return parse_records_csv(p.read_text(encoding="utf-8"), source=str(p), profile=profile)


def format_records_csv(records: CalibrationRecords, *, profile_spec: str) -> str:
    """CSV text of ``records`` in the layout :func:`parse_records_csv` reads.

    Parameters
    ----------
    records : CalibrationRecords
    profile_spec : str
        How a reader finds the profile (a name for :func:`usblkit.profiles.load_profile`).
    """
    s = records.setup
    n = s.noise
    lines = [
        "# usblkit calibration records (docs/calibration.md)",
        f"# frequency_hz: {s.frequency!r}",
        f"# spacing_m: {s.spacing!r}",
        f"# profile: {profile_spec}",
        f"# lever_arm_m: {','.join(repr(v) for v in s.lever_arm)}",
        f"# phase_noise_rad: {n.phase!r}",
        f"# travel_time_noise_s: {n.travel_time!r}",
        f"# roll_pitch_noise_deg: {math.degrees(n.roll_pitch)!r}",
        f"# heading_noise_deg: {math.degrees(n.heading)!r}",
        f"# gnss_horizontal_noise_m: {n.gnss_horizontal!r}",
        f"# gnss_vertical_noise_m: {n.gnss_vertical!r}",
    ]
    if s.transponder_depth is not None:
        lines.append(f"# transponder_depth_m: {s.transponder_depth!r}")
    header = ["time_s", *_REQUIRED[:3], "roll_rad", "pitch_rad", "heading_rad"]
    header += ["phase_x_rad", "phase_y_rad", "travel_time_s"]
    data = np.column_stack(
        [records.time, records.antenna, records.attitude, records.phase_differences,
         records.travel_time]
    )  # fmt: skip
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[repr(float(v)) for v in row] for row in data])
    return "\n".join(lines) + "\n" + buf.getvalue()
