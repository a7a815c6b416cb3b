"""Benchmark: the main job, ``usblkit reproduce`` (what ``make demo`` runs) and ``--quick``.

Each run is a fresh process, as a user starts it, into a new temporary folder: wall clock and
CPU time (user + sys of the process and of the guidance study's worker processes), with the
load average before and after each run (the machine may be shared: CPU time moves less with
the load than wall time, and the quick / default ratio less than either). Target (two
commands on any fresh machine): the default run <= 30 s wall on an idle 2-core machine.
``--full`` (20 missions per guidance policy pair) is not timed here: minutes.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import status, write_section
from usblkit.beyond import STUDY_MISSIONS

SCRIPT = Path(sys.executable).with_name("usblkit")


def children_cpu() -> float:
    """CPU time [s] (user + sys) of every finished child process so far (their children too)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(args: list[str]) -> tuple[float, float, float, float]:
    """(wall [s], CPU [s], load before, load after) of one ``usblkit reproduce`` run."""
    usblkit = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "usblkit"]
    with tempfile.TemporaryDirectory() as tmp:
        load0, cpu0, t0 = os.getloadavg()[0], children_cpu(), time.perf_counter()
        subprocess.run(
            [*usblkit, "reproduce", "--out", str(Path(tmp) / "out"), *args],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        wall, cpu = time.perf_counter() - t0, children_cpu() - cpu0
    return wall, cpu, load0, os.getloadavg()[0]


def main() -> None:
    rows = {name: run(args) for name, args in (("--quick", ["--quick"]), ("default", []))}
    cores = os.cpu_count()
    (qw, qc, *_), (dw, dc, *_) = rows["--quick"], rows["default"]
    lines = [
        "## The main job: `make demo` and `reproduce --quick`",
        "",
        "`usblkit reproduce` as a fresh process (imports included), one run each, wall clock",
        "and CPU time (user + sys, the guidance study's worker processes included), with the",
        f"1-min load average on the {cores} cores before and after. The default run",
        f"(`make demo`) has {STUDY_MISSIONS['default']} paired missions per guidance policy",
        f"pair, `--quick` {STUDY_MISSIONS['quick']} (10 min of the survey only), `--full`",
        f"{STUDY_MISSIONS['full']} (not timed here). Target: default <= 30 s wall, idle.",
        "",
        "| run | wall | CPU | load before / after |",
        "|---|---|---|---|",
    ]
    for name, (wall, cpu, l0, l1) in rows.items():
        lines.append(f"| `reproduce {name}` | {wall:.1f} s | {cpu:.1f} s | {l0:.1f} / {l1:.1f} |")
    lines += [
        "",
        f"Default / quick: {dw / qw:.2f}x wall, {dc / qc:.2f}x CPU.",
        "",
        "Most of the CPU of the default run is the guidance study",
        "(`usblkit.beyond.stage_guidance`). It was 20 missions per pair (180 missions); the",
        "default is now 4, with the power of each paired comparison stated in the report",
        "(docs/guidance.md), and `--full` runs 20. Its missions start before the first stage",
        "(the stage's `prepare` hook, `usblkit.reproduce.stage_prepare`) in a spawned pool of",
        "one process per core, the costliest policy pair first, while the parent draws the",
        "paper's figures; the figure's track missions come back from the same tasks. Each",
        "figure's constrained layout is computed once for its PNG and SVG. `reproduce` never",
        "compiles the kernels (`make`'s set-up builds them).",
    ]
    status("demo", "`make demo` (`reproduce`, default), fresh process, wall / CPU",
           f"{dw:.1f} s / {dc:.1f} s (load {rows['default'][2]:.1f})", "<= 30 s wall, idle",
           dw <= 30.0)  # fmt: skip
    write_section("demo", "\n".join(lines))


if __name__ == "__main__":
    main()
