"""The stages of usblkit.sweep on their own: the task store and the task sink."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from usblkit.sweep import loads_sweep
from usblkit.sweep.cells import compute_cells, run_task
from usblkit.sweep.load import RunSettings, _run_settings
from usblkit.sweep.run import TaskSink
from usblkit.sweep.store import MANIFEST, TaskStore, open_store

SPEC = """
[axes]
m = [2, 3]
horizontal_distance_m = [0.0, 500.0, 1000.0]
[run]
cells_per_task = 2
"""


def test_store_round_trips_a_task_exactly(tmp_path: Path) -> None:
    spec = loads_sweep(SPEC)
    store, done = open_store(spec, tmp_path, resume=False)
    assert done == set()
    assert json.loads((store.folder / MANIFEST).read_text())["n_tasks"] == 3
    res = compute_cells(spec, [2, 3])
    store.write(1, res)
    back = store.read(1)
    assert set(back) == set(res)
    for k in res:
        np.testing.assert_array_equal(back[k], res[k])
    assert store.task_ids() == {1}
    assert not list(store.folder.glob(".*"))  # no temporary file left behind


def test_resume_reuses_only_tasks_of_the_same_spec(tmp_path: Path) -> None:
    spec = loads_sweep(SPEC)
    store, _ = open_store(spec, tmp_path, resume=False)
    store.write(0, compute_cells(spec, [0, 1]))
    store.write(7, compute_cells(spec, [0, 1]))  # not a task of this spec: ignored
    assert open_store(spec, tmp_path, resume=True)[1] == {0}
    with pytest.raises(ValueError, match="different sweep"):
        open_store(spec.with_seed(1), tmp_path, resume=True)
    assert open_store(spec, tmp_path, resume=False)[0].task_ids() == set()


def test_sink_keeps_the_first_delivery_and_reports(tmp_path: Path) -> None:
    spec = loads_sweep(SPEC)
    calls: list[tuple[int, int]] = []
    sink = TaskSink(3, 1, TaskStore(tmp_path), lambda d, n: calls.append((d, n)))
    first = run_task(spec, 2, range(4, 6))
    sink(*first)
    sink(2, {k: v * 0 for k, v in first[1].items()})  # a retried task's second delivery
    assert calls == [(2, 3)]
    assert sink.results[2] is first[1]
    np.testing.assert_array_equal(TaskStore(tmp_path).read(2)["cell_index"], [4, 5])


def test_run_settings_default_from_scenario_and_axes() -> None:
    spec = loads_sweep(SPEC)
    run = _run_settings({}, spec.axes, spec.scenario)
    assert run == RunSettings(False, spec.scenario.montecarlo.samples, 0, 1)  # ceil(6 / 8)
