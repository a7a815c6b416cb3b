"""Benchmark: a 100-cell x 10^5-sample Monte Carlo sweep on every local scheduler.

In one run, interleaved over rounds: the machine's parallel capacity (2 processes running a
pure NumPy loop, no Dask, no usblkit), then the sweep with Dask's ``synchronous``, ``threads``
and ``processes`` schedulers and a ``LocalCluster``. Also: the fixed cost of a ``processes``
worker (its CPU time to start and import the engine, and the CLI's extra wall time against
``synchronous``), the scheduling overhead per task (bound-only sweep of one-cell tasks,
against the same cells computed in a plain loop) and an extrapolation of the per-sample cost
to a 10^10-sample sweep on a cluster. Every scheduler's assembled result is checked bitwise
against the serial one.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _report import status, write_section
from usblkit import _kernels
from usblkit.sweep import auto_scheduler, compute_cells, loads_sweep, run_sweep

SAMPLES = 100_000
ROUNDS = 3
BIG = f"""
scenario = "paper"
name = "bench-100x1e5"
[axes]
m = [1, 2, 3, 4]
horizontal_distance_m = {{ start = 0.0, stop = 3000.0, num = 25 }}
estimator = ["shared-offset"]
[run]
monte_carlo = true
samples = {SAMPLES}
seed = 1
"""
TINY = """
[axes]
m = [1, 2, 3, 4]
horizontal_distance_m = { start = 0.0, stop = 3000.0, num = 100 }
[run]
cells_per_task = 1
"""


def same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in a)


def timed(fn):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cpu_timed(fn, pids=()):  # type: ignore[no-untyped-def]
    """Wall time, CPU seconds (this process + ``pids``) and the result of ``fn()``.

    The CPU time is robust to other jobs sharing the machine; the wall time is not.
    """
    import psutil

    procs = [psutil.Process(p) for p in pids]

    def cpu() -> float:
        own = time.process_time()
        return own + sum(sum(p.cpu_times()[:2]) for p in procs)

    c0, t0 = cpu(), time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, cpu() - c0, out


def _burn(n: int) -> float:
    """A pure NumPy loop (no Dask, no usblkit): the machine's own parallel capacity."""
    x = np.random.default_rng(0).standard_normal(2_000_000)
    for _ in range(n):
        x = np.sqrt(x * x + 1.0)
    return float(x[0])


def machine_capacity(cores: int) -> float:
    """Throughput of ``cores`` processes running :func:`_burn` relative to one process."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(cores) as ex:
        list(ex.map(_burn, [1] * cores))  # start the processes
        one = min(timed(lambda: _burn(40))[0] for _ in range(2))
        many = min(timed(lambda: list(ex.map(_burn, [40] * cores)))[0] for _ in range(2))
    return cores * one / many


WORKER_PROBE = """
import time
from usblkit._entry import main  # the console script's import: what a spawned worker re-runs


def probe(spec):
    import time

    from usblkit.sweep.cells import compute_cells

    compute_cells(spec, [0])
    return time.process_time()


if __name__ == "__main__":
    import dask

    from usblkit.sweep import loads_sweep

    spec = loads_sweep("[axes]\\nm = [1, 2]\\n")
    print(dask.compute(dask.delayed(probe)(spec), scheduler="processes", num_workers=1)[0])
