"""Ctrl-C while Numba compiles: held back inside Numba's locks, delivered at a safe point.

A SIGINT whose Python handler runs inside one of llvmlite's ctypes callbacks (the execution
engine's object-cache notify, called from inside an LLVM call) raises KeyboardInterrupt where
ctypes can only print it and drop it; LLVM is then left without the compiled object and Numba
fails with "RuntimeError: no compiled object yet" (seen in CI: exit 2 instead of 130). usblkit
holds SIGINT back while the main thread holds Numba's compiler lock and delivers it at the next
safe point, outside every LLVM call (``usblkit._compiled``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from usblkit import _kernels


def _locks() -> tuple[Any, Any]:
    _kernels._jit()  # registers the hold-back listener
    from llvmlite.binding import ffi
    from numba.core.compiler_lock import global_compiler_lock

    return global_compiler_lock, ffi.lib._lock


def _lock_free(compiler: Any, llvm: Any) -> bool:
    """Neither lock is left held: the compiler lock by this thread, the (reentrant) LLVM lock
    by anyone (probed from another thread, since this one could re-acquire its own hold)."""
    got: list[bool] = []

    def probe() -> None:
        got.append(llvm._lock.acquire(blocking=False))
        if got[0]:
            llvm._lock.release()

    t = threading.Thread(target=probe)
    t.start()
    t.join()
    return not compiler.is_locked() and got == [True]


def test_sigint_while_compiling_arrives_when_the_compiler_lock_is_released() -> None:
    compiler, llvm = _locks()
    reached = []

    def compile_step() -> None:
        with compiler:
            with llvm:  # inside an LLVM call, as in the object-cache callback
                signal.raise_signal(signal.SIGINT)
                time.sleep(0.01)  # the handler must not run here ...
                reached.append("LLVM call returned")
            time.sleep(0.01)  # ... nor between LLVM calls of the same compile step
            reached.append("compile step finished")
        reached.append("after the release: must not be reached")

    with pytest.raises(KeyboardInterrupt):
        compile_step()
    assert reached == ["LLVM call returned", "compile step finished"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert _lock_free(compiler, llvm)


def test_held_sigint_is_delivered_before_a_nested_acquisition() -> None:
    compiler, llvm = _locks()
    reached = []

    def compile_steps() -> None:
        with compiler:
            signal.raise_signal(signal.SIGINT)
            reached.append("held")
            with compiler:  # the next compile step: delivered before this lock is taken
                reached.append("nested step: must not be reached")

    with pytest.raises(KeyboardInterrupt):
        compile_steps()
    assert reached == ["held"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert _lock_free(compiler, llvm)


def test_never_delivered_inside_an_llvm_call() -> None:
    compiler, llvm = _locks()
    reached = []

    def compile_steps() -> None:
        with compiler:
            with llvm:
                signal.raise_signal(signal.SIGINT)
                with compiler:  # a compiler-lock step started from inside an LLVM callback
                    reached.append("nested inside LLVM")
                reached.append("LLVM call returned")
            with compiler:
                reached.append("next step: must not be reached")

    with pytest.raises(KeyboardInterrupt):
        compile_steps()
    assert reached == ["nested inside LLVM", "LLVM call returned"]
    assert _lock_free(compiler, llvm)


def test_a_python_handler_in_place_gets_the_signal_and_is_restored() -> None:
    compiler, _ = _locks()
    got: list[int] = []

    def handler(signum: int, frame: object) -> None:
        got.append(signum)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        with compiler:
            signal.raise_signal(signal.SIGINT)
            assert got == []
        assert got == [signal.SIGINT]
        with compiler:
            pass
        assert got == [signal.SIGINT]
        assert signal.getsignal(signal.SIGINT) is handler
    finally:
        signal.signal(signal.SIGINT, previous)


def test_no_sigint_no_change() -> None:
    compiler, llvm = _locks()
    before = signal.getsignal(signal.SIGINT)
    with compiler:
        with llvm:
            pass
    assert signal.getsignal(signal.SIGINT) is before


_COMPILE_ALL = """
import sys
try:
    from usblkit import _kernels
    _kernels._jit()
    print("compiling", flush=True)
    _kernels.compile_all()
except KeyboardInterrupt:
    sys.stderr.write("interrupted\\n")
    sys.exit(130)
print("finished", flush=True)
"""


_MORE_DELAYS = (0.3, 0.9, 2.1, 2.7, 3.3, 3.9, 4.5)


@pytest.mark.parametrize(
    "delay", [1.5] + [pytest.param(d, marks=pytest.mark.slow) for d in _MORE_DELAYS]
)
def test_ctrl_c_during_a_cold_compile_is_one_clean_interrupt(delay: float, tmp_path: Path) -> None:
    # a cold cache (its own NUMBA_CACHE_DIR): compile_all takes ~9 s; one SIGINT somewhere in it.
    # Without the hold-back about 1 in 12 such signals lands inside a ctypes callback.
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen(
        [sys.executable, "-c", _COMPILE_ALL], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env,
    )  # fmt: skip
    assert proc.stdout is not None
    assert proc.stdout.readline() == "compiling\n"
    time.sleep(delay)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    if "finished" in out:
        pytest.skip("compiled before the signal")  # pragma: no cover
    assert proc.returncode == 130, err
    assert err == "interrupted\n"
    assert time.perf_counter() - t0 < 5.0  # the next safe point, not the end of the compile
