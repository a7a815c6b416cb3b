"""``usblkit live`` and ``usblkit replay``: streams in, the live track, the recording, faults.

Everything runs on loopback, each run bounded in time (``--duration-s`` or a Ctrl-C from the
test) and stopping by itself. The reference is ``usblkit track``'s own pipeline
(``fieldlog.read_log`` → ``usbl_fixes`` → ``tracking.track_series``) on the same file: the live
filter's final state must equal its filtered output at the last fix to 1e-9 m.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from usblkit import tracking
from usblkit.formats import fieldlog, recording
from usblkit.live.engine import LiveTracker, TrackSettings, _Unwrap

ROOT = Path(__file__).resolve().parents[1]
NMEA = ROOT / "examples" / "field_survey.nmea"
EVO = ROOT / "examples" / "field_survey_evologics.log"
EXAMPLES = {"nmea": NMEA, "evologics": EVO}
SCENARIO = ROOT / "examples" / "field_marseille.toml"
RATE = 100.0  # ≥ 20× real time: the NMEA example's 5 min in ~3 s
Q = TrackSettings().acceleration_psd  # live's default q, given to track too


def usblkit(*args: str) -> list[str]:
    return [sys.executable, "-m", "usblkit", *args]


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def track_reference(path: Path, fmt: str) -> dict[str, tracking.Track]:
    """``usblkit track``'s filtered tracks of a file (its own functions)."""
    flog = fieldlog.read_log(path.read_text(encoding="utf-8"), fmt=fmt)
    series, _, _, _ = fieldlog.usbl_fixes(flog)
    return {t.target: t for t in tracking.track_series(series, acceleration_psd=Q)}


def assert_equals_track(targets: list[dict], reference: dict[str, tracking.Track]) -> None:
    assert sorted(t["target"] for t in targets) == sorted(reference)
    for t in targets:
        ref = reference[t["target"]]
        assert t["fixes"] == len(ref.time)
        assert abs(t["east_m"] - ref.filtered[-1, 0]) <= 1e-9
        assert abs(t["north_m"] - ref.filtered[-1, 1]) <= 1e-9
        assert t["time_s"] == pytest.approx(ref.time[-1], abs=1e-6)


class Live:
    """A ``usblkit live`` process whose stderr is read in a thread."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(
            usblkit("live", "--status-interval-s", "0.2", "--print", "json", *args),
            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        self.err: list[str] = []
        self.out: list[str] = []
        self.readers = [
            threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True),
            threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True),
        ]
        for r in self.readers:
            r.start()

    @staticmethod
    def _read(stream: object, into: list[str]) -> None:
        for line in stream:  # type: ignore[attr-defined]
            into.append(line)

    def wait_for(self, text: str, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in line for line in self.err):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"{text!r} not seen; stderr: {''.join(self.err)[-2000:]}")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        self.proc.wait(timeout=timeout)
        for r in self.readers:
            r.join(timeout=5)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        return self.proc.returncode, "".join(self.out)


# ---- the per-line reader ---------------------------------------------------------------------


def _gga(sod: float, lat: float = 43.1, lon: float = 5.4) -> str:
    from usblkit.formats import nmea

    return nmea.gga("GN", sod, math.radians(lat), math.radians(lon))


def _ssb(sod: float, code: str = "B01", north: float = 10.0) -> str:
    from usblkit.formats import nmea

    return nmea.psimssb(sod, code, north=north, east=5.0, depth=50.0, accuracy=1.0)


def test_line_reader_admits_in_arrival_order_and_skips_by_reason() -> None:
    """Hand-built lines: a fix waits for a later GNSS fix; duplicates, reordered and late lines
    are counted by reason (``read_log``, which sees the whole file, sorts the reordered and the
    late fix in instead)."""
    lines = [
        _gga(100.0), _ssb(100.5), _ssb(100.5),  # duplicate
        _gga(101.0),  # releases 100.5
        _ssb(100.2),  # out of order: before the released 100.5 of B01
        _ssb(100.7, "B02"),  # another target may be earlier than B01's last: admitted
        _gga(100.9),  # GNSS out of order
        _gga(101.0),  # duplicate GGA
        _gga(102.0), _ssb(101.5), _gga(200.0),
        _ssb(130.0),  # more than LATE_S before the last GNSS: late
        "garbage", "$GNGGA,bad*00",
    ]  # fmt: skip
    r = fieldlog.LineReader(keep=True)
    keys = [r.feed(line) for line in lines]
    assert keys == [
        "used:GGA", "used:PSIMSSB", "skipped:duplicate", "used:GGA", "skipped:out of order",
        "used:PSIMSSB", "skipped:out of order", "skipped:duplicate", "used:GGA", "used:PSIMSSB",
        "used:GGA", "skipped:late", "skipped:malformed", "skipped:checksum",
    ]  # fmt: skip
    log = r.finish()
    assert [(f.target, round(f.time, 3)) for f in log.fixes] == [
        ("B01", 100.5), ("B02", 100.7), ("B01", 101.5)
    ]  # fmt: skip
    assert not log.jump_test
    whole = fieldlog.read_log("\n".join(lines), fmt="nmea")
    assert [(f.target, round(f.time, 3)) for f in whole.fixes] == [
        ("B01", 100.5), ("B01", 100.2), ("B02", 100.7), ("B01", 101.5), ("B01", 130.0)
    ]  # fmt: skip
    # in time order, the streaming reader reads what read_log reads
    ordered = [x for x, k in zip(lines, keys, strict=True) if k.startswith("used:")]
    a, b = fieldlog.LineReader(keep=True), None
    for x in ordered:
        a.feed(x)
    b = fieldlog.read_log("\n".join(ordered), fmt="nmea")
    fa, fb = a.finish(), b
    assert [(f.target, f.time, f.a, f.b) for f in fa.fixes] == [
        (f.target, f.time, f.a, f.b) for f in sorted(fb.fixes, key=lambda f: f.time)
    ]
    assert np.array_equal(fa.gnss_time, fb.gnss_time)


def test_incremental_unwrap_is_numpy_unwrap_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    raw = np.mod(np.cumsum(rng.normal(0.0, 1.2, 2000)), 2 * np.pi) - np.pi
    raw[::97] += np.pi  # jumps of exactly π and beyond
    u = _Unwrap()
    assert np.array_equal(np.array([u(v) for v in raw]), np.unwrap(raw))


def test_online_track_is_track_fixes_and_its_fixed_lag_is_rts_on_the_data_so_far() -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.5, 4.0, 60))
    z = np.column_stack([np.cos(t / 30), np.sin(t / 30)]) * 40 + rng.normal(0, 1.5, (60, 2))
    z[33] += 60.0  # an outlier: the gate rejects it in both
    s = rng.uniform(0.5, 3.0, 60)
    f, _ = tracking.track_fixes(t, z, s, acceleration_psd=0.05, gate=tracking.GATE)
    assert f.rejected is not None
    assert f.rejected[33]
    tr = tracking.OnlineTrack("x", 0.05, lag=20.0)
    for k in range(60):
        tr.update(t[k], z[k], s[k])
        assert np.array_equal(tr.mean, f.filtered_mean[k])
        if k == 40:
            t_lag, m_lag, _ = tr.smoothed()
            j = int(np.searchsorted(t, t[k] - 20.0))  # oldest fix within the lag
            assert t_lag == t[j]
            _, sm = tracking.track_fixes(t[: k + 1], z[: k + 1], s[: k + 1], acceleration_psd=0.05,
                                         gate=tracking.GATE)  # fmt: skip
            assert np.allclose(m_lag, sm.mean[j], atol=1e-9, rtol=0)
    assert tr.rejected == 1
    mean, lo, hi = tr.consistency()
    assert lo < 2.0 < hi
    assert math.isfinite(mean)


@pytest.mark.parametrize("fmt", ["nmea", "evologics"])
def test_live_tracker_line_by_line_is_track(fmt: str) -> None:
    text = EXAMPLES[fmt].read_text(encoding="utf-8")
    lt = LiveTracker([("file", fmt)], TrackSettings())
    for line in text.splitlines():
        lt.feed(0, line, 0.0)
    lt.end(0.0)
    ref = track_reference(EXAMPLES[fmt], fmt)
    for name, r in ref.items():
        assert lt.tracks[name].fixes == len(r.time)
        assert np.abs(lt.tracks[name].mean - r.filtered[-1]).max() <= 1e-9
    assert lt.reader.counts == fieldlog.read_log(text, fmt=fmt).counts
    assert len(lt._gnss) < 200  # the GNSS window stays bounded (the log has ~600)


# ---- end to end through UDP and TCP -----------------------------------------------------------


@pytest.mark.parametrize("fmt", ["nmea", "evologics"])
@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_replay_through_udp_and_tcp_gives_tracks_final_track(
    tmp_path: Path, fmt: str, transport: str
) -> None:
    port = free_port(socket.SOCK_DGRAM if transport == "udp" else socket.SOCK_STREAM)
    url = f"{transport}://127.0.0.1:{port}"
    replay: subprocess.Popen[str] | None = None
    if transport == "tcp":  # the device (replay) serves; live connects
        replay = subprocess.Popen(
            usblkit("replay", str(EXAMPLES[fmt]), "--to", url, "--rate", str(RATE),
                    "--format", fmt, "--wait-s", "30"),
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
    live = Live(["-i", f"{url}#format={fmt}", "--record", "rec"], tmp_path)
    if replay is None:
        live.wait_for("listening")
        replay = subprocess.Popen(
            usblkit("replay", str(EXAMPLES[fmt]), "--to", url, "--rate", str(RATE),
                    "--format", fmt),
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
    _, rerr = replay.communicate(timeout=60)
    assert replay.returncode == 0, rerr
    assert "lines to" in rerr
    n = sum(1 for x in EXAMPLES[fmt].read_text().splitlines() if x.strip())
    live.wait_for(f" {n} lines")  # the status has seen every line
    code, out = live.stop()
    assert code == 130, "".join(live.err)[-2000:]
    assert sum("interrupted" in line for line in live.err) == 1, "".join(live.err)[-3000:]
    data = json.loads((tmp_path / "rec" / "live.json").read_text())
    assert data["counts"] == dict(fieldlog.read_log(EXAMPLES[fmt].read_text(), fmt=fmt).counts)
    assert_equals_track(data["targets"], track_reference(EXAMPLES[fmt], fmt))
    # the recording read by track is the live track too
    rec = recording.read_recording((tmp_path / "rec" / "live.log").read_text())
    series, _, _, _ = fieldlog.usbl_fixes(rec)
    again = {t.target: t for t in tracking.track_series(series, acceleration_psd=Q)}
    assert_equals_track(data["targets"], again)
    manifest = json.loads((tmp_path / "rec" / ".usblkit-manifest.json").read_text())
    assert {"live.log", "live.json"} <= set(manifest["files"])


def test_track_on_the_recording_reproduces_the_live_run(tmp_path: Path) -> None:
    """The CLI round trip: live on a file, then `usblkit track --format recording`."""
    res = subprocess.run(
        usblkit("live", "-i", f"file://{EVO}?rate=0#format=evologics", "--record", "rec",
                "--print", "json"),
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    cmd = data["track_command"].split()
    assert cmd[:2] == ["usblkit", "track"]
    res = subprocess.run(
        usblkit(*cmd[1:], "--out", "post", "--print", "json"), cwd=tmp_path, capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    post = json.loads(res.stdout)
    assert post["counts"] == data["counts"]
    assert [t["fixes"] for t in post["targets"]] == [t["fixes"] for t in data["targets"]]
    # a second recording into the same folder is refused (the first one is kept)
    res = subprocess.run(
        usblkit("live", "-i", f"file://{EVO}?rate=0#format=evologics", "--record", "rec"),
        cwd=tmp_path, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 2
    assert "already holds a recording" in res.stderr


# ---- faults -----------------------------------------------------------------------------------


def _send_udp(port: int, lines: list[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for line in lines:
            s.sendto((line + "\r\n").encode(), ("127.0.0.1", port))
            time.sleep(0.0005)


def test_garbage_duplicates_reordering_and_a_stall(tmp_path: Path) -> None:
    """GNSS on one port, USBL on another, in the file's order: garbage, truncated, duplicated
    and reordered datagrams are counted by reason; the USBL input silent for 10 s of data
    (1.5 s of wall time) shows STALLED while the GNSS goes on; a 10 s GNSS gap is bridged as
    `track` bridges it; the result is `track`'s on the recording."""
    gnss_port, usbl_port = free_port(), free_port()
    lines = [x for x in NMEA.read_text().splitlines() if x]
    usbl_lines = [x for x in lines if x.startswith("$PSIMSSB")]
    delayed = {usbl_lines[i] for i in range(10, len(usbl_lines) - 6, 40)}
    plan: list[tuple[int, str] | float] = []
    held: list[tuple[int, tuple[int, str]]] = []
    count = 0
    for x in lines:
        if "GGA,0602" in x or "RMC,0602" in x:
            continue  # a 10 s GNSS gap
        if x.startswith("$PSIMSSB"):
            if ",0604" in x[:16]:
                if not any(isinstance(p, float) for p in plan):
                    plan.append(1.5)  # the USBL input silent: 10 s of data, 1.5 s of wall time
                continue
            count += 1
            if x in delayed:
                held.append((count, (usbl_port, x)))  # sent 4 fixes later: after its next fix
                continue
            plan.append((usbl_port, x))
            if count % 7 == 0:
                plan.append((usbl_port, x))  # duplicated
            if count % 11 == 0:
                plan += [(usbl_port, "$PSIMSSB,garbage*00"), (usbl_port, x[: len(x) // 2])]
            if held and count >= held[0][0] + 4:
                plan.append(held.pop(0)[1])
        else:
            plan.append((gnss_port, x))
    live = Live(
        ["-i", f"udp://127.0.0.1:{gnss_port}", "-i", f"udp://127.0.0.1:{usbl_port}",
         "--record", "rec", "--stall-s", "1"],
        tmp_path,
    )  # fmt: skip
    live.wait_for("listening")
    time.sleep(0.3)
    stall_until = 0.0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for item in plan:
            if isinstance(item, float):
                stall_until = time.monotonic() + item
                continue
            port, x = item
            while port == usbl_port and time.monotonic() < stall_until:
                time.sleep(0.01)  # the GNSS lines of the silence go on meanwhile (below)
            sock.sendto((x + "\r\n").encode(), ("127.0.0.1", port))
            time.sleep(0.02 if time.monotonic() < stall_until else 0.001)
    time.sleep(0.5)
    code, _ = live.stop()
    assert code == 130
    blocks = "".join(live.err).split("usblkit: udp://127.0.0.1:" + str(gnss_port))
    stalled = [b for b in blocks if f"STALLED udp://127.0.0.1:{usbl_port}" in b]
    assert stalled
    assert any("STALLED" not in b.split("\n")[0] for b in stalled)
    data = json.loads((tmp_path / "rec" / "live.json").read_text())
    skipped = data["inputs"][1]["skipped"]
    n = len([p for p in plan if not isinstance(p, float) and p[0] == usbl_port])
    assert skipped["duplicate"] >= 20
    assert skipped["checksum"] + skipped.get("malformed", 0) >= 30
    assert skipped["out of order"] >= 3
    assert data["inputs"][1]["lines"] == n
    rec = recording.read_recording((tmp_path / "rec" / "live.log").read_text())
    assert rec.counts == data["counts"]
    series, _, _, _ = fieldlog.usbl_fixes(rec)
    reference = {t.target: t for t in tracking.track_series(series, acceleration_psd=Q)}
    assert_equals_track(data["targets"], reference)


def test_tcp_device_that_drops_twice(tmp_path: Path) -> None:
    """A device server that closes the connection twice (once in the middle of a line): live
    reconnects, the cut line is skipped, and the track is `track`'s on the whole file."""
    lines = EVO.read_text().splitlines()
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    cuts = [len(lines) // 3, 2 * len(lines) // 3, len(lines)]
    accepted = []

    def serve() -> None:
        start = 0
        for k, stop in enumerate(cuts):
            conn, _ = server.accept()
            accepted.append(time.monotonic())
            with conn:
                for line in lines[start:stop]:
                    conn.sendall((line + "\r\n").encode())
                    time.sleep(0.0005)
                if k == 0:
                    conn.sendall(lines[stop][:20].encode())  # cut in the middle of a line
            start = stop
        server.close()

    threading.Thread(target=serve, daemon=True).start()
    live = Live(["-i", f"tcp://127.0.0.1:{port}#format=evologics", "--record", "rec",
                 "--reconnect-max-s", "0.5"], tmp_path)  # fmt: skip
    end = time.monotonic() + 30
    while len(accepted) < 3 and time.monotonic() < end:
        time.sleep(0.1)
    live.wait_for(f" {len(lines) + 1} lines")  # every line, and the cut one
    code, _ = live.stop()
    assert code == 130
    assert len(accepted) == 3
    data = json.loads((tmp_path / "rec" / "live.json").read_text())
    assert data["inputs"][0]["events"]["dropped"] >= 2
    assert data["lines"] == len(lines) + 1  # every line, and the cut one
    assert_equals_track(data["targets"], track_reference(EVO, "evologics"))


def test_sigkill_keeps_every_line_received_a_second_before(tmp_path: Path) -> None:
    port = free_port()
    live = Live(["-i", f"udp://127.0.0.1:{port}", "--record", "rec"], tmp_path)
    live.wait_for("listening")
    lines = NMEA.read_text().splitlines()
    sent: list[tuple[float, str]] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        end = time.monotonic() + 2.5
        i = 0
        while time.monotonic() < end:
            s.sendto((lines[i % len(lines)] + "\r\n").encode(), ("127.0.0.1", port))
            sent.append((time.monotonic(), lines[i % len(lines)]))
            i += 1
            time.sleep(0.002)
    killed = time.monotonic()
    code, _ = live.stop(signal.SIGKILL)
    assert code == -signal.SIGKILL
    rec = (tmp_path / "rec" / "live.log").read_text().splitlines()
    assert rec[0] == recording.MAGIC
    got = [recording.split(x) for x in rec[2:]]
    assert all(g is not None for g in got)
    texts = [g[2] for g in got if g is not None]
    must = [text for t, text in sent if t < killed - 1.0]
    assert len(must) > 100
    assert texts[: len(must)] == must  # line by line, in order
    assert texts == [text for _, text in sent[: len(texts)]]
    # the folder is not usblkit's to reuse: the killed run's recording is never replaced
    res = subprocess.run(usblkit("live", "-i", f"udp://127.0.0.1:{port}", "--record", "rec",
                                 "--duration-s", "0"), cwd=tmp_path, capture_output=True,
                         text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2
    assert "rec" in res.stderr


# ---- outputs ----------------------------------------------------------------------------------


def test_plotter_sentences_parse_with_pynmea2_and_place_the_targets(tmp_path: Path) -> None:
    import pynmea2
    import pyproj

    port = free_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(0.2)
    got: list[str] = []
    stop = threading.Event()

    def listen() -> None:
        while not stop.is_set():
            try:
                got.extend(rx.recv(65536).decode().split("\r\n"))
            except TimeoutError:
                pass

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    res = subprocess.run(
        usblkit("live", "-i", f"file://{NMEA}?rate=0", "--nmea-out", f"udp://127.0.0.1:{port}",
                "--sentences", "ttm,tll,psimssb", "--geojson", "map.geojson", "--print", "json"),
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    time.sleep(0.3)
    stop.set()
    th.join()
    rx.close()
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    msgs = [pynmea2.parse(x, check=True) for x in got if x]
    kinds = {type(m).__name__ for m in msgs}
    assert {"TTM", "TLL"} <= kinds
    last_tll = {m.target_name: m for m in msgs if type(m).__name__ == "TLL"}
    last_ttm = {m.name: m for m in msgs if type(m).__name__ == "TTM"}
    assert set(last_tll) == {t["target"] for t in data["targets"]}
    # the last TLL is the final filtered position (an independent PROJ pipeline back to ENU)
    o = data["origin"]
    enu = pyproj.Transformer.from_pipeline(
        f"+proj=pipeline +step +proj=cart +ellps=WGS84 +step +proj=topocentric +ellps=WGS84 "
        f"+lat_0={o['latitude_deg']} +lon_0={o['longitude_deg']} +h_0=0"
    )
    for t in data["targets"]:
        m = last_tll[t["target"]]
        e, n, _ = enu.transform(m.longitude, m.latitude, 0.0)
        assert math.hypot(e - t["east_m"], n - t["north_m"]) < 0.01  # ddmm.mmmmmm: 2 mm
        assert m.target_status == "T"
        assert last_ttm[t["target"]].status == "T"
        assert float(last_ttm[t["target"]].distance) > 0
    # the GeoJSON parses with an independent reader
    import geojson

    fc = geojson.loads((tmp_path / "map.geojson").read_text())
    assert fc.is_valid
    names = {f["properties"]["name"] for f in fc["features"]}
    assert {"USV", "B01", "B01 2-sigma", "B01 track"} <= names


# ---- guidance to the autopilot ----------------------------------------------------------------


class FakeAutopilot:
    """A vehicle on loopback (pymavlink): heartbeats, and the mission protocol's answers."""

    def __init__(self, port: int, *, mission: bool = False) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=1, source_component=1, dialect="common"
        )
        self.mission = mission
        self.received: list = []
        self.items: dict[int, object] = {}
        self.uploads: list[dict[int, object]] = []  # the missions acknowledged
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        last_hb = 0.0
        count = expected = 0
        while not self.stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            now = time.monotonic()
            if now - last_hb > 0.5 and msg is not None:
                try:  # once live's address is known: a boat, ArduPilot, in GUIDED (15)
                    self.conn.mav.heartbeat_send(11, 3, 0, 15, 4)
                except OSError:
                    pass
                last_hb = now
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.received.append(msg)
            if msg.get_type() == "MISSION_COUNT" and self.mission:
                count, expected = msg.count, 0
                self.items = {}  # a new upload replaces the mission
                self.conn.mav.mission_request_int_send(255, 190, 0)
            elif msg.get_type() == "MISSION_ITEM_INT" and self.mission and msg.seq == expected:
                self.items[msg.seq] = msg  # (an item not asked for is ignored, as a vehicle does)
                expected += 1
                if expected < count:
                    self.conn.mav.mission_request_int_send(255, 190, expected)
                else:
                    self.conn.mav.mission_ack_send(255, 190, 0)
                    self.uploads.append(dict(self.items))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.conn.close()


def _guided_run(tmp_path: Path, extra: list[str], timeout: float = 120) -> dict:
    res = subprocess.run(
        usblkit("live", "-i", f"file://{NMEA}?rate=40", "--record", "rec", "--guidance",
                "station", "--scenario", str(SCENARIO), "--print", "json", "--duration-s",
                "3", *extra),
        cwd=tmp_path, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def test_fake_autopilot_receives_the_policys_goals(tmp_path: Path) -> None:
    port = free_port()
    ap = FakeAutopilot(port)
    try:
        data = _guided_run(
            tmp_path, ["--mavlink", f"udp://127.0.0.1:{port}", "--goal-rate-hz", "5"]
        )
        time.sleep(0.3)
    finally:
        ap.close()
    decisions = _jsonl(tmp_path / "rec" / "decisions.jsonl")
    assert decisions
    assert data["mavlink_messages"] >= 1
    targets = [m for m in ap.received if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    beats = [m for m in ap.received if m.get_type() == "HEARTBEAT"]
    assert beats
    assert all(b.type == 6 for b in beats)
    assert targets
    goals = {(round(d["goal_latitude_deg"] * 1e7), round(d["goal_longitude_deg"] * 1e7))
             for d in decisions}  # fmt: skip
    for m in targets:
        assert (m.lat_int, m.lon_int) in goals
        assert m.type_mask == 0x0DF8
        assert m.coordinate_frame == 6
        assert m.target_system == 1  # the fake vehicle's system id, from its heartbeat
    # the first goal is the policy's own choice from the logged inputs
    first = next(d for d in decisions if d["kind"] == "goal")
    assert _station_goal(first) == pytest.approx(
        [first["goal_east_m"], first["goal_north_m"]], abs=1e-6
    )


def _station_goal(d: dict) -> list[float]:
    """The station policy asked again with the first decision's logged inputs."""
    from usblkit.cli._common import scenario_with
    from usblkit.mission.config import MissionSetup
    from usblkit.mission.guidance import FormationPlan
    from usblkit.policy_registry import GUIDANCE_REGISTRY

    setup = MissionSetup.from_scenario(scenario_with(str(SCENARIO)))
    policy = GUIDANCE_REGISTRY.get("station")(setup)
    now = np.array(d["task_point_now"])
    vel = np.array(d["velocity"])
    J = int(round(max(600.0, 2 * setup.config.decision_interval, setup.config.horizon)
                  / setup.config.time_step))  # fmt: skip
    rows = now + vel * (np.arange(J + 1)[:, None, None] * setup.config.time_step)
    spacing = np.resize(setup.fleet.min_spacing, len(now))
    plan = FormationPlan(rows, spacing, np.array(d["usv_pose"]), np.array(d["depth_m"]))
    leg = policy.start(plan)
    return list(
        leg.track.pose(min(setup.usv.speed * setup.config.decision_interval, leg.track.length))[:2]
    )


def test_dry_run_sends_nothing(tmp_path: Path) -> None:
    port = free_port()
    ap = FakeAutopilot(port)
    try:
        data = _guided_run(tmp_path, ["--mavlink", f"udp://127.0.0.1:{port}", "--dry-run"])
        time.sleep(0.3)
    finally:
        ap.close()
    assert ap.received == []
    logged = _jsonl(tmp_path / "rec" / "mavlink.jsonl")
    assert logged
    assert all(r["dry_run"] for r in logged)
    assert data["mavlink_messages"] == len(logged)


def test_mission_upload_of_the_next_leg(tmp_path: Path) -> None:
    port = free_port()
    ap = FakeAutopilot(port, mission=True)
    try:
        _guided_run(tmp_path, ["--mavlink", f"udp://127.0.0.1:{port}", "--mavlink-mode", "mission"])
        time.sleep(0.3)
    finally:
        ap.close()
    assert ap.uploads, [m.get_type() for m in ap.received]
    items = ap.uploads[-1]
    n = max(items) + 1
    assert sorted(items) == list(range(n))
    assert items[0].command == 16
    assert items[1].command == 178
    assert all(items[k].command == 16 for k in range(2, n))
    # the leg from the USV (home), a speed item, then waypoints along the leg
    import pyproj

    geod = pyproj.Geod(ellps="WGS84")
    lat = np.array([items[k].x for k in range(n)]) * 1e-7
    lon = np.array([items[k].y for k in range(n)]) * 1e-7
    wp_lat, wp_lon = lat[2:], lon[2:]  # along the leg (home is the USV, maybe off it)
    _, _, step = geod.inv(wp_lon[:-1], wp_lat[:-1], wp_lon[1:], wp_lat[1:])
    decisions = [d for d in _jsonl(tmp_path / "rec" / "decisions.jsonl") if d["kind"] == "goal"]
    lengths = [d["leg_length_m"] for d in decisions]
    assert np.all(step <= max(5.0, max(lengths) / 20.0) * 1.05 + 0.5)
    assert step.sum() <= max(lengths) + 1.0


# ---- the explorer's live view ---------------------------------------------------------------


def test_explorer_live_view_reads_the_live_geojson(tmp_path: Path) -> None:
    pytest.importorskip("bokeh")
    from usblkit.explorer.live import live_frame
    from usblkit.formats import geojson
    from usblkit.live.outputs import live_features

    assert "waiting for" in live_frame(tmp_path / "none.geojson").message
    lt = LiveTracker([("file", "nmea")], TrackSettings())
    for line in NMEA.read_text().splitlines():
        lt.feed(0, line, 0.0)
    goal = np.array([10.0, 20.0])
    path = tmp_path / "live.geojson"
    path.write_text(geojson.dumps(live_features(lt, goal=goal)))
    fr = live_frame(path)
    usv = lt.usv_east_north()
    assert usv is not None
    assert fr.usv is not None
    assert fr.goal is not None
    assert sorted(fr.targets) == sorted(lt.tracks)
    for name, tr in lt.tracks.items():
        d_live = tr.mean[:2] - usv
        d_view = np.subtract(fr.targets[name], fr.usv)
        assert np.linalg.norm(d_view - d_live) < 1e-4 * np.linalg.norm(d_live) + 0.002
        assert name in fr.ellipses
        assert name in fr.tracks
    assert np.linalg.norm(np.subtract(fr.goal, fr.usv) - (goal - usv)) < 0.05


def test_explore_live_serves_the_page(tmp_path: Path) -> None:
    pytest.importorskip("bokeh")
    import urllib.request

    proc = subprocess.Popen(
        usblkit("explore", "--live", str(tmp_path / "live.geojson"), "--port", "0",
                "--stop-after", "20"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "serving http://127.0.0.1:" in line, line
        url = line.split("serving ", 1)[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as page:
            html = page.read().decode()
        assert page.status == 200
        assert "usblkit live" in html
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


def test_serial_input_through_a_pty(tmp_path: Path) -> None:
    """A serial port (pyserial on a pseudo-terminal): the EvoLogics example written into it at
    4800 baud's pace or faster gives `track`'s filtered output."""
    pytest.importorskip("serial")
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        name = os.ttyname(slave)
        live = Live(["-i", f"serial://{name}?baud=115200#format=evologics", "--record", "rec"],
                    tmp_path)  # fmt: skip
        live.wait_for("open")
        for line in EVO.read_text().splitlines():
            os.write(master, (line + "\r\n").encode())
            time.sleep(0.001)
        n = sum(1 for x in EVO.read_text().splitlines() if x.strip())
        live.wait_for(f" {n} lines")
        code, _ = live.stop()
    finally:
        os.close(master)
        os.close(slave)
    assert code == 130, "".join(live.err)[-2000:]
    data = json.loads((tmp_path / "rec" / "live.json").read_text())
    assert_equals_track(data["targets"], track_reference(EVO, "evologics"))
