# Every target bootstraps .venv on a fresh machine; `make setup` is a no-op when nothing changed.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup lint format test test-slow test-proofs test-all perf bench report docs clean

EXPERIMENT ?= default

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -qq --upgrade pip
	$(PY) -m pip install -qq -e '.[test,docs]'
	$(PY) -m pip install -qq -e '.[lkh]' || echo "make setup: LKHpy (LKH-3, the lkh solver) did not install here; lkh will say so when asked"
	touch $(STAMP)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: setup
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

# the suite runs on every core (pytest-xdist); `slow` tests (shipped-data checks, the largest cross-checks)
# are left to `make test-slow`, which CI runs after `make test`
PYTEST := $(PY) -m pytest -n auto --dist loadgroup --durations=10

test: setup
	$(PYTEST) -m "not slow"

test-slow: setup
	$(PYTEST) -m "slow and not proofs"

# the heaviest re-checks of shipped proofs (eil76 m = 3's: 20 million labels; not in CI; run it when a certificate changes)
test-proofs: setup
	$(PYTEST) -m proofs

test-all: setup
	$(PYTEST)

perf: setup
	$(PY) -m benchmark perf

bench: setup
	$(PY) -m benchmark bench $(EXPERIMENT)
	$(PY) -m benchmark report $(EXPERIMENT)

report: setup
	$(PY) -m benchmark report $(EXPERIMENT)

# the documentation site into site/ (open site/index.html); --strict: a broken link or a failed generated page
# (docs/hooks.py) fails the build
docs: setup
	$(PY) docs/results/render.py --check
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

clean:
	rm -rf $(VENV) .pytest_cache .cache site
