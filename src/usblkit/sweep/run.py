"""Scheduling: run the tasks of a sweep on Dask (or serially), checkpoint, assemble.

``"threads"``, ``"processes"`` and ``"synchronous"`` are Dask's local schedulers (``"auto"``,
the default, picks threads or synchronous: :func:`auto_scheduler`);
``"tcp://HOST:PORT"`` (or ``tls://``) connects a :class:`distributed.Client` to a running
cluster. Without Dask the local schedulers fall back to a serial loop. Every finished task goes
through one :class:`TaskSink` in the driver process: it drops a retried task's second delivery,
writes the checkpoint and reports progress.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import budget
from usblkit.sweep.cells import run_task
from usblkit.sweep.result import SweepResult, assemble
from usblkit.sweep.spec import SweepSpec
from usblkit.sweep.store import TaskStore, open_store

__all__ = [
    "LOCAL_SCHEDULERS",
    "TaskSink",
    "THREADED_MIN_WORK",
    "auto_scheduler",
    "map_tasks",
    "monte_carlo_work",
    "run_sweep",
    "spawn_pool",
    "sweep_cost",
    "worker_ignores_sigint",
]

LOCAL_SCHEDULERS: tuple[str, ...] = ("auto", "threads", "processes", "synchronous")

_Sink = Callable[[int, Mapping[str, np.ndarray]], None]


@dataclass
class TaskSink:
    """Receives finished tasks in the driver: keeps the first delivery, checkpoints, reports.

    ``done`` counts the tasks finished so far (reused ones included); ``progress(done,
    n_tasks)`` is called after each new task.
    """

    n_tasks: int
    done: int
    store: TaskStore | None = None
    progress: Callable[[int, int], None] | None = None
    results: dict[int, Mapping[str, np.ndarray]] = field(default_factory=dict)

    def report(self) -> None:
        """Call ``progress`` with the current count."""
        if self.progress is not None:
            self.progress(self.done, self.n_tasks)

    def __call__(self, task_id: int, res: Mapping[str, np.ndarray]) -> None:
        if task_id in self.results:  # a retried task delivered twice: keep the first
            return
        if self.store is not None:
            self.store.write(task_id, res)
        self.results[task_id] = res
        self.done += 1
        self.report()


def _dask_available() -> bool:
    try:
        import dask  # noqa: F401
    except ImportError:
        return False
    return True


def _check_scheduler(scheduler: str, client: Any) -> bool:
    """Whether this is a cluster run; raises for an unknown local scheduler."""
    is_cluster = client is not None or "://" in scheduler
    if not is_cluster and scheduler not in LOCAL_SCHEDULERS:
        raise ValueError(
            f"scheduler must be one of {', '.join(LOCAL_SCHEDULERS)} or a cluster address "
            f"'tcp://HOST:PORT'; got {scheduler!r}"
        )
    return is_cluster


def _open(
    spec: SweepSpec, out_dir: str | os.PathLike[str] | None, resume: bool
) -> tuple[TaskStore | None, set[int]]:
    if out_dir is not None:
        return open_store(spec, Path(out_dir), resume)
    if resume:
        raise ValueError("resume needs out_dir (the folder holding the tasks of the first run)")
    return None, set()


def _execute(
    spec: SweepSpec,
    todo: list[int],
    sink: _Sink,
    *,
    scheduler: str,
    is_cluster: bool,
    client: Any,
    num_workers: int | None,
) -> tuple[str, str]:
    """Run the tasks ``todo``, handing each to ``sink``; return (what ran it, a note)."""
    tasks = spec.tasks()
    if not todo:
        return scheduler, ""
    if is_cluster:
        return _run_distributed(spec, tasks, todo, sink, scheduler, client), ""
    if _dask_available():
        _run_local_dask(spec, tasks, todo, sink, scheduler, num_workers)
        return scheduler, ""
    for t in todo:
        sink(*run_task(spec, t, tasks[t]))
    return "serial", "dask is not installed (pip install 'usblkit[dask]'): running serially"


def run_sweep(
    spec: SweepSpec,
    *,
    scheduler: str = "auto",
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    client: Any = None,
    num_workers: int | None = None,
    max_seconds: float | None = budget.DEFAULT_LIMIT_S,
) -> SweepResult:
    """Run a sweep on Dask (or serially) and assemble its results.

    Parameters
    ----------
    spec : SweepSpec
    scheduler : str
        ``"auto"`` (default: :func:`auto_scheduler`, ``"threads"`` for a large Monte Carlo
        sweep, else ``"synchronous"``), ``"threads"``, ``"processes"``,
        ``"synchronous"`` (Dask's local schedulers), or a cluster address
        ``"tcp://HOST:PORT"`` / ``"tls://..."`` (dask.distributed).
    out_dir : path, optional
        With it, each finished task is written atomically to ``out_dir/tasks/`` by this
        process, and ``resume`` reuses those files.
    resume : bool
        Recompute only the tasks missing from ``out_dir/tasks`` (same spec, checked by a
        fingerprint); without it, old task files are removed first.
    progress : callable, optional
        ``progress(done, total)`` in tasks, called in this thread after each task (including
        once at the start with the reused ones).
    client : distributed.Client, optional
        An existing client to use instead of ``scheduler``.
    num_workers : int, optional
        Threads or processes of the local Dask schedulers (default: Dask's, the CPU count).
    max_seconds : float or None
        Largest estimated time [s] (:func:`sweep_cost`) the sweep starts; above it
        :class:`usblkit.budget.BudgetError` is raised before any work. ``None``: no limit.

    Returns
    -------
    SweepResult
    """
    limit = budget.check_limit("max_seconds", max_seconds)
    budget.check(
        sweep_cost(spec), limit=limit,
        advice="lower the axes, samples or cells_per_task, or pass max_seconds=None",
    )  # fmt: skip
    is_cluster = _check_scheduler(scheduler, client)
    if scheduler == "auto":
        scheduler = auto_scheduler(spec)
    n_tasks = len(spec.tasks())
    store, reused = _open(spec, out_dir, resume)
    todo = [t for t in range(n_tasks) if t not in reused]
    sink = TaskSink(n_tasks, len(reused), store, progress)
    sink.report()
    used, note = _execute(
        spec,
        todo,
        sink,
        scheduler=scheduler,
        is_cluster=is_cluster,
        client=client,
        num_workers=num_workers,
    )
    parts = [sink.results[t] if t in sink.results else _read(store, t) for t in range(n_tasks)]
    return SweepResult(
        spec=spec,
        columns=assemble(spec, parts),
        scheduler=used,
        n_tasks=n_tasks,
        tasks_computed=len(todo),
        tasks_reused=len(reused),
        note=note,
    )


def monte_carlo_work_by_estimator(spec: SweepSpec) -> dict[str, float]:
    """AUV-samples of the sweep's Monte Carlo per estimator (sum over the cells of samples x
    m); empty without. The cells are a Cartesian product, so the sum factorises: (Σ samples)
    (Σ m) times the lengths of the other axes, for each estimator."""
    if not spec.monte_carlo:
        return {}
    axes = {a.name: a.values for a in spec.axes}
    samples = sum(axes["samples"]) if "samples" in axes else spec.samples
    m = sum(axes["m"]) if "m" in axes else spec.scenario.formation.m
    others = math.prod(len(v) for k, v in axes.items() if k not in ("samples", "m", "estimator"))
    estimators = axes.get("estimator", [spec.scenario.montecarlo.estimator])
    return {str(e): float(samples) * float(m) * float(others) for e in estimators}


def monte_carlo_work(spec: SweepSpec) -> int:
    """AUV-samples of the sweep's Monte Carlo (sum over the cells of samples x m); 0 without."""
    return int(sum(monte_carlo_work_by_estimator(spec).values()))


def sweep_cost(spec: SweepSpec) -> budget.Cost:
    """The estimated time of a sweep (:func:`usblkit.budget.sweep_cost`): its bound cells, its
    Monte Carlo per estimator and the overhead of each of its tasks."""
    n_tasks = -(-spec.n_cells // spec.cells_per_task)
    return budget.sweep_cost(
        bound_cells=spec.n_cells, mc_work=monte_carlo_work_by_estimator(spec), n_tasks=n_tasks
    )


#: AUV-samples of a sweep's Monte Carlo from which its cells run on threads (below, loading the
#: compiled kernels in each thread's first cell and the threads' overhead cost more than the
#: parallel kernels save).
THREADED_MIN_WORK = 1 << 22


def auto_scheduler(spec: SweepSpec) -> str:
    """``"threads"`` for a Monte Carlo sweep of at least :data:`THREADED_MIN_WORK` AUV-samples.

    Threads only pay where the work releases the GIL: the compiled Monte Carlo kernels do (and
    hold nearly all of a large Monte Carlo sweep's time); small cells and the bound columns
    hold it between short NumPy calls, so there threads add their overhead (~0.2 ms per task)
    and contention without a gain (benchmarks/bench_sweep.py). Else ``"synchronous"``.
    """
    return "threads" if monte_carlo_work(spec) >= THREADED_MIN_WORK else "synchronous"


def _read(store: TaskStore | None, task_id: int) -> dict[str, np.ndarray]:
    assert store is not None  # a task not computed in this run was reused from the store
    return store.read(task_id)


def _run_local_dask(
    spec: SweepSpec,
    tasks: list[range],
    todo: list[int],
    sink: _Sink,
    scheduler: str,
    num_workers: int | None,
) -> None:
    """Dask's local schedulers; a callback hands each finished task to ``sink`` in this thread."""
    argsets = {t: (spec, t, tasks[t]) for t in todo}
    _compute_local(run_task, argsets, "usblkit-sweep-task-{}", sink, scheduler, num_workers)


def _run_distributed(
    spec: SweepSpec,
    tasks: list[range],
    todo: list[int],
    sink: _Sink,
    address: str,
    client: Any,
) -> str:
    """dask.distributed: submit every task, collect them with ``as_completed``."""
    fp = spec.fingerprint()[:12]
    # the spec (~5 kB pickled) travels inside every task rather than scattered once: data
    # scattered to a worker that dies is lost for good, and its dependents are cancelled
    argsets = {t: (spec, t, tasks[t]) for t in todo}
    return _compute_distributed(
        run_task, argsets, f"usblkit-sweep-{fp}-{{}}", sink, address, client
    )


# -- worker processes ---------------------------------------------------------------------------
def worker_ignores_sigint() -> None:
    """Initializer of usblkit's worker processes: Ctrl-C is the parent's to handle (it
    terminates the pool). The workers start with SIGINT blocked (:func:`spawn_pool`), so the
    terminal's Ctrl-C, sent to every process of the group, cannot interrupt their start-up;
    from here on they ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def sigint_held_while_spawning() -> Iterator[None]:
    """Inside the block SIGINT is blocked in this thread (processes started here inherit the
    blocked mask) and, in the main thread, recorded instead of raised: a KeyboardInterrupt in
    the middle of a spawn leaves the child reading a half-written pipe, and it prints a
    traceback ("EOFError: Ran out of input") under the parent's one line. A Ctrl-C that came
    is raised again when the block ends."""
    main = threading.current_thread() is threading.main_thread()
    got: list[int] = []
    previous: Any = None
    if main:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    mask = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if mask else set()
    try:
        yield
    finally:
        if mask:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a pending Ctrl-C arrives here
        if main:
            signal.signal(signal.SIGINT, previous)
            if got:
                signal.raise_signal(signal.SIGINT)


def spawn_pool(processes: int | None = None) -> Any:
    """A ``multiprocessing`` pool of spawned processes (a forked one would inherit this
    process's threads and locks) that never see a Ctrl-C: started with SIGINT held
    (:func:`sigint_held_while_spawning`; the pool's own thread that replaces a worker is
    started there too, with the blocked mask), each worker ignoring it
    (:func:`worker_ignores_sigint`). Terminate it on an exception, Ctrl-C included."""
    import multiprocessing

    with sigint_held_while_spawning():
        return multiprocessing.get_context("spawn").Pool(
            processes, initializer=worker_ignores_sigint
        )


# -- generic task map (the mission sweeps of usblkit.sweep.missions use it too) -------------
_TaskFn = Callable[..., tuple[int, Mapping[str, np.ndarray]]]


def _compute_local(
    func: _TaskFn,
    argsets: Mapping[int, tuple[Any, ...]],
    key: str,
    sink: _Sink,
    scheduler: str,
    num_workers: int | None,
) -> None:
    """``func(*argsets[t])`` on a local Dask scheduler; each result goes to ``sink`` here."""
    import dask
    from dask.callbacks import Callback

    keys = {key.format(t): t for t in argsets}
    graph = []
    for t, args in argsets.items():
        delayed_args = [
            dask.delayed(a, traverse=False) if i == 0 else a for i, a in enumerate(args)
        ]
        graph.append(dask.delayed(func, pure=True)(*delayed_args, dask_key_name=key.format(t)))

    class _Sink(Callback):
        def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
            if key in keys:
                sink(*result)

    kw: dict[str, Any] = {"scheduler": scheduler}
    if scheduler == "processes":  # usblkit's pool: spawned safely, terminated on Ctrl-C
        kw["pool"] = spawn_pool(num_workers)
    elif num_workers is not None and scheduler != "synchronous":
        kw["num_workers"] = num_workers
    try:
        with _Sink():
            dask.compute(*graph, optimize_graph=False, **kw)  # culling 10⁴ layers is O(n²)
    except BaseException:
        if "pool" in kw:  # no worker outlives the run, nor finishes its task first
            kw["pool"].terminate()
            kw["pool"].join()
        raise
    if "pool" in kw:
        kw["pool"].close()
        kw["pool"].join()


def _compute_distributed(
    func: _TaskFn,
    argsets: Mapping[int, tuple[Any, ...]],
    key: str,
    sink: _Sink,
    address: str,
    client: Any,
) -> str:
    """``func(*argsets[t])`` on dask.distributed, collected with ``as_completed``."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError(
            f"scheduler {address!r} needs dask.distributed: pip install 'usblkit[dask]'"
        ) from None

    own = client is None
    if own:
        client = Client(address, timeout="30s")
    try:
        futures = [
            client.submit(func, *args, key=key.format(t), pure=False) for t, args in argsets.items()
        ]
        for fut in as_completed(futures):
            sink(*fut.result())
            fut.release()
        return str(client.scheduler.address)
    finally:
        if own:
            client.close()


def map_tasks(
    func: _TaskFn,
    argsets: Mapping[int, tuple[Any, ...]],
    sink: _Sink,
    *,
    scheduler: str = "threads",
    client: Any = None,
    num_workers: int | None = None,
    key: str = "usblkit-task-{}",
) -> str:
    """Run ``func(*argsets[t])`` (returning ``(t, columns)``) for every task t on Dask.

    The schedulers of :func:`run_sweep` (local, a cluster address, or ``client``; serial
    without Dask); every result is handed to ``sink(t, columns)`` in this thread as it
    arrives. ``key`` names each task (``key.format(t)``). Returns what ran the tasks.
    ``"auto"`` runs on threads here (:func:`auto_scheduler` sizes Monte Carlo sweeps only).
    """
    is_cluster = _check_scheduler(scheduler, client)
    if scheduler == "auto":
        scheduler = "threads"
    if is_cluster:
        return _compute_distributed(func, argsets, key, sink, scheduler, client)
    if _dask_available():
        _compute_local(func, argsets, key, sink, scheduler, num_workers)
        return scheduler
    for args in argsets.values():
        sink(*func(*args))
    return "serial"
