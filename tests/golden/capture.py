"""Capture the golden outputs pinned by ``tests/test_golden.py``.

Run ``python tests/golden/capture.py`` only when a change of numbers is intended and explained
in the commit message: the golden files pin what the package computed *before* a refactoring,
so that a restructuring which is meant to change nothing is checked to change nothing.

Pinned (issue 14): ``reproduce --quick`` results.json (minus its provenance), the CSVs of a
10-minute ``simulate`` on the paper scenario, a ``sweep`` results.csv, and ``plan_route`` on
the §4.1 example and three random instances (every float as ``float.hex``).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent

SWEEP_SPEC = """\
scenario = "paper"
name = "golden"
[axes]
m = [1, 2, 4]
depth_m = [400.0, 800.0]
horizontal_distance_m = { start = 0.0, stop = 3000.0, num = 5 }
estimator = ["shared-offset"]
[run]
monte_carlo = true
samples = 300
seed = 7
cells_per_task = 4
"""

SIMULATE_ARGS = ["--duration", "600", "--seed", "3", "--frames", "2"]


def random_instances() -> list[dict[str, Any]]:
    """Three reproducible random planning problems (m = 3, 4, 5), all solvable in avoid mode."""
    rng = np.random.default_rng(20261216)
    out: list[dict[str, Any]] = []
    while len(out) < 3:
        m = 3 + len(out)
        centres = rng.uniform(0.0, 80.0, size=(m, 2))
        r_hat = rng.uniform(2.0, 6.0, size=m)
        d = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        if np.any(d < (r_hat[:, None] + r_hat[None, :]) + 6.0):
            continue
        start = (-20.0, -20.0, float(rng.uniform(-math.pi, math.pi)))
        goal = (110.0, 100.0, float(rng.uniform(-math.pi, math.pi)))
        out.append(
            {
                "start": list(start),
                "goal": list(goal),
                "circles": [
                    [float(c[0]), float(c[1]), float(r)]
                    for c, r in zip(centres, r_hat, strict=True)
                ],
                "turning_radius": 4.0,
            }
        )
    return out


def _hex(a: Any) -> Any:
    arr = np.asarray(a, dtype=float)
    return [float(v).hex() for v in arr.ravel()]


def route_record(route: Any) -> dict[str, Any]:
    """Every number of a Route, exactly."""
    return {
        "length": float(route.length).hex(),
        "order": list(route.order),
        "directions": list(route.directions),
        "contact_angles": _hex(route.contact_angles),
        "contacts": _hex(route.contacts),
        "min_clearance": _hex(route.min_clearance),
        "legs": [
            {"word": leg.word, "segment_lengths": _hex(leg.segment_lengths)} for leg in route.legs
        ],
    }


def plan_records() -> dict[str, Any]:
    from usblkit import planning

    ex = planning.paper_example()
    rec: dict[str, Any] = {
        "paper_avoid": route_record(ex.plan(mode="avoid")),
        "paper_touch": route_record(ex.plan(mode="touch")),
        "random": [],
    }
    for inst in random_instances():
        route = planning.plan_route(
            inst["start"], inst["goal"], inst["circles"], turning_radius=inst["turning_radius"]
        )
        rec["random"].append({"problem": inst, "route": route_record(route)})
    return rec


def run_cli(*args: str) -> None:
    exe = Path(sys.executable).with_name("usblkit")
    subprocess.run([str(exe), *args], check=True, capture_output=True, text=True)


def reproduce_results(tmp: Path) -> dict[str, Any]:
    run_cli("reproduce", "--quick", "--out", str(tmp / "rep"))
    res = json.loads((tmp / "rep" / "results.json").read_text())
    res.pop("provenance", None)
    return res


def simulate_csvs(tmp: Path) -> dict[str, str]:
    run_cli("simulate", "--out", str(tmp / "sim"), *SIMULATE_ARGS)
    return {p.name: p.read_text() for p in sorted((tmp / "sim").glob("*.csv"))}


def sweep_csv(tmp: Path) -> str:
    spec = tmp / "golden_sweep.toml"
    spec.write_text(SWEEP_SPEC)
    run_cli("sweep", str(spec), "--out", str(tmp / "sweep"), "--scheduler", "synchronous")
    return (tmp / "sweep" / "results.csv").read_text()


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (HERE / "reproduce_quick_results.json").write_text(
            json.dumps(reproduce_results(tmp), indent=1, sort_keys=True) + "\n"
        )
        for name, text in simulate_csvs(tmp).items():
            (HERE / f"simulate_{name}").write_text(text)
        (HERE / "sweep_results.csv").write_text(sweep_csv(tmp))
    (HERE / "plan_routes.json").write_text(json.dumps(plan_records(), indent=1) + "\n")


if __name__ == "__main__":
    main()
