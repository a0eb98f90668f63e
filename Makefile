# vo-gym: every target sets up its own virtual environment on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.installed

.PHONY: install test test-fast demo lint format bench mutation docs browser clean \
	rllib-install rllib-smoke

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install -c constraints.txt -e ".[dev,viz,video,rl,notebooks,crowd,ray,docs]"
	touch $(STAMP)

## RLlib's own venv: ray[rllib] pins gymnasium==1.2.2, the main venv runs 1.4
## (constraints-rllib.txt). Only the RLlib example and its smoke test run there.
RLLIB_VENV  ?= .venv-rllib
RLLIB_PY    := $(RLLIB_VENV)/bin/python
RLLIB_STAMP := $(RLLIB_VENV)/.installed

rllib-install: $(RLLIB_STAMP)

$(RLLIB_STAMP): pyproject.toml constraints-rllib.txt
	$(PYTHON) -m venv $(RLLIB_VENV)
	$(RLLIB_PY) -m pip install --upgrade pip
	$(RLLIB_PY) -m pip install -c constraints-rllib.txt -e ".[rllib]" "pytest>=8"
	touch $(RLLIB_STAMP)

## The RLlib PPO example on vo_gym/Crossing-v1 (2 env runners, the native vector env):
## a few thousand steps and a checkpoint, in the RLlib venv.
rllib-smoke: $(RLLIB_STAMP)
	$(RLLIB_PY) -m pytest -p no:cacheprovider tests/test_rllib.py tests/test_gymnasium_compat.py

## Run the whole test suite (what CI runs). Never asks for root: the docs' browser test
## skips without Chromium (`make browser` installs it; .ci/run does so in CI).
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
	$(PY) tests/speed/bench_env.py
	$(PY) tests/speed/bench_planners.py
	$(PY) tests/speed/bench_training.py --quick

## Mutation testing of the core (slow, not in CI): score per module and the survivors.
mutation: $(STAMP)
	$(PY) tests/studies/mutation.py

## The documentation site (MkDocs + Material + mkdocstrings), strict, into site/.
docs: $(STAMP)
	DISABLE_MKDOCS_2_WARNING=true NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --site-dir site

## Headless Chromium from Debian's packages, for the docs' browser test (needs root or
## sudo; run it yourself, no test target calls it).
browser:
	@command -v chromium >/dev/null || { \
	  SUDO=$$([ "$$(id -u)" = 0 ] || echo sudo); \
	  $$SUDO apt-get update && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y --no-install-recommends chromium; }

clean:
	rm -rf $(VENV) $(RLLIB_VENV) results site .pytest_cache .hypothesis
