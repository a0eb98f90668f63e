# vo-gym: every target sets up its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.installed

.PHONY: install test test-fast demo lint format bench mutation clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install -c constraints.txt -e ".[dev,viz,video,rl,notebooks,crowd,ray]"
	touch $(STAMP)

## Run the whole test suite (what CI runs).
test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup

## Fast tests only.
test-fast: $(STAMP)
	$(PY) -m pytest -n 2 -m "not slow"

## The main job: the seed experiment, VO-MPC against VO on the S-curve scenario.
demo: $(STAMP)
	$(VENV)/bin/vo-gym experiment seed --out results/seed

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: $(STAMP)
	$(PY) tests/benchmarks/bench_env.py
	$(PY) tests/benchmarks/bench_planners.py
	$(PY) tests/benchmarks/bench_training.py --quick

## Mutation testing of the core (slow, not in CI): score per module and the survivors.
mutation: $(STAMP)
	$(PY) tests/benchmarks/mutation.py

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis
