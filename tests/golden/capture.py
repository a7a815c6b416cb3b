"""Capture the golden outputs pinned by ``tests/test_golden.py``.

Run ``python tests/golden/capture.py`` only when a change of numbers is intended and explained
in the commit message: the golden files pin what the package computed *before* a refactoring,
so that a restructuring which is meant to change nothing is checked to change nothing.

Pinned: ``reproduce --quick`` results.json (minus its provenance), the CSVs of a 10-minute
``simulate`` on the paper scenario, a ``sweep`` results.csv, and ``plan_route`` on the §4.1
example and three random instances (every float as ``float.hex``). ``tests/test_golden.py``
says how each is compared (exactly, or to a stated tolerance, and why).

Every capture also records, in ``ENVIRONMENT.json``, the machine and libraries that computed
each file (:func:`environment`: Python, platform, NumPy / SciPy / Numba / llvmlite versions,
NumPy's SIMD baseline and the dispatch targets it used, OpenBLAS's core).
``python tests/golden/capture.py --verified LABEL`` records the current machine as one that
passed the golden tests (under ``verified``, by label) without touching the golden files.
"""

from __future__ import annotations

import ctypes
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ENVIRONMENT = HERE / "ENVIRONMENT.json"
GOLDEN_FILES = (
    "reproduce_quick_results.json",
    "simulate_mission_slots.csv",
    "simulate_mission_tracks.csv",
    "simulate_mission_usv.csv",
    "sweep_results.csv",
    "plan_routes.json",
)

#: Environment variables that select another CPU code path (tools/test-emulated-cpu sets them).
CODE_PATH_VARIABLES = (
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
    "OPENBLAS_CORETYPE",
    "NUMBA_CPU_NAME",
    "NUMBA_CPU_FEATURES",
)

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

SIMULATE_ARGS = ["--duration-s", "600", "--seed", "3", "--frames", "2"]


def _version(module: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(module)
    except metadata.PackageNotFoundError:
        return None


def openblas_cores() -> list[dict[str, str]]:
    """The OpenBLAS libraries loaded in this process and the core each runs (may be empty).

    From threadpoolctl when it is installed, else from OpenBLAS's own ``*get_corename*``
    (the libraries NumPy and SciPy bundle, found in ``/proc/self/maps``; Linux only).
    """
    import numpy  # noqa: F401 -- loads NumPy's OpenBLAS
    import scipy.linalg  # noqa: F401 -- and SciPy's

    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        threadpool_info = None
    if threadpool_info is not None:
        return [
            {"library": Path(i["filepath"]).name, "core": str(i.get("architecture"))}
            for i in threadpool_info()
            if i.get("internal_api") == "openblas"
        ]
    maps = Path("/proc/self/maps")
    if not maps.exists():
        return []
    libs = sorted(
        {ln.split()[-1] for ln in maps.read_text().splitlines() if "openblas" in ln.lower()}
    )
    out = []
    for lib in libs:
        if ".so" not in lib:
            continue
        dll = ctypes.CDLL(lib)
        for name in (
            "openblas_get_corename",
            "openblas_get_corename64_",
            "scipy_openblas_get_corename",
            "scipy_openblas_get_corename64_",
        ):
            fn = getattr(dll, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                out.append({"library": Path(lib).name, "core": fn().decode()})
                break
    return out


def environment() -> dict[str, Any]:
    """The machine and libraries of this process: what may change a float's last bits."""
    try:
        from numpy._core import _multiarray_umath as mu
    except ImportError:  # NumPy 1.x
        from numpy.core import _multiarray_umath as mu  # type: ignore[no-redef]
    have = mu.__cpu_features__
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "numpy": np.__version__,
        "scipy": _version("scipy"),
        "numba": _version("numba"),
        "llvmlite": _version("llvmlite"),
        "numpy_cpu_baseline": list(mu.__cpu_baseline__),
        "numpy_cpu_dispatch_used": [f for f in mu.__cpu_dispatch__ if have.get(f)],
        "numpy_cpu_dispatch_unavailable": [f for f in mu.__cpu_dispatch__ if not have.get(f)],
        "cpu_features": sorted(f for f, on in have.items() if on),
        "openblas": openblas_cores(),
        "code_path_variables": {k: os.environ[k] for k in CODE_PATH_VARIABLES if k in os.environ},
    }


def read_environment() -> dict[str, Any]:
    """``ENVIRONMENT.json`` (an empty record if it does not exist yet)."""
    if ENVIRONMENT.exists():
        rec: dict[str, Any] = json.loads(ENVIRONMENT.read_text())
        return rec
    return {"captured": {}, "verified": {}}


def write_environment(rec: dict[str, Any]) -> None:
    ENVIRONMENT.write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n")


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


def read_results(folder: Path) -> dict[str, Any]:
    """``results.json`` of a ``reproduce`` output folder, minus its provenance."""
    res: dict[str, Any] = json.loads((folder / "results.json").read_text())
    res.pop("provenance", None)
    return res


def reproduce_results(tmp: Path) -> dict[str, Any]:
    """``reproduce --quick`` with the scenario's default seed (as the test fixture runs it)."""
    run_cli("reproduce", "--quick", "--out", str(tmp / "rep"))
    return read_results(tmp / "rep")


def simulate_csvs(tmp: Path) -> dict[str, str]:
    run_cli("simulate", "--out", str(tmp / "sim"), *SIMULATE_ARGS)
    return {p.name: p.read_text() for p in sorted((tmp / "sim").glob("*.csv"))}


def sweep_csv(tmp: Path) -> str:
    spec = tmp / "golden_sweep.toml"
    spec.write_text(SWEEP_SPEC)
    run_cli("sweep", str(spec), "--out", str(tmp / "sweep"), "--scheduler", "synchronous")
    return (tmp / "sweep" / "results.csv").read_text()


def main(argv: list[str]) -> None:
    rec = read_environment()
    if argv[:1] == ["--verified"] and len(argv) == 2:
        rec.setdefault("verified", {})[argv[1]] = environment()
        write_environment(rec)
        return
    if argv:
        sys.exit("usage: capture.py [--verified LABEL]")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (HERE / "reproduce_quick_results.json").write_text(
            json.dumps(reproduce_results(tmp), indent=1, sort_keys=True) + "\n"
        )
        for name, text in simulate_csvs(tmp).items():
            (HERE / f"simulate_{name}").write_text(text)
        (HERE / "sweep_results.csv").write_text(sweep_csv(tmp))
    (HERE / "plan_routes.json").write_text(json.dumps(plan_records(), indent=1) + "\n")
    env = environment()
    rec["captured"] = {name: env for name in GOLDEN_FILES}
    rec["verified"] = {}  # new numbers: earlier verifications were of the old ones
    write_environment(rec)


if __name__ == "__main__":
    main(sys.argv[1:])
