"""``usblkit live`` (streams in; tracks, plotter sentences and guidance out) and ``usblkit
replay`` (a log out to UDP or TCP, paced).

``live`` checks every input and output before it opens anything (bad input: one line, exit 2),
warns in one line for every address that is not a loopback one, then runs
:class:`usblkit.live.session.Session` until every input has ended (``file://`` inputs),
``--duration-s`` has passed, or Ctrl-C: then it releases the last fixes, flushes the recording,
writes the summary (``live.json`` in ``--record DIR``, and on stdout) and exits (130 after
Ctrl-C, with one line). The recording, the decisions and the MAVLink log in ``--record DIR`` are
streamed files of :meth:`usblkit.cli._output.OutputTarget.open_stream` (listed in the folder's
manifest when the run ends); ``--geojson FILE`` is replaced atomically every second
(:class:`usblkit.cli._output.PlotTarget`).
"""

from __future__ import annotations

import json
import math
import shlex
import sys
import time
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _field
from usblkit.cli._options import bounded
from usblkit.policy_registry import GUIDANCE_REGISTRY
from usblkit.vocab import LOG_FORMATS, readable_log_formats, stream_log_formats

__all__ = ["live", "replay"]

RECORD_FILES = ("live.log", "live.json", "decisions.jsonl", "mavlink.jsonl")

LineFormat = StrEnum("LineFormat", {n: n for n in stream_log_formats()})  # type: ignore[misc]
ReplayFormat = StrEnum(  # type: ignore[misc]
    "ReplayFormat", {n: n for n in readable_log_formats() if n != "csv"}
)
LINE_DEFAULT = LineFormat("nmea")
REPLAY_DEFAULT = ReplayFormat("nmea")
GuidanceChoice = StrEnum("GuidanceChoice", {n: n for n in GUIDANCE_REGISTRY})  # type: ignore[misc]


class MavlinkMode(StrEnum):
    """How the goals go to the autopilot."""

    position = "position"
    mission = "mission"


class _Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP: the run ends as after Ctrl-C (flushed), with the signal's status."""


class _EndSignals:
    """SIGTERM (a service stopped) and SIGHUP (the terminal closed) end a live run as Ctrl-C
    does: the last fixes released, the recording flushed, the summary written; exit 128 + the
    signal's number (SIGINT: 130)."""

    def __init__(self) -> None:
        self.name: str | None = None
        self.code = c.EXIT_INTERRUPTED
        self.previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: object) -> None:
        import signal

        self.name = "terminated" if signum == signal.SIGTERM else "hung up"
        self.code = 128 + signum
        raise _Terminated

    def __enter__(self) -> _EndSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                self.previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


def _warn(line: str | None) -> None:
    if line is not None:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()


