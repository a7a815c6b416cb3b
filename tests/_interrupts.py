"""Ctrl-C at random times: a harness for any long ``usblkit`` command (reusable).

A try starts the command as a fresh process on a copy of that command's previous output, sends
one SIGINT after a random delay and requires, whatever the moment:

* exit status 130 and one line (``usblkit: interrupted...``) on stderr, no traceback, within
  :data:`HANG_S` (a process that does not end is a hang, reported as such);
* the previous output byte for byte, or, when the line says the signal came after the new
  output was in place, a folder whose manifest describes every file;
* no module imported by a thread other than the main thread (a thread importing while the
  main thread is interrupted inside an import can wait on the import lock for ever: Rich's
  modules for the progress display, the output writers' ...). The process runs under a small
  wrapper (:data:`RECORDER`) that records such imports.

Half the tries run with stderr on a pseudo-terminal (the Rich bar draws from its own thread,
``USBLKIT_PROGRESS_DELAY_S=0``), half with pipes. Delays are uniform in ``[0.05, window]``; a
try whose process had already ended when the signal was due (or whose program had, or had not
yet begun: see :data:`RECORDER`) does not count and is drawn again
with half the window. The random generator is seeded (the seed is in every failure message).
:func:`run_tries` is the entry point; tests/test_cli_interrupts.py lists the commands.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: A process still running this long after the SIGINT has hung.
HANG_S = 45.0

#: ``python -c RECORDER args...``: usblkit's entry point, with every import made by a thread
#: other than the main one appended to the file named by $USBLKIT_TEST_IMPORT_LOG, and the
#: instant (``time.monotonic``, one clock for every process) of the program's last step, its
#: ``os._exit``, written to $USBLKIT_TEST_END_LOG: the kernel's tear-down after it takes
#: 10-30 ms for a process with Matplotlib and Numba mapped, and a SIGINT sent then (the process
#: not yet reaped, so "running") finds a program that has already ended; such a try did not
#: reach the program and is drawn again. Likewise the instant just before ``usblkit`` is first
#: imported goes to $USBLKIT_TEST_START_LOG: a SIGINT before it finds the interpreter (and this
#: wrapper) still starting (20-100 ms, more under load), where Python's default handler raises
#: KeyboardInterrupt in code that is not usblkit's; from that instant on, every moment is
#: usblkit's (its package import, then :func:`usblkit._entry.main` installs its handler).
RECORDER = """
import sys, threading
class _Recorder:
    @staticmethod
    def find_spec(name, path=None, target=None):
        t = threading.current_thread()
        if t is not threading.main_thread():
            with open(_LOG, "a") as fh:
                fh.write(t.name + " " + name + "\\n")
        return None
import os, time
_LOG = os.environ["USBLKIT_TEST_IMPORT_LOG"]
sys.meta_path.insert(0, _Recorder)
_real_exit = os._exit
def _exit(code):
    os.write(_END, repr(time.monotonic()).encode())
    _real_exit(code)
