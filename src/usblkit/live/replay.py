"""``usblkit replay``: a log sent out as a device would, paced by the times in its lines.

* ``udp://HOST:PORT``: each line is one datagram (with ``\\r\\n``), sent to HOST:PORT.
* ``tcp://HOST:PORT``: a TCP server on HOST:PORT, as a device's (an EvoLogics modem's, a serial
  server's): it waits for a client, then streams the lines to it; when the client goes, it waits
  for the next one and carries on from the next line (no line is sent twice).

The pacing is :func:`usblkit.live.streams.paced_lines` (rate R × real time by the lines' own
times; R = 0: at once).
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterable
from pathlib import Path

from usblkit.live.streams import InputUrl, paced_lines

__all__ = ["replay"]


def replay(path: Path, url: InputUrl, *, fmt: str, rate: float, wait: float = 60.0) -> int:
    """Send the lines of ``path`` to ``url`` (module docstring); the number sent."""
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        lines = paced_lines(fh, fmt=fmt, rate=rate)
        if url.scheme == "udp":
            return _udp(lines, url)
        return _tcp(lines, url, wait)


def _udp(lines: Iterable[tuple[str, float]], url: InputUrl) -> int:
    family = socket.AF_INET6 if ":" in url.host else socket.AF_INET
    sent = 0
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        for text, delay in lines:
            if delay > 0.0:
                time.sleep(delay)
            try:
                sock.sendto((text + "\r\n").encode("utf-8"), (url.host, url.port))
            except ConnectionRefusedError:  # nobody listening yet (ICMP): the line is lost
                continue
            sent += 1
    return sent


def _tcp(lines: Iterable[tuple[str, float]], url: InputUrl, wait: float) -> int:
    family = socket.AF_INET6 if ":" in url.host else socket.AF_INET
    sent = 0
    with socket.socket(family, socket.SOCK_STREAM) as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind((url.host, url.port))
        server.listen(1)
        server.settimeout(wait)
        client = None
        try:
            for text, delay in lines:
                if delay > 0.0:
                    time.sleep(delay)
                data = (text + "\r\n").encode("utf-8")
                while True:
                    if client is None:
                        try:
                            client, _ = server.accept()
                        except TimeoutError:
                            raise ValueError(
                                f"replay: no client connected to {url.name} within {wait:g} s"
                            ) from None
                    try:
                        client.sendall(data)
                        break
                    except OSError:  # the client went: wait for the next one
                        client.close()
                        client = None
                sent += 1
        finally:
            if client is not None:
                client.close()
    return sent
