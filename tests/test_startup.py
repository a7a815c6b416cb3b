"""Import-time properties: what start-up and sweep workers do not pay for.

Each check runs in a fresh interpreter (``sys.modules`` of the test process is shared).
"""

from __future__ import annotations

import subprocess
import sys

from usblkit import sweep


def imported_after(code: str, prefixes: tuple[str, ...]) -> list[str]:
    """Modules starting with one of ``prefixes`` loaded by ``code`` in a fresh interpreter."""
    probe = f"import sys; {code}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return [m for m in out.stdout.split() if m.startswith(prefixes)]


def test_console_entry_point_imports_no_cli_until_called():
    # the script's module is what spawned workers (Dask "processes") re-import
    assert imported_after("import usblkit._entry", ("usblkit.cli", "typer", "matplotlib")) == []


def test_models_and_sweep_engine_import_no_numba():
    code = "import usblkit.montecarlo, usblkit.fisher, usblkit.sweep.cells, usblkit.analysis"
    assert imported_after(code, ("numba", "llvmlite")) == []


def test_auto_scheduler_threads_only_for_large_monte_carlo_sweeps():
    n = sweep.THREADED_MIN_WORK // 3 + 1
    big = sweep.loads_sweep(f"[axes]\nm = [1, 2]\n[run]\nmonte_carlo = true\nsamples = {n}\n")
    small = sweep.loads_sweep("[axes]\nm = [1, 2]\n[run]\nmonte_carlo = true\nsamples = 100\n")
    bound_only = sweep.loads_sweep("[axes]\nm = [1, 2]\n")
    assert sweep.monte_carlo_work(small) == 300
    assert sweep.monte_carlo_work(bound_only) == 0
    assert sweep.auto_scheduler(big) == "threads"
    assert sweep.auto_scheduler(small) == "synchronous"
    assert sweep.auto_scheduler(bound_only) == "synchronous"
    res = sweep.run_sweep(bound_only)  # the default scheduler is "auto"
    assert res.scheduler == "synchronous"


def test_scenario_list_imports_neither_numpy_nor_the_models():
    # the presets' names and descriptions come from their TOML alone (usblkit.scenario.presets)
    code = (
        "import contextlib, io; from usblkit.cli._app import app, run_app; "
        "out = io.StringIO(); ctx = contextlib.redirect_stdout(out); ctx.__enter__(); "
        "code = run_app(app, ['scenario', 'list']); ctx.__exit__(None, None, None); "
        "assert code == 0 and 'survey' in out.getvalue(), (code, out.getvalue())"
    )
    assert imported_after(code, ("numpy", "usblkit.scenario.model", "usblkit.fisher")) == []


def test_preset_descriptions_are_the_scenarios():
    from usblkit.scenario import list_presets, load_scenario, preset_description

    for name in list_presets():
        assert preset_description(name) == load_scenario(name).description
