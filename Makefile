# wtftc: every target creates .venv if it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: help install test test-fast check lint bench table1 nrel5mw synthesize wheel-smoke clean

help:
	@echo "make table1   install (if needed) and reproduce Table I end to end"
	@echo "make nrel5mw  Table I on the NREL 5 MW with ROSCO (issue 18)"
	@echo "make test     install (if needed) and run the whole test suite in 2 workers (what CI runs, ~10 min)"
	@echo "make test-fast  the same without the tests marked slow (~3 min)"
	@echo "make check    ruff + tests"
	@echo "make bench    benchmarks: kernel speed, synthesis time, sweep throughput, make table1 warm"
	@echo "make wheel-smoke  build the wheel, install it without extras in a fresh venv, run it outside the checkout"

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,dask]'
	# ROSCO's compiled controller and NREL 5 MW files (issue 18); --no-deps: its Python
	# requirements pull in wisdem, and wtftc uses only the library and the data files
	$(BIN)/python -m pip install -q --no-deps rosco==2.10.6
	@touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check wtftc tests bench

# the suite in 2 worker processes (pytest-xdist), a test file per worker at a time (--dist loadfile:
# module fixtures such as a synthesis or the Table I cases run once); PYTEST_WORKERS=1 runs it serially
PYTEST_WORKERS ?= 2
PYTEST_N := $(if $(filter 1,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadfile)

test: $(STAMP)
	$(BIN)/ruff check wtftc tests bench
	$(BIN)/python -m pytest -q $(PYTEST_N)

test-fast: $(STAMP)
	$(BIN)/ruff check wtftc tests bench
	$(BIN)/python -m pytest -q -m "not slow" $(PYTEST_N)

check: test

bench: $(STAMP)
	$(BIN)/python -m bench.run

wheel-smoke:
	PYTHON=$(PYTHON) tools/wheel_smoke.sh

synthesize: $(STAMP)
	$(BIN)/wtftc synthesize --controller all

# the six studies in one simulate: one worker pool for all, and a case that an earlier study
# ran with the same config hash (table1's are table1_seeds' seed 0) is copied, not run again
TABLE1_STUDIES := table1,table1_seeds,constant_winds,discretization,discretization_seeds,airsweep

table1: $(STAMP)
	$(BIN)/wtftc synthesize --controller all
	$(BIN)/wtftc tune
	$(BIN)/wtftc simulate --study $(TABLE1_STUDIES)
	$(BIN)/wtftc table --study table1
	$(BIN)/wtftc table --study table1_seeds --gamma
	$(BIN)/wtftc table --study discretization
	$(BIN)/python tools/tustin_zoh_pairs.py results/discretization_seeds --plot results/discretization_seeds/tustin_zoh_seeds.png
	$(BIN)/wtftc plot fig5 --study table1
	$(BIN)/wtftc plot sweep --study airsweep --out results/table1/air_content_sweep.png

nrel5mw: $(STAMP)
	$(BIN)/wtftc synthesize --controller aftc,pftc,pftc_gf3 --turbine nrel5mw
	$(BIN)/wtftc simulate --study nrel5mw_table1
	$(BIN)/wtftc table --study nrel5mw_table1

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