@c.guarded
def live(
    inputs: Annotated[
        list[str],
        typer.Option(
            "--input",
            "-i",
            help="A stream: udp://HOST:PORT, tcp://HOST:PORT (a device's server), "
            "serial:///dev/ttyUSB0?baud=115200, file://LOG?rate=R (replay); #format=NAME after "
            "it overrides --format. Repeat for several streams.",
        ),
    ],
    log_format: Annotated[
        LineFormat,
        typer.Option("--format", help=f"{LOG_FORMATS.describe(stream_log_formats())}."),
    ] = LINE_DEFAULT,
    record: Annotated[
        Path | None,
        typer.Option(
            "--record",
            help="Folder for the raw recording (live.log: every line with its receive time), "
            "the decisions and the summary: new or empty (see --force).",
        ),
    ] = None,
    force: c.ForceOpt = False,
    acceleration_psd: Annotated[
        float,
        bounded(
            "--acceleration-psd",
            "Target acceleration spectral density q of the constant-velocity model",
            0,
            100,
            "m²/s³",
            "a real-time filter takes it given: `usblkit track` estimates it from a previous log",
        ),
    ] = 0.3,
    speed_sigma: _field.SpeedSigmaOpt = 2.0,
    default_sigma: _field.DefaultSigmaOpt = 2.0,
    clock_offset: _field.ClockOffsetOpt = None,
    origin_latitude: _field.LogOriginLatOpt = None,
    origin_longitude: _field.LogOriginLonOpt = None,
    lag: Annotated[
        float, bounded("--lag-s", "Fixed-lag smoother window", 0, 3600, "s", "0: the filter only")
    ] = 0.0,
    nmea_out: Annotated[
        str | None,
        typer.Option(
            "--nmea-out",
            help="Send the targets to a chart plotter: udp://HOST:PORT.",
        ),
    ] = None,
    sentences: Annotated[
        str,
        typer.Option(
            "--sentences",
            show_default=True,
            help="Sentences of --nmea-out, comma-separated: ttm, tll, psimssb.",
        ),
    ] = "ttm,tll",
    geojson: Annotated[
        Path | None,
        typer.Option("--geojson", help="A GeoJSON file of the live map, replaced every second."),
    ] = None,
    guidance: Annotated[
        GuidanceChoice | None,
        typer.Option(
            "--guidance",
            help=f"Steer the USV: {GUIDANCE_REGISTRY.describe()} (needs --mavlink or --dry-run).",
        ),
    ] = None,
    scenario: Annotated[
        str,
        typer.Option(
            "--scenario",
            "-s",
            help="Preset or TOML file of the guidance's USV, array, link and [mission].",
        ),
    ] = "survey",
    mavlink: Annotated[
        str | None,
        typer.Option(
            "--mavlink",
            help="The autopilot: udp://HOST:PORT, tcp://HOST:PORT or serial:///dev/X?baud=B.",
        ),
    ] = None,
    mavlink_mode: Annotated[
        MavlinkMode,
        typer.Option(
            "--mavlink-mode",
            help="position: SET_POSITION_TARGET_GLOBAL_INT (GUIDED); mission: upload the next leg.",
        ),
    ] = MavlinkMode.position,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Log the MAVLink messages; send nothing.")
    ] = False,
    goal_rate: Annotated[
        float, bounded("--goal-rate-hz", "Most goal messages per second", 0.01, 50)
    ] = 1.0,
    stale: Annotated[
        float,
        bounded(
            "--stale-s", "Hold position when no target has a fix younger than this", 1, 86400, "s"
        ),
    ] = 60.0,
    stall: Annotated[
        float,
        bounded(
            "--stall-s", "Show an input stalled after this long without a line", 0.1, 3600, "s"
        ),
    ] = 5.0,
    reconnect_max: Annotated[
        float,
        bounded(
            "--reconnect-max-s", "Longest wait between two TCP connection attempts", 0.1, 600, "s"
        ),
    ] = 10.0,
    duration: Annotated[
        float | None,
        bounded(
            "--duration-s",
            "Stop after this long",
            0,
            1e7,
            "s",
            "default: when every input has ended, or Ctrl-C",
            show_default=False,
        ),
    ] = None,
    status_interval: Annotated[
        float,
        bounded("--status-interval-s", "Time between two status blocks on stderr", 0.1, 3600, "s"),
    ] = 1.0,
    fmt: Annotated[
        c.OutputFormat, typer.Option("--print", help="Print the summary as a table or JSON.")
    ] = c.OutputFormat.table,
) -> None:
    """Read live streams: per-target tracks, a recording, plotter sentences, guidance out."""
    from usblkit.live import streams

    formats = stream_log_formats()
    if not inputs:
        raise ValueError("give at least one --input URL")
    urls = [
        streams.parse_input(u, default_format=log_format.value, formats=formats) for u in inputs
    ]
    for u in urls:
        if u.scheme in ("udp", "tcp"):
            _warn(
                streams.loopback_warning(
                    u.name, u.host, "listens on" if u.scheme == "udp" else "connects to"
                )
            )
    origin = _field.log_origin(origin_latitude, origin_longitude)
    wanted = [s.strip().lower() for s in sentences.split(",") if s.strip()]
    from usblkit.live.outputs import SENTENCES

    bad = [s for s in wanted if s not in SENTENCES]
    if bad or not wanted:
        raise ValueError(
            f"--sentences must be a comma list of {', '.join(SENTENCES)}; got {sentences!r}"
        )
    plot_to = None
    if nmea_out is not None:
        plot_to = streams.parse_input(nmea_out, default_format=formats[0], formats=formats)
        if plot_to.scheme != "udp":
            raise ValueError(f"--nmea-out {nmea_out!r}: give udp://HOST:PORT")
        _warn(streams.loopback_warning(plot_to.name, plot_to.host, "sends to"))
    address = None
    if guidance is None and (mavlink is not None or dry_run):
        raise ValueError("--mavlink and --dry-run go with --guidance")
    if guidance is not None:
        if mavlink is None and not dry_run:
            raise ValueError("--guidance needs --mavlink URL (the autopilot) or --dry-run")
        from usblkit.live.autopilot import mavlink_address

        if mavlink is not None:
            address, host = mavlink_address(mavlink)
            if host:
                _warn(streams.loopback_warning(mavlink, host, "sends to"))
    setup = None
    if guidance is not None:
        from usblkit.mission.config import MissionSetup

        setup = MissionSetup.from_scenario(c.scenario_with(scenario))
    target = None
    if record is not None:
        target = c.prepare_output(record, command="live", force=force, expected=RECORD_FILES)
        assert target is not None
        if (target.folder / "live.log").exists():
            raise ValueError(
                f"--record {str(record)!r} already holds a recording (live.log); choose a new "
                "or empty folder"
            )
    for u in urls:
        streams.check_listen(u)
    plot_target = c.prepare_plot(geojson)
    if plot_target is not None:
        plot_target.flag, plot_target.command = "--geojson", "live"
        plot_target.check()

    from usblkit.live.engine import LiveTracker, TrackSettings
    from usblkit.live.outputs import PlotterOutput
    from usblkit.live.session import Session, TerminalStatus

    settings = TrackSettings(
        acceleration_psd=acceleration_psd, speed_sigma=speed_sigma, default_sigma=default_sigma,
        clock_offset=clock_offset, origin=origin, lag=lag,
    )  # fmt: skip
    tracker = LiveTracker([(u.name, u.fmt) for u in urls], settings)
    provenance = c.provenance(None, seed=None, command="live")
    session = Session(tracker, urls, stall=stall, reconnect_max=reconnect_max)
    status = TerminalStatus()
    session.status = status
    session.status_interval = status_interval
    streams_open: list[Any] = []

    def stream(rel: str) -> Any:
        assert target is not None
        fh = target.open_stream(rel)
        streams_open.append((rel, fh))
        return fh

    if target is not None:
        session.record = stream("live.log")
    if plot_to is not None:
        session.plotter = PlotterOutput(plot_to.host, plot_to.port, sentences=wanted, stale=stale)
    if plot_target is not None:
        from usblkit.formats import geojson as gj
        from usblkit.live.outputs import live_features

        def write_geojson(tr: Any, goal: Any) -> None:
            feats = live_features(tr, goal=goal)
            if feats:  # nothing to map before the first GNSS fix
                text = gj.dumps(feats, metadata=provenance)
                plot_target.write(lambda p: p.write_text(text, encoding="utf-8"))

        session.geojson = write_geojson
    if guidance is not None and setup is not None:
        from usblkit.live.autopilot import Autopilot, LiveGuidance

        policy = GUIDANCE_REGISTRY.get(guidance.value)(setup)
        session.guidance = LiveGuidance(guidance.value, policy, setup, stale=stale)
        decisions = stream("decisions.jsonl") if target is not None else None
        messages = stream("mavlink.jsonl") if target is not None else None

        def log_decision(rec: dict[str, Any]) -> None:
            if decisions is not None:
                decisions.write(json.dumps(c.to_jsonable(rec)) + "\n")

        def log_message(rec: dict[str, Any]) -> None:
            if messages is not None:
                messages.write(json.dumps(c.to_jsonable(rec)) + "\n")
            if dry_run and messages is None and "mavpackettype" in rec:
                status.note(f"dry run, not sent: {json.dumps(c.to_jsonable(rec))}")

        session.decisions = log_decision
        session.autopilot = Autopilot(
            address, log=log_message, dry_run=dry_run, mode=mavlink_mode.value, rate=goal_rate,
            speed=setup.usv.speed,
        )  # fmt: skip

    end = None if duration is None else time.monotonic() + duration
    interrupted: str | None = None
    ended_by = _EndSignals()
    try:
        with ended_by:
            session.run(until=None if end is None else (lambda: time.monotonic() >= end))
    except KeyboardInterrupt:
        interrupted = ended_by.name or "interrupted"
    finally:
        if session.plotter is not None:
            session.plotter.close()
        if session.autopilot is not None:
            session.autopilot.close()
    data = session.summary()
    data["provenance"] = provenance
    pairing = tracker.reader.pairing
    offset = None if pairing is None else pairing.offset
    data["settings"] = {
        "acceleration_psd_m2_s3": acceleration_psd, "speed_sigma_m_s": speed_sigma,
        "default_sigma_m": default_sigma, "clock_offset_s": offset, "lag_s": lag,
    }  # fmt: skip
    if pairing is not None:
        data["device_clock"] = pairing.describe()
    if tracker.errors:
        data["errors"] = list(tracker.errors)
    if target is not None:
        log_path = target.folder / "live.log"
        data["recording"] = str(log_path)
        data["track_command"] = " ".join(
            ["usblkit", "track", shlex.quote(str(log_path)), "--format", "recording",
             "--acceleration-psd", repr(acceleration_psd), "--speed-sigma-m-s", repr(speed_sigma),
             "--default-sigma-m", repr(default_sigma)]
            + ([] if offset is None else ["--clock-offset-s", repr(offset)])
            + ([] if origin is None else ["--origin-latitude-deg", repr(origin_latitude),
                                          "--origin-longitude-deg", repr(origin_longitude)])
        )  # fmt: skip
        for rel, fh in streams_open:
            fh.flush()
            fh.close()
            target.adopt(rel)
        c.atomic_write_text(target.folder / "live.json", c.dumps(data) + "\n")
        target.adopt("live.json")
    if interrupted is not None:
        where = f"; the recording {data['recording']} is complete" if target is not None else ""
        if ended_by.code == c.EXIT_INTERRUPTED:
            raise c.interrupted(f"{interrupted}{where}")
        sys.stderr.write(f"usblkit: {interrupted}{where}\n")
        raise typer.Exit(ended_by.code)

    def table() -> None:
        rows = [("read", data["reading"])]
        for s in data["inputs"]:
            rows.append((f"input {s['url']}", f"{s['lines']} lines"))
        for t in data["targets"]:
            rows.append(
                (f"target {t['target']}: fixes / σ", f"{t['fixes']} / {t['sigma_m']:.3f} m")
            )
        p = data["processing_ms"]
        if p["median"] is not None:
            rows.append(("per line: median / p99", f"{p['median']:.3f} / {p['p99']:.3f} ms"))
        if target is not None:
            rows.append(("recording", data["recording"]))
        c.print_table("usblkit live", rows)

    c.emit(data, fmt, table)


@c.guarded
def replay(
    log: Annotated[Path, typer.Argument(help="The log file (text).")],
    to: Annotated[
        str,
        typer.Option(
            "--to",
            help="udp://HOST:PORT (a datagram per line) or tcp://HOST:PORT (a server that "
            "streams to each client that connects, as a device does).",
        ),
    ],
    rate: Annotated[
        float,
        bounded(
            "--rate",
            "Speed-up over real time, by the times in the lines",
            0,
            1e6,
            note="0: at once",
        ),
    ] = 1.0,
    log_format: Annotated[
        ReplayFormat,
        typer.Option("--format", help="The log's format (for its times)."),
    ] = REPLAY_DEFAULT,
    wait: Annotated[
        float, bounded("--wait-s", "tcp: how long to wait for a client", 0, 3600, "s")
    ] = 60.0,
) -> None:
    """Send a log to UDP or TCP at R times real time (to drive usblkit live)."""
    from usblkit.live import replay as rp
    from usblkit.live import streams

    if rate != 0.0 and rate < 1e-3:
        raise ValueError(f"--rate must be 0 or in 0.001..1e6; got {rate:g}")
    url = streams.parse_input(to, default_format="nmea", formats=stream_log_formats())
    if url.scheme not in ("udp", "tcp"):
        raise ValueError(f"--to {to!r}: give udp://HOST:PORT or tcp://HOST:PORT")
    _warn(
        streams.loopback_warning(
            url.name, url.host, "sends to" if url.scheme == "udp" else "listens on"
        )
    )
    if not log.is_file():
        raise ValueError(f"cannot read log {str(log)!r}: no such file")
    started = time.monotonic()
    sent = rp.replay(log, url, fmt=log_format.value, rate=rate, wait=wait)
    took = time.monotonic() - started
    sys.stderr.write(
        f"usblkit: replay: {sent} lines to {url.name} in {took:.1f} s"
        + (f" ({sent / took:.0f} lines/s)" if took > 0 and math.isfinite(took) else "")
        + "\n"
    )
