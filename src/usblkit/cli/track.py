"""``usblkit track``: post-process a USBL/GNSS field log into filtered and smoothed tracks."""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _field
from usblkit.cli._field import LOG_READ_DEFAULT, LogReadChoice
from usblkit.cli._progress import working
from usblkit.vocab import LOG_FORMATS, readable_log_formats

__all__ = ["track", "tracks_csv"]

TRACK_FILES = ("track.csv", "track.geojson", "track.png", "track.json")


def _g(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.10g}"


def tracks_csv(tracks: list[Any], origin: Any, *, date_known: bool) -> str:
    """One row per fix: the raw fix, the filter and the smoother (local, geodetic and UTM in
    the zone of the origin)."""
    import numpy as np

    from usblkit import geodesy

    header = [
        "time_s", "time_utc", "target", "depth_m", "fix_east_m", "fix_north_m", "fix_sigma_m",
        "filtered_east_m", "filtered_north_m", "filtered_sigma_east_m", "filtered_sigma_north_m",
        "filtered_cov_en_m2", "smoothed_east_m", "smoothed_north_m", "smoothed_sigma_east_m",
        "smoothed_sigma_north_m", "smoothed_cov_en_m2", "smoothed_latitude_deg",
        "smoothed_longitude_deg", "smoothed_utm_easting_m", "smoothed_utm_northing_m", "utm_epsg",
    ]  # fmt: skip
    epsg = geodesy.utm_epsg(origin.latitude, origin.longitude)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for tr in tracks:
        llr = geodesy.geodetic_from_local(tr.smoothed[:, :2], origin=origin)[:, :2]
        ll = np.degrees(llr)
        utm = geodesy.utm_from_geodetic(llr[:, 0], llr[:, 1], epsg=epsg)
        for i, t in enumerate(tr.time):
            Pf, Ps = tr.filtered_covariance[i], tr.smoothed_covariance[i]
            utc = (
                dt.datetime.fromtimestamp(float(t), tz=dt.UTC).isoformat(timespec="milliseconds")
                if date_known
                else ""
            )
            w.writerow(
                [
                    f"{t:.3f}", utc, tr.target, _g(tr.depth[i]), _g(tr.fixes[i, 0]),
                    _g(tr.fixes[i, 1]),
                    _g(tr.sigma[i]), _g(tr.filtered[i, 0]), _g(tr.filtered[i, 1]),
                    _g(math.sqrt(Pf[0, 0])), _g(math.sqrt(Pf[1, 1])), _g(Pf[0, 1]),
                    _g(tr.smoothed[i, 0]), _g(tr.smoothed[i, 1]), _g(math.sqrt(Ps[0, 0])),
                    _g(math.sqrt(Ps[1, 1])), _g(Ps[0, 1]), f"{ll[i, 0]:.9f}", f"{ll[i, 1]:.9f}",
                    f"{utm[i, 0]:.3f}", f"{utm[i, 1]:.3f}", epsg,
                ]
            )  # fmt: skip
    return buf.getvalue()


def _summary(tracks: list[Any]) -> list[dict[str, Any]]:
    import numpy as np

    out = []
    for tr in tracks:
        sf = np.sqrt(np.trace(tr.filtered_covariance[:, :2, :2], axis1=-2, axis2=-1))
        ss = np.sqrt(np.trace(tr.smoothed_covariance[:, :2, :2], axis1=-2, axis2=-1))
        resid = np.hypot(*(tr.fixes - tr.smoothed[:, :2]).T)
        nis, (lo, hi), n_nis = tr.mean_nis()
        out.append(
            {
                "target": tr.target,
                "fixes": len(tr.time),
                "duration_s": float(tr.time[-1] - tr.time[0]),
                "median_fix_sigma_m": float(np.median(tr.sigma)),
                "rms_filtered_sigma_m": float(np.sqrt(np.mean(sf**2))),
                "rms_smoothed_sigma_m": float(np.sqrt(np.mean(ss**2))),
                "rms_fix_minus_smoothed_m": float(np.sqrt(np.mean(resid**2))),
                "acceleration_psd_m2_s3": tr.acceleration_psd,
                "acceleration_psd_estimated": tr.q_estimated,
                "gate_rejected_fixes": int(np.sum(tr.rejected)) if tr.rejected is not None else 0,
                "mean_nis": nis,
                "mean_nis_95_interval": [lo, hi],
                "nis_fixes": n_nis,
                "nis_consistent": bool(lo <= nis <= hi),
            }
        )
    return out


