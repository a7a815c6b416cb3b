"""Reading sound-speed profiles: CSV tables, CTD casts and the named profiles shipped as data.

The edge between files and :class:`usblkit.ocean.SoundSpeedProfile` (the model stays free of
I/O). Two CSV layouts, both with one header row of column names and optional ``#`` comment
lines before it:

- a (depth, speed) table: columns ``depth_m`` and ``speed_m_s``;
- a CTD cast: ``pressure_dbar`` or ``depth_m``, ``temperature_degC`` (in-situ, ITS-90) and
  ``practical_salinity`` (PSS-78), with the cast position in comment lines
  ``# latitude_deg: 59.0`` and ``# longitude_deg: 20.0`` (or passed as arguments).

A third layout is Sea-Bird's ``.cnv`` (:func:`read_cnv`): a header of ``*`` lines (the
instrument's, with the NMEA position) and ``#`` lines (``# name i = short: long [unit]`` for
each column, ``# bad_flag = ...``, ``# file_type = ascii``) ended by ``*END*``, then one scan
per line in columns of 11 characters [4]. The cast is read as Sea-Bird's own processing chain
would leave it for a sound-speed profile: the downcast (up to the deepest scan), pressure
reversals removed (a scan is kept only if it is deeper than every earlier one: the ship's heave
on the wire), bins of 1 dbar averaged (``bin_size_dbar``), practical salinity from
conductivity, temperature and pressure (``gsw.SP_from_C``, PSS-78) when the file has no
salinity column, temperatures on ITS-68 converted to ITS-90 (T90 = T68 / 1.00024).

Why not a library: ``ctd`` (python-ctd) reads .cnv into pandas and needs pandas, pandas-flavor
and chardet at run time (none of them a dependency of usblkit), and its ``press_check`` loops
in Python over every reversal, masking later scans (the raw SBE 9 test cast of python-ctd has
28,663 reversals in 71,325 scans); ``seabird`` 0.12 (its last release, 2023) took 8.2 s on that
cast here and renames columns by rules that differ between files (t068C -> "temperature",
t090C -> "TEMP", tv290C kept), so the Sea-Bird names would still have to be known. The header
format is small and documented, and the processing above is a few array operations.

Named profiles (:func:`load_profile`) are the sources of the registry
:data:`usblkit.vocab.PROFILE_SOURCES`: ``munk`` (canonical, 0-5000 m every 10 m),
``baltic-ctd`` (a shallow-water cast shipped in ``usblkit/data``, its source in the file) and
``isovelocity-<c>`` (e.g. ``isovelocity-1500``). Their loaders are the ``*_source`` functions
below; a new source is a loader and one ``PROFILE_SOURCES.add`` (docs/architecture.md).

References
----------
[4] Sea-Bird Scientific, SBE Data Processing manual (Seasoft V2), "Data Conversion" and the
    .cnv file format (header, ``# name``/``# span``/``# bad_flag`` lines, ``*END*``).
"""

from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from usblkit.ocean import SoundSpeedProfile
from usblkit.registry import Entry, load
from usblkit.vocab import PROFILE_FILES, PROFILE_SOURCES, ProfileFile, profile_spellings

__all__ = [
    "CnvCast",
    "baltic_ctd_source",
    "describe_profile",
    "parse_cnv",
    "read_cnv",
    "isovelocity_source",
    "load_profile",
    "munk_source",
    "parse_ctd_csv",
    "parse_profile_csv",
    "read_ctd_csv",
    "read_profile_csv",
    "resolve_profile_path",
]


def split_commented_csv(text: str) -> tuple[dict[str, str], list[str]]:
    """``# key: value`` comment lines as a metadata dict, and the other non-blank lines.

    The header convention of every CSV this package reads (profiles, CTD casts, calibration
    records).
    """
    meta: dict[str, str] = {}
    body: list[str] = []
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, sep, value = stripped[1:].partition(":")
            if sep:
                meta[key.strip()] = value.strip()
            continue
        body.append(stripped)
    return meta, body


