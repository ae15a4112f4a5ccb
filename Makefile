# slamsim: `make run` sets everything up and runs the default scenario; `make test` runs the tests.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SCENARIO ?= scenarios/basic_2agents.yaml

.PHONY: run test lint bench figures clean-cache install fuzz

$(STAMP): pyproject.toml requirements/constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c requirements/constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/slamsim run $(SCENARIO)

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check simulator tests benchmarks
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports --no-cache --config pyproject.toml

# the fuzz suite of tests/fuzz with FUZZ_SCALE times the examples `make test` runs, random instead of fixed
FUZZ_SCALE ?= 30
fuzz: $(STAMP)
	SLAMSIM_FUZZ_SCALE=$(FUZZ_SCALE) $(PY) -m pytest tests/fuzz -q -p no:cacheprovider --hypothesis-show-statistics

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c requirements/constraints.txt -e '.[dev,peer]' \
		|| echo "pyorbslam3 not installable: bench_accuracy reports the ORB-SLAM3 comparison as blocked"
	$(PY) -m pytest benchmarks -q -s -m bench -p no:cacheprovider

figures: $(STAMP)
	$(VENV)/bin/slamsim figures --run-sweeps results

clean-cache:
	rm -rf .cache results/runs
