# Conda alternative to `make .venv`: the same dependencies and lower bounds as pyproject.toml
# (runtime, dev and book), then the package itself in editable mode.
#   conda env create -f environment.yml && conda activate vtolbook
#   pytest -n auto        # the same suite as `make test`, after `ruff check vtolbook tests benchmarks`
#   jupyter lab --ip=127.0.0.1 --ServerApp.root_dir=notebooks
#   sphinx-build -b html -j auto book _build/html    # the HTML book, as `make book`
#   python -m demo.browser book _build/html           # its offline check, as `make book-check`
#   python -m demo.serve 05                           # chapter 5 as a dashboard, as `make demo CH=05`
# (`make lab` also installs jupyter/lab/settings/overrides.json into the environment; with
# conda copy it to $CONDA_PREFIX/share/jupyter/lab/settings/ so chapters open as notebooks.)
name: vtolbook
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  # runtime
  - numpy>=2.4
  - scipy>=1.17
  - sympy>=1.14
  - control>=0.10.2          # python-control
  - matplotlib>=3.11
  - pillow>=13.0             # vtolbook.widgets encodes the panels' images (JPEG option)
  - ipywidgets>=8.1.9
  - jupytext>=1.19.7
  # dev
  - pytest>=9.2
  - pytest-xdist>=3.9
  - nbval>=0.11
  - nbformat>=5.10
  - jupyterlab>=4.6.7
  - ipykernel>=7.4
  - ruff>=0.17.7
  - docutils>=0.22          # tests/test_demo.py tests book/_ext, which uses docutils
  - pip:
      # conda-forge lags behind these bounds (schemdraw 0.19, jupyterlab-myst 2.6 there);
      # isal from PyPI too, with the bound pyproject.toml tested
      - schemdraw>=0.23
      - jupyterlab-myst>=2.7
      - isal>=1.9.1              # vtolbook.widgets deflates the panels' PNGs with ISA-L
      # book (the `book` extra): only for `make book`, i.e. the sphinx-build line above;
      # from PyPI like those above, so that its bounds are the ones pyproject.toml tested
      - sphinx>=9.0.4
      - myst-nb>=1.4
      - sphinx-book-theme>=1.4
      - sphinx-design>=0.8
      - sphinx-mathjax-offline>=0.0.2
      # demo (the `demo` extra): only for `make demo`, i.e. python -m demo.serve NN
      - voila>=0.5.13
      # check (the `check` extra) and the browser tests of tests/browser (in `dev`):
      # make book-check / make demo-check (python -m demo.browser), pytest tests/browser
      - playwright>=1.66
      - -e .
