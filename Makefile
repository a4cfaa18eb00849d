# Entry points: `make demo` (the main job), `make test` (lint, types and the
# whole suite: what CI runs), `make test-fast` (the edit loop), `make lint`.
# Each creates the environment in .venv/ when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(BIN)/planner plan scenarios/fig6.yaml -o out/fig6.plan.json --csv out/fig6.controls.csv --plot out/fig6.png

lint: $(STAMP)
	$(BIN)/ruff check planner tests benchmarks
	$(BIN)/mypy

# Two workers (the machines here have 2 cores); tests sharing one module-scoped
# set-up ask for the same worker with xdist_group. Tests marked `timing` plan
# under a wall-clock limit, so they run afterwards, one at a time, on an
# otherwise idle machine (exit 5: none is marked any more).
# These machines set PYTHONDONTWRITEBYTECODE=1, so every process (each worker,
# each `planner` subprocess, each notebook kernel) compiled the package and the
# tests again: half of collecting the suite, a quarter of a CLI run. The tests
# keep their bytecode in .venv/pycache instead (outside the tree; `make clean`
# removes it).
PYTEST := PYTHONDONTWRITEBYTECODE= PYTHONPYCACHEPREFIX=$(abspath $(VENV))/pycache $(BIN)/python -m pytest -q
PARALLEL := -n 2 --dist loadgroup
# The timing pass collects only the files that mark a test `timing` (a few
# seconds less than collecting the whole suite again), and runs its few CLI
# cases as plain processes (tests/forked_cli.py's server would not pay off).
TIMING_FILES = $(shell grep -l 'mark\.timing' tests/test_*.py)
TIMING := TESTS_FORKED_CLI=0 $(PYTEST) $(TIMING_FILES)

test: lint
	$(PYTEST) $(PARALLEL) -m "not timing"
	$(TIMING) -m timing || test $$? -eq 5

test-fast: $(STAMP)
	$(PYTEST) $(PARALLEL) -m "not slow and not timing"
	$(TIMING) -m "timing and not slow" || test $$? -eq 5

clean:
	rm -rf $(VENV) out
