"""The inputs of ``usblkit live``: URLs, and one reading thread per input.

An input is a URL, with its log format as a fragment (``#format=evologics``; default the
command's ``--format``):

* ``udp://HOST:PORT`` — bind HOST:PORT and read datagrams, each one or more lines (a device or a
  multiplexer that sends NMEA over UDP, the usual port 10110);
* ``tcp://HOST:PORT`` — connect to a device's TCP server (an EvoLogics modem's port 9200, a
  serial-to-Ethernet converter) and read its byte stream as lines; when the connection drops or
  cannot be made, try again after 0.5 s, doubling to at most ``reconnect_max`` [s];
* ``serial:///dev/ttyUSB0?baud=115200`` — a serial port through pyserial (8N1);
* ``file://LOG?rate=R`` — replay a log, paced by the times in its lines at R times real time
  (``rate=0``: as fast as it can be read; a recording of ``usblkit live`` is paced by its
  receive times).

HOST defaults to nothing: it must be given, and a HOST that is not a loopback address
(127.0.0.0/8, ``::1``, ``localhost``) is allowed but named in a one-line warning
(:func:`loopback_warning`), so that a live run listens on or connects to the network only when
asked to. Every source runs in its own daemon thread and puts ``(input, line, receive time)``
on one queue, so a stalled input never blocks the others. A line is cut at ``\\n`` and loses its
``\\r``; a datagram's last line needs no line end; the part line left when a TCP connection
drops is delivered as it is (the reader rejects it, and the recording keeps it).
"""

from __future__ import annotations

import ipaddress
import math
import queue
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

__all__ = [
    "EVENT",
    "LINE",
    "InputUrl",
    "Source",
    "check_listen",
    "is_loopback",
    "loopback_warning",
    "parse_input",
    "paced_lines",
    "start_source",
]

SCHEMES = ("udp", "tcp", "serial", "file")
#: Kinds of queue items: a line, or an event of the source (connected, dropped, ended, error).
LINE, EVENT = "line", "event"
#: Largest UDP datagram read [bytes].
DATAGRAM = 65536
#: Receive buffer asked for a UDP input [bytes].
RECEIVE_BUFFER = 4 << 20


@dataclass(frozen=True)
class InputUrl:
    """A parsed input URL (module docstring).

    Attributes
    ----------
    text : str
        The URL as given.
    scheme : {"udp", "tcp", "serial", "file"}
    host : str
        UDP/TCP host ("" otherwise).
    port : int
        UDP/TCP port (0 otherwise).
    path : str
        Serial device or log file ("" otherwise).
    fmt : str
        Log format of its lines.
    baud : int
        Serial speed [bit/s].
    rate : float
        Replay speed-up of a file (0: as fast as possible).
    """

    text: str
    scheme: str
    fmt: str
    host: str = ""
    port: int = 0
    path: str = ""
    baud: int = 115200
    rate: float = 1.0

    @property
    def name(self) -> str:
        """The URL without its fragment (how the status names it)."""
        return self.text.split("#", 1)[0]


def parse_input(text: str, *, default_format: str, formats: tuple[str, ...]) -> InputUrl:
    """Parse an input URL; a one-line :class:`ValueError` naming what is wrong.

    ``formats`` are the formats read as streams (:func:`usblkit.vocab.stream_log_formats`).
    """
    shown = f"--input {text!r}"
    parts = urlsplit(text)
    scheme = parts.scheme.lower()
    if scheme not in SCHEMES:
        raise ValueError(
            f"{shown}: the scheme must be one of {', '.join(s + '://' for s in SCHEMES)}; "
            f"got {parts.scheme + '://' if parts.scheme else 'none'}"
        )
    fmt = default_format
    if parts.fragment:
        key, _, value = parts.fragment.partition("=")
        if key != "format" or not value:
            raise ValueError(f"{shown}: the fragment must be #format=NAME; got #{parts.fragment}")
        fmt = value
    if fmt not in formats:
        raise ValueError(f"{shown}: format must be one of {', '.join(formats)}; got {fmt!r}")
    query = parse_qs(parts.query, keep_blank_values=True)
    allowed = {"serial": {"baud"}, "file": {"rate"}}.get(scheme, set())
    extra = sorted(set(query) - allowed)
    if extra:
        what = ", ".join(sorted(allowed)) or "none"
        raise ValueError(f"{shown}: unknown parameter {extra[0]!r} (allowed: {what})")
    if scheme in ("udp", "tcp"):
        host = parts.hostname or ""
        try:
            port = parts.port
        except ValueError:
            port = None
        if not host or port is None or not 1 <= port <= 65535:
            raise ValueError(f"{shown}: give {scheme}://HOST:PORT with PORT in 1..65535")
        return InputUrl(text, scheme, fmt, host=host, port=port)
    path = unquote(parts.netloc + parts.path)
    if not path:
        raise ValueError(f"{shown}: give the {'device' if scheme == 'serial' else 'file'} path")
    if scheme == "serial":
        baud = _number(query, "baud", 115200, shown, integer=True)
        if not 50 <= baud <= 4_000_000:
            raise ValueError(f"{shown}: baud must be in 50..4000000; got {baud:g}")
        return InputUrl(text, scheme, fmt, path=path, baud=int(baud))
    rate = _number(query, "rate", 1.0, shown, integer=False)
    if not (rate == 0.0 or 1e-3 <= rate <= 1e6):
        raise ValueError(f"{shown}: rate must be 0 (as fast as possible) or in 0.001..1e6")
    if not Path(path).is_file():
        raise ValueError(f"{shown}: no such file {path!r}")
    return InputUrl(text, scheme, fmt, path=path, rate=rate)


