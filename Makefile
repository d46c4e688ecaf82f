# foldq: `make report` runs the main job, `make test` runs the tests.
# Both create .venv and install the project with the pinned versions in requirements/lock.txt.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: test test-slow report bench bench-uq bench-uq-engine lint clean

$(STAMP): pyproject.toml requirements/lock.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c requirements/lock.txt -r requirements/lock.txt
	$(PY) -m pip install -q -c requirements/lock.txt -e .
	touch $(STAMP)

# one BLAS thread per process: the tests and studies parallelise over processes
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

report: $(STAMP)
	$(VENV)/bin/foldq report

# model speed + the felupe peer check (felupe is a benchmark extra, not a runtime dependency)
bench: $(STAMP)
	$(PY) -m pip install -q "felupe==11.3.0"
	$(PY) -m foldq.studies.bench_model
	$(PY) -m foldq.studies.bench_felupe
	$(PY) -m foldq.studies.bench_mesh
	$(PY) -m foldq.studies.bench_limits

# the UQ study from an empty store and again warm (about 10 minutes)
bench-uq: $(STAMP)
	$(PY) -m foldq.studies.uq_fold --bench

# the UQ engine on analytic test functions (PCE runs to error, Saltelli CI coverage; a few
# minutes); OpenTURNS is compared if installed, never a runtime dependency
bench-uq-engine: $(STAMP)
	$(PY) -m foldq.studies.bench_uq

lint: $(STAMP)
	$(VENV)/bin/ruff check model uq studies tests

clean:
	rm -rf $(VENV) *.egg-info
