# One-command entry points (see README). Everything installs into .venv from PyPI.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

setup: $(STAMP)

# The main job on a zero-setup default: the paper's dry slalom through the plant, CSV in out/.
demo: $(STAMP)
	@mkdir -p out
	$(BIN)/sim-ecu simulate --manoeuvre slalom-dry --seed 0 --out out/slalom-dry.csv

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/sim-ecu bench --json out/sim-bench.json

clean:
	rm -rf $(VENV) out .pytest_cache
