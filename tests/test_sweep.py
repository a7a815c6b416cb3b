"""Tests of usblkit.sweep, its CLI command and its figures.

Oracles: the closed forms of SPEC §3-§4 for the bound (equal range and elevation:
det J_m = (K²/σ²)² [m² s + (1 - s)² F] / S⁴, and for the optimal ring ε_p² = 4σ²S²/(K²m(1 + s));
one AUV: tr J⁻¹ = (σS/K)² (1 + 1/s)), itertools.product for the cell layout, numpy's
SeedSequence.spawn for the seeds, and a direct run_trials call for the Monte Carlo adapter.
Determinism is checked bit for bit across schedulers, batch sizes and a LocalCluster with a
worker killed mid-sweep.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import signal
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from typer.testing import CliRunner

from usblkit import montecarlo, sweep
from usblkit.cli import app
from usblkit.montecarlo import TrialDesign, TrialGeometry, run_trials
from usblkit.sweep import SweepSpecError, cell_seed, compute_cells, loads_sweep, run_sweep
from usblkit.usbl import MeasurementNoise

K_PAPER = 2 * math.pi * 10e3 * 0.04 / 1500.0  # SPEC §2: 1.6755160819 rad

MC_SPEC = """
scenario = "paper"
[axes]
m = [1, 3]
horizontal_distance_m = [0.0, 700.0, 1500.0]
estimator = ["known-depth", "shared-offset"]
[run]
monte_carlo = true
samples = 3000
seed = 11
cells_per_task = 2
"""


def assert_same_results(a: sweep.SweepResult, b: sweep.SweepResult) -> None:
    """Bitwise equality of every column of two assembled sweeps."""
    assert a.columns.keys() == b.columns.keys()
    for key in a.columns:
        assert_array_equal(a.columns[key], b.columns[key], err_msg=key)


@pytest.fixture(scope="module")
def mc_spec() -> sweep.SweepSpec:
    return loads_sweep(MC_SPEC)


@pytest.fixture(scope="module")
def serial(mc_spec: sweep.SweepSpec) -> sweep.SweepResult:
    return run_sweep(mc_spec, scheduler="synchronous")


# ---------------------------------------------------------------------------------------------
# Spec files
# ---------------------------------------------------------------------------------------------
def test_axes_layout_is_the_cartesian_product_in_c_order() -> None:
    spec = loads_sweep(
        """
        [axes]
        m = [2, 1, 4]
        depth_m = {start = 100.0, stop = 400.0, num = 4}
        estimator = ["range", "known-depth"]
        """
    )
    assert spec.shape == (3, 4, 2)
    assert spec.n_cells == 24
    assert_allclose(spec.axes[1].values, [100.0, 200.0, 300.0, 400.0], rtol=0, atol=1e-12)
    expected = list(
        itertools.product([2, 1, 4], [100.0, 200.0, 300.0, 400.0], ["range", "known-depth"])
    )
    got = spec.cell_values(np.arange(24))
    assert list(zip(got["m"], got["depth_m"], got["estimator"], strict=True)) == expected


def test_defaults_come_from_the_scenario() -> None:
    spec = loads_sweep("[axes]\nm = [2]\n")
    sc = spec.scenario
    par = spec.parameters([0])
    assert par["depth"][0] == sc.formation.depth
    assert par["horizontal_distance"][0] == sc.formation.horizontal_distance
    assert par["phase_noise"][0] == sc.usbl.phase_noise
    assert par["estimator"][0] == sc.montecarlo.estimator
    assert spec.samples == sc.montecarlo.samples
    assert spec.seed == sc.montecarlo.seed
    assert np.isnan(par["azimuth_step"][0])  # optimal formation
    assert spec.monte_carlo is False


def test_overrides_and_relative_scenario_path(tmp_path: Path) -> None:
    from usblkit.scenario import preset_text

    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "mine.toml").write_text(
        preset_text("paper").replace("phase_noise_rad = 0.01", "phase_noise_rad = 0.03")
    )
    (tmp_path / "s.toml").write_text(
        'scenario = "sc/mine.toml"\n[overrides]\n"formation.depth_m" = 500.0\n[axes]\nm = [1]\n'
    )
    spec = sweep.load_sweep(tmp_path / "s.toml")
    assert spec.scenario.usbl.phase_noise == 0.03
    assert spec.scenario.formation.depth == 500.0


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("[axes]\ndepth_m = [-5.0]\n", ["[axes].depth_m[0]", "-5.0", "(0, 12000] m"]),
        ("[axes]\nm = [0, 1]\n", ["[axes].m[0]", "0", "[1, 64]"]),
        ("[axes]\nm = [1.5]\n", ["[axes].m[0]", "1.5", "an integer"]),
        ("[axes]\nwidth = [1.0]\n", ["unknown axis 'width'", "allowed axes", "depth_m"]),
        ("[axes]\nestimator = ['ml']\n", ["[axes].estimator[0]", "'ml'", "'known-depth'"]),
        ("[axes]\nm = []\n", ["[axes].m", "non-empty list"]),
        ("[axes]\nm = [1, 1]\n", ["[axes].m", "distinct", "1"]),
        ("[axes]\nm = {start = 1, stop = 4, num = 4}\n", ["[axes].m", "list of values"]),
        (
            "[axes]\ndepth_m = {start = 1.0, stop = 4.0, num = 0}\n",
            ["[axes].depth_m.num", "0", "[1, 1e+06]"],
        ),
        ("[axes]\ndepth_m = {start = 1.0, num = 3}\n", ["[axes].depth_m.stop", "required"]),
        (
            "[axes]\ndepth_m = {start = 1.0, stop = 2.0, num = 3, step = 1}\n",
            ["unknown key 'step'", "start, stop, num"],
        ),
        (
            "[axes]\nphase_noise_rad = {start = 0.01, stop = 4.0, num = 3}\n",
            ["[axes].phase_noise_rad.stop", "4.0", "(0, 3.14159] rad"],
        ),
        ("[axes]\ndepth_m = 5.0\n", ["[axes].depth_m", "5.0", "list of values"]),
        ("m = [1]\n", ["unknown key 'm'", "allowed keys"]),
        ("[run]\nmonte_carlo = true\n", ["[axes] is required"]),
        ("[axes]\nm = [1]\n[run]\nsamples = 1\n", ["[run].samples", "1", "[2, 1e+10]"]),
        ("[axes]\nm = [1]\n[run]\nmonte_carlo = 1\n", ["[run].monte_carlo", "true or false"]),
        ("[axes]\nm = [1]\n[run]\nworkers = 2\n", ["[run]: unknown key 'workers'"]),
        ("[axes]\nm = [1]\n[run]\ncells_per_task = 0\n", ["[run].cells_per_task", "0"]),
        (
            "[axes]\nsamples = [10, 20]\n[run]\nsamples = 10\n",
            ["[run].samples and [axes].samples"],
        ),
        ("[axes\nm = [1]\n", ["not valid TOML"]),
        ('scenario = "nope"\n[axes]\nm = [1]\n', ["unknown scenario 'nope'"]),
        (
            "[axes]\nhorizontal_distance_m = {start = 0.0, stop = 1.0, num = 4000}\n"
            "depth_m = {start = 1.0, stop = 2.0, num = 4000}\n",
            ["16000000 cells", "at most 10000000"],
        ),
    ],
)
def test_bad_sweep_files_name_key_value_and_range(text: str, fragments: list[str]) -> None:
    with pytest.raises(ValueError, match=r".") as info:  # SweepSpecError or ScenarioError
        loads_sweep(text)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_spec_error_is_a_value_error() -> None:
    assert issubclass(SweepSpecError, ValueError)


def test_missing_sweep_file(tmp_path: Path) -> None:
    with pytest.raises(SweepSpecError, match="does not exist"):
        sweep.load_sweep(tmp_path / "none.toml")


def test_auto_cells_per_task_batches_cells() -> None:
    spec = loads_sweep("[axes]\nhorizontal_distance_m = {start = 0, stop = 3000, num = 3001}\n")
    assert spec.cells_per_task == math.ceil(3001 / 8)  # bound only: 8 tasks
    spec = loads_sweep(
        "[axes]\nhorizontal_distance_m = {start = 0, stop = 3000, num = 500}\n"
        "[run]\nmonte_carlo = true\nsamples = 100000\n"
    )
    assert spec.cells_per_task == math.ceil(40 / spec.scenario.formation.m)  # 4e6 AUV-samples
    assert len(spec.tasks()) < spec.n_cells


# ---------------------------------------------------------------------------------------------
# The cell function
# ---------------------------------------------------------------------------------------------
def test_bound_matches_the_equal_range_closed_forms() -> None:
    spec = loads_sweep(
        """
        [axes]
        m = [1, 2, 3, 4, 7]
        depth_m = [50.0, 800.0]
        horizontal_distance_m = [0.0, 300.0, 2500.0]
        phase_noise_rad = [0.004, 0.03]
        """
    )
    res = compute_cells(spec, range(spec.n_cells))
    v = spec.cell_values(np.arange(spec.n_cells))
    m, z, p, sig = v["m"], v["depth_m"], v["horizontal_distance_m"], v["phase_noise_rad"]
    S2 = p**2 + z**2
    s = (z**2 / S2) ** 2  # sin^4(gamma)
    # one AUV: eigenvalues K² s/(σ²S²) (radial), K²/(σ²S²) (tangential)
    tr1 = sig**2 * S2 / K_PAPER**2 * (1 + 1 / s)
    # optimal ring (F = m²/4), SPEC §4
    trm = 4 * sig**2 * S2 / (K_PAPER**2 * m * (1 + s))
    expected_tr = np.where(m == 1, tr1, trm)
    # rounding: the 2x2 det/inverse from the entries loses ~cond(J) ulps; cond = 1/s for one
    # AUV (up to 6e6 here, at z = 50 m, p = 2500 m), 1 for the optimal ring
    cond = np.where(m == 1, 1 / s, 1.0)
    tol = 1e-13 * cond
    assert np.all(np.abs(res["crlb_trace_m2"] / expected_tr - 1) <= tol)
    assert np.all(np.abs(res["point_error_bound_m"] / np.sqrt(expected_tr) - 1) <= tol)
    F = np.where(m == 1, 0.0, m**2 / 4)
    det = (K_PAPER**2 / sig**2) ** 2 / S2**2 * (m**2 * s + (1 - s) ** 2 * F)
    assert np.all(np.abs(res["log10_det_fim_per_m4"] - np.log10(det)) <= tol)
    assert np.abs(res["crlb_trace_m2"] / expected_tr - 1).max() > 0  # not a copy of the model
    assert_array_equal(res["cell_index"], np.arange(spec.n_cells))


def test_alpha_axis_uses_rings_of_step_alpha() -> None:
    spec = loads_sweep(
        """
        [axes]
        m = [3, 4]
        alpha_deg = [30.0, 60.0, 90.0, 120.0]
        [overrides]
        "formation.horizontal_distance_m" = 900.0
        "formation.depth_m" = 800.0
        """
    )
    res = compute_cells(spec, range(spec.n_cells))
    v = spec.cell_values(np.arange(spec.n_cells))
    S2 = 900.0**2 + 800.0**2
    s = (800.0**2 / S2) ** 2
    sig = spec.scenario.usbl.phase_noise
    F = []
    for m, a in zip(v["m"], v["alpha_deg"], strict=True):
        phi = np.radians(a) * np.arange(m)
        F.append(
            sum(math.sin(phi[i] - phi[j]) ** 2 for i, j in itertools.combinations(range(m), 2))
        )
    det = (K_PAPER**2 / sig**2) ** 2 / S2**2 * (v["m"] ** 2 * s + (1 - s) ** 2 * np.array(F))
    assert_allclose(res["log10_det_fim_per_m4"], np.log10(det), rtol=0, atol=1e-12)


def test_cell_seed_is_the_spawned_child() -> None:
    children = np.random.SeedSequence(2024).spawn(7)
    for i, child in enumerate(children):
        state = child.generate_state(4, np.uint32)
        assert cell_seed(2024, i) == int.from_bytes(state.astype("<u4").tobytes(), "little")
    assert len({cell_seed(0, i) for i in range(1000)}) == 1000


def test_monte_carlo_cell_is_a_thin_adapter_over_run_trials(mc_spec: sweep.SweepSpec) -> None:
    cell = 7
    got = compute_cells(mc_spec, [cell])
    par = mc_spec.parameters([cell])
    direct = run_trials(
        TrialGeometry.ring(
            float(par["horizontal_distance"][0]), float(par["depth"][0]), n_auv=int(par["m"][0])
        ),
        array=mc_spec.scenario.array(),
        noise=MeasurementNoise(phase=float(par["phase_noise"][0])),
        estimator=str(par["estimator"][0]),  # type: ignore[arg-type]
        design=TrialDesign(n_samples=int(par["samples"][0]), seed=cell_seed(mc_spec.seed, cell)),
    )
    assert got["mc_point_error_sq_m2"][0] == direct.point_error_sq[0]
    assert got["mc_bound_m2"][0] == direct.bound[0]
    assert got["mc_ratio"][0] == direct.ratio[0]
    assert got["mc_ratio_se"][0] == direct.ratio_std_error[0]
    assert got["mc_point_error_m"][0] == math.sqrt(direct.point_error_sq[0])


def test_shared_offset_bound_is_the_sweeps_bound(serial: sweep.SweepResult) -> None:
    c = serial.columns
    shared = c["estimator"] == "shared-offset"
    assert_allclose(c["mc_bound_m2"][shared], c["crlb_trace_m2"][shared], rtol=1e-10)
    # the efficient estimator meets its bound: ratio within 4 standard errors of 1
    assert np.all(np.abs(c["mc_ratio"][shared] - 1) < 4 * c["mc_ratio_se"][shared])


def test_result_does_not_depend_on_the_cells_of_a_task(mc_spec: sweep.SweepSpec) -> None:
    whole = compute_cells(mc_spec, range(mc_spec.n_cells))
    for cells in ([5], [11, 3, 0], list(range(4, 9))):
        part = compute_cells(mc_spec, cells)
        for key, col in part.items():
            assert_array_equal(col, whole[key][cells], err_msg=key)


def test_compute_cells_rejects_out_of_range_cells(mc_spec: sweep.SweepSpec) -> None:
    with pytest.raises(ValueError, match=r"cells must be in \[0, 12\)"):
        compute_cells(mc_spec, [12])


# ---------------------------------------------------------------------------------------------
# Schedulers and determinism
# ---------------------------------------------------------------------------------------------
def test_threads_and_batch_sizes_give_identical_results(
    mc_spec: sweep.SweepSpec, serial: sweep.SweepResult
) -> None:
    assert serial.n_tasks == 6
    assert serial.tasks_computed == 6
    for k in (1, 5, 12):
        assert_same_results(run_sweep(mc_spec.with_cells_per_task(k), scheduler="threads"), serial)
    assert_same_results(run_sweep(mc_spec, scheduler="threads", num_workers=2), serial)


def test_processes_scheduler_gives_identical_results(
    mc_spec: sweep.SweepSpec, serial: sweep.SweepResult
) -> None:
    assert_same_results(run_sweep(mc_spec, scheduler="processes", num_workers=2), serial)


def test_seed_changes_the_monte_carlo_only(
    mc_spec: sweep.SweepSpec, serial: sweep.SweepResult
) -> None:
    other = run_sweep(mc_spec.with_seed(12), scheduler="synchronous")
    assert_array_equal(other.columns["crlb_trace_m2"], serial.columns["crlb_trace_m2"])
    assert not np.any(
        other.columns["mc_point_error_sq_m2"] == serial.columns["mc_point_error_sq_m2"]
    )


def test_unknown_scheduler_is_rejected(mc_spec: sweep.SweepSpec) -> None:
    with pytest.raises(ValueError, match="scheduler must be one of auto, threads, processes"):
        run_sweep(mc_spec, scheduler="gpu")


def test_without_dask_runs_serially_with_a_note(
    monkeypatch: pytest.MonkeyPatch, mc_spec: sweep.SweepSpec, serial: sweep.SweepResult
) -> None:
    monkeypatch.setitem(sys.modules, "dask", None)  # `import dask` now raises ImportError
    res = run_sweep(mc_spec)
    assert res.scheduler == "serial"
    assert "dask is not installed" in res.note
    assert_same_results(res, serial)


def test_progress_reports_every_task(mc_spec: sweep.SweepSpec) -> None:
    calls: list[tuple[int, int]] = []
    run_sweep(mc_spec, scheduler="threads", progress=lambda d, t: calls.append((d, t)))
    assert calls == [(i, 6) for i in range(7)]


# ---------------------------------------------------------------------------------------------
# Checkpoints and resume
# ---------------------------------------------------------------------------------------------
class CountingTrials:
    """run_trials that counts its calls and can simulate Ctrl-C after a number of cells.

    :func:`count_trials` puts it in place of ``usblkit.montecarlo.run_trials`` (what the cells
    call) for one test; the schedulers used with it run the cells in this process.
    """

    def __init__(self, interrupt_after: int | None = None) -> None:
        self.calls = 0
        self.interrupt_after = interrupt_after

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.interrupt_after is not None and self.calls >= self.interrupt_after:
            raise KeyboardInterrupt
        self.calls += 1
        return run_trials(*args, **kwargs)


def count_trials(monkeypatch: pytest.MonkeyPatch, interrupt_after: int | None = None) -> Any:
    """Count the cells' ``run_trials`` calls from here on (a fresh counter each time)."""
    counter = CountingTrials(interrupt_after)
    monkeypatch.setattr(montecarlo, "run_trials", counter)
    return counter


def test_resume_recomputes_only_missing_tasks(
    tmp_path: Path,
    mc_spec: sweep.SweepSpec,
    serial: sweep.SweepResult,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # an interrupted run: Ctrl-C in the 4th task (its 2nd cell), after 3 tasks were written
    # (Dask picks the order of the tasks)
    count_trials(monkeypatch, interrupt_after=7)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(mc_spec, scheduler="synchronous", out_dir=tmp_path)
    written = sorted((tmp_path / "tasks").glob("task-*.npz"))
    assert len(written) == 3
    # lose one more checkpoint, then resume: 4 tasks (8 cells) are recomputed
    written[1].unlink()
    again = count_trials(monkeypatch)
    res = run_sweep(mc_spec, scheduler="synchronous", out_dir=tmp_path, resume=True)
    assert (res.tasks_computed, res.tasks_reused) == (4, 2)
    assert again.calls == 8
    assert_same_results(res, serial)
    # resuming a complete sweep computes nothing
    idle = count_trials(monkeypatch)
    res = run_sweep(mc_spec, out_dir=tmp_path, resume=True)
    assert (res.tasks_computed, res.tasks_reused, idle.calls) == (0, 6, 0)
    assert_same_results(res, serial)


def test_without_resume_old_tasks_are_discarded(
    tmp_path: Path, mc_spec: sweep.SweepSpec, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_sweep(mc_spec, out_dir=tmp_path)
    counter = count_trials(monkeypatch)
    res = run_sweep(mc_spec, out_dir=tmp_path)
    assert (res.tasks_computed, res.tasks_reused, counter.calls) == (6, 0, 12)


def test_resume_refuses_tasks_of_another_sweep(tmp_path: Path, mc_spec: sweep.SweepSpec) -> None:
    run_sweep(mc_spec, out_dir=tmp_path)
    with pytest.raises(ValueError, match="holds tasks of a different sweep"):
        run_sweep(mc_spec.with_seed(99), out_dir=tmp_path, resume=True)
    with pytest.raises(ValueError, match="holds tasks of a different sweep"):
        run_sweep(mc_spec.with_cells_per_task(3), out_dir=tmp_path, resume=True)
    with pytest.raises(ValueError, match="resume needs out_dir"):
        run_sweep(mc_spec, resume=True)


def test_assembly_detects_lost_and_duplicated_cells(mc_spec: sweep.SweepSpec) -> None:
    parts = [compute_cells(mc_spec, t) for t in mc_spec.tasks()]
    bad = dict(parts[-1])
    bad["cell_index"] = np.array([10, 0])
    with pytest.raises(
        ValueError, match=r"1 missing \(first \[11\]\), 1 duplicated \(first \[0\]\)"
    ):
        sweep.assemble(mc_spec, [*parts[:-1], bad])
    with pytest.raises(ValueError, match="2 missing"):
        sweep.assemble(mc_spec, parts[:-1])


# ---------------------------------------------------------------------------------------------
# Outputs
# ---------------------------------------------------------------------------------------------
def test_csv_is_tidy_with_units_in_column_names(serial: sweep.SweepResult) -> None:
    rows = list(csv.DictReader(io.StringIO(serial.to_csv_text())))
    assert len(rows) == 12
    assert list(rows[0]) == [
        "cell_index",
        "m",
        "horizontal_distance_m",
        "estimator",
        "crlb_trace_m2",
        "point_error_bound_m",
        "log10_det_fim_per_m4",
        "mc_point_error_m",
        "mc_point_error_sq_m2",
        "mc_point_error_sq_se_m2",
        "mc_bound_m2",
        "mc_ratio",
        "mc_ratio_se",
        "mc_n_failed",
    ]
    assert rows[3]["m"] == "1"
    assert rows[3]["horizontal_distance_m"] == "700.0"
    assert rows[3]["estimator"] == "shared-offset"
    # repr() floats round-trip exactly
    assert float(rows[3]["mc_ratio"]) == serial.columns["mc_ratio"][3]


def test_netcdf_has_named_dimensions_and_units(tmp_path: Path, serial: sweep.SweepResult) -> None:
    xr = pytest.importorskip("xarray")
    ds = serial.to_xarray(attrs={"seed": 11, "note": "x"})
    path = tmp_path / "r.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with xr.open_dataset(path, engine="h5netcdf") as back:
        assert back["point_error_bound"].dims == ("m", "horizontal_distance", "estimator")
        assert back["point_error_bound"].attrs["units"] == "m"
        assert back["horizontal_distance"].attrs["units"] == "m"
        assert back["crlb_trace"].attrs["units"] == "m2"
        assert list(back["estimator"].values) == ["known-depth", "shared-offset"]
        assert back.attrs["seed"] == "11"
        sel = back["mc_ratio"].sel(m=3, horizontal_distance=700.0, estimator="shared-offset")
        cell = np.ravel_multi_index((1, 1, 1), serial.spec.shape)
        assert float(sel) == serial.columns["mc_ratio"][cell]


def test_figures_one_per_swept_pair(serial: sweep.SweepResult) -> None:
    from usblkit.figures.sweep import sweep_figures

    figs = sweep_figures(serial)
    assert sorted(figs) == [
        "sweep_horizontal_distance_m__estimator",
        "sweep_m__estimator",
        "sweep_m__horizontal_distance_m",
    ]
    fig = figs["sweep_m__horizontal_distance_m"]
    ax_b = fig.axes[0]  # the bound panel (then the ratio panel and the two colour bars)
    assert len(fig.axes) == 4
    assert ax_b.get_xlabel() == "horizontal distance $p$ [m]"
    assert ax_b.get_ylabel() == "number of AUVs $m$"
    mesh = ax_b.collections[0]
    expected = serial.grid("point_error_bound_m")[:, :, 0]  # estimator held at its first value
    assert_allclose(np.asarray(mesh.get_array()).reshape(expected.shape), expected, rtol=0)
    assert "held at estimator = known-depth" in fig.get_suptitle()
    # categorical axes: one cell per swept value, centred on 0 … n - 1 with the values as ticks
    n_p = len(serial.spec.axes[1].values)
    assert_allclose(ax_b.get_xticks(), np.arange(n_p))
    assert [t.get_text() for t in ax_b.get_xticklabels()] == [
        f"{v:g}" for v in serial.spec.axes[1].values
    ]
    # the ratio panel: a fixed colour range, cells > 2 SE from 1 hatched, failures counted
    ax_r = fig.axes[1]
    norm = ax_r.collections[0].norm
    assert (norm.vmin, norm.vmax) == (0.5, 1.5)
    ratio = serial.grid("mc_ratio")[:, :, 0]
    se = serial.grid("mc_ratio_se")[:, :, 0]
    n_off = int(np.sum(np.abs(ratio - 1.0) > 2.0 * se))
    assert len(ax_r.patches) == n_off
    assert f"{n_off} of {ratio.size} cells > 2 SE from 1" in ax_r.get_title()
    assert "failed samples" in ax_r.get_title()


def test_single_axis_gets_a_line_figure() -> None:
    from usblkit.figures.sweep import sweep_figures

    spec = loads_sweep("[axes]\nhorizontal_distance_m = [0.0, 500.0, 1000.0]\nm = [3]\n")
    figs = sweep_figures(run_sweep(spec, scheduler="synchronous"))
    assert list(figs) == ["sweep_horizontal_distance_m"]
    line = figs["sweep_horizontal_distance_m"].axes[0].lines[0]
    assert_allclose(line.get_xdata(), [0.0, 500.0, 1000.0])


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def spec_file(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(textwrap.dedent(MC_SPEC))
    return path


def test_cli_sweep_writes_every_output(
    tmp_path: Path, spec_file: Path, serial: sweep.SweepResult
) -> None:
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["sweep", str(spec_file), "--out", str(out), "--format", "json"]
    )
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert (info["n_cells"], info["n_tasks"], info["tasks_computed"]) == (12, 6, 6)
    assert (out / "results.csv").read_text() == serial.to_csv_text()
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["seed"] == 11
    assert prov["command"] == "sweep"
    assert prov["sweep_spec"]["axes"]["m"] == [1, 3]
    assert prov["scenario"]["usbl"]["phase_noise_rad"] == 0.01
    assert prov["version"]
    assert (out / "results.nc").stat().st_size > 0
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(pngs) == 3
    assert all((out / "figures" / p).stat().st_size > 20_000 for p in pngs)
    # --resume on the complete folder recomputes nothing and gives the same table
    again = CliRunner().invoke(
        app, ["sweep", str(spec_file), "--out", str(out), "--resume", "-f", "json"]
    )
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)["tasks_computed"] == 0
    assert (out / "results.csv").read_text() == serial.to_csv_text()


def test_cli_table_and_seed(tmp_path: Path, spec_file: Path) -> None:
    result = CliRunner().invoke(
        app, ["sweep", str(spec_file), "--seed", "5", "--scheduler", "synchronous"]
    )
    assert result.exit_code == 0, result.output
    assert "Parameter sweep" in result.stdout
    assert "synchronous" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--resume"], "--resume needs --out DIR"),
        (["--scheduler", "gpu"], "--scheduler 'gpu': expected one of auto, threads"),
    ],
)
def test_cli_errors_are_one_line(spec_file: Path, args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, ["sweep", str(spec_file), *args])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("usblkit: error: ")
    assert message in lines[-1]


