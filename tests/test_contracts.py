"""The import contracts of pyproject.toml cover every module and catch the forbidden imports.

* every module of ``src/usblkit`` is in a layers contract (itself or a package above it is a
  layer), and in the layers contract of its own package where that package has one;
* adding an import of the configuration, the orchestrators, the CLI or the figures to a model
  (``error_budget``, ``calibration``, ``formats``, the model core, the orchestrated models)
  breaks a contract: checked on the import graph with one import added, and once end to end
  with ``lint-imports`` on a copy of the sources.
"""

from __future__ import annotations

import copy
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "usblkit"
CONTRACTS: list[dict[str, Any]] = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"][
    "importlinter"
]["contracts"]

#: The models: no one of them may import what is listed in :data:`ABOVE_THE_MODELS`.
MODELS = (
    "acoustics",
    "calibration",
    "calibration.solve",
    "consistency",
    "dubins",
    "error_budget",
    "filtering",
    "fisher",
    "formation",
    "formats",
    "formats.nmea",
    "geodesy",
    "mission",
    "mission.simulate",
    "montecarlo",
    "montecarlo.trials",
    "ocean",
    "planning",
    "planning.planner",
    "profiles",
    "smoothing",
    "tracking",
    "usbl",
)
ABOVE_THE_MODELS = ("scenario", "analysis", "sweep", "cli", "figures")


def modules() -> list[str]:
    """Every module of src/usblkit (packages by their name), from the files."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(parts))
    return out


def layer_names(contract: dict[str, Any]) -> set[str]:
    """The modules a layers contract names: each container's layers."""
    names = set()
    for layer in contract["layers"]:
        for name in re.split(r"[|:]", layer):
            name = name.strip().strip("()").strip()
            for container in contract.get("containers", [""]):
                names.add(f"{container}.{name}" if container else name)
    return names


def in_layers(module: str, contract: dict[str, Any]) -> bool:
    return any(module == n or module.startswith(n + ".") for n in layer_names(contract))


def layers_contracts() -> list[dict[str, Any]]:
    return [c for c in CONTRACTS if c["type"] == "layers"]


def test_the_module_list_is_complete() -> None:
    import pkgutil

    import usblkit

    found = {m.name for m in pkgutil.walk_packages(usblkit.__path__, "usblkit.")}
    assert found == set(modules()) - {"usblkit"}
    assert len(found) > 100


def test_every_module_is_in_a_layers_contract() -> None:
    outside = [
        m
        for m in modules()
        if m != "usblkit" and not any(in_layers(m, c) for c in layers_contracts())
    ]
    assert outside == [], f"give these modules a layer in pyproject.toml: {outside}"


def test_every_module_of_a_layered_package_is_in_its_layers() -> None:
    for contract in layers_contracts():
        for container in contract.get("containers", []):
            children = [m for m in modules() if m.rpartition(".")[0] == container]
            outside = [m for m in children if not in_layers(m, contract)]
            assert outside == [], (contract["name"], outside)
            assert contract.get("exhaustive") is True, contract["name"]


def test_no_deprecated_contract_options() -> None:
    for contract in CONTRACTS:
        assert "ignore_imports" not in contract, contract["name"]


# -- the contracts catch a forbidden import ------------------------------------------------------
@pytest.fixture(scope="module")
def check() -> Any:
    """``check(graph)``: the names of the contracts of pyproject.toml that ``graph`` breaks."""
    grimp = pytest.importorskip("grimp")
    from importlinter.api import read_configuration
    from importlinter.contracts.forbidden import ForbiddenContract
    from importlinter.contracts.independence import IndependenceContract
    from importlinter.contracts.layers import LayersContract

    config = read_configuration(str(ROOT / "pyproject.toml"))
    kinds = {
        "layers": LayersContract,
        "forbidden": ForbiddenContract,
        "independence": IndependenceContract,
    }
    contracts = [
        kinds[o["type"]](
            name=o["name"], session_options=config["session_options"], contract_options=o
        )
        for o in config["contracts_options"]
    ]
    graph = grimp.build_graph("usblkit", include_external_packages=True, cache_dir=None)

    def broken(extra: tuple[str, str] | None = None) -> list[str]:
        g = copy.deepcopy(graph)
        if extra is not None:
            g.add_import(importer=extra[0], imported=extra[1])
        return [c.name for c in contracts if not c.check(copy.deepcopy(g), verbose=False).kept]

    return broken


def test_the_code_keeps_every_contract(check: Any) -> None:
    assert check() == []


@pytest.mark.parametrize("target", ABOVE_THE_MODELS)
@pytest.mark.parametrize("model", MODELS)
def test_a_model_importing_config_orchestration_cli_or_figures_breaks_a_contract(
    check: Any, model: str, target: str
) -> None:
    broken = check((f"usblkit.{model}", f"usblkit.{target}"))
    assert broken, f"usblkit.{model} may import usblkit.{target}: no contract forbids it"
    assert any(name.startswith("Layers of usblkit") for name in broken), broken


def test_the_compiled_monte_carlo_is_layered(check: Any) -> None:
    names = set().union(*(layer_names(c) for c in layers_contracts()))
    for module in ("usblkit._compiled", "usblkit._kernels"):
        assert module in names
    assert "usblkit.montecarlo.estimators" in names
    assert check(("usblkit.montecarlo.estimators", "usblkit.montecarlo.trials"))
    assert check(("usblkit._kernels", "usblkit.montecarlo"))


def test_lint_imports_fails_on_a_copy_with_one_bad_import(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.skip("lint-imports is not installed (the dev extra)")
    src = tmp_path / "src"
    shutil.copytree(PACKAGE, src / "usblkit", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = src / "usblkit" / "error_budget.py"
    target.write_text(target.read_text() + "\nfrom usblkit import scenario  # noqa: E402\n")
    env = {"PYTHONPATH": str(src), "PATH": str(exe.parent)}
    res = subprocess.run(
        [str(exe), "--no-cache"], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert "usblkit.error_budget -> usblkit.scenario" in res.stdout, res.stdout
    assert "BROKEN" in res.stdout
