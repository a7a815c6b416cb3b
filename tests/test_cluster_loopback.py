"""The cluster path end to end: ``dask scheduler`` + 2 ``dask worker`` processes on 127.0.0.1.

The commands are those of the walkthrough in docs/sweeps.md ("A cluster on one machine"), with
``--port 0`` and ``--scheduler-file`` so that the operating system picks a free port. Every
process is a subprocess of this venv's ``dask`` CLI in its own process group, killed and reaped
when the module's tests end (even on failure); the scheduler also stops by itself after
``--idle-timeout`` and the workers after ``--death-timeout`` without it, so an interrupted
session leaves nothing running. Oracle: the same command with ``--scheduler synchronous``,
whose numbers must be identical (cell i draws from ``SeedSequence(seed, spawn_key=(i,))``,
whatever worker runs it).

The cluster commands run as subprocesses, as a user runs them: an in-process run would inherit
whatever Dask configuration earlier tests left (the ``KeyError: 'distributed'`` of the output
stage appeared only when ``distributed`` was first imported inside the command).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from usblkit.cli import app

pytest.importorskip("distributed")

START_TIMEOUT_S = 60.0  # generous: a loaded 2-core machine starts a worker in ~5-15 s
RUN_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 15.0

SPEC = """
scenario = "paper"
name = "loopback"
[axes]
m = [1, 3]
horizontal_distance_m = { start = 0.0, stop = 2000.0, num = 3 }
[run]
monte_carlo = true
samples = 400
seed = 11
cells_per_task = 2
"""


def _cli(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    return [str(script)] if script.exists() else [sys.executable, "-m", name]


def _tail(path: Path, n: int = 15) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-n:])


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the process group (a worker's nanny and its worker), then SIGKILL; reap."""
    for sig, wait in ((signal.SIGTERM, STOP_TIMEOUT_S), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _wait_for(what: str, ready: Any, procs: list[subprocess.Popen[bytes]], log: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while not ready():
        dead = [p for p in procs if p.poll() is not None]
        if dead:
            pytest.fail(f"{what}: a process exited with {dead[0].returncode}:\n{_tail(log)}")
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not ready after {START_TIMEOUT_S:.0f} s:\n{_tail(log)}")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def loopback_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address ``tcp://127.0.0.1:PORT`` of a scheduler with 2 one-thread workers."""
    d = tmp_path_factory.mktemp("cluster")
    dask = _cli("dask")
    procs: list[subprocess.Popen[bytes]] = []

    def start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
        with log.open("wb") as f:
            p = subprocess.Popen(
                [*dask, *args], cwd=d, stdin=subprocess.DEVNULL, stdout=f, stderr=f,
                start_new_session=True,
            )  # fmt: skip
        procs.append(p)
        return p

    try:
        info = d / "scheduler.json"
        slog = d / "scheduler.log"
        start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(info), "--idle-timeout", "300s"], slog)  # fmt: skip
        _wait_for("dask scheduler", lambda: info.exists() and info.stat().st_size, procs, slog)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        logs = [d / f"worker-{i}.log" for i in (1, 2)]
        for log in logs:
            start(["worker", address, "--host", "127.0.0.1", "--nworkers", "1",
                   "--nthreads", "1", "--no-dashboard", "--death-timeout", "60s",
                   "--local-directory", str(d / "scratch")], log)  # fmt: skip
        for log in logs:
            _wait_for("dask worker", lambda log=log: "Registered to:" in log.read_text(), procs,
                      log)  # fmt: skip
        yield address
    finally:
        for p in reversed(procs):  # workers first, then the scheduler
            _stop(p)


