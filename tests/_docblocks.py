"""A runner for the code blocks of README.md and docs/*.md: the text that users copy runs.

Every fenced block has a language. ``text`` blocks (diagrams, printed output) and MyST
directives (``{toctree}``) are not code; every other block runs, in order, per document, in one
temporary folder holding a copy of ``examples/`` (so a block may use the files an earlier one
wrote):

* ``sh``/``bash``/``console``/``shell``: each command line (``$ `` prompts stripped, comments and
  ``source ...`` skipped) must exit 0. ``usblkit ...`` (also ``.venv/bin/usblkit``) runs
  in-process through Typer's CliRunner, ``> FILE`` redirecting its stdout; any other line runs
  with ``bash -c`` and the virtual environment's ``bin`` first on ``PATH``.
* ``python``: executed statement by statement in one namespace per document. An expression
  statement whose trailing comment starts with values (``x  # 4578.77 m``, ``p.word, p.length
  # 'RSL', 19.61 m``) is compared with them: each number to the digits printed, each quoted
  string exactly, in order over the flattened result.
* ``toml``: parsed; a sweep spec (an ``[axes]`` table) is validated by ``usblkit.sweep``, any
  other file as a scenario.

A block that must not run says so on the line before it: ``<!-- docs-test: no-run: why -->``;
``<!-- docs-test: slow -->`` runs it in the slow tier only (``make test-slow``).
"""

from __future__ import annotations

import ast
import io
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SHELL = {"sh", "bash", "console", "shell"}
CODE = SHELL | {"python", "toml"}
NOT_CODE = {"text"}
_MARK = re.compile(r"<!--\s*docs-test:\s*(slow|no-run)\s*(?::\s*(.*?))?\s*-->")


