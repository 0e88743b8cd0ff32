# One-command entry points (see README). Everything installs into .venv from PyPI.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup demo validate test bench campaign docs clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,plot,bench,campaign,cars,mf4]'
	touch $(STAMP)

setup: $(STAMP)

# The main job on a zero-setup default: the sim-ECU and the vehcan service on python-can's
# in-process virtual bus, the paper's dry slalom in real time with a live view; NRMS table,
# candump log and plots in out/demo/.
demo: $(STAMP)
	$(BIN)/vehcan demo --manoeuvre slalom-dry --out out/demo

# The offline closed-loop validation: all paper manoeuvres, five noise seeds.
validate: $(STAMP)
	@mkdir -p out
	$(BIN)/sim-ecu validate --manoeuvre all --seeds 0-4 --json out/validate.json \
	    --markdown out/validate.md --plots out/plots

test: $(STAMP)
	$(BIN)/python -m pytest -q

# Benchmarks (not tests): the service path, then the plant beside CommonRoad's multi-body model.
bench: $(STAMP)
	@mkdir -p out
	$(BIN)/vehcan bench --json out/vehcan-bench.json
	$(BIN)/sim-ecu bench --json out/sim-bench.json

# The robustness campaign on an embedded Dask cluster (one worker per core); re-running
# goes on from the cases already in out/robustness (--resume). On a cluster: docs/campaigns.md.
campaign: $(STAMP)
	$(BIN)/sim-ecu campaign campaigns/robustness.toml --out out/robustness --resume

# The documentation site (mkdocs.yml, docs/) into site/; broken links and anchors fail the build.
docs: $(STAMP)
	$(BIN)/pip install --quiet -e '.[docs]'
	$(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) out .pytest_cache site
