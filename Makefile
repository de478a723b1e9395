# vtolbook: make lab | make test | make book | make demo | make clean
#
# Every target works from a fresh clone: the first one to run makes the virtual
# environment .venv (python3 >= 3.11 with the venv module is all it needs), and it is
# re-made whenever pyproject.toml is newer than it.

PYTHON ?= python3
# One OpenBLAS thread for every process the targets start (kernels of make lab, make demo,
# make test, make book inherit it): the book's matrices are at most 16 x 16, where worker
# threads only add overhead, and on a loaded 2-core machine they wait for a core (scipy's
# expm of a 16 x 16 matrix: 1.8 ms of CPU with the default threads, 0.08 ms with one, load 7).
# Set OPENBLAS_NUM_THREADS in the environment to override.
export OPENBLAS_NUM_THREADS ?= 1
VENV := .venv
BIN := $(VENV)/bin
# Stamp of a complete install: pip ran to the end after the last change of pyproject.toml.
INSTALLED := $(VENV)/.installed
# JupyterLab settings defaults for this environment only (never the user's home):
# double-clicking a chapter .md opens it as a notebook; the notebook toolbar has no
# execution indicator and the tab's favicon does not switch to busy: on every slider move
# the kernel reports busy and idle, and those two redraws cost a panel 5-10 ms of the
# page's time each (README, "Slider panels"). The status bar still shows the
# kernel's state. Templates tracked in jupyter/.
LAB_OVERRIDES := $(VENV)/share/jupyter/lab/settings/overrides.json
LAB_PAGE_CONFIG := $(VENV)/etc/jupyter/labconfig/page_config.json

# Extra arguments for `jupyter lab`, e.g. make lab LAB_ARGS="--no-browser --port=8899".
LAB_ARGS ?=
# Jupyter refuses to run as root unless told; add the flag only when we are root.
ALLOW_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root)

# pytest-xdist workers for `make test` (each chapter runs whole on one worker: --dist
# loadfile is in pyproject.toml).
PYTEST_WORKERS ?= auto
LINT_DIRS := $(wildcard vtolbook tests benchmarks demo book/conf.py book/_ext)

# `make book`: the packages of the `book` extra (Sphinx, myst-nb, ...), installed into .venv on
# the first `make book` (and again after pyproject.toml changes), never by `make lab`/`make test`.
BOOK_INSTALLED := $(VENV)/.installed-book
# Extra arguments for sphinx-build, e.g. make book SPHINXOPTS=-W (warnings fail the build).
SPHINXOPTS ?=

# `make demo CH=NN`: chapter NN as a Voilà dashboard (demo/serve.py). The `demo` extra is
# installed on the first `make demo`. DEMO_ARGS go to demo/serve.py: --port P (default 8866 or
# the next free one), --no-browser, --token T (default: $$DEMO_TOKEN or a random one),
# --progressive. The URL with its token is printed and written to _build/demo/server.json.
CH ?=
DEMO_ARGS ?=
DEMO_INSTALLED := $(VENV)/.installed-demo
# `make book-check` / `make demo-check`: Playwright (the `check` extra) drives Debian's chromium.
CHECK_INSTALLED := $(VENV)/.installed-check
CHROMIUM ?= /usr/bin/chromium

.DEFAULT_GOAL := help
# `make mutation`: the packages of the `mutation` extra (mutmut), installed on the first
# `make mutation`, never by `make lab`/`make test`. MUTATION_WORKERS: mutants tested at once.
MUTATION_INSTALLED := $(VENV)/.installed-mutation
MUTATION_WORKERS ?= 2

.PHONY: help .venv lab test browser book book-check demo demo-check mutation clean

