# Every target that needs Python creates .venv first (fresh machine: `make demo`, `make test`).
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
OUT     ?= out

.PHONY: demo test test-fast test-slow check lint format bench clean

$(STAMP): pyproject.toml
	@echo "usblkit: setting up $(VENV)/ and installing usblkit with its dependencies (quiet; about 2 min on a fresh machine)..."
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,dask,xarray,explore]"
	$(BIN)/python -c "from usblkit import _kernels; print(f'usblkit: compiled kernels ready ({_kernels.compile_all():.0f} s)')"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/usblkit reproduce --out $(OUT)
	@echo "Report: $(OUT)/report.html (also $(OUT)/report.md, results.json, provenance.json)"
	@echo "Run usblkit yourself: $(BIN)/usblkit --help (or: source $(BIN)/activate, then usblkit --help)"

check: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy
	$(BIN)/lint-imports

test: check
	@tools/ensure-chromium
	$(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
