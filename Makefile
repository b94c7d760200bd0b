# terrell — set-up and entry points. `make demo` and `make test` work on a fresh clone with only
# Python ≥ 3.11, make and git: they create .venv, install the package from the package index and run.
# `make demo` renders the demo's views and writes the bundled panorama's viewer as a static site
# (its first view compiles the colour loop beside its own); `make test` first compiles the render loops
# in parallel processes (terrell.render.warm), so that the test workers do not each compile them.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test bench docs lint install clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' || \
		{ echo "terrell needs Python >= 3.11; set PYTHON=/path/to/python3.11 (found: $$($(PYTHON) --version 2>&1))" >&2; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,farm,notebook]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/terrell demo
	$(BIN)/terrell export -o terrell-demo/site --beta 0.9 --effects full --exposure auto

test: $(STAMP)
	@command -v chromium >/dev/null 2>&1 || test -n "$$TERRELL_CHROMIUM" || \
		echo "note: the viewer tests need Chromium and will fail without it: apt-get install chromium (Debian/Ubuntu), or set TERRELL_CHROMIUM=/path/to/chrome" >&2
	$(BIN)/python -m terrell.render.warm all
	$(BIN)/python -m pytest -n 2 -q

# The documentation site, into docs/_build/html: warnings are errors (-W), every cross-reference must
# resolve (-n). The API pages are generated from the docstrings; the gallery's images are committed.
DOCS_STAMP := $(VENV)/.docs-stamp

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,farm,notebook,docs]'
	@touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -b html -W -n --keep-going -j 2 -q docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

# Lint: ruff's rules and its formatter (pyproject.toml [tool.ruff]), then mypy over the package.
LINT_STAMP := $(VENV)/.lint-stamp

$(LINT_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,farm,notebook,lint]'
	@touch $(LINT_STAMP)

lint: $(LINT_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_render.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info terrell-demo docs/_build docs/api docs/examples/*.md
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
