"""Reading sound-speed profiles: CSV tables, CTD casts and the named profiles shipped as data.

The edge between files and :class:`usblkit.ocean.SoundSpeedProfile` (the model stays free of
I/O). Two CSV layouts, both with one header row of column names and optional ``#`` comment
lines before it:

- a (depth, speed) table: columns ``depth_m`` and ``speed_m_s``;
- a CTD cast: ``pressure_dbar`` or ``depth_m``, ``temperature_degC`` (in-situ, ITS-90) and
  ``practical_salinity`` (PSS-78), with the cast position in comment lines
  ``# latitude_deg: 59.0`` and ``# longitude_deg: 20.0`` (or passed as arguments).

Named profiles (:func:`load_profile`) are the sources of the registry
:data:`usblkit.vocab.PROFILE_SOURCES`: ``munk`` (canonical, 0-5000 m every 10 m),
``baltic-ctd`` (a shallow-water cast shipped in ``usblkit/data``, its source in the file) and
``isovelocity-<c>`` (e.g. ``isovelocity-1500``). Their loaders are the ``*_source`` functions
below; a new source is a loader and one ``PROFILE_SOURCES.add`` (docs/architecture.md).
"""

from __future__ import annotations

import csv
import io
import os
from importlib import resources
from pathlib import Path

import numpy as np

from usblkit.ocean import SoundSpeedProfile
from usblkit.registry import load
from usblkit.vocab import PROFILE_FILES, PROFILE_SOURCES, profile_spellings

__all__ = [
    "baltic_ctd_source",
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


def _table(text: str, source: str) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    meta, body = split_commented_csv(text)
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    if len(rows) < 3:
        raise ValueError(f"{source}: needs a header row and at least 2 data rows")
    header = [h.strip() for h in rows[0]]
    columns: dict[str, list[float]] = {h: [] for h in header}
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(
                f"{source}: data row {n - 1} has {len(row)} fields, expected {len(header)}"
            )
        for h, v in zip(header, row, strict=True):
            try:
                columns[h].append(float(v))
            except ValueError:
                raise ValueError(
                    f"{source}: column {h!r}, data row {n - 1}: {v!r} is not a number"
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
    path = Path(key)
    if not path.is_file():
        raise ValueError(
            f"profile {spec!r}: not a named profile ({', '.join(profile_spellings())}) "
            "nor a CSV file"
        )
    text = path.read_text(encoding="utf-8")
    layouts = [PROFILE_FILES.get(n) for n in PROFILE_FILES]
    for spec_file in sorted(layouts, key=lambda f: not f.marker):  # the catch-alls last
        if spec_file.marker in text:
            parsed: SoundSpeedProfile = load(spec_file.parser)(
                text, source=str(path), name=path.stem
            )
            return parsed
    raise ValueError(f"profile {spec!r}: no CSV layout matches ({', '.join(PROFILE_FILES)})")