help:
	@echo "make lab    JupyterLab on notebooks/ (127.0.0.1, with a token)"
	@echo "make test   ruff + unit tests + every chapter (nbval) + browser tests (Chromium)"
	@echo "make browser  install Debian's chromium for the browser tests, if missing (root)"
	@echo "make book   execute every chapter into static HTML in _build/html/"
	@echo "make mutation  mutation score of the core modules against the unit tests (slow)"
	@echo "make book-check  open the built book in Chromium, offline: maths, figures, no failed load"
	@echo "make demo CH=NN  chapter NN as a dashboard for the lecture hall (make demo: the list)"
	@echo "make demo-check CH=NN  serve the demo headless and check it in Chromium, offline"
	@echo "make clean  remove .venv, _build and caches"
	@echo "make .venv  only make the environment"

# `make .venv` alone makes (or updates) the environment; it does nothing when up to date.
.venv: $(INSTALLED) $(LAB_OVERRIDES) $(LAB_PAGE_CONFIG)

$(INSTALLED): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "error: need $(PYTHON) >= 3.11 with venv (or: make PYTHON=python3.12 ...)" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -e '.[dev]'
	touch $@

$(LAB_OVERRIDES): jupyter/lab/settings/overrides.json $(INSTALLED)
	mkdir -p $(@D)
	cp $< $@

$(LAB_PAGE_CONFIG): jupyter/labconfig/page_config.json $(INSTALLED)
	mkdir -p $(@D)
	cp $< $@

# jupyter/jupyter_server_config.py: a chapter opens unmodified (see the file).
lab: .venv
	$(BIN)/jupyter lab --config=$(CURDIR)/jupyter/jupyter_server_config.py \
	  --ServerApp.root_dir=notebooks --ServerApp.ip=127.0.0.1 $(ALLOW_ROOT) $(LAB_ARGS)

# Every chapter must run with either vehicle: after the whole suite (with the vehicle of
# VTOLBOOK_PARAMS, the seed by default) the VTOL chapters run once more with the other one
# (without the rerun of chapters that draw random numbers: tests/conftest.py).
OTHER_VEHICLE := $(if $(filter controlbook,$(VTOLBOOK_PARAMS)),seed,controlbook)
# The second pass runs only the chapters whose vehicle is VTOLBOOK_PARAMS' (their one vehicle
# line calls VTOLParams.from_env()); the quadcopter chapter and the appendices do not depend on it.
VTOL_CHAPTERS = $(shell grep -l 'VTOLParams.from_env()' notebooks/[0-9][0-9]-*.md)

# Lint and both test passes all run; the target fails if any does. The browser tests
# (tests/browser: JupyterLab and the demo in headless Chromium) run when $(CHROMIUM) exists
# and are skipped, said here and in pytest's summary, when it does not; with CI=true a
# missing browser fails them. The demo extra is installed for the demo's tests.
test: .venv $(DEMO_INSTALLED)
	@status=0; \
	if [ ! -x $(CHROMIUM) ]; then \
	  if [ "$(CI)" = true ]; then echo "make test: CI=true and $(CHROMIUM) is missing: the browser tests will FAIL (make browser installs it)"; \
	  else echo "make test: $(CHROMIUM) is missing: the browser tests (tests/browser) are SKIPPED; make browser installs it"; fi; \
	fi; \
	echo "$(BIN)/ruff check $(LINT_DIRS)"; $(BIN)/ruff check $(LINT_DIRS) || status=1; \
	echo "$(BIN)/pytest -n $(PYTEST_WORKERS)"; $(BIN)/pytest -n $(PYTEST_WORKERS) || status=1; \
	echo "VTOLBOOK_PARAMS=$(OTHER_VEHICLE) $(BIN)/pytest -n $(PYTEST_WORKERS) --no-rerun-check (the VTOL chapters)"; \
	VTOLBOOK_PARAMS=$(OTHER_VEHICLE) $(BIN)/pytest -n $(PYTEST_WORKERS) --no-rerun-check $(VTOL_CHAPTERS) || status=1; \
	exit $$status

# Debian's chromium for the browser tests (and book-check/demo-check), when it is missing.
# apt-get needs root (as in CI); otherwise it says what to run.
browser:
	@if [ -x $(CHROMIUM) ]; then echo "browser: $(CHROMIUM) is installed"; \
	elif [ "$$(id -u)" = 0 ]; then \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	else echo "browser: $(CHROMIUM) is missing; as root: apt-get install -y chromium" >&2; exit 1; fi