def test_cli_bad_spec_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes]\ndepth_m = [-1.0]\n")
    result = CliRunner().invoke(app, ["sweep", str(bad)])
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        "usblkit: error: [axes].depth_m[0] = -1.0 is invalid: expected a number in (0, 12000] m"
    )


# ---------------------------------------------------------------------------------------------
# dask.distributed LocalCluster (2 worker processes)
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cluster() -> Any:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        # dashboard_address=None means "the default port 8787", which another process may hold
        dashboard_address="127.0.0.1:0",
        worker_dashboard_address=None,
    ) as cl:
        yield cl


@pytest.mark.cluster
def test_local_cluster_gives_the_serial_numbers(
    cluster: Any, mc_spec: sweep.SweepSpec, serial: sweep.SweepResult, tmp_path: Path
) -> None:
    res = run_sweep(mc_spec, scheduler=cluster.scheduler_address, out_dir=tmp_path)
    assert res.scheduler == cluster.scheduler_address
    assert_same_results(res, serial)
    assert len(list((tmp_path / "tasks").glob("task-*.npz"))) == 6


@pytest.mark.cluster
def test_killed_worker_loses_and_duplicates_no_cell(cluster: Any, tmp_path: Path) -> None:
    from distributed import Client

    spec = loads_sweep(
        """
        [axes]
        m = [1, 2, 3, 4]
        horizontal_distance_m = {start = 0.0, stop = 1500.0, num = 6}
        [run]
        monte_carlo = true
        samples = 40000
        seed = 3
        cells_per_task = 1
        """
    )
    reference = run_sweep(spec, scheduler="threads")
    with Client(cluster) as client:
        before = client.run(os.getpid)
        victim = max(before)  # one worker's address
        killed: list[int] = []

        def progress(done: int, total: int) -> None:
            if done == 2 and not killed:  # mid-sweep: 22 of 24 tasks still to deliver
                os.kill(before[victim], signal.SIGKILL)
                killed.append(done)

        res = run_sweep(spec, client=client, out_dir=tmp_path, progress=progress)
        client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker
        after = client.run(os.getpid)
        prefix = f"usblkit-sweep-{spec.fingerprint()[:12]}-"

        def processing_counts(dask_scheduler: Any) -> dict[str, int]:
            counts: dict[str, int] = {}
            for key, _start, finish, *_ in dask_scheduler.transition_log:
                if finish == "processing" and str(key).startswith(prefix):
                    counts[str(key)] = counts.get(str(key), 0) + 1
            return counts

        counts = client.run_on_scheduler(processing_counts)
    assert killed == [2]
    assert before[victim] not in after.values()  # the process really died
    assert len(counts) == 24
    assert max(counts.values()) >= 2  # tasks lost with the worker were run again elsewhere
    assert (res.n_tasks, res.tasks_computed) == (24, 24)
    assert_same_results(res, reference)


