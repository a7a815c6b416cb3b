"""Benchmark: a 500-cell x 10^5-sample Monte Carlo sweep, serial vs threads vs LocalCluster.

Also measures the scheduling overhead per task (bound-only sweep of one-cell tasks, against the
same cells computed in a plain loop) and extrapolates the per-sample cost to a 10^10-sample
sweep on a cluster. Every scheduler's assembled result is checked bitwise against the serial one.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from _report import write_section
from usblkit.sweep import compute_cells, loads_sweep, run_sweep

SAMPLES = 100_000
BIG = f"""
scenario = "paper"
name = "bench-500x1e5"
[axes]
m = [1, 2, 3, 4]
horizontal_distance_m = {{ start = 0.0, stop = 3000.0, num = 125 }}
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
        one = min(timed(lambda: _burn(60))[0] for _ in range(3))
        many = min(timed(lambda: list(ex.map(_burn, [60] * cores)))[0] for _ in range(3))
    return cores * one / many


def main() -> None:
    from distributed import Client, LocalCluster

    cores = os.cpu_count() or 1
    spec = loads_sweep(BIG)
    n_samples = spec.n_cells * SAMPLES
    n_auv_samples = SAMPLES * sum(int(m) for m in spec.cell_values(range(spec.n_cells))["m"])
    print(f"{spec.n_cells} cells, {len(spec.tasks())} tasks of {spec.cells_per_task} cells")

    load0 = os.getloadavg()[0]
    capacity = machine_capacity(cores)
    print(f"capacity {capacity:.2f}x")
    t_serial, cpu_serial, ref = cpu_timed(lambda: run_sweep(spec, scheduler="synchronous"))
    print(f"serial {t_serial:.1f} s, {cpu_serial:.1f} CPU s")
    t_threads, cpu_threads, res_t = cpu_timed(
        lambda: run_sweep(spec, scheduler="threads", num_workers=cores)
    )
    print(f"threads {t_threads:.1f} s, {cpu_threads:.1f} CPU s")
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
    for name, r in (("threads", res_t), ("cluster", res_c)):
        if not same(r.columns, ref.columns):
            raise SystemExit(f"{name} result differs from the serial one")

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

    speed = {"threads": t_serial / t_threads, "cluster": t_serial / t_cluster}
    md = (
        f"""
## Parameter sweeps on Dask (issue 8)

`benchmarks/bench_sweep.py`: a sweep of **{spec.n_cells} cells × {SAMPLES:.0e} Monte Carlo
samples** ({n_samples:.1e} samples; m = 1…4 AUVs × 125 horizontal distances, z = 800 m,
shared-offset Gauss-Newton estimator with its bound J_m⁻¹), {len(spec.tasks())} tasks of
{spec.cells_per_task} cells (automatic batching), one run each (not scaled down). Every
scheduler's assembled result is **bitwise identical** to the serial one (checked by the script).

| scheduler | wall time | speed-up (wall) | CPU time |
|---|---:|---:|---:|
| serial (Dask `synchronous`) | {t_serial:.1f} s | 1.00× | {cpu_serial:.1f} s |
| Dask threads ({cores}) | {t_threads:.1f} s | {speed["threads"]:.2f}× | {cpu_threads:.1f} s |
| `LocalCluster` ({cores} processes × 1 thread) | {t_cluster:.1f} s (+{t_start:.1f} s start) \
| {speed["cluster"]:.2f}× | {cpu_cluster:.1f} s |

**Caveat:** the machine was shared with other jobs during the run (1-min load average
{load0:.1f} at the start, {load1:.1f} at the end, on {cores} cores), so wall times and speed-ups
are pessimistic and noisy; the CPU times (this process plus the worker processes) are less
affected and are what the estimate below uses. Calibration without Dask or usblkit: {cores}
processes running a pure NumPy loop deliver **{capacity:.2f}×** the throughput of one on this
machine at the start of the run (ideal {cores}×): the scale for the speed-ups above, as the
load changes during the run.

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
    write_section("sweep", md)


if __name__ == "__main__":
    main()