# The book: Sphinx with myst-nb and sphinx-book-theme (configured in book/conf.py) reads the
# chapters, executes each one (a cell that raises fails the build), and writes
# _build/html/index.html with one page per chapter. Full animations: VTOLBOOK_TESTING is unset.
# Sphinx reads its sources from $(BOOK_SRC): book/index.md and copies of the chapters, made with
# cp -p (so an unchanged chapter keeps its time stamp and is not re-executed) and pruned of
# chapters that no longer exist; no symlink, so a checkout without symlinks builds too. The
# configuration stays in book/ (-c book). Sphinx is incremental: it re-runs a chapter only when
# the chapter, a vtolbook/ module or VTOLBOOK_PARAMS changed since the last build, so `make book`
# always calls it. -j auto: two chapters at once on two cores; -T: a failed cell's traceback is
# printed, not just its file.
BOOK_SRC := _build/book-src
book: $(BOOK_INSTALLED)
	@mkdir -p $(BOOK_SRC)/notebooks
	@cp -p book/index.md $(BOOK_SRC)/index.md
	@for f in $(BOOK_SRC)/notebooks/*.md; do \
	  [ -e "notebooks/$${f##*/}" ] || rm -f "$$f"; done
	@cp -p notebooks/[0-9][0-9]-*.md $(BOOK_SRC)/notebooks/
	$(BIN)/sphinx-build -b html -c book -j auto -T $(SPHINXOPTS) $(BOOK_SRC) _build/html
	@echo "book: _build/html/index.html"

$(BOOK_INSTALLED): pyproject.toml $(INSTALLED)
	$(BIN)/pip install -e '.[book]'
	touch $@

# Mutation testing (not part of `make test`): mutmut mutates the core modules listed under
# [tool.mutmut] in pyproject.toml, runs the unit tests that reach each mutant, then prints
# the score per module and every survivor not explained in tests/mutation/equivalent.md.
# Fails when one survives unexplained or the score is under 90 %. Results stay in mutants/;
# a second run only retests what changed. Report only: $(BIN)/python tests/mutation/run.py --report
mutation: $(MUTATION_INSTALLED)
	$(BIN)/python tests/mutation/run.py --max-children $(MUTATION_WORKERS)

$(MUTATION_INSTALLED): pyproject.toml $(INSTALLED)
	$(BIN)/pip install -e '.[mutation]'
	touch $@

# Without CH: the list of chapters (the standard library only, before any .venv exists).
demo:
ifeq ($(strip $(CH)),)
	@$(PYTHON) -m demo.serve
else
	@$(MAKE) --no-print-directory $(DEMO_INSTALLED)
	$(BIN)/python -m demo.serve $(CH) $(DEMO_ARGS)
endif

$(DEMO_INSTALLED): pyproject.toml $(INSTALLED)
	$(BIN)/pip install -e '.[demo]'
	touch $@

$(CHECK_INSTALLED): pyproject.toml $(INSTALLED)
	$(BIN)/pip install -e '.[check]'
	@test -x $(CHROMIUM) || { echo "error: $(CHROMIUM) is missing: apt-get install -y chromium" >&2; exit 1; }
	touch $@

# After `make book`: every page of _build/html in headless Chromium with every request to
# another host blocked; fails on raw TeX, a figure that did not load, or any failed request.
book-check: $(CHECK_INSTALLED)
	$(BIN)/python -m demo.browser book _build/html --chromium $(CHROMIUM)

# The demo of chapter CH (default 05) served headless and checked the same way, plus its
# token (a request without it is refused) and its callouts; prints the time to first page.
demo-check: $(CHECK_INSTALLED) $(DEMO_INSTALLED)
	$(BIN)/python -m demo.browser demo $(or $(CH),05) --chromium $(CHROMIUM)

clean:
	rm -rf $(VENV) _build mutants .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
	find . -name .ipynb_checkpoints -type d -prune -exec rm -rf {} +
