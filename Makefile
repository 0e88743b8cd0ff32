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

# The main job on a zero-setup default: the paper's dry slalom, plant -> sensors -> vehcan's
# estimators in closed loop, scored against the paper; table, JSON and figures in out/.
demo: $(STAMP)
	@mkdir -p out
	$(BIN)/sim-ecu validate --manoeuvre slalom-dry --seeds 0 --json out/validate.json \
	    --markdown out/validate.md --plots out/plots

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/sim-ecu bench --json out/sim-bench.json

clean:
	rm -rf $(VENV) out .pytest_cache
