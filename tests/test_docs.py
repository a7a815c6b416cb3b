"""The docs build with no warning: the Markdown pages, the figure gallery, the API reference.

One Sphinx build (as ``make docs``: warnings are errors) into a temporary folder, then checks
that the reference has a page for every public module with each name of its ``__all__``, and
that the gallery shows every figure of ``docs/figures``. The version is defined once
(pyproject.toml) and the changelog has its entry.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

pytest.importorskip("sphinx", reason="the docs extra (pip install '.[docs]')")
pytest.importorskip("numpydoc", reason="the docs extra")
pytest.importorskip("myst_parser", reason="the docs extra")


@pytest.fixture(scope="module")
def html(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("docs")
    res = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(DOCS), str(out / "html"), "-d", str(out / "doctrees")],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-5000:]
    assert res.stderr.strip() == "", res.stderr[-5000:]  # not one warning
    return out / "html"


def _conf() -> Any:
    """docs/conf.py as a module (its list of public modules and where a name is documented)."""
    spec = importlib.util.spec_from_file_location("usblkit_docs_conf", DOCS / "conf.py")
    assert spec is not None
    assert spec.loader is not None
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    return conf


def test_every_public_module_has_its_page_with_its_names(html: Path) -> None:
    conf = _conf()
    modules = conf.public_modules()
    assert "usblkit.fisher" in modules
    assert "usblkit.montecarlo.trials" in modules
    assert not [m for m in modules if "._" in m]
    documented: set[str] = set()
    for name in modules:
        page = html / "_generated" / f"{name}.html"
        assert page.is_file(), name
        documented.update(re.findall(r'id="(usblkit\.[\w.]+)"', page.read_text()))
    missing = []
    for name in modules:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            if attr == "__version__":
                continue
            # documented here, or where the module re-exports it from
            home = conf._where(module, attr)
            if f"{name}.{attr}" not in documented and f"{home}.{attr}" not in documented:
                missing.append(f"{name}.{attr}")
    assert missing == [], missing


def test_the_gallery_shows_every_figure(html: Path) -> None:
    gallery = (html / "_generated" / "gallery.html").read_text()
    for png in sorted((DOCS / "figures").glob("*.png")):
        assert png.name in gallery, png.name
        assert (html / "_images" / png.name).is_file(), png.name


def test_every_docs_page_is_in_the_site(html: Path) -> None:
    for page in sorted(DOCS.glob("*.md")):
        assert (html / f"{page.stem}.html").is_file(), page.name
    index = (html / "index.html").read_text()
    assert "API reference" in index
    assert "Figure gallery" in index


def test_the_version_is_defined_once_and_has_a_changelog_entry() -> None:
    import tomllib

    import usblkit
    from usblkit.report import provenance

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert usblkit.__version__ == version
    assert provenance(None, seed=None, command="test")["version"] == version
    cli = subprocess.run(
        [sys.executable, "-m", "usblkit", "--version"], capture_output=True, text=True, check=True
    )
    assert cli.stdout == f"usblkit {version}\n"
    assert version not in (ROOT / "src" / "usblkit" / "__init__.py").read_text()
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"\n## [{version}] - " in changelog
    assert "\n## [Unreleased]" in changelog


def test_the_paper_is_cited_in_full_once_in_the_package_docstring() -> None:
    import usblkit

    src = ROOT / "src" / "usblkit"
    title = "Fisher-Information-Matrix-Based USBL Cooperative Location"
    assert f"[1] {title}" in (usblkit.__doc__ or "")
    for path in sorted(src.rglob("*.py")):
        if path == src / "__init__.py":
            continue
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.startswith("[1] "):  # a module's [1]: a pointer to usblkit or another work
                assert title not in line, f"{path.relative_to(src)}: {line}"
