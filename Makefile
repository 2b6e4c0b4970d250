# Fresh-machine entry points: `make demo` and `make test` create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m shearlab run materials/copper-ore-8mc.yaml --protocol protocols/demo.yaml --fidelity quick --jobs 2 --out reports/demo-copper-ore-8mc

# Two pytest workers with one engine thread each (two OpenMP threads per process beside a
# busy one spin at barriers: 80-250x slower, measured); the two-thread tests run after, alone.
# Files go to the workers in the order tests/conftest.py sets (longest first), not by count.
test: $(STAMP)
	NUMBA_NUM_THREADS=1 $(PY) -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder -m "not two_threads" --durations=15
	$(PY) -m pytest -q -m two_threads

bench: $(STAMP)
	$(PY) bench/engine.py --quick

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