def _number(
    query: dict[str, list[str]], key: str, default: float, shown: str, *, integer: bool
) -> float:
    if key not in query:
        return default
    value = query[key][-1]
    try:
        number = float(int(value)) if integer else float(value)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{shown}: {key} must be {kind}; got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{shown}: {key} must be finite; got {value!r}")
    return number


def check_listen(url: InputUrl) -> None:
    """Bind a ``udp://`` input's address once, to refuse a port in use or a bad host up front
    (a one-line ValueError); other inputs are not checked here."""
    if url.scheme != "udp":
        return
    family = socket.AF_INET6 if ":" in url.host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_DGRAM) as sock:
            sock.bind((url.host, url.port))
    except OSError as exc:
        raise ValueError(
            f"--input {url.text!r}: cannot listen on {url.host}:{url.port} "
            f"({exc.strerror or exc}); is another program (or usblkit live) using it?"
        ) from None


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``."""
    if host.lower() in ("localhost", "localhost.", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def loopback_warning(url: str, host: str, what: str) -> str | None:
    """The warning for a non-loopback ``host`` (None for loopback)."""
    if is_loopback(host):
        return None
    return f"usblkit: warning: {url} {what} {host}, which is not a loopback address"


# ---- sources -------------------------------------------------------------------------------

Emit = Callable[[tuple[str, int, str, float]], None]


@dataclass
class Source:
    """One input's reading thread (:func:`start_source`); ``stop`` ends it."""

    index: int
    url: InputUrl
    emit: Emit
    stop: threading.Event = field(default_factory=threading.Event)
    reconnect_max: float = 10.0
    thread: threading.Thread | None = None

    def line(self, text: str) -> None:
        self.emit((LINE, self.index, text, time.time()))

    def event(self, what: str) -> None:
        self.emit((EVENT, self.index, what, time.time()))

    def lines_of(self, data: bytes, rest: bytes, *, final: bool) -> bytes:
        """Deliver the complete lines of ``rest + data``; return what is left (``final``: all)."""
        buf = rest + data
        *whole, tail = buf.split(b"\n")
        for raw in whole:
            self.line(raw.decode("utf-8", errors="replace").rstrip("\r"))
        if final and tail:
            self.line(tail.decode("utf-8", errors="replace").rstrip("\r"))
            return b""
        return tail

    def run(self) -> None:
        try:
            {"udp": self._udp, "tcp": self._tcp, "serial": self._serial, "file": self._file}[
                self.url.scheme
            ]()
        except Exception as exc:  # one line in the status; the other inputs go on
            self.event(f"error: {type(exc).__name__}: {exc}")
        finally:
            self.event("ended")

    def _udp(self) -> None:
        family = socket.AF_INET6 if ":" in self.url.host else socket.AF_INET
        with socket.socket(family, socket.SOCK_DGRAM) as sock:
            # a large receive buffer rides out a burst while this thread waits for the CPU
            # (the kernel caps it at net.core.rmem_max)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            sock.bind((self.url.host, self.url.port))  # no SO_REUSEADDR: one listener a port
            sock.settimeout(0.2)
            self.event("listening")
            while not self.stop.is_set():
                try:
                    data = sock.recv(DATAGRAM)
                except TimeoutError:
                    continue
                self.lines_of(data, b"", final=True)

    def _tcp(self) -> None:
        delay = 0.5
        while not self.stop.is_set():
            try:
                sock = socket.create_connection((self.url.host, self.url.port), timeout=2.0)
            except OSError as exc:
                self.event(f"cannot connect ({exc.strerror or exc}); retrying in {delay:g} s")
                self.stop.wait(delay)
                delay = min(2.0 * delay, self.reconnect_max)
                continue
            delay = 0.5
            self.event("connected")
            rest = b""
            with sock:
                sock.settimeout(0.2)
                while not self.stop.is_set():
                    try:
                        data = sock.recv(DATAGRAM)
                    except TimeoutError:
                        continue
                    except OSError:
                        data = b""
                    if not data:
                        break
                    rest = self.lines_of(data, rest, final=False)
            self.lines_of(b"", rest, final=True)
            if not self.stop.is_set():
                self.event("dropped; reconnecting")
                self.stop.wait(delay)

    def _serial(self) -> None:
        try:
            import serial
        except ImportError:
            raise RuntimeError("serial inputs need pyserial: pip install 'usblkit[live]'") from None
        with serial.serial_for_url(self.url.path, baudrate=self.url.baud, timeout=0.2) as port:
            self.event("open")
            rest = b""
            while not self.stop.is_set():
                data = port.read(port.in_waiting or 1)
                if data:
                    rest = self.lines_of(data, rest, final=False)
            self.lines_of(b"", rest, final=True)

    def _file(self) -> None:
        with open(self.url.path, encoding="utf-8", errors="replace", newline="") as fh:
            for text, wait in paced_lines(fh, fmt=self.url.fmt, rate=self.url.rate):
                if wait > 0.0 and self.stop.wait(wait):
                    return
                if self.stop.is_set():
                    return
                self.line(text)
        self.event("end of file")