def _usblkit(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "USBLKIT_DEBUG": "1"}  # a traceback instead of "internal error"
    res = subprocess.run(
        [*_cli("usblkit"), *args], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=RUN_TIMEOUT_S, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return res


def _in_process(args: list[str]) -> None:
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output + (res.stderr or "")


def test_sweep_on_the_cluster_writes_the_synchronous_results(
    loopback_cluster: str, tmp_path: Path
) -> None:
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    spec = tmp_path / "spec.toml"
    spec.write_text(textwrap.dedent(SPEC))
    _usblkit(["sweep", str(spec), "--scheduler", loopback_cluster, "--out", "c1"], tmp_path)
    _in_process(["sweep", str(spec), "--scheduler", "synchronous", "--out", str(tmp_path / "s1")])
    cluster, local = tmp_path / "c1", tmp_path / "s1"

    prov = json.loads((cluster / "provenance.json").read_text())
    assert (prov["scheduler"], prov["n_tasks"], prov["tasks_computed"]) == (
        loopback_cluster, 3, 3
    )  # fmt: skip
    assert (cluster / "results.csv").read_bytes() == (local / "results.csv").read_bytes()
    with (
        xr.open_dataset(cluster / "results.nc", engine="h5netcdf") as a,
        xr.open_dataset(local / "results.nc", engine="h5netcdf") as b,
    ):
        assert a.attrs["scheduler"] == loopback_cluster
        # exact: values (NaN where NaN), dimensions, coordinates and their units
        xr.testing.assert_identical(a.drop_attrs(deep=False), b.drop_attrs(deep=False))


def test_compare_guidance_on_the_cluster_writes_the_synchronous_numbers(
    loopback_cluster: str, tmp_path: Path
) -> None:
    study = ["compare-guidance", "--scenario", "paper", "--missions", "2", "--duration-s", "60",
             "--formation-policy", "fixed"]  # fmt: skip
    _usblkit([*study, "--scheduler", loopback_cluster, "--out", "g1"], tmp_path)
    _in_process([*study, "--scheduler", "synchronous", "--out", str(tmp_path / "g0")])
    cluster, local = tmp_path / "g1", tmp_path / "g0"

    a, b = (json.loads((p / "results.json").read_text()) for p in (cluster, local))
    assert a["scenarios"]["paper"]["scheduler"] == loopback_cluster
    for r in (a, b):
        for s in r["scenarios"].values():
            del s["scheduler"], s["provenance"]  # where and when it ran
    assert a == b
    assert a["scenarios"]["paper"]["stats"]  # not an empty study
    table = "table_paper.md"
    assert (cluster / table).read_bytes() == (local / table).read_bytes()


def test_a_connect_timeout_leaves_distributed_configured() -> None:
    # the root cause of "KeyError: 'distributed'": dask.config.set of a key in a section that
    # does not exist yet (distributed not imported) deleted the whole section on exit, with the
    # defaults that importing distributed inside the block had merged into it. A fresh
    # interpreter, as a user's command starts; the oracle is distributed's own defaults
    # (dask.config.refresh re-reads them)
    code = textwrap.dedent(
        """
        import copy, sys
        import dask
        from usblkit.cli.sweep_cmd import _connect_timeout
        assert "distributed" not in sys.modules
        with _connect_timeout("8s"):
            import distributed
            assert dask.config.get("distributed.comm.timeouts.connect") == "8s"
        after = copy.deepcopy(dask.config.get("distributed"))
        dask.config.refresh()
        assert after == dask.config.get("distributed")
        """
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
        check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]


def test_results_nc_takes_no_lock_on_a_current_client(
    loopback_cluster: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # xarray picks its write lock from the current Dask scheduler: under a current Client that
    # is a distributed.Lock held on the cluster; the output stage must not depend on a cluster
    pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    import dask.distributed
    from distributed import Client

    from usblkit.cli.sweep_cmd import write_outputs
    from usblkit.sweep import loads_sweep, run_sweep

    def no_lock(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the netCDF write asked the cluster for a lock")

    spec = loads_sweep("[axes]\nm = [1, 2]\n")
    result = run_sweep(spec, scheduler="synchronous")
    monkeypatch.setattr(dask.distributed, "Lock", no_lock)
    with Client(loopback_cluster, timeout="30s"):
        written = write_outputs(result, tmp_path, {"command": "sweep"})
    assert tmp_path / "results.nc" in written