@dataclass(frozen=True)
class Block:
    """One fenced block: where, its language, its text and its marker."""

    path: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    mark: str | None  # None, "slow" or "no-run"
    reason: str = ""

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def documents() -> list[Path]:
    """README.md and every page of docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown file, with the marker of the line before each."""
    out: list[Block] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^(`{3,}|~{3,})(.*)$", lines[i])
        if not m:
            i += 1
            continue
        fence, info = m.group(1), m.group(2).strip()
        j = i + 1
        while j < len(lines) and not lines[j].startswith(fence):
            j += 1
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mark = _MARK.search(lines[k]) if k >= 0 else None
        lang = info.split()[0] if info else ""
        out.append(Block(path, i + 1, lang, "\n".join(lines[i + 1 : j]) + "\n",
                         mark.group(1) if mark else None,
                         (mark.group(2) or "") if mark else ""))  # fmt: skip
        i = j + 1
    return out


# -- shell ---------------------------------------------------------------------------------------
def shell_lines(block: Block) -> Iterator[tuple[int, str]]:
    """(line number, command) of a shell block: prompts stripped, continuations joined."""
    pending, start = "", 0
    for n, raw in enumerate(block.text.splitlines(), start=block.line + 1):
        line = raw.rstrip()
        if block.lang == "console" and not pending:
            if not line.startswith("$ "):
                continue  # printed output
            line = line[2:]
        if not pending:
            start = n
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line, pending = pending + line, ""
        words = shlex.split(line, comments=True)
        if not words or words[0] == "source":
            continue
        yield start, line


def _venv_bin() -> str:
    return str(Path(sys.executable).parent)


def run_shell_line(line: str, cwd: Path, runner: Any, app: Any) -> tuple[int, str]:
    """Run one command line in ``cwd``; (exit status, what it printed on stderr)."""
    words = shlex.split(line, comments=True)
    redirect = None
    if len(words) >= 3 and words[-2] == ">":
        words, redirect = words[:-2], words[-1]
    plain = not any(w in ("|", "&&", "||", ";", "&", ">", ">>", "<") for w in words)
    if plain and words[0] in ("usblkit", ".venv/bin/usblkit"):
        here = os.getcwd()
        os.chdir(cwd)
        try:
            res = runner.invoke(app, words[1:])
        finally:
            os.chdir(here)
        if redirect is not None and res.exit_code == 0:
            (cwd / redirect).write_text(res.stdout, encoding="utf-8")
        return res.exit_code, res.stderr + (
            repr(res.exception)
            if res.exception and not isinstance(res.exception, SystemExit)
            else ""
        )
    env = dict(os.environ, PATH=_venv_bin() + os.pathsep + os.environ.get("PATH", ""))
    proc = subprocess.run(["bash", "-c", line], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    return proc.returncode, proc.stderr


# -- python --------------------------------------------------------------------------------------
_TOKEN = re.compile(
    r"""(?P<str>'[^']*'|"[^"]*")|(?P<num>[-+−]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)|(?P<punct>[\[\](),])"""
    r"""|(?P<word>[^\s\[\](),]+)"""
)
#: Words a value comment may have after a number before the next one (units).
UNITS = {"m", "s", "rad", "dB", "dB/km", "km", "m/s", "Hz", "kHz", "°", "%", "deg", "1/m²",
         "1/m⁴", "m²", "ms", "µs"}  # fmt: skip


def comment_values(comment: str) -> list[tuple[str, Any]]:
    """The values a comment starts with: ("num", (value, text)) and ("str", text) items, up to
    the first ``;`` or a word that is not a unit."""
    items: list[tuple[str, Any]] = []
    for m in _TOKEN.finditer(comment.split(";")[0]):
        if m.group("str"):
            items.append(("str", m.group("str")[1:-1]))
        elif m.group("num"):
            text = m.group("num").replace("−", "-")
            items.append(("num", (float(text), text)))
        elif m.group("word") and m.group("word") not in UNITS:
            break
    return items


def flatten(value: Any) -> list[Any]:
    """Numbers and strings of a result, depth first (arrays, tuples, lists, NumPy scalars)."""
    import numpy as np

    if isinstance(value, str):
        return [value]
    if isinstance(value, (bool, int, float, np.generic)):
        return [value.item() if isinstance(value, np.generic) else value]
    if isinstance(value, np.ndarray):
        return [x.item() for x in value.ravel()]
    if isinstance(value, (tuple, list)):
        return [x for v in value for x in flatten(v)]
    return [value]


def matches(text: str, claimed: float, actual: Any) -> bool:
    """Whether ``actual`` prints as ``text``: within half a unit of its last printed digit."""
    if not isinstance(actual, (int, float)) or isinstance(actual, bool):
        return False
    mantissa, _, exp = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    half = 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))
    return math.isfinite(actual) and abs(actual - claimed) <= half * (1 + 1e-9) + 1e-12


def _comments(source: str) -> dict[int, str]:
    out = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out[tok.start[0]] = tok.string[1:].strip()
    return out


def run_python(block: Block, namespace: dict[str, Any]) -> None:
    """Execute a Python block; check every value comment (AssertionError naming the line)."""
    tree = ast.parse(block.text, filename=block.where)
    comments = _comments(block.text)
    for stmt in tree.body:
        line = block.line + stmt.lineno  # the fence is line block.line
        where = f"{block.path.relative_to(ROOT)}:{line}"
        code = compile(ast.Module([stmt], []), where, "exec")
        if isinstance(stmt, ast.Expr):
            value = eval(compile(ast.Expression(stmt.value), where, "eval"), namespace)
            comment = comments.get(stmt.end_lineno or stmt.lineno, "")
            claimed = comment_values(comment)
            if claimed:
                got = flatten(value)
                assert len(got) >= len(claimed), f"{where}: {comment!r} but the value is {value!r}"
                for (kind, c), a in zip(claimed, got, strict=False):
                    ok = c == a if kind == "str" else matches(c[1], c[0], a)
                    assert ok, f"{where}: the comment says {comment!r}; the value is {value!r}"
        else:
            exec(code, namespace)


def run_toml(block: Block) -> None:
    """Parse a TOML block and validate it as a sweep spec or a scenario."""
    import tomllib

    data = tomllib.loads(block.text)
    if "axes" in data:
        from usblkit.sweep import loads_sweep

        loads_sweep(block.text, source=block.where)
    else:
        from usblkit.scenario import loads

        loads(block.text, source=block.where)


def workspace(tmp: Path) -> Path:
    """A temporary working folder with a copy of the shipped examples."""
    shutil.copytree(ROOT / "examples", tmp / "examples")
    return tmp
