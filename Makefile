# Two entry points for a fresh machine: `make demo` runs the main job, `make test` runs the checks.
# Each creates the virtual environment on first use and refreshes it when pyproject.toml changes.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.egoloc-installed

.PHONY: demo test lint bench bench-foundation venv clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $@

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/egoloc demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q

# Speed figures (never part of the tests): see benchmarks/ and the README's Performance section.
bench-foundation: $(STAMP)
	$(BIN)/python -m benchmarks.foundation

bench: $(STAMP)
	$(BIN)/python -m benchmarks.foundation
	$(BIN)/python -m benchmarks.bench_dynamics
	$(BIN)/python -m benchmarks.bench_speed_stage
	$(BIN)/python -m benchmarks.bench_icp
	$(BIN)/python -m benchmarks.bench_client

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