def test_cli_without_dask_notes_the_serial_fallback(
    monkeypatch: pytest.MonkeyPatch, spec_file: Path, serial: sweep.SweepResult, tmp_path: Path
) -> None:
    monkeypatch.setitem(sys.modules, "dask", None)  # `import dask` now raises ImportError
    out = tmp_path / "o"
    result = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "-f", "json"])
    assert result.exit_code == 0, result.output
    assert "usblkit: note: dask is not installed" in result.stderr
    assert json.loads(result.stdout)["scheduler"] == "serial"
    assert (out / "results.csv").read_text() == serial.to_csv_text()


def test_cli_workers_option(spec_file: Path, serial: sweep.SweepResult, tmp_path: Path) -> None:
    out = tmp_path / "w"
    result = CliRunner().invoke(
        app, ["sweep", str(spec_file), "--workers", "1", "--out", str(out), "-f", "json"]
    )
    assert result.exit_code == 0, result.output
    assert (out / "results.csv").read_text() == serial.to_csv_text()


@pytest.mark.cluster
def test_resume_on_the_cluster_recomputes_only_missing_tasks(
    cluster: Any, mc_spec: sweep.SweepSpec, serial: sweep.SweepResult, tmp_path: Path
) -> None:
    run_sweep(mc_spec, scheduler="synchronous", out_dir=tmp_path)
    for name in ("task-000002.npz", "task-000005.npz"):
        (tmp_path / "tasks" / name).unlink()
    res = run_sweep(mc_spec, scheduler=cluster.scheduler_address, out_dir=tmp_path, resume=True)
    assert (res.tasks_computed, res.tasks_reused) == (2, 4)
    assert_same_results(res, serial)


@pytest.mark.slow
@pytest.mark.cluster
def test_two_killed_workers_on_a_larger_sweep(cluster: Any, tmp_path: Path) -> None:
    from distributed import Client

    spec = loads_sweep(
        """
        [axes]
        m = [1, 2, 3, 4]
        depth_m = [300.0, 800.0]
        horizontal_distance_m = {start = 0.0, stop = 2000.0, num = 9}
        estimator = ["known-depth", "range", "shared-offset"]
        [run]
        monte_carlo = true
        samples = 20000
        seed = 8
        cells_per_task = 3
        """
    )
    reference = run_sweep(spec, scheduler="synchronous")
    with Client(cluster) as client:
        killed: list[int] = []

        def progress(done: int, total: int) -> None:
            # kill one worker after 10 tasks and the other (or its replacement) after 40
            if (done >= 10 and not killed) or (done >= 40 and len(killed) == 1):
                pids = sorted(client.run(os.getpid).values())
                os.kill(pids[len(killed) % len(pids)], signal.SIGKILL)
                killed.append(done)

        res = run_sweep(spec, client=client, out_dir=tmp_path, progress=progress)
        client.wait_for_workers(2, timeout=60)
    assert len(killed) == 2
    assert res.tasks_computed == res.n_tasks == 72
    assert_same_results(res, reference)