def csv_columns(body: list[str], source: str, *, min_rows: int = 0) -> dict[str, list[str]]:
    """The columns of a CSV table (the ``body`` of :func:`split_commented_csv`) by header name,
    as stripped strings: one header row of distinct names, then data rows of as many fields.

    ``ValueError`` names ``source`` and the row: no header, duplicate names, a row of the wrong
    length, fewer than ``min_rows`` data rows.
    """
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    if len(rows) - 1 < min_rows:
        raise ValueError(f"{source}: needs a header row and at least {min_rows} data rows")
    if not rows:
        raise ValueError(f"{source}: no header row")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise ValueError(f"{source}: duplicate column names in {header}")
    cols: dict[str, list[str]] = {h: [] for h in header}
    for n, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise ValueError(
                f"{source}: data row {n} has {len(row)} fields, expected {len(header)}"
            )
        for h, v in zip(header, row, strict=True):
            cols[h].append(v.strip())
    return cols


def _table(text: str, source: str) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    meta, body = split_commented_csv(text)
    cols = csv_columns(body, source, min_rows=2)
    columns: dict[str, list[float]] = {h: [] for h in cols}
    for n, row in enumerate(zip(*cols.values(), strict=True), start=1):
        for h, v in zip(cols, row, strict=True):
            try:
                columns[h].append(float(v))
            except ValueError:
                raise ValueError(
                    f"{source}: column {h!r}, data row {n}: {v!r} is not a number"
                ) from None
    return meta, {h: np.array(v) for h, v in columns.items()}


def _need(columns: dict[str, np.ndarray], name: str, source: str) -> np.ndarray:
    if name not in columns:
        raise ValueError(f"{source}: missing column {name!r} (have {', '.join(columns)})")
    return columns[name]


