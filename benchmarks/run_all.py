"""Run every ``benchmarks/bench_*.py`` in turn; each writes its section of docs/performance.md.

Then writes the run's summary at the top of docs/performance.md (the ``run`` block): when, on
which commit, how long, the 1-min load average at the start, the end and its range over the
scripts, and the status table of the headline numbers the scripts recorded
(:func:`_report.status`), so every number on the page comes from this one run. A script that
fails is reported there (and the exit status is 1); the others still run.
"""

from __future__ import annotations

import runpy
import subprocess
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _commit() -> str:
    def git(*args: str) -> str:
        out = subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True)
        return out.stdout.strip() if out.returncode == 0 else ""

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    return head + (" (with uncommitted changes)" if git("status", "--porcelain", "src") else "")


def main() -> int:
    sys.path.insert(0, str(HERE))
    import _report

    t0, load0 = time.perf_counter(), _report.load()
    loads, failed = [load0], []
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"== {script.name} (load {_report.load():.1f})", flush=True)
        _report.begin()
        try:
            runpy.run_path(str(script), run_name="__main__")
        except Exception:  # report it, run the others
            traceback.print_exc()
            failed.append(script.name)
        loads.append(_report.load())
    took = time.perf_counter() - t0
    failures = ""
    if failed:
        failures = f"\n**Failed (their sections are from an earlier run):** {', '.join(failed)}\n"
    rows = "\n".join(
        f"| {s.section} | {s.what} | {s.measured} | {s.target} | "
        f"{'' if s.met is None else ('**yes**' if s.met else '**no**')} |"
        for s in _report.STATUS
    )
    block = f"""## This run

`make bench` on commit {_commit()}, {_report.machine()}: {took / 60:.0f} min, one script after
the other. 1-min load average (a shared machine with 2 cores: other jobs run): {load0:.1f} at
the start, {_report.load():.1f} at the end, {min(loads):.1f}-{max(loads):.1f} between the
scripts; each section records its own. Speeds are stated as ratios to an anchor or floor
measured in the same script (the load moves absolute times more than ratios).
{failures}
| section | what | measured | target | met |
|---|---|---|---|---|
{rows}"""
    text = _report.PERF.read_text()
    _report.PERF.write_text(_report.replace_block(text, "run", block))
    print(block)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
