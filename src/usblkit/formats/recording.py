"""The raw recording of ``usblkit live``: every line received, with its receive time and input.

One text file, UTF-8, a header of ``#`` lines and then one line per received line, in the order
``usblkit live`` read them::

    # usblkit live recording, format 1
    # input 1 nmea udp://127.0.0.1:10110
    # input 2 evologics tcp://127.0.0.1:9200
    1767247201.416833<TAB>1<TAB>$GNGGA,060000.00,4306.000000,N,...
    1767247201.503120<TAB>2<TAB>+++AT:138:USBLLONG,...

The first field is the receive time (Unix seconds, UTC, six decimals: the computer's clock when
the line arrived), the second the input's number in the header, the rest the line exactly as
received (without its line end). ``cut -f3- live.log`` gives the raw log back.

:func:`read_recording` (``usblkit track --format recording``) reads the recorded lines with one
:class:`usblkit.formats.fieldlog.LineReader`, in the recorded order: the same reader, the same
records and the same order as the live run that wrote it (every input's lines go through the
same reader, which reads every registered line format; the formats in the header are the
inputs' as given).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from usblkit.formats.fieldlog import FieldLog, LineReader
from usblkit.vocab import stream_log_formats

__all__ = ["MAGIC", "header", "line", "read_recording", "split"]

#: The first line of a recording.
MAGIC = "# usblkit live recording, format 1"


def header(inputs: Sequence[tuple[str, str]]) -> str:
    """The header of a recording of ``inputs`` (URL, format), inputs numbered from 1."""
    rows = [MAGIC] + [f"# input {i} {fmt} {url}" for i, (url, fmt) in enumerate(inputs, 1)]
    return "\n".join(rows) + "\n"


def line(receive_time: float, index: int, text: str) -> str:
    """One recorded line (with its line end): receive time [s], input number, the line."""
    return f"{receive_time:.6f}\t{index}\t{text}\n"


def split(text: str) -> tuple[float, int, str] | None:
    """(receive time, input number, line) of a recorded line; None if it is not one."""
    parts = text.rstrip("\r\n").split("\t", 2)
    if len(parts) != 3:
        return None
    try:
        return float(parts[0]), int(parts[1]), parts[2]
    except ValueError:
        return None


def read_recording(
    lines: Iterable[str | bytes] | str, *, clock_offset: float | None = None
) -> FieldLog:
    """Read a recording (module docstring), as ``usblkit live`` read its lines.

    A line that is not ``time<TAB>input<TAB>line`` of a declared input (a last line cut by a
    crash) is counted ``skipped:malformed``. ``clock_offset`` [s] as for ``track``'s readers
    (default: paired, :class:`~usblkit.formats.fieldlog.LineReader`).
    """
    it = lines.splitlines() if isinstance(lines, str) else lines
    reader = LineReader(clock_offset=clock_offset, keep=True)
    inputs: set[int] = set()
    first = True
    for raw in it:
        text = (raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw).rstrip("\r\n")
        if first:
            if text != MAGIC:
                raise ValueError(f"not a usblkit live recording (the first line is not {MAGIC!r})")
            first = False
            continue
        if text.startswith("# input "):
            number, fmt, _url = (text[len("# input ") :].split(" ", 2) + ["", ""])[:3]
            if not number.isdigit() or fmt not in stream_log_formats():
                raise ValueError(f"recording header {text!r}: not 'input N FORMAT URL'")
            inputs.add(int(number))
            continue
        if text.startswith("#") or not text.strip():
            continue
        parsed = split(text)
        if parsed is None or parsed[1] not in inputs:
            reader.lines_read += 1
            reader.counts["lines"] += 1
            reader.skip("malformed", f"line {reader.lines_read}: not time, input and a line")
            continue
        reader.feed(parsed[2])
    if first:
        raise ValueError("the recording is empty (no header)")
    return reader.finish()
