"""Cost estimates of the long computations, checked before they start.

Every knob that multiplies work (Monte Carlo samples × AUVs × distances, mission duration / time
step × AUVs, planner contact angles and circles, map grid points × AUVs, sweep cells) has an
estimate here of the wall time it takes on a 2-core laptop. :func:`check` refuses an estimate
above the limit (default :data:`DEFAULT_LIMIT_S`, two minutes) with one line that names the
knob, the estimate and the limit; ``force=True`` (the CLI's ``--force``) goes on anyway. The
models that can run for hours check their own cost too, with a keyword ``max_seconds``
(``planning.PlannerOptions``, ``montecarlo.TrialDesign``, ``sweep.run_sweep``; ``None``: no
limit), so that the Python API is bounded like the CLI.

The rates are measured (``benchmarks/bench_cli.py``, numbers in docs/performance.md): each
function's docstring gives its work unit and the rate. They are deliberately simple models
(a power law fitted to a handful of runs, within a factor of about 1.5), meant to tell minutes
from hours, not to predict seconds.

Standard library only, and independent of the model modules, so that the CLI can check a cost
at start-up and the models (``planning.plan_route(search="exact")``) can bound their own work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "DEFAULT_LIMIT_S",
    "BudgetError",
    "Cost",
    "check",
    "error_budget_cost",
    "fim_map_cost",
    "mission_cost",
    "mission_study_cost",
    "montecarlo_cost",
    "plan_cost",
    "sweep_cost",
    "track_cost",
]

#: Largest estimated wall time [s] a command starts without ``--force``.
DEFAULT_LIMIT_S = 120.0
#: Largest estimated peak memory [bytes] a command starts without ``--force``.
DEFAULT_MEMORY_LIMIT = 4e9

#: Measured rates on the reference machine (2 cores, idle), in work units per second.
RATE_MC = {"known-depth": 1.5e7, "range": 2.0e7, "shared-offset": 8.0e6}  # AUV-samples/s
RATE_MISSION = 9.0e3  # AUV-steps/s, fixes, EKF, PCRLB and re-plans included
RATE_FIM = 4.0e6  # grid points per second (independent of m: the ring's sums over AUVs)
RATE_CSV = 1.0e6  # CSV rows per second (np.savetxt)
RATE_PLAN_EXACT = 3.5e7  # 2^n n² A² per second (Held–Karp over orders and contact angles)
RATE_TRACK = 3.0e6  # log bytes per second: reading, ML q, filter, smoother and outputs
MEMORY_TRACK = 6.0  # peak bytes of memory per byte of log
RATE_PLAN_HEURISTIC = 8.0e6  # n⁴ A² per second (nearest neighbour + 2-opt, exact chain DP)
#: Time per mission relative to :data:`RATE_MISSION` under each formation policy (the adaptive
#: one re-solves the formation as the AUVs move); measured on the survey preset's missions.
FORMATION_POLICY_FACTOR = {"fixed": 1.5, "adaptive": 4.5}
MISSION_S = 0.015  # set-up per mission [s] (scenario, formation, first plan), on top of its steps
TASK_S = 3.0e-3  # overhead per sweep task [s]: Dask's scheduling and the task's checkpoint file
#: one at-sea fix of the error budget's check and Monte Carlo (the truth's eigenray and the
#: ray-traced fix): seconds per fix, plus per fix and profile layer (the rays are summed layer
#: by layer); ~2 µs in isovelocity water, ~100 µs in the 500-layer Munk table at 1-3 km
SECONDS_PER_FIX = (2.0e-6, 2.0e-7)


class BudgetError(ValueError):
    """An estimated cost above its limit; the message names the knob, estimate and limit."""


@dataclass(frozen=True)
class Cost:
    """The estimated cost of one run.

    Attributes
    ----------
    knob : str
        What the user can lower (flag or scenario key), e.g. ``"--samples"``.
    work : float
        Work units (see ``unit``).
    unit : str
        e.g. ``"AUV-samples"``.
    seconds : float
        Estimated wall time [s] on the reference machine.
    memory : float
        Estimated peak memory [bytes] (0 when it is small whatever the knob).
    """

    knob: str
    work: float
    unit: str
    seconds: float
    memory: float = 0.0


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.3g} days"


def check(
    cost: Cost,
    *,
    force: bool = False,
    limit: float | None = DEFAULT_LIMIT_S,
    memory_limit: float = DEFAULT_MEMORY_LIMIT,
    advice: str | None = None,
) -> Cost:
    """Raise :class:`BudgetError` when the time or memory is above its limit, unless ``force``
    (or ``limit`` is None). ``advice`` ends the message (default: lower the knob or add
    ``--force``; the API names its ``max_seconds=None``)."""
    if force or limit is None:
        return cost
    tail = advice or f"lower {cost.knob} or add --force"
    if cost.memory > memory_limit:
        raise BudgetError(
            f"{cost.knob}: about {cost.work:.3g} {cost.unit} need about "
            f"{cost.memory / 1e9:.3g} GB of memory, above the limit of {memory_limit / 1e9:g} GB; "
            f"{tail}"
        )
    if cost.seconds <= limit:
        return cost
    raise BudgetError(
        f"{cost.knob}: about {cost.work:.3g} {cost.unit} ≈ {_duration(cost.seconds)} on a "
        f"2-core laptop, above the limit of {_duration(limit)}; {tail}"
    )


def check_limit(name: str, value: float | None) -> float | None:
    """A ``max_seconds`` keyword: None (no limit) or a number > 0 [s]; else ``ValueError``."""
    if value is None:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not x > 0.0:
        raise ValueError(f"{name} = {value!r} is invalid: expected None or a number > 0 s")
    return x


def montecarlo_cost(
    *, samples: int, m_values: list[int] | tuple[int, ...], n_distances: int, estimator: str,
    knob: str = "--samples",
) -> Cost:  # fmt: skip
    """Monte Carlo of Fig. 7: samples × Σm × distances AUV-samples at :data:`RATE_MC`."""
    work = float(samples) * float(sum(m_values)) * float(n_distances)
    rate = RATE_MC.get(estimator, min(RATE_MC.values()))
    return Cost(knob, work, "AUV-samples", work / rate)


def mission_cost(
    *, duration: float, time_step: float, n_auvs: int, knob: str = "--duration-s"
) -> Cost:
    """Mission simulation: (duration / time_step) × AUVs AUV-steps at :data:`RATE_MISSION`."""
    steps = math.ceil(duration / time_step) if time_step > 0 else math.inf
    work = float(steps) * max(int(n_auvs), 1)
    return Cost(knob, work, "AUV-steps", work / RATE_MISSION)


def fim_map_cost(*, points: int, m: int, rows_written: bool, knob: str = "--points") -> Cost:
    """lg det map: points² grid points at :data:`RATE_FIM` (+ points² CSV rows if written).

    The ring formula sums over the AUVs once (C = Σ cos 2φ, D = Σ sin 2φ), so the time does not
    grow with m. Memory: the map (8 bytes per point, twice with the summary's reductions) plus
    one block of temporaries (~100 MB);
    the CSV is written block by block.
    """
    n = float(points) ** 2
    seconds = n / RATE_FIM + (n / RATE_CSV if rows_written else 0.0)
    memory = n * 8.0 * 2.0 + 1e8
    return Cost(knob, n, "grid points", seconds, memory)


def plan_cost(
    *, n_circles: int, angle_samples: int, exact: bool, knob: str = "--angle-samples"
) -> Cost:
    """Route planner: 2ⁿ n² A² (exact) or n⁴ A² (heuristic) units, A contact angles per circle.

    Fitted to runs of n = 5…20 circles and A = 36…144 angles (benchmarks/bench_cli.py).
    Memory: the leg-cost matrices between the 2A contact poses of every pair of circles,
    n² (2A)² float64, about four times over with the intermediates.
    """
    n, a = float(n_circles), float(angle_samples)
    memory = 4.0 * 8.0 * (n + 1.0) ** 2 * (2.0 * a) ** 2
    if exact:
        work = 2.0**n * n * n * a * a
        unit = "Held–Karp states × contact angles²"
        return Cost(knob, work, unit, work / RATE_PLAN_EXACT, memory)
    work = n**4 * a * a
    return Cost(knob, work, "heuristic search units", work / RATE_PLAN_HEURISTIC, memory)


def error_budget_cost(*, fixes: float, layers: int, knob: str = "--mc-samples") -> Cost:
    """The error budget's fixes (its check and its Monte Carlo) at :data:`SECONDS_PER_FIX`.

    Long rays (tens of km) take more Newton steps: up to ten times the rate.
    """
    a, b = SECONDS_PER_FIX
    return Cost(knob, float(fixes), "at-sea fixes", float(fixes) * (a + b * max(layers, 1)))


def track_cost(*, log_bytes: int, knob: str = "the log's size") -> Cost:
    """``usblkit track``: the log's bytes at :data:`RATE_TRACK`, memory
    :data:`MEMORY_TRACK` per byte (the records kept for the smoother)."""
    work = float(log_bytes)
    return Cost(knob, work / 1e6, "MB of log", work / RATE_TRACK, MEMORY_TRACK * work)


def mission_study_cost(
    *, mission: Cost, policies: list[str] | tuple[str, ...], missions_per_policy: int,
    parallel: int = 1, knob: str = "--missions",
) -> Cost:  # fmt: skip
    """A batch of missions (the guidance study): ``missions_per_policy`` missions of cost
    ``mission`` (:func:`mission_cost`) under each of ``policies`` (formation policy names,
    weighted by :data:`FORMATION_POLICY_FACTOR`, plus :data:`MISSION_S` each), run ``parallel``
    side by side."""
    worst = max(FORMATION_POLICY_FACTOR.values())
    weight = sum(FORMATION_POLICY_FACTOR.get(p, worst) for p in policies)
    n = float(missions_per_policy) * len(policies)
    serial = (mission.seconds * weight + MISSION_S * len(policies)) * float(missions_per_policy)
    return Cost(knob, mission.work * n, mission.unit, serial / max(int(parallel), 1))


def sweep_cost(
    *, bound_cells: int, mc_work: dict[str, float], n_tasks: int,
    knob: str = "the sweep's axes, samples or cells_per_task",
) -> Cost:  # fmt: skip
    """Sweep: the bound cells (~1e6/s), the Monte Carlo AUV-samples of all cells per estimator
    (``mc_work``, at :data:`RATE_MC`) and :data:`TASK_S` per task."""
    mc_seconds = sum(w / RATE_MC.get(e, min(RATE_MC.values())) for e, w in mc_work.items())
    seconds = bound_cells / 1e6 + mc_seconds + n_tasks * TASK_S
    work = float(sum(mc_work.values())) + bound_cells
    return Cost(knob, work, "cell AUV-samples", seconds)
