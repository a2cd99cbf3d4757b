# shoal: the two commands of the README do all set-up on a fresh machine with Python 3.11.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
PAPER := paper-sim1 paper-sim2 paper-sim3 paper-sim1-as-printed paper-sim2-as-printed paper-sim3-as-printed

.PHONY: demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# Main job: certify the packaged paper scenarios (the as-printed ones fail by design:
# `shoal design` exits 1 for a failed condition, which the demo reports, not hides).
demo: $(VENV)/.installed
	@for s in $(PAPER); do \
	  $(BIN)/shoal design $$s; rc=$$?; \
	  if [ $$rc -ge 2 ]; then exit $$rc; fi; \
	  echo "  -> shoal design $$s exited $$rc"; echo; \
	done

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_topology.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache
