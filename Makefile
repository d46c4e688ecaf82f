# foldq: `make report` runs the main job, `make test` runs the tests.
# Both create .venv and install the project with every version pinned in requirements/lock.txt
# (the complete default environment); extras have their own locks (lock-dask.txt, bench).
# After `make`, call the CLI as .venv/bin/foldq (or `. .venv/bin/activate` first).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: test test-slow test-dask report report-cold hypotheses bench bench-uq bench-uq-engine lint clean

$(STAMP): pyproject.toml requirements/lock.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements/lock.txt
	$(PY) -m pip install -q --no-deps -e .
	touch $(STAMP)

# one BLAS thread per process: the tests and studies parallelise over processes
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

# the lint (ruff, incl. the function-size rule) runs first: a layout regression fails the tests
test: $(STAMP)
	$(VENV)/bin/ruff check model uq studies tests
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

# the one command that writes the shipped results/ (run store and report cache in .runs/);
# a warm rerun takes seconds, the first run (empty .runs/) a few minutes
report: $(STAMP)
	$(VENV)/bin/foldq report --results results --store .runs/foldq.sqlite

# the same from an empty run store and cache: the cold time lands in results/report_timing.json
report-cold: $(STAMP)
	rm -rf .runs/foldq.sqlite .runs/foldq.sqlite-wal .runs/foldq.sqlite-shm .runs/report-cache
	$(VENV)/bin/foldq report --results results --store .runs/foldq.sqlite

# the optional dask executor (its own lock), then its test
test-dask: $(STAMP)
	$(PY) -m pip install -q -r requirements/lock-dask.txt
	$(PY) -m pytest -q tests/test_cli.py -k dask

# the model-form study (hypotheses.csv / .png in results/paper; a few minutes)
hypotheses: $(STAMP)
	$(PY) -m foldq.studies.hypotheses --out results

# model speed + the felupe peer check (felupe is a benchmark extra, not a runtime dependency)
bench: $(STAMP)
	$(PY) -m pip install -q "felupe==11.3.0"
	$(PY) -m foldq.studies.bench_model --out results
	$(PY) -m foldq.studies.bench_felupe --out results
	$(PY) -m foldq.studies.bench_mesh --out results
	$(PY) -m foldq.studies.bench_limits --out results

# the UQ study from an empty store and again warm (about 10 minutes)
bench-uq: $(STAMP)
	$(PY) -m foldq.studies.uq_fold --bench

# the UQ engine on analytic test functions (PCE runs to error, Saltelli CI coverage; a few
# minutes); OpenTURNS is compared if installed, never a runtime dependency
bench-uq-engine: $(STAMP)
	$(PY) -m foldq.studies.bench_uq --out results

lint: $(STAMP)
	$(VENV)/bin/ruff check model uq studies tests

clean:
	rm -rf $(VENV) *.egg-info
