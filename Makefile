# shoal: the two commands of the README do all set-up on a fresh machine with Python 3.11.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test docs lint bench bench-trees clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# Main job: certify paper-sim1, then reproduce the paper (corrected and as-printed
# simulations, figures, REPORT.md) into results/paper.
demo: $(VENV)/.installed
	$(BIN)/shoal design paper-sim1
	$(BIN)/shoal reproduce paper -o results/paper --force

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks examples
	# the documentation, warnings as errors
	$(BIN)/python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
	# two workers, one BLAS thread each (two cores; BLAS threads on top oversubscribe them)
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 --dist worksteal

# The documentation site (theory, vehicles, scenarios, architecture, API) into docs/_build/html.
docs: $(VENV)/.installed-test
	$(BIN)/python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks

# Benchmarks: each prints a table and a JSON line; about 29 minutes in all.
bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_load.py
	$(BIN)/python benchmarks/bench_topology.py
	$(BIN)/python benchmarks/bench_engine.py
	$(BIN)/python benchmarks/bench_auv.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_channels.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_figures.py
	$(BIN)/python benchmarks/bench_safety.py
	$(BIN)/python benchmarks/bench_events.py
	$(BIN)/python benchmarks/bench_runtime.py

# The engine of an earlier commit against this one, alternating: make bench-trees REV=abc123
bench-trees: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_trees.py $(REV)

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache
