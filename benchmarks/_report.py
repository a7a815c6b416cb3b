"""Shared helper for the benchmark scripts: write one section of docs/performance.md.

Each ``bench_<topic>.py`` measures in one run and calls :func:`write_section`, which replaces the
text between ``<!-- bench:<topic> -->`` and ``<!-- /bench:<topic> -->`` (appending the section
when it is new), so scripts can be re-run one at a time without clobbering the others.
"""

from __future__ import annotations

import os
import platform
import re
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


def machine() -> str:
    """One line describing where the numbers were measured."""
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, NumPy {np.__version__}, "
        f"{datetime.now(UTC).strftime('%Y-%m-%d')}"
    )


def write_section(topic: str, markdown: str) -> None:
    """Replace (or append) the ``topic`` section of docs/performance.md."""
    begin, end = f"<!-- bench:{topic} -->", f"<!-- /bench:{topic} -->"
    block = f"{begin}\n{markdown.strip()}\n\n_Measured on {machine()}._\n{end}"
    text = PERF.read_text() if PERF.exists() else HEADER
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
    text = (
        pattern.sub(lambda _m: block, text)
        if pattern.search(text)
        else text.rstrip() + "\n\n" + block + "\n"
    )
    PERF.parent.mkdir(parents=True, exist_ok=True)
    PERF.write_text(text)
    print(markdown)
