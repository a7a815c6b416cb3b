"""Shared helper for the benchmark scripts: write one section of docs/performance.md.

Each ``bench_<topic>.py`` measures in one run and calls :func:`write_section`, which replaces the
text between ``<!-- bench:<topic> -->`` and ``<!-- /bench:<topic> -->`` (appending the section
when it is new), so scripts can be re-run one at a time without clobbering the others. Every
section ends with the machine, the date, how long the script took and the 1-min load average
before and after it (:func:`begin` marks the start: ``run_all.py`` calls it before each script;
a script run alone starts when this module is imported).

A script states each headline number against its target with :func:`status`; ``run_all.py``
gathers them into the status table at the top of docs/performance.md, so that every claim there
comes from the same run.
"""

from __future__ import annotations

import os
import platform
import re
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

PERF = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
HEADER = (
    "# Performance\n\n"
    "Measured by `make bench` (all scripts in `benchmarks/`) or one script at a time "
    "(`.venv/bin/python benchmarks/bench_<topic>.py`). Each section records the machine and "
    "date of its own run. Targets come from the issues; timings are wall clock, best of "
    "several repeats.\n"
)


def load() -> float:
    """The 1-min load average now."""
    return os.getloadavg()[0]


_START = {"time": time.perf_counter(), "load": load()}


def begin() -> None:
    """Mark the start of a script (its section's duration and load before)."""
    _START.update(time=time.perf_counter(), load=load())


@dataclass(frozen=True)
class Status:
    """One headline number of a section against its target."""

    section: str
    what: str
    measured: str
    target: str
    met: bool | None  # None: no target, reported only


STATUS: list[Status] = []


def status(
    section: str, what: str, measured: str, target: str = "", met: bool | None = None
) -> None:
    """Record a headline number for the status table of ``run_all.py``."""
    STATUS.append(Status(section, what, measured, target, met))


def machine() -> str:
    """One line describing where the numbers were measured."""
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, NumPy {np.__version__}, "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M')} UTC"
    )


def replace_block(text: str, topic: str, block: str) -> str:
    """``text`` with the ``topic`` block replaced by ``block`` (appended when new)."""
    begin_tag, end_tag = f"<!-- bench:{topic} -->", f"<!-- /bench:{topic} -->"
    block = f"{begin_tag}\n{block.strip()}\n{end_tag}"
    pattern = re.compile(re.escape(begin_tag) + r".*?" + re.escape(end_tag), re.DOTALL)
    if pattern.search(text):
        return pattern.sub(lambda _m: block, text)
    return text.rstrip() + "\n\n" + block + "\n"


def write_section(topic: str, markdown: str) -> None:
    """Replace (or append) the ``topic`` section of docs/performance.md."""
    took = time.perf_counter() - _START["time"]
    footer = (
        f"_Measured on {machine()}: {took:.0f} s, 1-min load average "
        f"{_START['load']:.1f} before, {load():.1f} after._"
    )
    text = PERF.read_text() if PERF.exists() else HEADER
    PERF.parent.mkdir(parents=True, exist_ok=True)
    PERF.write_text(replace_block(text, topic, f"{markdown.strip()}\n\n{footer}"))
    print(markdown)