class HeadingSource(StrEnum):
    """Where the EvoLogics fixes get their north from."""

    device = "device"
    ship = "ship"


def list_formats() -> str:
    """The text of ``usblkit track --list-formats``: every log format read, with its source."""
    from usblkit.vocab import line_log_formats

    files = readable_log_formats()
    rows = [f"  {n:<10} {LOG_FORMATS.entry(n).description}" for n in files]
    lines = [
        "Log files (--format):",
        *rows,
        "",
        "Lines read in every text log (an optional counter, ISO or epoch time stamp may "
        "precede each line):",
    ]
    for n in line_log_formats():
        spec = LOG_FORMATS.get(n)
        lines.append(f"  {n:<10} {LOG_FORMATS.entry(n).description}")
        lines.append(f"  {'':<10} source: {spec.source}; checksum {spec.checksum}"
                     if spec.nmea else f"  {'':<10} source: {spec.source}")  # fmt: skip
    return "\n".join(lines) + "\n"


def _lines(path: Path, progress: Any) -> Any:
    """The log's lines as bytes, streamed, with the progress in bytes."""
    total = path.stat().st_size
    done = 0
    progress(0, total)
    with path.open("rb") as fh:
        for i, raw in enumerate(fh):
            done += len(raw)
            if not i & 0x3FFF:
                progress(done, total)
            yield raw
    progress(total, total)


