"""API entry checks: empty arrays, non-finite values and unbounded sampling steps
raise a ValueError that names the argument, instead of a silent zero or a huge allocation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usblkit import dubins, fisher
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0}


@pytest.mark.parametrize(
    ("usv", "auv", "match"),
    [
        (np.zeros(2), np.zeros((0, 3)), "auv_xyz must have shape"),
        (np.zeros(2), np.zeros(3), "auv_xyz must have shape"),
        (np.zeros((0, 2)), np.ones((1, 3)), "must not be empty"),
        (np.zeros(2), [[1.0, np.nan, 5.0]], "auv_xyz must be finite"),
        (np.zeros(2), [[1.0, 2.0, np.inf]], "auv_xyz must be finite"),
        ([np.nan, 0.0], [[1.0, 2.0, 5.0]], "usv_xy must be finite"),
        (np.zeros(3), [[1.0, 2.0, 5.0]], "usv_xy must have shape"),
    ],
)
def test_fisher_information_rejects_bad_geometry(usv: object, auv: object, match: str) -> None:
    for fn in (fisher.fisher_information, fisher.per_auv_fisher_information):
        with pytest.raises(ValueError, match=match):
            fn(usv, auv, array=UsblArray(**ARRAY), phase_noise=0.01)
    with pytest.raises(ValueError, match=match):
        fisher.measurement_jacobian(usv, auv, array=UsblArray(**ARRAY))


def test_closed_form_determinant_rejects_no_auvs() -> None:
    with pytest.raises(ValueError, match="azimuths must have shape"):
        fisher.det_closed_form(
            horizontal_distances=np.zeros(0), depths=np.zeros(0), azimuths=np.zeros(0),
            array=UsblArray(**ARRAY), phase_noise=0.01,
        )  # fmt: skip


def test_fisher_information_still_sums_one_auv() -> None:
    # the check must not change a valid call: one AUV's J equals the per-AUV J
    usv, auv = np.zeros(2), np.array([[100.0, 50.0, 80.0]])
    J = fisher.fisher_information(usv, auv, array=UsblArray(**ARRAY), phase_noise=0.01)
    Jk = fisher.per_auv_fisher_information(usv, auv, array=UsblArray(**ARRAY), phase_noise=0.01)
    np.testing.assert_allclose(J, Jk[0], rtol=1e-12)


def test_dubins_sample_step_is_bounded() -> None:
    p = dubins.shortest_path([0.0, 0.0, 0.0], [10.0, 3.0, 1.0], turning_radius=2.0)
    with pytest.raises(ValueError, match=r"step = 1e-12 m would give .* poses"):
        p.sample(1e-12)
    smallest = p.length / dubins.MAX_SAMPLES * 1.01
    assert p.sample(max(smallest, 1e-3)).shape[1] == 3
    for bad in (0.0, -1.0, math.nan, math.inf * 0):
        with pytest.raises(ValueError, match="step"):
            p.sample(bad)


def test_exact_search_over_many_circles_is_refused_quickly() -> None:
    import time

    from usblkit import planning

    rng = np.random.default_rng(3)
    circles = np.column_stack([rng.uniform(0, 300, 16), rng.uniform(0, 300, 16), np.full(16, 3.0)])
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"search='exact' over 16 circles"):
        planning.plan_route(
            [-50.0, -50.0, 0.0],
            [400.0, 400.0, 0.0],
            circles,
            turning_radius=3.0,
            options=planning.PlannerOptions(search="exact"),
        )
    assert time.perf_counter() - t0 < 1.0
    # within the bound the exact search still runs (and agrees with auto, which is exact here)
    few = circles[:4]
    ends = ([-50.0, -50.0, 0.0], [400.0, 400.0, 0.0])
    grid = planning.PlannerOptions(search="exact", angle_samples=12)
    exact = planning.plan_route(*ends, few, turning_radius=3.0, options=grid)
    auto_grid = planning.PlannerOptions(angle_samples=12)
    auto = planning.plan_route(*ends, few, turning_radius=3.0, options=auto_grid)
    assert exact.length == pytest.approx(auto.length, rel=1e-12)


def test_long_route_clearance_check_is_bounded() -> None:
    # a 2000 km route: the avoid-mode clearance check samples it block by block (no MemoryError)
    from usblkit import planning

    circles = np.array([[1e6, 0.0, 3.0]])
    coarse = planning.PlannerOptions(angle_samples=8)
    route = planning.plan_route([0.0, 0.0, 0.0], [0.0, 10.0, math.pi], circles,
                                turning_radius=3.0, options=coarse)  # fmt: skip
    assert route.length > 1.99e6


# --------------------------------------------------------------------------------------------
# The API's long computations are bounded like the CLI's (usblkit.budget, ``max_seconds``)
# --------------------------------------------------------------------------------------------
def _quickly(fn: object, match: str) -> None:
    import time

    from usblkit import budget

    t0 = time.perf_counter()
    with pytest.raises(budget.BudgetError, match=match) as err:
        fn()  # type: ignore[operator]
    assert time.perf_counter() - t0 < 2.0, "refused only after the work"
    assert "\n" not in str(err.value)


def test_run_trials_with_a_trillion_samples_is_refused_before_any_work() -> None:
    # repro: run_trials(..., design=TrialDesign(n_samples=10**12)) ran past 30 s
    from usblkit import montecarlo
    from usblkit.usbl import MeasurementNoise

    geometry = montecarlo.TrialGeometry.ring([100.0, 500.0], 800.0, n_auv=3)
    kw = dict(array=UsblArray(**ARRAY), noise=MeasurementNoise(phase=0.01))
    huge = montecarlo.TrialDesign(n_samples=10**12)
    _quickly(lambda: montecarlo.run_trials(geometry, **kw, design=huge),
             r"n_samples = 1e\+12: about 6e\+12 AUV-samples .* days .*above the limit of 2 min; "
             r".*TrialDesign\(max_seconds=None\)")  # fmt: skip
    _quickly(lambda: montecarlo.trials_by_formation_size(
        depth=800.0, horizontal_distance=[100.0], n_auv=(1, 2), design=huge, **kw),
        "above the limit")  # fmt: skip
    # a lower limit of the caller's own; and the limit checked like every other argument
    tight = montecarlo.TrialDesign(n_samples=10**6, max_seconds=0.01)
    _quickly(lambda: montecarlo.run_trials(geometry, **kw, design=tight), "limit of 0 s")
    for bad in (0.0, -1.0, math.nan, "fast", True):
        with pytest.raises(ValueError, match="max_seconds = .* expected None or a number > 0"):
            montecarlo.TrialDesign(max_seconds=bad)  # type: ignore[arg-type]
    free = montecarlo.TrialDesign(n_samples=100, max_seconds=None)
    assert montecarlo.run_trials(geometry, **kw, design=free).point_error.shape == (2,)


def test_exact_search_obeys_the_callers_limit() -> None:
    # repro: plan_route(search="exact") over 16 circles at few angles ran past 30 s; the caller
    # bounds it with PlannerOptions(max_seconds=...), checked before any work
    from usblkit import planning

    rng = np.random.default_rng(3)
    circles = np.column_stack([rng.uniform(0, 300, 16), rng.uniform(0, 300, 16), np.full(16, 3.0)])
    ends = ([-50.0, -50.0, 0.0], [400.0, 400.0, 0.0])
    opts = planning.PlannerOptions(search="exact", angle_samples=8, max_seconds=5.0)
    _quickly(lambda: planning.plan_route(*ends, circles, turning_radius=3.0, options=opts),
             r"search='exact' over 16 circles at 8 angle_samples: about .* ≈ 31 s on a 2-core "
             r"laptop, above the limit of 5 s; .*PlannerOptions\(max_seconds=None\)")  # fmt: skip
    with pytest.raises(ValueError, match="max_seconds = -1"):
        planning.plan_route(*ends, circles[:3], turning_radius=3.0,
                            options=planning.PlannerOptions(max_seconds=-1))  # fmt: skip


def test_a_sweep_of_many_tiny_tasks_is_refused_before_any_work() -> None:
    # repro: 10^4 one-cell tasks took 33 s against an estimate of 0.01 s (no cost per task);
    # 10^7 of them would have run for hours and written 10^7 checkpoint files
    from usblkit import sweep

    spec = sweep.loads_sweep(
        "[axes]\nm = [1, 2, 3, 4]\nhorizontal_distance_m = { start = 0.0, stop = 3000.0, "
        "num = 250000 }\n[run]\ncells_per_task = 1\n"
    )
    assert sweep.sweep_cost(spec).seconds > 2000.0
    _quickly(lambda: sweep.run_sweep(spec, scheduler="synchronous"),
             r"about .* cell AUV-samples ≈ 50 min .*max_seconds=None")  # fmt: skip
