"""The dependency lock and its record in provenance (usblkit._lock).

Oracles: hashlib over the file's bytes for the digest, importlib.metadata (which parses every
METADATA file) for the installed versions read from folder names, and packaging's
specifiers for "the committed lock satisfies pyproject.toml's ranges".
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from packaging.requirements import Requirement

from usblkit import _lock
from usblkit.report import provenance

ROOT = Path(__file__).resolve().parents[1]

LOCK_TEXT = """\
# a header comment
Jinja2==3.1.6 \\
    --hash=sha256:aaaa \\
    --hash=sha256:bbbb
    # via bokeh
tomli_w==1.2.0 \\
    --hash=sha256:cccc
pydantic[email]==2.14.4 ; python_version >= "3.11" \\
    --hash=sha256:dddd
--no-binary some-package
outcome==1.3.0.post0
"""


def _checkout(tmp_path: Path, lock: str | None = LOCK_TEXT) -> Path:
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "usblkit"\n')
    if lock is not None:
        (tmp_path / "requirements").mkdir()
        (tmp_path / _lock.LOCK_FILE).write_text(lock)
    return tmp_path


def test_read_pins_names_versions_only() -> None:
    assert _lock.read_pins(LOCK_TEXT) == {
        "jinja2": "3.1.6",
        "tomli-w": "1.2.0",
        "pydantic": "2.14.4",
        "outcome": "1.3.0.post0",
    }


def test_record_matches_when_every_pin_is_installed(tmp_path: Path) -> None:
    root = _checkout(tmp_path)
    installed = {
        "jinja2": "3.1.6",
        "tomli-w": "1.2.0",
        "pydantic": "2.14.4",
        "outcome": "1.3.0.post0",
        "uv": "0.13.15",  # installed beyond the lock: does not count
    }
    rec = _lock.lock_record(root, installed=installed)
    assert rec == {
        "file": "requirements/lock.txt",
        "sha256": hashlib.sha256(LOCK_TEXT.encode()).hexdigest(),
        "packages": 4,
        "matches_installed": True,
        "n_differences": 0,
        "differences": {},
    }


def test_record_lists_what_differs(tmp_path: Path) -> None:
    root = _checkout(tmp_path)
    rec = _lock.lock_record(root, installed={"jinja2": "3.1.5", "tomli-w": "1.2.0"})
    assert rec["matches_installed"] is False
    assert rec["n_differences"] == 3
    assert rec["differences"] == {
        "jinja2": {"locked": "3.1.6", "installed": "3.1.5"},
        "outcome": {"locked": "1.3.0.post0", "installed": None},
        "pydantic": {"locked": "2.14.4", "installed": None},
    }


def test_record_counts_all_differences_lists_the_first_ten(tmp_path: Path) -> None:
    lock = "".join(f"pkg{i:02d}==1.0\n" for i in range(25))
    rec = _lock.lock_record(_checkout(tmp_path, lock), installed={})
    assert rec["n_differences"] == 25
    assert list(rec["differences"]) == [f"pkg{i:02d}" for i in range(_lock.MAX_DIFFERENCES)]


def test_no_lock_in_checkout_says_none(tmp_path: Path) -> None:
    rec = _lock.lock_record(_checkout(tmp_path, lock=None), installed={})
    assert rec["file"] == "none"
    assert rec["sha256"] is None
    assert rec["matches_installed"] is None
    assert "requirements/lock.txt" in rec["reason"]


def test_installed_from_a_wheel_says_none(tmp_path: Path, monkeypatch) -> None:
    site = tmp_path / "lib" / "python3.11" / "site-packages" / "usblkit"
    site.mkdir(parents=True)
    monkeypatch.setattr(_lock, "__file__", str(site / "_lock.py"))
    assert _lock.checkout_root() is None
    rec = _lock.lock_record()
    assert rec["file"] == "none"
    assert "wheel" in rec["reason"]


def test_checkout_root_is_usblkits_own(tmp_path: Path, monkeypatch) -> None:
    pkg = tmp_path / "src" / "usblkit"
    pkg.mkdir(parents=True)
    monkeypatch.setattr(_lock, "__file__", str(pkg / "_lock.py"))
    assert _lock.checkout_root() is None  # no pyproject.toml
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "another"\n')
    assert _lock.checkout_root() is None
    _checkout(tmp_path)
    assert _lock.checkout_root() == tmp_path.resolve()


def test_installed_versions_agree_with_importlib_metadata() -> None:
    ref: dict[str, str] = {}
    for dist in metadata.distributions():
        ref.setdefault(_lock.canonical_name(dist.metadata["Name"]), dist.version)
    assert _lock.installed_versions() == ref


def test_provenance_records_the_lock_and_versions() -> None:
    prov = provenance(None, seed=None, command="test")
    json.dumps(prov)  # serialisable as written to provenance.json
    assert prov["lock"] == _lock.lock_record()
    if _lock.checkout_root() is not None:  # an editable install or src/ on the path
        assert prov["lock"]["file"] == "requirements/lock.txt"
        assert len(prov["lock"]["sha256"]) == 64
    else:  # the tests run against an installed wheel
        assert prov["lock"]["file"] == "none"
    assert prov["versions"]["numpy"] == np.__version__
    assert prov["versions"]["llvmlite"] == metadata.version("llvmlite")


# ---- the committed lock ------------------------------------------------------------------


def _pyproject_requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    return [Requirement(r) for r in reqs]


def test_committed_lock_satisfies_pyproject_ranges() -> None:
    pins = _lock.read_pins((ROOT / _lock.LOCK_FILE).read_text())
    for req in _pyproject_requirements():
        name = _lock.canonical_name(req.name)
        assert name in pins, f"{name} is not in the lock: run `make lock`"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"lock pins {name}=={pins[name]}, outside pyproject's {req}: run `make lock`"
        )


def test_committed_lock_has_a_hash_for_every_pin() -> None:
    text = (ROOT / _lock.LOCK_FILE).read_text()
    lines = text.splitlines()
    header = []
    for line in lines:
        if not line.startswith("#"):
            break
        header.append(line.lstrip("# "))
    assert "CPython 3.11 on Linux x86_64" in " ".join(header), "the header states the scope"
    blocks = [b for b in lines if b and not b.startswith((" ", "#"))]
    for line in blocks:
        assert line.endswith("\\"), f"{line!r}: no --hash line follows (pip --require-hashes)"
    assert len(blocks) == len(_lock.read_pins(text))


@pytest.mark.parametrize("name", ["Jinja2", "tomli_w", "zope.interface", "A-_.b"])
def test_canonical_name_is_pep503(name: str) -> None:
    expected = {"Jinja2": "jinja2", "tomli_w": "tomli-w", "zope.interface": "zope-interface"}
    assert _lock.canonical_name(name) == expected.get(name, "a-b")
