"""``usblkit explore``: option handling, start-up lines, Ctrl-C (the page itself:
tests/test_explorer_browser.py)."""

from __future__ import annotations

import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from usblkit.cli import app

pytest.importorskip("bokeh", reason="bokeh (the [explore] extra) is not installed")

CMD = [sys.executable, "-c", "from usblkit.cli import main; main()", "explore"]


def test_a_bad_scenario_fails_before_the_server_starts() -> None:
    result = CliRunner().invoke(app, ["explore", "--scenario", "nosuch", "--port", "0"])
    assert result.exit_code == 2
    assert result.stderr.startswith("usblkit: error: unknown scenario 'nosuch'")
    assert result.stdout == ""


def test_a_non_local_host_warns_and_the_server_stops_by_itself() -> None:
    # 127.0.0.2 is loopback (never reachable from elsewhere) but not the default address
    args = ["explore", "--host", "127.0.0.2", "--port", "0", "--stop-after", "0.2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "usblkit: warning: --host 127.0.0.2 makes the explorer reachable" in result.stderr
    assert "serving http://127.0.0.2:" in result.stdout


def test_a_port_in_use_is_one_line_naming_port() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        result = CliRunner().invoke(app, ["explore", "--port", str(port), "--stop-after", "1"])
    assert result.exit_code == 2
    assert result.stderr == (
        f"usblkit: error: --port {port}: the port is in use on 127.0.0.1; choose another, or "
        "--port 0 for a free one\n"
    )
    assert "Errno" not in result.stderr
    assert result.stdout == ""


@pytest.mark.parametrize("host", ["no-such-host.invalid", "300.1.2.3", "192.0.2.1"])
def test_a_bogus_host_is_one_line_naming_host(host: str) -> None:
    # a name that does not resolve, an impossible address, an address of no interface here
    result = CliRunner().invoke(
        app, ["explore", "--host", host, "--port", "0", "--stop-after", "1"]
    )
    assert result.exit_code == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1, result.stderr
    assert errors[0].startswith(f"usblkit: error: --host {host!r}: not an address of this machine")
    assert result.stdout == ""


@pytest.mark.parametrize("compiles", [False, True])
def test_the_compiling_line_appears_only_when_numba_compiles(
    compiles: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    from usblkit import _kernels

    def compile_all(on_compile=None):  # type: ignore[no-untyped-def]
        if compiles and on_compile is not None:
            on_compile()  # what Numba's "numba:compile" event does on a cache miss
        return 0.0

    monkeypatch.setattr(_kernels, "compile_all", compile_all)
    result = CliRunner().invoke(app, ["explore", "--port", "0", "--stop-after", "0.2"])
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    if compiles:
        assert lines[0].startswith("usblkit explore: compiling the numerical kernels, once")
        assert re.fullmatch(r"usblkit explore: kernels compiled in \d+ s", lines[1])
    else:
        assert lines == []
    assert "serving http://127.0.0.1:" in result.stdout


def _start(env: dict[str, str] | None = None) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [*CMD, "--port", "0", "--stop-after", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if sel.select(timeout=1.0):
            line = proc.stdout.readline()
            if "serving" in line:
                return proc, line
    proc.kill()
    raise AssertionError(f"no server: {proc.communicate()}")


def test_ctrl_c_prints_one_line_and_exits_130() -> None:
    proc, _ = _start()
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert err == "usblkit: interrupted; the explorer stopped (files it saved are complete)\n"


def test_ctrl_c_with_a_page_open_and_a_monte_carlo_running_exits_at_once() -> None:
    """An open session (its worker and Monte Carlo threads) must not hold the exit."""
    pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    import test_explorer_browser as tb

    if not (os.access(tb.CHROMIUM, os.X_OK) and os.access(tb.DRIVER, os.X_OK)):
        pytest.skip("no Chromium/chromedriver (tools/ensure-chromium)")
    proc, line = _start()
    url = re.search(r"serving (\S+/)", line).group(1)  # type: ignore[union-attr]
    d = tb.new_driver()
    try:
        tb.open_page(d, url)
        tb._type_into(d, "mc_samples", "200000")
        tb._wait(lambda: "set samples per point" in tb._edits(d), what="the samples")
        tb._click(d, "mc_run")
        tb._wait(lambda: "samples" in tb._text(d, "mc_progress"), what="the run")
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
        assert time.monotonic() - t0 < 10.0
    finally:
        tb.quit_driver(d)
    assert proc.returncode == 130
    assert err.count("\n") == 1
    assert err.startswith("usblkit: interrupted")


@pytest.mark.slow
def test_a_cold_numba_cache_says_compiling_and_a_warm_one_does_not(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for expect in (True, False):  # the first start compiles into the empty cache
        proc, _ = _start(env)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130
        said = "usblkit explore: compiling the numerical kernels" in err
        assert said is expect, err
        assert ("kernels compiled in" in err) is expect
