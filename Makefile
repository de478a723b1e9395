# vtolbook: make lab | make test | make book | make clean
#
# Every target works from a fresh clone: the first one to run makes the virtual
# environment .venv (python3 >= 3.11 with the venv module is all it needs), and it is
# re-made whenever pyproject.toml is newer than it.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Stamp of a complete install: pip ran to the end after the last change of pyproject.toml.
INSTALLED := $(VENV)/.installed
# JupyterLab settings defaults for this environment only (never the user's home):
# double-clicking a chapter .md opens it as a notebook. Template tracked in jupyter/.
LAB_OVERRIDES := $(VENV)/share/jupyter/lab/settings/overrides.json

# Extra arguments for `jupyter lab`, e.g. make lab LAB_ARGS="--no-browser --port=8899".
LAB_ARGS ?=
# Jupyter refuses to run as root unless told; add the flag only when we are root.
ALLOW_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root)

# pytest-xdist workers for `make test` (each chapter runs whole on one worker: --dist
# loadfile is in pyproject.toml).
PYTEST_WORKERS ?= auto
LINT_DIRS := $(wildcard vtolbook tests benchmarks)

CHAPTERS := $(sort $(wildcard notebooks/[0-9][0-9]-*.md))
BOOK_IPYNB := $(patsubst notebooks/%.md,_build/ipynb/%.ipynb,$(CHAPTERS))
BOOK_HTML := $(patsubst notebooks/%.md,_build/html/%.html,$(CHAPTERS))
PACKAGE_SOURCES := $(wildcard vtolbook/*.py)

.DEFAULT_GOAL := help
.PHONY: help .venv lab test book clean

help:
	@echo "make lab    JupyterLab on notebooks/ (127.0.0.1, with a token)"
	@echo "make test   ruff + unit tests + every chapter (nbval)"
	@echo "make book   execute every chapter into static HTML in _build/html/"
	@echo "make clean  remove .venv, _build and caches"
	@echo "make .venv  only make the environment"

# `make .venv` alone makes (or updates) the environment; it does nothing when up to date.
.venv: $(INSTALLED) $(LAB_OVERRIDES)

$(INSTALLED): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "error: need $(PYTHON) >= 3.11 with venv (or: make PYTHON=python3.12 ...)" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -e '.[dev]'
	touch $@

$(LAB_OVERRIDES): jupyter/lab/settings/overrides.json $(INSTALLED)
	mkdir -p $(@D)
	cp $< $@

lab: .venv
	$(BIN)/jupyter lab --ServerApp.root_dir=notebooks --ServerApp.ip=127.0.0.1 \
	  $(ALLOW_ROOT) $(LAB_ARGS)

# Every chapter must run with either vehicle: after the whole suite (with the vehicle of
# VTOLBOOK_PARAMS, the seed by default) the chapters run once more with the other one.
OTHER_VEHICLE := $(if $(filter controlbook,$(VTOLBOOK_PARAMS)),seed,controlbook)

# Lint and both test passes all run; the target fails if any does.
test: .venv
	@status=0; \
	echo "$(BIN)/ruff check $(LINT_DIRS)"; $(BIN)/ruff check $(LINT_DIRS) || status=1; \
	echo "$(BIN)/pytest -n $(PYTEST_WORKERS)"; $(BIN)/pytest -n $(PYTEST_WORKERS) || status=1; \
	echo "VTOLBOOK_PARAMS=$(OTHER_VEHICLE) $(BIN)/pytest -n $(PYTEST_WORKERS) notebooks"; \
	VTOLBOOK_PARAMS=$(OTHER_VEHICLE) $(BIN)/pytest -n $(PYTEST_WORKERS) notebooks || status=1; \
	exit $$status

# The book: each chapter executed (in notebooks/, so relative paths work) by jupytext into
# _build/ipynb/, then rendered to HTML. Full animations: VTOLBOOK_TESTING is not set.
book: _build/html/index.html
# Keep the executed notebooks: an unchanged chapter is not run again.
.SECONDARY: $(BOOK_IPYNB)

_build/ipynb/%.ipynb: notebooks/%.md $(PACKAGE_SOURCES) | .venv
	@mkdir -p $(@D)
	$(BIN)/jupytext --to ipynb --execute --run-path notebooks --output $@ $<

_build/html/%.html: _build/ipynb/%.ipynb
	@mkdir -p $(@D)
	$(BIN)/jupyter nbconvert --to html --output-dir $(@D) $<

_build/html/index.html: $(BOOK_HTML)
	@mkdir -p $(@D)
	@{ echo '<!DOCTYPE html>'; \
	   echo '<html><head><meta charset="utf-8"><title>vtolbook</title></head><body>'; \
	   echo '<h1>vtolbook: feedback control of a planar VTOL</h1>'; echo '<ul>'; \
	   for md in $(CHAPTERS); do \
	     name=$$(basename $$md .md); \
	     title=$$(sed -n 's/^# //p' $$md | head -n 1 | sed 's/&/\&amp;/g; s/</\&lt;/g; s/>/\&gt;/g'); \
	     echo "<li><a href=\"$$name.html\">$${title:-$$name}</a></li>"; \
	   done; \
	   echo '</ul></body></html>'; } > $@
	@echo "book: $@"

clean:
	rm -rf $(VENV) _build .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
	find . -name .ipynb_checkpoints -type d -prune -exec rm -rf {} +
