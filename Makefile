# Set-up is part of every target: a fresh machine needs only Python 3 and the package registries.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test bench figures clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,cluster,pictures,sim]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/softgrasp score configs/examples/bottle.yaml

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run $(BENCH_ARGS)
	$(BIN)/python -m benchmarks.bench_streaming
	$(BIN)/python -m benchmarks.bench_cluster
	$(BIN)/python -m benchmarks.bench_hard
	$(BIN)/python -m benchmarks.bench_multi
	$(BIN)/python -m benchmarks.bench_settle

# the paper's tables and figures, recomputed: docs/figures/ (docs/figures/README.md)
figures: $(STAMP)
	$(BIN)/python docs/figures/make_figures.py

clean:
	rm -rf $(VENV) build dist *.egg-info
