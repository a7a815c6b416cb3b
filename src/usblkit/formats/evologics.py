r"""EvoLogics S2C USBL notifications ``USBLLONG`` and ``USBLANGLES``: read and write.

The S2C modems' AT command interface ("S2C Communication Protocol Guide", the
``USBLLONG``/``USBLANGLES`` asynchronous notifications) prints, one per line, either bare (AT
command mode) or framed as ``+++AT:<length>:<payload>`` in data mode, where ``<length>`` is the
number of characters of the payload (checked here, the format's only integrity check):

* ``USBLLONG,<current time>,<measurement time>,<remote address>,<X>,<Y>,<Z>,<E>,<N>,<U>,
  <roll>,<pitch>,<yaw>,<propagation time>,<RSSI>,<integrity>,<accuracy>``: times [s] of the
  device clock (the notification's and the signal reception's), the remote modem's address,
  its position in the transceiver's own frame (X, Y, Z [m]) and motion-compensated in
  east-north-up (E, N, U [m]) relative to the transceiver, the transceiver's attitude [rad],
  the one-way propagation time [µs], RSSI [dB re 1 V], signal integrity and the position
  accuracy estimate [m];
* ``USBLANGLES,<current time>,<measurement time>,<remote address>,<lbearing>,<lelevation>,
  <bearing>,<elevation>,<roll>,<pitch>,<yaw>,<RSSI>,<integrity>,<accuracy>``: the direction
  only (local and motion-compensated bearing and elevation [rad]), sent when no range is
  available.

The device clock is seconds since the Unix epoch when the modem's clock was set to UTC (the
usual set-up, and what :func:`usbllong` writes); a clock counting from power-on needs the offset
to UTC from the user.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from usblkit.formats.nmea import SentenceError

__all__ = ["UsblAngles", "UsblLong", "parse", "usbllong"]

_FRAME = re.compile(r"^\+\+\+AT:(\d+):(.*)$")


@dataclass(frozen=True)
class UsblLong:
    """A ``USBLLONG`` notification (SI units, module docstring)."""

    current_time: float
    measurement_time: float
    remote_address: int
    xyz: tuple[float, float, float]
    enu: tuple[float, float, float]
    attitude: tuple[float, float, float]
    propagation_time: float  #: [s] (the sentence's µs)
    rssi: float
    integrity: float
    accuracy: float


@dataclass(frozen=True)
class UsblAngles:
    """A ``USBLANGLES`` notification (angles [rad])."""

    current_time: float
    measurement_time: float
    remote_address: int
    local_bearing: float
    local_elevation: float
    bearing: float
    elevation: float
    attitude: tuple[float, float, float]
    rssi: float
    integrity: float
    accuracy: float


def _floats(fields: list[str], n: int, what: str) -> list[float]:
    if len(fields) != n:
        raise SentenceError("malformed", f"{what} has {len(fields)} fields; expected {n}")
    try:
        out = [float(f) for f in fields]
    except ValueError:
        raise SentenceError("malformed", f"{what} has a non-numeric field") from None
    if not all(math.isfinite(v) for v in out):
        raise SentenceError("malformed", f"{what} has a non-finite field")
    return out


def parse(line: str) -> UsblLong | UsblAngles:
    """One notification line, bare or ``+++AT:<len>:`` framed.

    Raises
    ------
    SentenceError
        ``length`` (the frame's length disagrees with its payload), ``unknown`` (another
        notification) or ``malformed``.
    """
    text = line.strip()
    m = _FRAME.match(text)
    if m:
        length, text = int(m.group(1)), m.group(2)
        if length != len(text):
            raise SentenceError("length", f"frame length {length} != payload length {len(text)}")
    head, _, rest = text.partition(",")
    fields = rest.split(",")
    if head == "USBLLONG":
        v = _floats(fields, 16, "USBLLONG")
        if v[2] != int(v[2]) or v[2] < 0:
            raise SentenceError("malformed", f"USBLLONG remote address {v[2]:g} is not an address")
        return UsblLong(
            v[0], v[1], int(v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), (v[9], v[10], v[11]),
            v[12] * 1e-6, v[13], v[14], v[15],
        )  # fmt: skip
    if head == "USBLANGLES":
        v = _floats(fields, 13, "USBLANGLES")
        if v[2] != int(v[2]) or v[2] < 0:
            raise SentenceError("malformed", "USBLANGLES remote address is not an address")
        return UsblAngles(
            v[0], v[1], int(v[2]), v[3], v[4], v[5], v[6], (v[7], v[8], v[9]), v[10], v[11], v[12]
        )
    raise SentenceError("unknown", f"not a USBL notification: {head[:20]!r}")


def usbllong(
    *,
    current_time: float,
    measurement_time: float,
    remote_address: int,
    enu: tuple[float, float, float],
    heading: float,
    propagation_time: float,
    rssi: float,
    integrity: float,
    accuracy: float,
    framed: bool = True,
) -> str:
    """A ``USBLLONG`` line; X, Y, Z are the ENU offset rotated into the transceiver's frame.

    The keywords are the fields of the S2C ``USBLLONG`` notification in the order of the
    EvoLogics manual (the rotated X, Y, Z and the attitude are derived from ``enu`` and
    ``heading``), so they stay one keyword per field rather than a grouping of this module's.

    The transceiver is taken level (roll = pitch = 0) with yaw = the heading [rad], X forward,
    Y to port, Z up: :math:`X = E\\sin H + N\\cos H`, :math:`Y = -E\\cos H + N\\sin H`.
    """
    e, n, u = enu
    x = e * math.sin(heading) + n * math.cos(heading)
    y = -e * math.cos(heading) + n * math.sin(heading)
    payload = (
        f"USBLLONG,{current_time:.6f},{measurement_time:.6f},{int(remote_address)},"
        f"{x:.4f},{y:.4f},{u:.4f},{e:.4f},{n:.4f},{u:.4f},0.0000,0.0000,{heading:.4f},"
        f"{round(propagation_time * 1e6)},{round(rssi)},{round(integrity)},{accuracy:.4f}"
    )
    return f"+++AT:{len(payload)}:{payload}" if framed else payload
