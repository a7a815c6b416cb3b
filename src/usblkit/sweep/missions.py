r"""Mission sweeps: many independent missions per guidance policy, on the sweep's Dask machinery.

A :class:`MissionSweep` is a scenario, the guidance policies and formation policies to compare
and a number of missions; its cells are the product (guidance × formation policy × mission), C
order, mission fastest. Mission i of every policy uses the same random stream,
``SeedSequence(seed, spawn_key=(i,))``, so the policies are compared on the same dead
reckoning, fading and noise draws (common random numbers: the paired differences have a
smaller standard error than independent runs would). Cells are batched into tasks of
``cells_per_task``; tasks run through :func:`usblkit.sweep.run.map_tasks` (threads, processes,
a cluster address), and the results do not depend on the scheduler.

:func:`mission_metrics` reduces one :class:`usblkit.mission.MissionResult` to the comparison's
metrics; :func:`summarize` gives mean ± standard error across missions per policy and
:func:`paired_ratio` the ratio of two policies' means with its delta-method standard error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from usblkit import budget, mission
from usblkit.mission import FIX, MissionResult
from usblkit.sweep.run import TaskSink, map_tasks
from usblkit.vocab import FORMATION_POLICIES, GUIDANCES, check_choice

__all__ = [
    "METRICS",
    "MissionSweep",
    "MissionSweepResult",
    "PendingMissionSweep",
    "mission_metrics",
    "paired_ratio",
    "run_mission_sweep",
    "submit_mission_sweep",
    "summarize",
]

#: Per-mission metrics (means over the AUVs of per-AUV values, except where stated).
METRICS: dict[str, str] = {
    "error_mean_m": "time-mean horizontal position error, mean over AUVs [m]",
    "error_p95_m": "95th percentile over time of the position error, mean over AUVs [m]",
    "pcrlb_mean_m": "time-mean √trace of the PCRLB position block, mean over AUVs [m]",
    # the RMS pair: E|e|² >= trace PCRLB at every step, so the RMS error (over time and AUVs)
    # is bounded by the RMS of √trace PCRLB; a mean error is not (E|e| <= RMS)
    "error_rms_m": "RMS over time and AUVs of the horizontal position error [m]",
    "pcrlb_rms_m": "RMS over time and AUVs of √trace of the PCRLB position block [m]",
    "fix_rate": "fraction of TDMA slots that gave a fix [-]",
    "longest_gap_s": "longest time without a fix of any one AUV [s]",
    "usv_distance_m": "distance run by the USV [m]",
}


def _longest_gap(result: MissionResult) -> np.ndarray:
    """(m,) longest interval without a fix per AUV [s], from the start to the end."""
    m = len(result.names)
    t_end = float(result.times[-1])
    out = np.empty(m)
    for k in range(m):
        fixes = result.slot_reply[(result.slot_auv == k) & (result.slot_outcome == FIX)]
        edges = np.concatenate([[0.0], np.sort(fixes), [t_end]])
        out[k] = float(np.max(np.diff(edges)))
    return out


def mission_metrics(result: MissionResult) -> dict[str, np.ndarray]:
    """The metrics of one mission: per AUV (m,) and the headline scalars of :data:`METRICS`."""
    err = np.hypot(*np.moveaxis(result.position_error, -1, 0))  # (T, m)
    bound = np.sqrt(np.trace(result.pcrlb[..., :2, :2], axis1=-2, axis2=-1))  # (T, m)
    per_auv = {
        "error_mean_m": err.mean(axis=0),
        "error_p95_m": np.percentile(err, 95.0, axis=0),
        "pcrlb_mean_m": bound.mean(axis=0),
        "fix_rate": np.array(
            [
                float(np.mean(result.slot_outcome[result.slot_auv == k] == FIX))
                for k in range(err.shape[1])
            ]
        ),
        "longest_gap_s": _longest_gap(result),
    }
    out = {f"{name}_auv": v for name, v in per_auv.items()}
    for name, v in per_auv.items():
        out[name] = np.asarray(float(np.max(v) if name == "longest_gap_s" else np.mean(v)))
    out["fix_rate"] = np.asarray(float(np.mean(result.slot_outcome == FIX)))
    out["usv_distance_m"] = np.asarray(_track_distance(result.usv_pose))
    out["error_rms_m"] = np.asarray(float(np.sqrt(np.mean(err**2))))
    out["pcrlb_rms_m"] = np.asarray(float(np.sqrt(np.mean(bound**2))))
    out["error_time_m"] = err.mean(axis=1)
    out["error_sq_time_m2"] = np.mean(err**2, axis=1)  # per step, mean over AUVs of |e|²
    out["pcrlb_sq_time_m2"] = np.mean(bound**2, axis=1)  # per step, mean over AUVs of trace P
    return out


def _track_distance(pose: np.ndarray) -> float:
    """The distance run along a track of poses (x, y, heading) [m, m, rad], shape (T, 3) [m].

    Between two poses the USV (a Dubins car) runs an arc of constant curvature, or a straight
    line: with chord c and heading change Δψ the arc is c (Δψ/2) / sin(Δψ/2). The sum of the
    chords alone falls short by about (Δψ)²/24 of every circling step: 0.46 % on the survey
    preset (5 m steps on a 15 m turning circle). A step that joins an arc to a straight line is
    between the two.
    """
    pose = np.asarray(pose, dtype=float)
    step = np.diff(pose, axis=0)
    chord = np.hypot(step[:, 0], step[:, 1])
    half_turn = 0.5 * np.angle(np.exp(1j * step[:, 2]))  # Δψ/2, Δψ wrapped to (-π, π]
    return float(np.sum(chord / np.sinc(half_turn / np.pi)))  # sinc(x/π) = sin(x)/x


@dataclass(frozen=True)
class MissionSweep:
    """The cells of a mission comparison (see the module docstring).

    Attributes
    ----------
    scenario : usblkit.scenario.Scenario
        The base scenario; ``[mission] guidance`` and ``formation_policy`` are overridden.
    guidances, formation_policies : sequence of str
        The policies compared (stored as tuples; default: every registered guidance).
    n_missions : int
        Independent missions per (guidance, formation policy).
    seed : int
        Root seed.
    duration : float or None
        Mission length [s] (None: the scenario's).
    cells_per_task : int
        Cells per Dask task.
    """

    scenario: Any
    guidances: Sequence[str] = GUIDANCES
    formation_policies: Sequence[str] = ("fixed",)
    n_missions: int = 20
    seed: int = 0
    duration: float | None = None
    cells_per_task: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "guidances", tuple(self.guidances))
        object.__setattr__(self, "formation_policies", tuple(self.formation_policies))
        for g in self.guidances:
            check_choice("guidance", g, GUIDANCES)
        for f in self.formation_policies:
            check_choice("formation_policy", f, FORMATION_POLICIES)
        if self.n_missions < 1:
            raise ValueError(f"n_missions must be >= 1; got {self.n_missions}")
        if self.cells_per_task < 1:
            raise ValueError(f"cells_per_task must be >= 1; got {self.cells_per_task}")

    @property
    def n_cells(self) -> int:
        """Number of missions in the sweep."""
        return len(self.guidances) * len(self.formation_policies) * self.n_missions

    def cost(self, *, parallel: int = 1, knob: str = "n_missions or duration") -> budget.Cost:
        """The estimated time of the missions (:func:`usblkit.budget.mission_study_cost`), run
        ``parallel`` side by side."""
        sc = self.scenario
        duration = sc.mission.duration if self.duration is None else self.duration
        one = budget.mission_cost(
            duration=duration, time_step=sc.mission.time_step, n_auvs=len(sc.auvs), knob=knob
        )
        policies = [f for _g in self.guidances for f in self.formation_policies]
        return budget.mission_study_cost(
            mission=one, policies=policies, missions_per_policy=self.n_missions,
            parallel=parallel, knob=knob,
        )  # fmt: skip

    def cell(self, i: int) -> tuple[str, str, int]:
        """(guidance, formation policy, mission index) of cell i (mission fastest)."""
        g, rest = divmod(int(i), len(self.formation_policies) * self.n_missions)
        f, k = divmod(rest, self.n_missions)
        return self.guidances[g], self.formation_policies[f], k

    def tasks(self) -> list[range]:
        """Consecutive cell ranges of ``cells_per_task``."""
        n, c = self.n_cells, self.cells_per_task
        return [range(a, min(a + c, n)) for a in range(0, n, c)]

    def run_cell(self, i: int) -> MissionResult:
        """The mission of cell i."""
        g, f, k = self.cell(i)
        sc = self.scenario.with_overrides({"mission.guidance": g, "mission.formation_policy": f})
        ss = np.random.SeedSequence(self.seed, spawn_key=(k,))
        return mission.simulate_scenario(sc, seed=ss, duration=self.duration)


def run_mission_task(
    spec: MissionSweep, task_id: int, cells: range
) -> tuple[int, dict[str, np.ndarray]]:
    """One task: the metrics of its cells, stacked (what a Dask worker runs)."""
    return task_id, _task_columns(spec, cells, ())[0]


def run_mission_task_keeping(
    spec: MissionSweep, task_id: int, cells: range, keep: Collection[int]
) -> tuple[int, dict[str, np.ndarray], dict[int, MissionResult]]:
    """:func:`run_mission_task`, also returning the whole result of the cells in ``keep``."""
    columns, kept = _task_columns(spec, cells, keep)
    return task_id, columns, kept


def _task_columns(
    spec: MissionSweep, cells: range, keep: Collection[int]
) -> tuple[dict[str, np.ndarray], dict[int, MissionResult]]:
    """The stacked metrics of ``cells`` (one mission each) and the results of those in ``keep``
    (the others are dropped as soon as their metrics are taken)."""
    rows, kept = [], {}
    for i in cells:
        result = spec.run_cell(i)
        rows.append(mission_metrics(result))
        if i in keep:
            kept[i] = result
    out = {name: np.stack([r[name] for r in rows]) for name in rows[0]}
    out["cell_index"] = np.arange(cells.start, cells.stop)
    return out, kept


def _assemble(spec: MissionSweep, parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, Any]:
    """The columns of every cell from the tasks' parts (in task order), checked complete."""
    columns = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    if not np.array_equal(columns["cell_index"], np.arange(spec.n_cells)):
        raise RuntimeError("mission sweep: the tasks did not return every cell exactly once")
    return columns


class _AsyncResult(Protocol):
    def get(self) -> Any: ...


class _AsyncPool(Protocol):
    def apply_async(self, func: Callable[..., Any], args: tuple[Any, ...]) -> _AsyncResult: ...


@dataclass(frozen=True)
class PendingMissionSweep:
    """The tasks of a :class:`MissionSweep` submitted to a process pool, not yet collected.

    Made by :func:`submit_mission_sweep`; :meth:`collect` waits for them. The pool belongs to
    the caller (it terminates the pool to abandon the sweep).
    """

    spec: MissionSweep
    pending: Mapping[int, _AsyncResult]
    keep: frozenset[int]

    def collect(
        self, progress: Callable[[int, int], None] | None = None
    ) -> tuple[MissionSweepResult, dict[int, MissionResult]]:
        """Wait for every task: the sweep's result (as :func:`run_mission_sweep` gives it) and
        the whole :class:`~usblkit.mission.MissionResult` of each kept cell.

        ``progress(done, total)`` in tasks, once at the start and after each task (tasks are
        waited for in the order they were submitted).
        """
        n = len(self.pending)
        sink = TaskSink(n, 0, None, progress)
        sink.report()
        kept: dict[int, MissionResult] = {}
        for fut in self.pending.values():
            task_id, columns, results = fut.get()
            kept.update(results)
            sink(task_id, columns)
        parts = [sink.results[t] for t in range(n)]
        return MissionSweepResult(self.spec, _assemble(self.spec, parts), "processes"), kept


def submit_mission_sweep(
    spec: MissionSweep,
    pool: _AsyncPool,
    *,
    keep: Iterable[int] = (),
    order: Sequence[int] | None = None,
) -> PendingMissionSweep:
    """Submit every task of ``spec`` to ``pool`` and return at once (:class:`PendingMissionSweep`).

    ``pool``: anything with ``apply_async(func, args)`` returning an object with ``get()``
    (a :class:`multiprocessing.pool.Pool`). ``keep``: cells whose whole mission result is
    returned too (e.g. the missions whose tracks a figure draws: they are not run twice).
    ``order``: the task ids in the order to submit them (default: task order); a pool starts
    tasks in submission order, so the longest first keeps a worker from being left alone with
    a long one at the end. The results do not depend on the order or the pool.
    """
    tasks = spec.tasks()
    ids = list(range(len(tasks))) if order is None else [int(t) for t in order]
    if sorted(ids) != list(range(len(tasks))):
        raise ValueError(f"order must be a permutation of the {len(tasks)} task ids; got {ids}")
    wanted = frozenset(int(i) for i in keep)
    pending = {
        t: pool.apply_async(run_mission_task_keeping, (spec, t, tasks[t], wanted)) for t in ids
    }
    return PendingMissionSweep(spec, pending, wanted)


@dataclass(frozen=True)
class MissionSweepResult:
    """The metrics of every cell of a :class:`MissionSweep`, in cell order.

    ``columns[name]`` has the cell axis first: scalars (n,), per AUV (n, m), and per step
    (n, T): ``error_time_m`` (the error vs time, mean over AUVs), ``error_sq_time_m2`` and
    ``pcrlb_sq_time_m2`` (the squared error and the PCRLB's trace, mean over AUVs).
    """

    spec: MissionSweep
    columns: Mapping[str, np.ndarray]
    scheduler: str

    def select(self, guidance: str, formation_policy: str = "fixed") -> dict[str, np.ndarray]:
        """The columns of one policy pair, (n_missions, ...) each, mission order."""
        g = self.spec.guidances.index(guidance)
        f = self.spec.formation_policies.index(formation_policy)
        n = self.spec.n_missions
        a = (g * len(self.spec.formation_policies) + f) * n
        return {k: v[a : a + n] for k, v in self.columns.items()}


def run_mission_sweep(
    spec: MissionSweep,
    *,
    scheduler: str = "threads",
    client: Any = None,
    num_workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MissionSweepResult:
    """Run every mission of ``spec`` on Dask (:func:`usblkit.sweep.run.map_tasks`)."""
    tasks = spec.tasks()
    sink = TaskSink(len(tasks), 0, None, progress)
    sink.report()
    argsets = {t: (spec, t, cells) for t, cells in enumerate(tasks)}
    used = map_tasks(
        run_mission_task,
        argsets,
        sink,
        scheduler=scheduler,
        client=client,
        num_workers=num_workers,
        key="usblkit-mission-sweep-task-{}",
    )
    parts = [sink.results[t] for t in range(len(tasks))]
    return MissionSweepResult(spec, _assemble(spec, parts), used)


def summarize(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """(mean, standard error) across missions: SE = s / √n (0 for one mission)."""
    v = np.asarray(values, dtype=float)
    se = float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
    return float(np.mean(v)), se


def paired_ratio(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray
) -> tuple[float, float]:
    r"""r = mean(a) / mean(b) of paired samples and its delta-method standard error.

    .. math:: \mathrm{SE}(r)^2 \approx \frac{s_a^2 - 2 r\, s_{ab} + r^2 s_b^2}{n\,\bar b^2}

    (first-order Taylor expansion of the ratio of means; s the sample (co)variances).
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    r = float(np.mean(x) / np.mean(y))
    if x.size < 2:
        return r, 0.0
    C = np.cov(x, y, ddof=1)
    var = (C[0, 0] - 2.0 * r * C[0, 1] + r * r * C[1, 1]) / (x.size * float(np.mean(y)) ** 2)
    return r, float(math.sqrt(max(var, 0.0)))