"""

CLI_SPEC = """
scenario = "paper"
[axes]
m = [1, 2]
horizontal_distance_m = { start = 0.0, stop = 3000.0, num = 4 }
[run]
cells_per_task = 1
"""


def worker_startup(cores: int) -> tuple[float, float]:
    """(CPU seconds of a fresh ``processes`` worker to start, import the engine and compute a
    bound cell; extra wall seconds per worker of ``usblkit sweep --scheduler processes``
    against ``synchronous`` on an 8-task bound-only sweep), best of 3."""
    exe = Path(sys.executable).with_name("usblkit")
    with tempfile.TemporaryDirectory() as tmp:
        probe = Path(tmp, "probe.py")
        probe.write_text(WORKER_PROBE)
        cpu = min(
            float(subprocess.run([sys.executable, str(probe)], capture_output=True, text=True,
                                 check=True).stdout)
            for _ in range(3)
        )  # fmt: skip
        spec = Path(tmp, "tiny.toml")
        spec.write_text(CLI_SPEC)
        wall = {}
        for sched in ("synchronous", "processes"):
            runs = []
            for i in range(3):
                out = Path(tmp, f"{sched}{i}")
                cmd = [str(exe), "sweep", str(spec), "--scheduler", sched, "-o", str(out)]
                cmd += ["-f", "json", "--workers", str(cores)] if sched != "synchronous" else []
                cmd += ["-f", "json"] if sched == "synchronous" else []
                runs.append(timed(lambda cmd=cmd: subprocess.run(cmd, capture_output=True,
                                                                 check=True))[0])  # fmt: skip
            wall[sched] = min(runs)
    return cpu, (wall["processes"] - wall["synchronous"]) / cores


def main() -> None:
    from distributed import Client, LocalCluster

    cores = os.cpu_count() or 1
    spec = loads_sweep(BIG)
    n_samples = spec.n_cells * SAMPLES
    n_auv_samples = SAMPLES * sum(int(m) for m in spec.cell_values(range(spec.n_cells))["m"])
    threads = auto_scheduler(spec) == "threads"
    print(f"{spec.n_cells} cells, {len(spec.tasks())} tasks of {spec.cells_per_task} cells")

    load0 = os.getloadavg()[0]
    _kernels.compile_all()  # loaded (from the cache) before the timings
    startup_cpu, startup_wall = worker_startup(cores)
    print(f"worker start-up {startup_cpu:.2f} CPU s, CLI +{startup_wall:.2f} s per worker")
    rounds: dict[str, list[float]] = {k: [] for k in ("capacity", "sync", "threads", "procs")}
    cpus: dict[str, list[float]] = {k: [] for k in ("sync", "threads")}
    ref = res_t = res_p = None
    for _ in range(ROUNDS):
        rounds["capacity"].append(machine_capacity(cores))
        t, c, ref = cpu_timed(lambda: run_sweep(spec, scheduler="synchronous"))
        rounds["sync"].append(t)
        cpus["sync"].append(c)
        t, c, res_t = cpu_timed(lambda: run_sweep(spec, scheduler="threads", num_workers=cores))
        rounds["threads"].append(t)
        cpus["threads"].append(c)
        t, res_p = timed(lambda: run_sweep(spec, scheduler="processes", num_workers=cores))
        rounds["procs"].append(t)
        print({k: f"{v[-1]:.2f}" for k, v in rounds.items()})
    capacity = rounds["capacity"]
    sp_t = [s / t for s, t in zip(rounds["sync"], rounds["threads"], strict=True)]
    sp_p = [s / t for s, t in zip(rounds["sync"], rounds["procs"], strict=True)]
    of_cap_t = [a / c for a, c in zip(sp_t, capacity, strict=True)]
    of_cap_p = [a / c for a, c in zip(sp_p, capacity, strict=True)]
    t_serial = min(rounds["sync"])
    cpu_serial = min(cpus["sync"])

    t0 = time.perf_counter()
    with (
        LocalCluster(
            n_workers=cores,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        ) as cluster,
        Client(cluster) as client,
    ):
        t_start = time.perf_counter() - t0
        pids = list(client.run(os.getpid).values())
        t_cluster, cpu_cluster, res_c = cpu_timed(lambda: run_sweep(spec, client=client), pids)
        print(f"cluster {t_cluster:.1f} s (+{t_start:.1f} s start), {cpu_cluster:.1f} CPU s")

        # per-task overhead: one-cell bound-only tasks vs the same cells in a plain loop
        tiny = loads_sweep(TINY)
        tasks = tiny.tasks()

        def inline() -> None:
            for t in tasks:
                compute_cells(tiny, np.arange(t.start, t.stop))

        inline()  # warm up imports
        base = min(timed(inline)[0] for _ in range(3))
        over = {}
        for name, kw in (
            ("synchronous", {"scheduler": "synchronous"}),
            ("threads", {"scheduler": "threads"}),
            ("processes", {"scheduler": "processes"}),
            ("LocalCluster", {"client": client}),
        ):
            best = min(timed(lambda kw=kw: run_sweep(tiny, **kw))[0] for _ in range(3))
            over[name] = (best, (best - base) / len(tasks))
            print(name, over[name])

    load1 = os.getloadavg()[0]
    for name, r in (("threads", res_t), ("processes", res_p), ("cluster", res_c)):
        if r is None or ref is None or not same(r.columns, ref.columns):
            raise SystemExit(f"{name} result differs from the serial one")
    med = float(np.median(of_cap_t))
    threads_ok = med >= 0.9 and min(sp_t) >= 1.0

    # core-seconds per Monte Carlo sample (this mix), from CPU time: other jobs on the machine
    # inflate wall times but not the CPU time a run consumes
    per_task = t_serial / len(spec.tasks())
    c_sample = cpu_serial / n_samples
    c_auv = cpu_serial / n_auv_samples
    eff = cpu_serial / cpu_cluster  # work efficiency: serial CPU / CPU spent on the cluster
    target = 1e10
    rows_est = []
    for n_cores in (16, 64, 256, 1024):
        cells = target / SAMPLES
        n_tasks = math.ceil(cells / spec.cells_per_task)
        t = target * c_sample / (n_cores * eff) + n_tasks * over["LocalCluster"][1] / n_cores
        rows_est.append(f"| {n_cores} | {t / 60:.1f} min | {t * n_cores / 3600:.1f} core-h |")

    def fmt(v: list[float]) -> str:
        return " / ".join(f"{x:.2f}" for x in v)

    md = (
        f"""
## Parameter sweeps on Dask

`benchmarks/bench_sweep.py`: a sweep of **{spec.n_cells} cells × {SAMPLES:.0e} Monte Carlo
samples** ({n_samples:.1e} samples; m = 1…4 AUVs × 25 horizontal distances, z = 800 m,
shared-offset Gauss-Newton estimator with its bound J_m⁻¹), {len(spec.tasks())} tasks of
{spec.cells_per_task} cells (automatic batching); the cells run the compiled kernels
(which release the GIL; `sweep.auto_scheduler` takes threads: {"yes" if threads else "no"},
from 2²² AUV-samples in all). {ROUNDS} rounds, each
timing in turn the machine's capacity (2 processes running a pure NumPy loop, no Dask, no
usblkit: throughput relative to one), `synchronous`, `threads` ({cores}) and `processes`
({cores}, pool start included); the speed-ups are per round (so each is compared with the
capacity measured next to it). Load average (1 min, {cores} cores): {load0:.1f} before,
{load1:.1f} after. Every scheduler's result is **bitwise identical** to the serial one.

| per round | round 1 / 2 / 3 |
|---|---|
| machine capacity ({cores} processes) | {fmt(capacity)} |
| `synchronous` wall [s] | {fmt(rounds["sync"])} |
| `threads` wall [s] | {fmt(rounds["threads"])} |
| `processes` wall [s] | {fmt(rounds["procs"])} |
| `threads` speed-up over `synchronous` | {fmt(sp_t)} |
| `processes` speed-up over `synchronous` | {fmt(sp_p)} |
| **`threads` speed-up / capacity** (target >= 0.9) | **{fmt(of_cap_t)}** |
| `processes` speed-up / capacity | {fmt(of_cap_p)} |

`threads` reaches a median **{med:.2f}** of the machine's parallel capacity and is
{"always" if min(sp_t) >= 1.0 else "NOT always"} faster than `synchronous` (target met:
{"yes" if threads_ok else "no"}). The default scheduler `auto` takes `threads` for such a
sweep (compiled cells) and `synchronous` otherwise. CPU time of the serial run
{cpu_serial:.2f} s, of the threaded run {min(cpus["threads"]):.2f} s (this process).
`LocalCluster` ({cores} processes × 1 thread): {t_cluster:.1f} s (+{t_start:.1f} s start),
{cpu_cluster:.1f} CPU s.

`processes` fixed cost: a fresh worker spends **{startup_cpu:.2f} s** of CPU to start,
import the engine and compute one bound cell (target <= 0.5 s; the console script
`usblkit` points at `usblkit._entry`, which imports the CLI only when called, so a spawned
worker re-importing `__main__` no longer imports Typer, Rich and Matplotlib, and SciPy's
optimize/stats/special are imported where used); `usblkit sweep --scheduler processes`
takes **{startup_wall:+.2f} s** wall per worker more than `synchronous` on an 8-task
bound-only sweep.

Cost per sample (serial CPU time, this mix): **{c_sample * 1e9:.0f} ns** per sample of a
cell, i.e. {c_auv * 1e9:.0f} ns per AUV-sample (Gauss-Newton over m AUVs; see the montecarlo
section for the per-estimator kernels). Work efficiency of the LocalCluster (serial CPU time /
CPU time on the workers and the client): {eff:.0%}.

Scheduling overhead per task ({len(tasks)} one-cell bound-only tasks, best of 3, minus the same
cells computed in a plain loop, {base * 1e3 / len(tasks):.2f} ms per cell):

| scheduler | total | overhead per task |
|---|---:|---:|
"""
        + "\n".join(f"| {k} | {v[0] * 1e3:.0f} ms | {v[1] * 1e3:.2f} ms |" for k, v in over.items())
        + f"""

With the automatic batch of ~4·10⁶ AUV-samples per task (~{t_serial / len(spec.tasks()):.2f} s of
work per task here) the overhead is {100 * over["LocalCluster"][1] / per_task:.1f} % of the work on
the LocalCluster, {100 * over["processes"][1] / per_task:.1f} % with Dask processes and
{100 * over["threads"][1] / per_task:.2f} % with threads.

**Paper estimate for a 10¹⁰-sample sweep** (10⁵ cells of 10⁵ samples, the same mix), from the
measured {c_sample * 1e9:.0f} ns per sample, the measured {eff:.0%} work efficiency and
{over["LocalCluster"][1] * 1e3:.1f} ms distributed overhead per task
({math.ceil(target / SAMPLES / spec.cells_per_task)} tasks); total work
{target * c_sample / 3600:.1f} core-hours:

| cores | wall time | core-hours |
|---:|---:|---:|
"""
        + "\n".join(rows_est)
        + """

Assumptions: cores like this machine's and not shared, one worker process per core, the work
efficiency measured on {cores} local workers holds on a cluster (results per task are a few
hundred bytes, so the network is not a limit), and a scheduler throughput of ~10³ tasks/s is
far above what these task sizes need; cluster start-up and worker imports (seconds) come on top.
""".replace("{cores}", str(cores))
    )
    status("sweep", "`threads` speed-up / machine capacity (median of 3 rounds)", f"{med:.2f}",
           ">= 0.9", med >= 0.9)  # fmt: skip
    status("sweep", "`processes` worker start-up (fresh worker, CPU)", f"{startup_cpu:.2f} s",
           "<= 0.5 s", startup_cpu <= 0.5)  # fmt: skip
    write_section("sweep", md)


if __name__ == "__main__":
    main()