def parse_profile_csv(text: str, *, source: str = "profile", name: str = "") -> SoundSpeedProfile:
    """A (depth_m, speed_m_s) CSV table as text -> :class:`SoundSpeedProfile`."""
    _, cols = _table(text, source)
    depth, speed = _need(cols, "depth_m", source), _need(cols, "speed_m_s", source)
    try:
        return SoundSpeedProfile(depth=depth, speed=speed, name=name or source)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def parse_ctd_csv(
    text: str,
    *,
    source: str = "ctd",
    latitude: float | None = None,
    longitude: float | None = None,
    name: str = "",
) -> SoundSpeedProfile:
    """A CTD cast CSV as text -> :class:`SoundSpeedProfile` through TEOS-10 (``from_ctd``)."""
    meta, cols = _table(text, source)
    pos = {}
    for key, given in (("latitude_deg", latitude), ("longitude_deg", longitude)):
        if given is not None:
            pos[key] = float(given)
        elif key in meta:
            try:
                pos[key] = float(meta[key])
            except ValueError:
                raise ValueError(
                    f"{source}: comment {key}: {meta[key]!r} is not a number"
                ) from None
        else:
            raise ValueError(f"{source}: the cast position is needed: a '# {key}: ...' line")
    has_p, has_z = "pressure_dbar" in cols, "depth_m" in cols
    if has_p == has_z:
        raise ValueError(f"{source}: needs exactly one of the columns 'pressure_dbar', 'depth_m'")
    try:
        return SoundSpeedProfile.from_ctd(
            pressure=cols["pressure_dbar"] if has_p else None,
            depth=cols["depth_m"] if has_z else None,
            temperature=_need(cols, "temperature_degC", source),
            practical_salinity=_need(cols, "practical_salinity", source),
            latitude=pos["latitude_deg"],
            longitude=pos["longitude_deg"],
            name=name or source,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def read_profile_csv(path: str | Path) -> SoundSpeedProfile:
    """Read a (depth_m, speed_m_s) CSV file."""
    p = Path(path)
    return parse_profile_csv(p.read_text(encoding="utf-8"), source=str(p), name=p.stem)


def read_ctd_csv(
    path: str | Path, *, latitude: float | None = None, longitude: float | None = None
) -> SoundSpeedProfile:
    """Read a CTD cast CSV file (columns and position as in the module docstring)."""
    p = Path(path)
    return parse_ctd_csv(
        p.read_text(encoding="utf-8"),
        source=str(p),
        latitude=latitude,
        longitude=longitude,
        name=p.stem,
    )


def munk_source(argument: str) -> SoundSpeedProfile:
    """``munk``: :meth:`SoundSpeedProfile.munk` (no argument)."""
    return SoundSpeedProfile.munk()


def baltic_ctd_source(argument: str) -> SoundSpeedProfile:
    """``baltic-ctd``: the CTD cast ``usblkit/data/baltic-ctd.csv`` (no argument)."""
    text = resources.files("usblkit").joinpath("data", "baltic-ctd.csv").read_text(encoding="utf-8")
    return parse_ctd_csv(text, source="baltic-ctd", name="baltic-ctd")


def isovelocity_source(argument: str) -> SoundSpeedProfile:
    """``isovelocity-<c>``: :meth:`SoundSpeedProfile.isovelocity` at c [m/s]."""
    try:
        c = float(argument)
    except ValueError:
        raise ValueError("expected isovelocity-<speed in m/s>") from None
    return SoundSpeedProfile.isovelocity(c)


def _source(key: str) -> tuple[str, str] | None:
    """(name, argument) of the registered source ``key`` is written as, else None."""
    if key in PROFILE_SOURCES and not PROFILE_SOURCES.get(key).argument:
        return key, ""
    for name in PROFILE_SOURCES:
        if PROFILE_SOURCES.get(name).argument and key.startswith(name + "-"):
            return name, key.removeprefix(name + "-")
    return None


def resolve_profile_path(spec: str, base_dir: str | os.PathLike[str]) -> str:
    """``spec`` with a relative CSV path made relative to ``base_dir`` (the folder of the
    scenario file that names it, as a sweep spec's scenario path is); a named profile or an
    absolute path unchanged."""
    key = spec.strip()
    if not key or _source(key) is not None or Path(key).is_absolute():
        return spec
    return os.path.join(os.path.abspath(base_dir), key)


def load_profile(spec: str) -> SoundSpeedProfile:
    """A named profile (:data:`usblkit.vocab.PROFILE_SOURCES`: ``munk``, ``baltic-ctd``,
    ``isovelocity-1500``, ...) or a CSV file path.

    A file is read by the first layout of :data:`usblkit.vocab.PROFILE_FILES` whose marker it
    holds (those without a marker last): a CTD cast if it has a ``temperature_degC`` column,
    else a (depth, speed) table.
    """
    key = spec.strip()
    found = _source(key)
    if found is not None:
        name, argument = found
        loader = load(PROFILE_SOURCES.get(name).loader)
        try:
            profile: SoundSpeedProfile = loader(argument)
        except ValueError as exc:
            raise ValueError(f"profile {spec!r}: {exc}") from None
        return profile
    path, text, layout = _profile_file(spec)
    parsed: SoundSpeedProfile = load(PROFILE_FILES.get(layout).parser)(
        text, source=str(path), name=path.stem
    )
    return parsed


def _profile_file(spec: str) -> tuple[Path, str, str]:
    """(path, text, layout name) of a profile file: the first layout of
    :data:`usblkit.vocab.PROFILE_FILES` whose marker the text holds, the catch-alls last."""
    path = Path(spec.strip())
    if not path.is_file():
        raise ValueError(
            f"profile {spec!r}: not a named profile ({', '.join(profile_spellings())}) nor a file"
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"profile {spec!r}: cannot be read ({exc.strerror})") from None
    # Sea-Bird headers may hold Latin-1 bytes (sigma-é00): undecodable bytes are replaced
    text = raw.decode("utf-8", errors="replace")
    layouts = sorted(PROFILE_FILES.entries(), key=lambda e: not _marker(e))  # catch-alls last
    for entry in layouts:
        if _marker(entry) in text:
            return path, text, entry.name
    raise ValueError(f"profile {spec!r}: no file layout matches ({', '.join(PROFILE_FILES)})")


def _marker(entry: Entry[ProfileFile]) -> str:
    value: ProfileFile = load(entry.value)
    return value.marker


def describe_profile(spec: str) -> tuple[SoundSpeedProfile, list[tuple[str, str]]]:
    """A profile (:func:`load_profile`) and what was read, as (label, value) rows."""
    profile = load_profile(spec)
    if _source(spec.strip()) is not None:
        return profile, [("source", f"named profile {spec.strip()!r}"), *profile_summary(profile)]
    path, text, layout = _profile_file(spec)
    entry = PROFILE_FILES.get(layout)
    rows = [("file", str(path)), ("layout", f"{layout}: {PROFILE_FILES.entry(layout).description}")]
    if entry.describe is not None:
        return profile, rows + list(load(entry.describe)(text, source=str(path)))
    return profile, rows + profile_summary(profile)


# ------------------------------------------------------------------------------------------
# Sea-Bird .cnv
# ------------------------------------------------------------------------------------------

#: Sea-Bird short names, preferred first (primary sensors before secondary ones)
_CNV_PRESSURE = ("prDM", "prdM", "prSM", "prM", "prE", "pr50M", "pr50M1", "prDE", "pr")
_CNV_DEPTH = ("depSM", "depSF", "depFM", "depFF")
_CNV_TEMPERATURE_90 = ("t090C", "t090", "tv290C", "t190C", "t4990C", "t3890C")
_CNV_TEMPERATURE_68 = ("t068C", "t068", "t168C", "tv268C")
_CNV_SALINITY = ("sal00", "sal11")
#: conductivity columns and their factor to mS/cm (gsw's unit)
_CNV_CONDUCTIVITY = {"c0S/m": 10.0, "c0mS/cm": 1.0, "c0uS/cm": 1e-3, "c1S/m": 10.0,
                     "c1mS/cm": 1.0, "c1uS/cm": 1e-3}  # fmt: skip
_NMEA = re.compile(r"^\*\s*NMEA\s+(Latitude|Longitude)\s*=\s*(\d+)\s+([\d.]+)\s*([NSEW])\s*$")
#: a header-form entry typed in Seasave: ``** Latitude: 39 16.23 N`` or ``** Latitude: -17.9785``
_USER = re.compile(
    r"^\*\*\s*(Latitude|Longitude)\s*[:=]\s*(-?\d+(?:\.\d*)?)(?:\s+([\d.]+))?\s*([NSEW])?\s*$",
    re.IGNORECASE,
)


@dataclass(frozen=True)
class CnvCast:
    """A Sea-Bird cast as read by :func:`read_cnv`: the profile and how it was made.

    Attributes
    ----------
    profile : SoundSpeedProfile
    instrument : str
        The header's first line (``Sea-Bird SBE 9 Data File:``).
    latitude, longitude : float
        Cast position [degrees] and where it came from (``position_source``).
    columns : dict
        The Sea-Bird column used for each quantity (pressure, temperature, salinity or
        conductivity).
    scans, downcast_scans, reversals, kept_scans, bins : int
        Scans in the file, in the downcast, downcast scans removed as pressure reversals (not
        deeper than an earlier scan), scans kept, bins.
    reversals_in_file : int
        Scans shallower than the one before them, in the whole file.
    salinity_from_conductivity : bool
        True when practical salinity was computed from conductivity (gsw.SP_from_C).
    bin_size : float
        Bin width [dbar] (0: not binned).
    """

    profile: SoundSpeedProfile
    instrument: str
    latitude: float
    longitude: float
    position_source: str
    columns: dict[str, str] = field(default_factory=dict)
    scans: int = 0
    downcast_scans: int = 0
    reversals: int = 0
    kept_scans: int = 0
    bins: int = 0
    salinity_from_conductivity: bool = False
    bin_size: float = 1.0
    reversals_in_file: int = 0

    def summary(self) -> list[tuple[str, str]]:
        """(label, value) rows for ``usblkit profile show``."""
        p = self.profile
        rows = [
            ("format", "Sea-Bird .cnv: " + self.instrument),
            ("position", f"{self.latitude:.5f}°, {self.longitude:.5f}° ({self.position_source})"),
            ("columns", ", ".join(f"{k} = {v}" for k, v in self.columns.items())),
            ("scans", f"{self.scans} in the file, {self.downcast_scans} in the downcast"),
            (
                "pressure reversals",
                f"{self.reversals_in_file} in the file; {self.reversals} "
                "downcast scans removed (not deeper than an earlier scan)",
            ),  # fmt: skip
            (
                "salinity",
                "from conductivity (gsw.SP_from_C)"
                if self.salinity_from_conductivity
                else "from the file",
            ),  # fmt: skip
            ("bins", f"{self.bins} of {self.bin_size:g} dbar" if self.bin_size else "not binned"),
        ]
        return rows + profile_summary(p)


def profile_summary(profile: SoundSpeedProfile) -> list[tuple[str, str]]:
    """(label, value) rows of a profile for ``usblkit profile show``."""
    z, c = profile.depth, profile.speed
    i_min = int(np.argmin(c))
    return [
        ("depth", f"{z[0]:g} to {z[-1]:g} m, {z.size} nodes"),
        ("sound speed", f"{c.min():.2f} to {c.max():.2f} m/s (minimum at {z[i_min]:g} m)"),
        ("at the surface", f"{c[0]:.2f} m/s"),
    ]


def _cnv_error(source: str, what: str) -> ValueError:
    return ValueError(f"{source}: not a readable Sea-Bird .cnv file: {what}")


def _cnv_header(lines: list[str], source: str) -> tuple[int, dict[int, str], dict[str, str]]:
    """(index of *END*, column names by index, other ``# key = value`` entries)."""
    end = next((i for i, ln in enumerate(lines) if ln.strip() == "*END*"), None)
    if end is None:
        raise _cnv_error(source, "no '*END*' line ends the header")
    names: dict[int, str] = {}
    meta: dict[str, str] = {}
    for ln in lines[:end]:
        if not ln.startswith("#"):
            continue
        key, sep, value = ln[1:].partition("=")
        if not sep:
            continue
        key = key.strip()
        if key.startswith("name "):
            try:
                names[int(key[5:])] = value.split(":", 1)[0].strip()
            except ValueError:
                raise _cnv_error(source, f"header line {ln.strip()!r}") from None
        else:
            meta.setdefault(key, value.strip())
    if not names:
        raise _cnv_error(source, "no '# name N = ...' column lines in the header")
    if meta.get("file_type", "ascii").lower() != "ascii":
        raise _cnv_error(source, f"file_type = {meta['file_type']} (only ascii files are read)")
    return end, names, meta


def _cnv_table(lines: list[str], n: int, source: str, end: int) -> np.ndarray:
    """The scans as an (N, n) float array (whitespace-separated, else 11-character fields)."""
    body = [ln for ln in lines if ln.strip()]
    if not body:
        raise _cnv_error(source, "no data lines after '*END*'")
    try:
        flat = np.array(" ".join(body).split(), dtype=float)
    except ValueError:
        flat = np.empty(0)
    if flat.size == len(body) * n:
        return flat.reshape(len(body), n)
    rows = []
    for k, ln in enumerate(body):
        fields = ln.split()
        if len(fields) != n:  # numbers that ran together: Sea-Bird's fixed 11-character columns
            fields = [ln[i : i + 11] for i in range(0, 11 * n, 11)]
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            raise _cnv_error(
                source, f"line {end + 2 + k}: expected {n} numbers, got {ln.strip()[:60]!r}"
            ) from None
    return np.array(rows)


def _cnv_position(
    lines: list[str], cols: dict[str, np.ndarray], source: str
) -> tuple[float | None, float | None, str]:
    found: dict[str, float] = {}
    for ln in lines:
        m = _NMEA.match(ln.strip())
        if m:
            deg = float(m.group(2)) + float(m.group(3)) / 60.0
            found[m.group(1)] = -deg if m.group(4) in "SW" else deg
    if "Latitude" in found and "Longitude" in found:
        return found["Latitude"], found["Longitude"], "NMEA header"
    typed: dict[str, float] = {}
    for ln in lines:
        m = _USER.match(ln.strip())
        if m:
            deg = abs(float(m.group(2))) + (float(m.group(3)) / 60.0 if m.group(3) else 0.0)
            south = (m.group(4) or "").upper() in ("S", "W") or m.group(2).startswith("-")
            typed[m.group(1).capitalize()] = -deg if south else deg
    if "Latitude" in typed and "Longitude" in typed:
        return typed["Latitude"], typed["Longitude"], "'** Latitude/Longitude' header lines"
    if "latitude" in cols and "longitude" in cols:
        lat, lon = cols["latitude"], cols["longitude"]
        ok = np.isfinite(lat) & np.isfinite(lon)
        if ok.any():
            return (
                float(np.median(lat[ok])),
                float(np.median(lon[ok])),
                "latitude/longitude columns",
            )
    return None, None, ""


def _first(cols: dict[str, np.ndarray], names: tuple[str, ...]) -> str | None:
    return next((n for n in names if n in cols), None)


def read_cnv(
    text: str,
    *,
    source: str = "cnv",
    name: str = "",
    latitude: float | None = None,
    longitude: float | None = None,
    bin_size_dbar: float = 1.0,
) -> CnvCast:
    """A Sea-Bird .cnv cast as text -> :class:`CnvCast` (module docstring: what is done).

    Parameters
    ----------
    text : str
        The file's content.
    source, name : str
        For messages, and the profile's name.
    latitude, longitude : float, optional
        The cast position [degrees] when the header has none (or to override it).
    bin_size_dbar : float
        Bin width [dbar], >= 0 (0: every kept scan is a node).

    Raises
    ------
    ValueError
        One line naming the file and what could not be read.
    """
    lines = text.splitlines()
    end, names, meta = _cnv_header(lines, source)
    n = max(names) + 1
    data = _cnv_table(lines[end + 1 :], n, source, end)
    bad = meta.get("bad_flag")
    if bad is not None:
        try:
            data[data == float(bad)] = np.nan
        except ValueError:
            pass
    cols: dict[str, np.ndarray] = {}
    for i in sorted(names):
        cols.setdefault(names[i], data[:, i])
    used: dict[str, str] = {}
    pkey = _first(cols, _CNV_PRESSURE)
    zkey = _first(cols, _CNV_DEPTH) if pkey is None else None
    if pkey is None and zkey is None:
        raise _cnv_error(source, f"no pressure column ({', '.join(_CNV_PRESSURE)}) nor depth "
                                 f"({', '.join(_CNV_DEPTH)})")  # fmt: skip
    t90, t68 = _first(cols, _CNV_TEMPERATURE_90), _first(cols, _CNV_TEMPERATURE_68)
    if t90 is None and t68 is None:
        raise _cnv_error(source, "no temperature column (t090C, t068C, ...)")
    skey = _first(cols, _CNV_SALINITY)
    ckey = _first(cols, tuple(_CNV_CONDUCTIVITY))
    if skey is None and ckey is None:
        raise _cnv_error(source, "no salinity (sal00) nor conductivity (c0S/m, c0mS/cm) column")
    lat, lon, where = _cnv_position(lines[:end], cols, source)
    if latitude is not None:
        lat, where = float(latitude), "given"
    if longitude is not None:
        lon, where = float(longitude), "given"
    if lat is None or lon is None:
        raise _cnv_error(
            source, "no position: no '* NMEA Latitude/Longitude' header lines nor latitude and "
            "longitude columns (add '** Latitude: 39 16.23 N' and '** Longitude: 150 06.34 W' "
            "lines to the header)",
        )  # fmt: skip
    import gsw  # lazy: only CTD users pay the import

    if pkey is not None:
        p, used["pressure"] = cols[pkey], pkey
    else:
        assert zkey is not None
        p, used["depth"] = np.asarray(gsw.p_from_z(-cols[zkey], lat), dtype=float), zkey
    if t90 is not None:
        t, used["temperature"] = cols[t90], t90
    else:
        assert t68 is not None
        t, used["temperature"] = cols[t68] / 1.00024, t68 + " (to ITS-90)"
    from_c = skey is None
    if skey is not None:
        sp, used["salinity"] = cols[skey], skey
    else:
        assert ckey is not None
        sp = np.asarray(gsw.SP_from_C(cols[ckey] * _CNV_CONDUCTIVITY[ckey], t, p), dtype=float)
        used["conductivity"] = ckey
    good = np.isfinite(p) & np.isfinite(t) & np.isfinite(sp)
    p, t, sp = p[good], t[good], sp[good]
    if p.size < 2:
        raise _cnv_error(source, f"{p.size} scans with pressure, temperature and salinity")
    scans = int(good.size)
    reversals_in_file = int(np.sum(np.diff(p) < 0.0))
    deepest = int(np.argmax(p))
    p, t, sp = p[: deepest + 1], t[: deepest + 1], sp[: deepest + 1]  # the downcast
    down = p.size
    # pressure reversals: keep a scan only if deeper than every earlier one (and in the water)
    before = np.concatenate([[-np.inf], np.maximum.accumulate(p)[:-1]])
    keep = (p > before) & (p >= 0.0)
    p, t, sp = p[keep], t[keep], sp[keep]
    h = float(bin_size_dbar)
    if not (h >= 0.0 and np.isfinite(h)):
        raise ValueError(f"bin_size_dbar must be >= 0 dbar; got {bin_size_dbar!r}")
    if h > 0.0:
        k = np.floor(p / h).astype(np.int64)
        _, first, count = np.unique(k, return_index=True, return_counts=True)
        p, t, sp = (np.add.reduceat(a, first) / count for a in (p, t, sp))
    if p.size < 2:
        raise _cnv_error(source, f"the downcast has {p.size} bin(s) of {h:g} dbar; need 2")
    try:
        sal = np.clip(sp, 0.0, None)  # PSS-78 is not defined below 0 (fresh water, in air)
        profile = SoundSpeedProfile.from_ctd(
            pressure=p, temperature=t, practical_salinity=sal, latitude=lat, longitude=lon,
            name=name or source,
        )  # fmt: skip
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return CnvCast(
        profile=profile,
        instrument=lines[0].lstrip("* ").strip() if lines else "",
        latitude=float(lat),
        longitude=float(lon),
        position_source=where,
        columns=used,
        scans=scans,
        downcast_scans=down,
        reversals=int(down - keep.sum()),
        kept_scans=int(keep.sum()),
        bins=int(p.size) if h > 0.0 else 0,
        salinity_from_conductivity=from_c,
        bin_size=h,
        reversals_in_file=reversals_in_file,
    )


def parse_cnv(text: str, *, source: str = "cnv", name: str = "") -> SoundSpeedProfile:
    """A Sea-Bird .cnv cast as text -> :class:`SoundSpeedProfile` (:func:`read_cnv`)."""
    return read_cnv(text, source=source, name=name).profile


def describe_cnv(text: str, *, source: str = "cnv") -> list[tuple[str, str]]:
    """What :func:`read_cnv` read and did, as (label, value) rows."""
    return read_cnv(text, source=source).summary()
