# Two commands do all set-up on a fresh machine:
#   make demo   build .venv if missing, then run the whole pipeline on the embedded synthetic capture
#   make test   build .venv if missing, then run the test suite
#   make report the HTML report of the last run (results/report.html)
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
CORES ?= all
STAMP := $(VENV)/.installed

.PHONY: demo test report lint format venv sysdeps testdeps clean

demo: sysdeps $(STAMP)
	$(BIN)/snakemake --profile profiles/local --cores $(CORES)
	$(BIN)/snakemake --profile profiles/local --report results/report.html
	@cat results/report/summary.txt
	@echo "Open the report: $(CURDIR)/results/report.html"

# the HTML report of the last run: tables, pictures and time per rule, by stage and subject
report: $(STAMP)
	$(BIN)/snakemake --profile profiles/local --report results/report.html
	@echo "report: $(CURDIR)/results/report.html"

# one test process per core, up to 4 (pytest-xdist); the tiny end-to-end run is made once, beside the other tests
test: sysdeps testdeps $(STAMP)
	$(BIN)/python -m pytest --numprocesses logical --maxprocesses 4 --dist loadgroup --no-loadscope-reorder

lint: $(STAMP)
	$(BIN)/snakemake --lint
	$(BIN)/snakefmt --check Snakefile workflow/rules
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/snakefmt Snakefile workflow/rules
	$(BIN)/ruff check --fix --select I .
	$(BIN)/ruff format .

venv: $(STAMP)

# The environment is rebuilt when a pin changes; pip takes the exact versions of requirements*.txt.
$(STAMP): requirements.txt requirements-dev.txt pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "Python 3.11 or newer is needed, found " + sys.version' \
		|| { echo "error: set PYTHON=/path/to/python3.11 (make PYTHON=... demo)"; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	@touch $(STAMP)

# System libraries that wheels link against but do not ship: libusb-1.0 for open3d.
sysdeps:
	@bash .ci/sysdeps.sh

# What the tests need beyond the environment: chromium for the report, SLURM and munge for the cluster test.
testdeps:
	@bash .ci/sysdeps.sh --test

clean:
	rm -rf results logs .snakemake

# `make distclean` also drops the environment and the generated resources (converted body models, captures).
distclean: clean
	rm -rf $(VENV) resources