def start_source(source: Source) -> Source:
    """Start ``source``'s thread (a daemon: it never keeps the process alive)."""
    source.thread = threading.Thread(
        target=source.run, name=f"usblkit-input-{source.index}", daemon=True
    )
    source.thread.start()
    return source


def paced_lines(lines: Iterable[str], *, fmt: str, rate: float) -> Iterator[tuple[str, float]]:
    """The lines of a log with how long to wait before each one [s] at ``rate`` × real time.

    The times are those ``track``'s reader finds in each line
    (:class:`usblkit.formats.fieldlog.LineReader`: GNSS, heading and fix times, on the date of
    the first dated sentence once known; a recording of ``usblkit live``: its receive times);
    a line without one goes at once. ``fmt`` says whether the log is a recording. A time earlier
    than the last one does not wait. ``rate`` 0: no waiting.
    """
    from usblkit.formats import fieldlog, recording

    reader = None if fmt == "recording" or rate == 0.0 else fieldlog.LineReader()
    start_wall: float | None = None
    start_time = 0.0
    last = -math.inf
    on_utc: bool | None = None  # the clock the pacing follows (UTC or times of day): the first
    for raw in lines:
        text = raw.rstrip("\r\n")
        stamp: float | None = None
        if rate > 0.0 and fmt == "recording":
            parsed = recording.split(text)
            stamp = parsed[0] if parsed is not None else None
        elif reader is not None:
            reader.feed(text)
            reader.take()
            if reader.line_time is not None:
                t, absolute = reader.line_time
                if on_utc is None:
                    on_utc = absolute
                base = reader.time_base
                if absolute == on_utc:
                    stamp = t
                elif base is not None:  # the other clock, through the date
                    stamp = t - base if absolute else t + base
        wait = 0.0
        if stamp is not None:
            if start_wall is None:
                start_wall, start_time = time.monotonic(), stamp
            elif stamp > last:
                wait = start_wall + (stamp - start_time) / rate - time.monotonic()
            last = max(last, stamp)
        yield text, max(wait, 0.0)


#: Lines the queue holds at most: a source that reads faster than the lines are processed (a
#: file replayed at once) waits, so the memory stays bounded; a network source never gets near.
QUEUE_LINES = 10_000


class LineQueue:
    """The one queue every source puts its lines and events on (bounded: :data:`QUEUE_LINES`)."""

    def __init__(self) -> None:
        self.q: queue.Queue[tuple[str, int, str, float]] = queue.Queue(maxsize=QUEUE_LINES)

    def put(self, item: tuple[str, int, str, float]) -> None:
        self.q.put(item)

    def get(self, timeout: float) -> tuple[str, int, str, float] | None:
        try:
            return self.q.get(timeout=timeout)
        except queue.Empty:
            return None
