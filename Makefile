# The two commands of the README: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.installed-run
STAMP_DEV := $(VENV)/.installed-dev

.PHONY: run test lint docs clean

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

clean:
	rm -rf $(VENV) build .pytest_cache .mypy_cache .ruff_cache
