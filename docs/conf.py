"""Sphinx configuration: the Markdown pages of docs/, the figure gallery and the API reference.

``make docs`` builds it with warnings as errors (``sphinx-build -W``); ``tests/test_docs.py``
builds it in the test tier. The reference has one page per public module (no part of its name
starts with ``_``): the module's docstring, then each name of its ``__all__`` that the module
defines; the names a package re-exports are listed on its page with a link to where they are
documented. Those pages and the gallery are written at each build into ``docs/_generated/``
(not committed), so they follow ``__all__`` and ``docs/figures/`` without a second list.
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import pkgutil
import sys
import types
from pathlib import Path
from types import ModuleType

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

import usblkit  # noqa: E402

project = "usblkit"
author = "usblkit developers"
copyright = "usblkit developers, MIT licence"  # noqa: A001
release = version = usblkit.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "data", "figures/*.py"]
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "Cooperative USBL positioning of AUV formations"}

# NumPy-style docstrings as written: no per-member stub pages, no validation report
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the docstrings state types and units
autodoc_preserve_defaults = True

# MyST: the pages' $…$ maths, tables and heading anchors (links "page.md#section")
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

GENERATED = HERE / "_generated"


@functools.cache
def public_modules() -> tuple[str, ...]:
    """``usblkit`` and every module below it with no ``_`` part in its name."""
    names = [m.name for m in pkgutil.walk_packages(usblkit.__path__, "usblkit.")]
    public = sorted(n for n in names if not any(p.startswith("_") for p in n.split(".")[1:]))
    return ("usblkit", *public)


@functools.cache
def _defined_here(module: ModuleType) -> set[str]:
    """The top-level names the module's own source binds (def, class, assignment)."""
    source = Path(module.__file__ or "").read_text()
    names: set[str] = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                elts = target.elts if isinstance(target, ast.Tuple) else [target]
                names.update(t.id for t in elts if isinstance(t, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _is_class(module: ModuleType, name: str) -> bool:
    obj = getattr(module, name)
    return inspect.isclass(obj) and not isinstance(obj, types.GenericAlias)


def _source_of(module: ModuleType, name: str) -> str:
    """The right-hand side of ``name = ...`` as written in the module's source."""
    source = Path(module.__file__ or "").read_text()
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == name for t in node.targets
        ):
            return ast.get_source_segment(source, node.value) or ""
    return ""


def _where(module: ModuleType, name: str) -> str | None:
    """The public module that documents the re-exported ``module.name`` (None if none)."""
    obj = getattr(module, name)
    home = getattr(obj, "__module__", None)
    if isinstance(home, str) and home in public_modules() and name in _own(home):
        return home
    for other in public_modules():
        if other != module.__name__ and name in _own(other):
            if getattr(importlib.import_module(other), name, None) is obj:
                return other
    return None


@functools.cache
def _own(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    here = _defined_here(module)
    return [n for n in getattr(module, "__all__", []) if n in here]


def module_page(name: str) -> str:
    """The page of one module: its docstring, its own names, links to what it re-exports."""
    module = importlib.import_module(name)
    exported = [n for n in getattr(module, "__all__", []) if n != "__version__"]
    homes = {n: None if n in _own(name) else _where(module, n) for n in exported}
    own = [n for n in exported if homes[n] is None]  # here, or from a module with no page
    title = f"``{name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {name}"]
    code = [n for n in own if inspect.isroutine(getattr(module, n)) or _is_class(module, n)]
    if code:
        lines.append(f"   :members: {', '.join(code)}")
    lines.append("")
    for n in own:
        if n in code:
            continue
        obj = getattr(module, n)
        if isinstance(obj, types.GenericAlias):  # passes for a class: as data
            lines += [f".. py:data:: {n}", f"   :value: {_source_of(module, n)}", ""]
            lines += ["   A type alias (annotations only).", ""]
        elif type(obj).__module__ in ("builtins", "typing"):
            lines += [f".. autodata:: {n}", ""]
        else:  # an instance of a library class: its class's docstring is not about it
            kind = f"{type(obj).__module__}.{type(obj).__qualname__}"
            lines += [f".. py:data:: {n}", f"   :type: {kind}", ""]
    links = [f":py:obj:`{n} <{homes[n]}.{n}>`" for n in exported if homes[n] is not None]
    if links:
        lines += ["", f"Also importable from ``{name}``: " + ", ".join(links) + ".", ""]
    subs = [m for m in public_modules() if m.rpartition(".")[0] == name]
    if subs:
        lines += ["", ".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   {m}" for m in subs]
        lines.append("")
    return "\n".join(lines)


def gallery_page() -> str:
    lines = [
        "# Figure gallery",
        "",
        "The figures of the docs pages (`docs/figures/`), each made by the script or the docs "
        "page that names it.",
        "",
    ]
    for png in sorted((HERE / "figures").glob("*.png")):
        lines += [f"## {png.stem}", "", f"![{png.stem}](../figures/{png.name})", ""]
    return "\n".join(lines)


def _write(path: Path, text: str) -> None:
    # unchanged pages keep their time stamp, so an incremental build re-reads only what changed
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def write_generated() -> None:
    GENERATED.mkdir(exist_ok=True)
    wanted = {f"{m}.rst": module_page(m) for m in public_modules()}
    wanted["gallery.md"] = gallery_page()
    for old in GENERATED.iterdir():
        if old.name not in wanted:
            old.unlink()
    for file, text in wanted.items():
        _write(GENERATED / file, text)


write_generated()