@c.guarded
def track(
    log: Annotated[Path | None, typer.Argument(help="The log file (text).")] = None,
    log_format: Annotated[
        LogReadChoice,
        typer.Option("--format", help=f"{LOG_FORMATS.describe(readable_log_formats())}."),
    ] = LOG_READ_DEFAULT,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    fmt: Annotated[
        c.OutputFormat, typer.Option("--print", help="Print a table or JSON.")
    ] = c.OutputFormat.table,
    acceleration_psd: Annotated[
        float | None,
        typer.Option(
            "--acceleration-psd",
            min=0.0,
            max=100.0,
            help="Target acceleration spectral density q of the constant-velocity model "
            "[m²/s³], 0..100. Default: estimated per target by maximum likelihood.",
        ),
    ] = None,
    speed_sigma: _field.SpeedSigmaOpt = 2.0,
    default_sigma: _field.DefaultSigmaOpt = 2.0,
    clock_offset: _field.ClockOffsetOpt = None,
    heading_source: Annotated[
        HeadingSource,
        typer.Option(
            "--heading-source",
            help="EvoLogics fixes: the device's own AHRS east/north (device) or its "
            "transceiver X/Y turned by the ship's true heading (ship).",
        ),
    ] = HeadingSource.device,
    origin_latitude: _field.LogOriginLatOpt = None,
    origin_longitude: _field.LogOriginLonOpt = None,
    formats: Annotated[
        bool, typer.Option("--list-formats", help="List the log formats read and exit.")
    ] = False,
) -> None:
    """Read a USBL/GNSS log, filter and RTS-smooth every target: CSV, GeoJSON and a figure."""
    if formats:
        c.stdout.print(list_formats(), end="", markup=False, highlight=False)
        return
    if log is None:
        raise ValueError("give the log file (usblkit track LOG; --list-formats lists the formats)")
    from usblkit import budget, tracking
    from usblkit.formats import fieldlog

    origin = _field.log_origin(origin_latitude, origin_longitude)
    try:
        size = log.stat().st_size
        if not log.is_file():
            raise IsADirectoryError(21, "not a file")
    except OSError as exc:
        raise ValueError(f"cannot read log {str(log)!r}: {exc.strerror or exc}") from None
    budget.check(budget.track_cost(log_bytes=size), force=force)
    run = c.Run.prepare("track", out, force=force, files=TRACK_FILES)
    with working("reading the log", "bytes") as w:
        try:
            flog = fieldlog.read_log(
                _lines(log, w), fmt=log_format.value, clock_offset=clock_offset
            )
        except OSError as exc:
            raise ValueError(f"cannot read log {str(log)!r}: {exc.strerror or exc}") from None
    if not flog.fixes:
        raise ValueError(f"{log}: no usable USBL fix ({flog.summary()})")
    if origin is None and flog.fixes[0].frame == "LOCAL":
        raise ValueError("a CSV log in east_m/north_m needs --origin-latitude-deg/-longitude-deg")
    series, origin, _, usv = fieldlog.usbl_fixes(
        flog, origin=origin, default_sigma=default_sigma, heading=heading_source.value
    )
    if not series:
        raise ValueError(f"{log}: no USBL fix could be placed ({flog.summary()})")
    with working("filtering and smoothing the tracks", "targets") as w:
        tracks = []
        for k, s in enumerate(series):  # one target at a time, for the progress
            w(k, len(series))
            tracks += tracking.track_series(
                [s], acceleration_psd=acceleration_psd, speed_sigma=speed_sigma
            )
        w(len(series), len(series))
    data: dict[str, Any] = {
        "log": log.name,
        "format": log_format.value,
        "reading": flog.summary(),
        "counts": dict(flog.counts),
        "skipped": flog.skipped_lines(),
        "angles_notifications": flog.angles,
        "clock": None if flog.clock is None else flog.clock.describe(),
        "origin": {
            "latitude_deg": math.degrees(origin.latitude),
            "longitude_deg": math.degrees(origin.longitude),
        },
        "process_noise": "estimated per target: leave-one-out cross-validation of the smoother"
        if acceleration_psd is None
        else f"given: {acceleration_psd:g} m²/s³",
        "innovation_gate": f"χ²(2) at probability {tracking.GATE_PROBABILITY:g} "
        f"(NIS > {tracking.GATE:.2f} rejected)",
        "targets": _summary(tracks),
        "provenance": run.provenance(None, seed=None),
    }
    if out is not None:
        data["files"] = [str(out / f) for f in TRACK_FILES]

    def write(tmp: Path) -> None:
        from usblkit.figures._common import save_figure
        from usblkit.figures.track import plot_tracks
        from usblkit.formats import geojson
        from usblkit.formats.exports import portable_metadata
        from usblkit.formats.layers import track_features

        csv_text = tracks_csv(tracks, origin, date_known=flog.date_known)
        c.atomic_write_text(tmp / "track.csv", csv_text)
        feats = track_features(tracks, origin=origin, usv_east_north=usv)
        c.atomic_write_text(
            tmp / "track.geojson",
            geojson.dumps(feats, metadata=portable_metadata(data["provenance"])),
        )
        save_figure(plot_tracks(tracks, usv_east_north=usv, title=f"{log.name}"), tmp / "track.png")

    run.write(write, "track.json", data)

    def table() -> None:
        rows = [("log", str(log)), ("read", flog.summary())]
        rows += [("skipped", line) for line in data["skipped"]]
        if data["clock"]:
            rows.append(("clock", data["clock"]))
        for s in data["targets"]:
            q_how = "ML" if s["acceleration_psd_estimated"] else "given"
            lo, hi = s["mean_nis_95_interval"]
            flag = "" if s["nis_consistent"] else "  (outside: the model does not fit)"
            rows.append(
                (
                    f"target {s['target']}: fixes / filter σ / smoother σ",
                    f"{s['fixes']} / {s['rms_filtered_sigma_m']:.3f} / "
                    f"{s['rms_smoothed_sigma_m']:.3f} m",
                )
            )
            rows.append(
                (
                    f"target {s['target']}: q ({q_how}) / mean NIS [95 %] / gated",
                    f"{s['acceleration_psd_m2_s3']:.3g} m²/s³ / {s['mean_nis']:.2f} "
                    f"[{lo:.2f}, {hi:.2f}]{flag} / {s['gate_rejected_fixes']}",
                )
            )
        if out is not None:
            rows.append(("outputs", str(out)))
        c.print_table("USBL track post-processing", rows)

    c.emit(data, fmt, table)
