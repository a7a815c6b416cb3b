"""usblkit.budget: cost estimates and the one-line refusal, and the bounded-memory
block computation of the lg det map that keeps every allowed grid size within them."""

from __future__ import annotations

import numpy as np
import pytest

from usblkit import analysis, budget
from usblkit.usbl import UsblArray


def test_refusal_names_knob_estimate_and_limit() -> None:
    cost = budget.montecarlo_cost(
        samples=10**10, m_values=[1, 2, 3, 4], n_distances=13, estimator="shared-offset"
    )
    with pytest.raises(budget.BudgetError) as err:
        budget.check(cost)
    msg = str(err.value)
    assert msg.startswith("--samples: about 1.3e+12 AUV-samples")
    assert "above the limit of 2 min" in msg
    assert "--force" in msg
    assert "\n" not in msg
    assert budget.check(cost, force=True) is cost


def test_estimates_scale_as_documented() -> None:
    a = budget.mission_cost(duration=7200.0, time_step=1.0, n_auvs=3)
    b = budget.mission_cost(duration=7200.0, time_step=0.5, n_auvs=3)
    assert b.work == 2 * a.work
    assert b.seconds == pytest.approx(2 * a.seconds)
    e6 = budget.plan_cost(n_circles=6, angle_samples=72, exact=True)
    e7 = budget.plan_cost(n_circles=7, angle_samples=72, exact=True)
    assert e7.work / e6.work == pytest.approx(2 * 49 / 36)  # 2^n n²
    f1 = budget.fim_map_cost(points=1001, m=3, rows_written=False)
    f2 = budget.fim_map_cost(points=1001, m=64, rows_written=False)
    assert f1.seconds == f2.seconds  # the ring formula does not grow with m
    assert budget.fim_map_cost(points=1001, m=3, rows_written=True).seconds > f1.seconds


def test_the_paper_defaults_are_well_inside_the_budget() -> None:
    for cost in (
        budget.montecarlo_cost(samples=500, m_values=[1, 2, 3, 4], n_distances=13,
                               estimator="shared-offset"),
        budget.mission_cost(duration=7200.0, time_step=1.0, n_auvs=3),
        budget.plan_cost(n_circles=3, angle_samples=72, exact=True),
        budget.fim_map_cost(points=301, m=3, rows_written=True),
    ):  # fmt: skip
        assert budget.check(cost).seconds < 10.0


def test_memory_refusal() -> None:
    cost = budget.plan_cost(n_circles=3, angle_samples=7200, exact=True)
    with pytest.raises(budget.BudgetError, match="GB of memory, above the limit of 4 GB"):
        budget.check(cost)


def test_fim_map_blocks_give_the_same_map(monkeypatch: pytest.MonkeyPatch) -> None:
    kw = dict(max_distance=3000.0, max_depth=1000.0, n_points=41,
              array=UsblArray(10e3, 0.04, 1500.0), phase_noise=0.01)  # fmt: skip
    phi = analysis.azimuths_from_step(3, None)
    whole = analysis.fim_map(phi, **kw)
    seen: list[tuple[int, int]] = []
    monkeypatch.setattr(analysis, "FIM_MAP_BLOCK", 41 * 3)  # blocks of 3 rows, the last of 2
    blocks = analysis.fim_map(phi, **kw, progress=lambda d, t: seen.append((d, t)))
    np.testing.assert_array_equal(blocks.lg_det, whole.lg_det)  # elementwise: bit-identical
    assert seen[-1] == (41, 41)
    assert len(seen) == 14
    assert np.isnan(blocks.lg_det[0, 0])
    assert np.isfinite(blocks.lg_det).sum() == 41 * 41 - 1


def test_a_mission_study_costs_its_missions_weighted_by_policy() -> None:
    one = budget.mission_cost(duration=600.0, time_step=1.0, n_auvs=3)
    kw = dict(mission=one, policies=["fixed"], missions_per_policy=10)
    a = budget.mission_study_cost(**kw)  # type: ignore[arg-type]
    assert a.seconds == pytest.approx(10 * (one.seconds * 1.5 + budget.MISSION_S))
    assert a.work == 10 * one.work
    b = budget.mission_study_cost(**{**kw, "missions_per_policy": 20})  # type: ignore[arg-type]
    assert b.seconds == pytest.approx(2 * a.seconds)
    c = budget.mission_study_cost(**{**kw, "parallel": 2})  # type: ignore[arg-type]
    assert c.seconds == pytest.approx(a.seconds / 2)
    d = budget.mission_study_cost(**{**kw, "policies": ["fixed", "adaptive"]})  # type: ignore[arg-type]
    assert d.seconds == pytest.approx(10 * (one.seconds * 6.0 + 2 * budget.MISSION_S))
    unknown = budget.mission_study_cost(**{**kw, "policies": ["new"]})  # type: ignore[arg-type]
    assert unknown.seconds == pytest.approx(10 * (one.seconds * 4.5 + budget.MISSION_S))


def test_a_sweep_costs_its_tasks_too() -> None:
    few = budget.sweep_cost(bound_cells=10**6, mc_work={}, n_tasks=1)
    many = budget.sweep_cost(bound_cells=10**6, mc_work={}, n_tasks=10**6)
    assert few.seconds == pytest.approx(1.0 + budget.TASK_S)
    assert many.seconds - few.seconds == pytest.approx((10**6 - 1) * budget.TASK_S)
    mixed = budget.sweep_cost(bound_cells=0, mc_work={"known-depth": 1.5e7, "range": 2e7},
                              n_tasks=0)  # fmt: skip
    assert mixed.seconds == pytest.approx(2.0)
    with pytest.raises(budget.BudgetError, match="lower the sweep's axes, samples or cells_per"):
        budget.check(many)


def test_the_api_advice_replaces_the_cli_advice() -> None:
    cost = budget.mission_cost(duration=1e9, time_step=1.0, n_auvs=3, knob="n")
    with pytest.raises(budget.BudgetError, match=r"; pass max_seconds=None$"):
        budget.check(cost, advice="pass max_seconds=None")
    assert budget.check(cost, limit=None) is cost
