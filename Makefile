# Every target that needs Python creates .venv first (fresh machine: `make demo`, `make test`).
# The venv installs the exact versions of requirements/lock.txt (CPython 3.11 on Linux x86_64);
# on another Python or platform it warns in one line and installs pyproject.toml's ranges.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
KERNELS := $(VENV)/.kernels
OUT     ?= out
LOCK    := requirements/lock.txt
EXTRAS  := dev,dask,xarray,explore,live,docs
comma   := ,
UV      := uv==0.13.15
# The lock's scope: exit 0 on CPython 3.11 on Linux x86_64 (the interpreter given as $(1)).
IN_LOCK_SCOPE = $(1) -c 'import platform as p, sys; sys.exit(not (p.python_implementation() == "CPython" and sys.version_info[:2] == (3, 11) and sys.platform == "linux" and p.machine() == "x86_64"))'

.PHONY: demo test test-emulated test-fast test-slow check lint format bench clean lock docs

$(STAMP): pyproject.toml $(LOCK)
	@echo "usblkit: setting up $(VENV)/ and installing usblkit with its dependencies (quiet; a few minutes on a fresh machine)..."
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@if $(call IN_LOCK_SCOPE,$(BIN)/python); then \
	  echo "$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)"; \
	  $(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK) || exit 1; \
	  echo "$(BIN)/python -m pip install --quiet --no-deps -e ."; \
	  $(BIN)/python -m pip install --quiet --no-deps -e . || exit 1; \
	else \
	  echo "usblkit: warning: $(LOCK) is for CPython 3.11 on Linux x86_64, not $$($(BIN)/python -c 'import platform as p; print(p.python_implementation(), p.python_version(), p.system(), p.machine())'): installing pyproject.toml's ranges (versions the tests did not pin)"; \
	  $(BIN)/python -m pip install --quiet --upgrade pip || exit 1; \
	  $(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]" || exit 1; \
	fi
	touch $(STAMP)

# The compiled kernels into Numba's cache (once after an install or a change of the kernels).
$(KERNELS): $(STAMP) src/usblkit/_compiled.py src/usblkit/_kernels.py
	$(BIN)/python -c "from usblkit import _kernels; print(f'usblkit: compiled kernels ready ({_kernels.compile_all():.0f} s)')"
	touch $(KERNELS)

# Re-resolve requirements/lock.txt from pyproject.toml's ranges with uv (installed into .venv):
# pins (and their hashes) that still satisfy the ranges are kept; `make lock UPGRADE=1` takes the
# newest versions and hashes them anew. An unchanged lock is left untouched (no re-install).
# Then `make demo` / `make test` re-install (the stamp depends on the lock).
lock:
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet "$(UV)"
	cp $(LOCK) $(LOCK).new  # uv keeps the pins of its output file that still fit
	$(BIN)/uv pip compile pyproject.toml $(foreach e,$(subst $(comma), ,$(EXTRAS)),--extra $(e)) \
	  --python-version 3.11 --python-platform x86_64-manylinux_2_28 --generate-hashes \
	  --no-header --quiet $(if $(UPGRADE),--upgrade) -o $(LOCK).new || { rm -f $(LOCK).new; exit 1; }
	{ cat requirements/lock-header.txt; grep -v '^#' $(LOCK).new; } > $(LOCK).tmp && rm $(LOCK).new
	@if cmp -s $(LOCK).tmp $(LOCK); then rm $(LOCK).tmp; echo "usblkit: $(LOCK) unchanged"; \
	else mv $(LOCK).tmp $(LOCK); echo "usblkit: wrote $(LOCK) ($$(grep -c '^[A-Za-z0-9]' $(LOCK)) packages); commit it with pyproject.toml"; fi

demo: $(KERNELS)
	$(BIN)/usblkit reproduce --out $(OUT)
	@echo "Report: $(OUT)/report.html (also $(OUT)/report.md, results.json, provenance.json)"
	@echo "Run usblkit yourself: $(BIN)/usblkit --help (or: source $(BIN)/activate, then usblkit --help)"

check: $(STAMP)
	$(BIN)/ruff check src tests benchmarks docs/conf.py
	$(BIN)/ruff format --check src tests benchmarks docs/conf.py
	$(BIN)/mypy
	$(BIN)/lint-imports

# The suite on two worker processes (pytest-xdist), a test file per worker at a time (its
# module fixtures made once), the longest files first (tests/conftest.py: LONGEST_FIRST);
# `$(BIN)/python -m pytest tests/test_x.py` runs serially.
PYTEST_WORKERS ?= -n 2 --dist loadfile --no-loadscope-reorder

# The lint and type checks and the kernels' compilation side by side (one core each), then
# the suite.
test: $(STAMP)
	@$(MAKE) --no-print-directory -j2 check $(KERNELS)
	@tools/ensure-chromium
	$(BIN)/python -m pytest $(PYTEST_WORKERS)
	$(BIN)/python tools/test-emulated-cpu $(PYTEST_WORKERS)

# The golden and bit-exactness tests again on an older CPU's code paths (NumPy's baseline SIMD,
# OpenBLAS Nehalem kernels, Numba for a generic x86-64): see tools/test-emulated-cpu, on the same two workers.
test-emulated: $(KERNELS)
	$(BIN)/python tools/test-emulated-cpu $(PYTEST_WORKERS)

test-slow: $(KERNELS)
	$(BIN)/python -m pytest -m slow $(PYTEST_WORKERS)

# The docs pages, the figure gallery and the API reference (Sphinx), warnings as errors, into
# $(OUT)/docs/index.html; tests/test_docs.py builds the same in the test tier.
docs: $(STAMP)
	$(BIN)/sphinx-build -W --keep-going -q -b html docs $(OUT)/docs -d $(OUT)/docs/.doctrees
	@echo "Docs: $(OUT)/docs/index.html"

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

bench: $(KERNELS)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
