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

test: $(STAMP)
	$(PY) -m pytest -q --durations=15

bench: $(STAMP)
	$(PY) bench/engine.py --quick

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