_END = os.open(os.environ["USBLKIT_TEST_END_LOG"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
os._exit = _exit
with open(os.environ["USBLKIT_TEST_START_LOG"], "w") as fh:
    fh.write(repr(time.monotonic()))
from usblkit._entry import main
main()
"""

MANIFEST = ".usblkit-manifest.json"


@dataclass(frozen=True)
class LongCommand:
    """A command to interrupt: its arguments (``{spec}``, ``{examples}`` are filled in) and
    the window of the random delay [s] (about its run time as a fresh process, idle machine)."""

    args: tuple[str, ...]
    window: float


@dataclass
class Outcome:
    """One try: the delay, whether the SIGINT reached a running process, what it did."""

    delay: float
    delivered: bool
    code: int | None
    stderr: str
    hung: bool = False
    imports: list[str] = field(default_factory=list)


def snapshot(root: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """SHA-256 of every file under ``root`` (folders as empty entries), except the sub-trees
    ``skip`` (a sweep's checkpoints, which Ctrl-C keeps by design)."""
    snap: dict[str, str] = {}
    for dirpath, dirs, files in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        if rel == ".":
            dirs[:] = [d for d in dirs if d not in skip]
        snap[rel + "/"] = ""
        for f in files:
            p = Path(dirpath) / f
            snap[os.path.join(rel, f)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return snap


def trees(out: Path) -> tuple[str, ...]:
    """The sub-trees a usblkit folder's manifest owns whole (checkpoints)."""
    try:
        return tuple(json.loads((out / MANIFEST).read_text()).get("trees", []))
    except (OSError, ValueError):
        return ()


def manifest_describes(out: Path) -> bool:
    """Every file the folder's manifest lists is there with its recorded size and SHA-256."""
    try:
        files = json.loads((out / MANIFEST).read_text())["files"]
    except (OSError, ValueError, KeyError):
        return False
    for rel, entry in files.items():
        p = out / rel
        if not (p.is_file() and p.stat().st_size == entry["bytes"]):
            return False
        if hashlib.sha256(p.read_bytes()).hexdigest() != entry["sha256"]:
            return False
    return bool(files)


def _env(tty: bool, log: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("FORCE_COLOR", "NO_COLOR",
           "TTY_COMPATIBLE", "TTY_INTERACTIVE", "USBLKIT_DEBUG", "COLUMNS", "LINES")}  # fmt: skip
    env.update(USBLKIT_TEST_IMPORT_LOG=str(log), USBLKIT_TEST_END_LOG=str(log.with_name(".end")),
               USBLKIT_TEST_START_LOG=str(log.with_name(".start")), TERM="xterm-256color",
               COLUMNS="120")  # fmt: skip
    if tty:
        env["USBLKIT_PROGRESS_DELAY_S"] = "0"
    return env


def _strip(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]|\r", "", text)


def interrupt_once(args: list[str], delay: float, cwd: Path, *, tty: bool) -> Outcome:
    """Start ``usblkit args`` in ``cwd``, send SIGINT after ``delay`` seconds, wait for it."""
    log = cwd / ".imports.log"
    log.unlink(missing_ok=True)
    log.with_name(".end").unlink(missing_ok=True)
    log.with_name(".start").unlink(missing_ok=True)
    cmd = [sys.executable, "-c", RECORDER, *args]
    env = _env(tty, log)
    master = slave = -1
    if tty:
        import fcntl
        import termios

        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
        proc = subprocess.Popen(cmd, cwd=cwd, stdin=slave, stdout=subprocess.DEVNULL,
                                stderr=slave, env=env, start_new_session=True)  # fmt: skip
        os.close(slave)
    else:
        proc = subprocess.Popen(cmd, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, env=env, text=True)  # fmt: skip
    shown = bytearray()
    t0 = time.monotonic()
    delivered = False
    sent = float("inf")
    try:
        if tty:
            due = t0 + delay
            deadline = due + HANG_S
            while True:
                now = time.monotonic()
                if not delivered and now >= due:
                    delivered = proc.poll() is None
                    if delivered:
                        sent = time.monotonic()
                        proc.send_signal(signal.SIGINT)
                    else:
                        break
                if now > deadline:
                    raise subprocess.TimeoutExpired(cmd, HANG_S)
                wait = max(0.0, min(0.2, due - now)) if not delivered else 0.2
                ready, _, _ = select.select([master], [], [], wait)
                if ready:
                    try:
                        chunk = os.read(master, 65536)
                    except OSError:
                        chunk = b""
                    if not chunk and proc.poll() is not None:
                        break
                    shown += chunk
                elif proc.poll() is not None and (delivered or now >= due):
                    break
            code = proc.wait(timeout=HANG_S)
            err = _strip(shown.decode("utf-8", "replace"))
        else:
            time.sleep(delay)
            delivered = proc.poll() is None
            if delivered:
                sent = time.monotonic()
                proc.send_signal(signal.SIGINT)
            _out, err = proc.communicate(timeout=HANG_S)
            code = proc.returncode
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return Outcome(delay, delivered, None, _strip(shown.decode("utf-8", "replace")), True)
    finally:
        if tty:
            os.close(master)
    imports = log.read_text().splitlines() if log.exists() else []
    end, start = log.with_name(".end"), log.with_name(".start")
    ended = float(end.read_text() or "inf") if end.exists() else float("inf")
    started = float(start.read_text() or "inf") if start.exists() else float("inf")
    if delivered and not started < sent < ended:  # the interpreter still starting, or the
        delivered = False  # program over (only the kernel's tear-down left): see RECORDER
    return Outcome(delay, delivered, code, err, imports=imports)


def check(outcome: Outcome, out: Path, before: dict[str, str], *, tty: bool) -> str | None:
    """What is wrong with one delivered try, or None."""
    if outcome.hung:
        return f"hung (no exit {HANG_S:g} s after the SIGINT)"
    if outcome.imports:
        return f"imports outside the main thread: {outcome.imports[:5]}"
    lines = [x for x in outcome.stderr.splitlines() if x.strip()]
    if outcome.code != 130:
        return f"exit {outcome.code}, stderr: {outcome.stderr[-400:]!r}"
    if "Traceback" in outcome.stderr or "internal error" in outcome.stderr:
        return f"a traceback: {outcome.stderr[-800:]!r}"
    if not lines or not lines[-1].strip().startswith("usblkit: interrupted"):
        return f"no 'usblkit: interrupted' line: {outcome.stderr[-400:]!r}"
    if not tty and len(lines) != 1:
        return f"{len(lines)} lines on stderr: {outcome.stderr[-400:]!r}"
    if "output was complete" in lines[-1]:
        return None if manifest_describes(out) else "the new output is not complete"
    if snapshot(out, trees(out)) != before:
        return "the previous output changed"
    return None


def run_tries(
    name: str, command: LongCommand, previous: Path, work: Path, *, tries: int, seed: int,
    fill: dict[str, str] | None = None,
) -> list[Outcome]:  # fmt: skip
    """``tries`` delivered SIGINTs at random times to ``command`` over copies of ``previous``;
    fails (AssertionError listing every bad try) unless each one passes :func:`check`."""
    rng = np.random.default_rng([seed, int(hashlib.sha256(name.encode()).hexdigest()[:8], 16)])
    args = [a.format(**(fill or {})) for a in command.args]
    window = command.window
    outcomes: list[Outcome] = []
    problems: list[str] = []
    attempts = 0
    while len(outcomes) < tries:
        attempts += 1
        if attempts > 4 * tries + 4:
            raise AssertionError(f"{name}: the command keeps ending before the signal")
        i = len(outcomes)
        tty = i % 2 == 1
        delay = float(rng.uniform(0.05, max(window, 0.1)))
        here = work / f"try-{attempts}"
        out = here / "out"
        shutil.copytree(previous, out)
        before = snapshot(out, trees(out))
        outcome = interrupt_once([*args, "--out", str(out)], delay, here, tty=tty)
        if not outcome.delivered:
            window = delay / 2.0  # it ended first: earlier next time
            shutil.rmtree(here, ignore_errors=True)
            continue
        outcomes.append(outcome)
        problem = check(outcome, out, before, tty=tty)
        if problem is not None:
            problems.append(f"{name} try {i} ({'tty' if tty else 'pipe'}, SIGINT at "
                            f"{delay:.2f} s, seed {seed}): {problem}")  # fmt: skip
        else:
            shutil.rmtree(here, ignore_errors=True)
    assert not problems, "\n".join(problems)
    return outcomes


def previous_output(runner: Any, app: Any, args: list[str], out: Path) -> Path:
    """Run the command in-process once into ``out`` (the previous output the tries keep)."""
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out
