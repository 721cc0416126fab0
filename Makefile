# The two commands of the README: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.installed-run
STAMP_DEV := $(VENV)/.installed-dev

.PHONY: run test lint docs clean peers

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP_RUN): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(STAMP_DEV): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@ $(STAMP_RUN)

run: $(STAMP_RUN)
	$(BIN)/irlkit run mountaincar

lint: $(STAMP_DEV)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts
	$(BIN)/mypy src

# The documentation site (mkdocs.yml), built with warnings as errors into the git-ignored site/;
# docs/results.md and the README's table must equal what scripts/results_page.py makes.
docs: $(STAMP_DEV)
	$(BIN)/python scripts/results_page.py --check
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# pytest's worker processes (pytest-xdist), one per core of the two-core machine the suite is
# sized for; each test module stays in one worker (--dist loadscope), so its module fixtures are
# built once. TEST_WORKERS=0 runs the suite in this process, one test after another.
TEST_WORKERS ?= 2

test: lint docs
	SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy MPLBACKEND=Agg $(BIN)/pytest -n $(TEST_WORKERS) --dist loadscope

# The peers' own environment (benchmarks/peers/, docs/peers.md): imitation 1.0.1 with seals and
# torch's CPU build. imitation pins gymnasium 0.29, so it never shares irlkit's .venv; `make test`
# does not need it.
PEERS_VENV := .peers-venv
PEERS_STAMP := $(PEERS_VENV)/.installed
# torch's CPU-only build (no CUDA packages); PEERS_TORCH=torch==2.13.0 takes the default build.
PEERS_TORCH ?= torch==2.13.0+cpu

$(PEERS_STAMP): benchmarks/peers/requirements.txt
	$(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(PEERS_VENV)/bin/python -m pip install --quiet '$(PEERS_TORCH)' -r benchmarks/peers/requirements.txt
	touch $@

peers: $(PEERS_STAMP)

clean:
	rm -rf $(VENV) build .pytest_cache .mypy_cache .ruff_cache
