"""Pytest setup shared by the whole suite: the book's chapters run as notebook tests.

Each chapter ``notebooks/NN-name.md`` is a jupytext MyST-Markdown notebook. pytest collects
it as an nbval notebook: every code cell is one test item, run in order in one kernel, and
the chapter fails if a cell raises (a cell tagged ``raises-exception`` may raise); the cells
after a failed one are skipped.

* Lax semantics always (as ``--nbval-lax``): the chapters store no outputs, and widget and
  figure outputs differ from run to run, so outputs are never compared. What a chapter
  checks, it checks with ``assert`` cells.
* The kernel is this environment's Python (as ``--nbval-current-env``), whatever kernel the
  chapter's header names; ``--nbval-kernel-name`` still overrides it.
* The kernels do not see the user's Jupyter, IPython or matplotlib configuration: their
  config and data directories are fresh temporary ones, matplotlib draws with Agg, and
  ``VTOLBOOK_TESTING=1`` tells the chapters they run as a test (they may only shorten
  animations with it). ``VTOLBOOK_PARAMS`` passes through, so
  ``VTOLBOOK_PARAMS=controlbook make test`` runs the book with the BYU vehicle.

Only ``.md`` files under ``notebooks/`` that begin with a jupytext header are chapters.

Under load (a 2-core machine running other test suites) a kernel can take well over a
minute to start, and nbval's own limits (60 s to start, then 10 s for the first reply and
5 s for each output message) fail the suite at random. The chapters' kernels get
``--nbval-kernel-startup-timeout`` (pyproject.toml) to start, two attempts, and 60 s per
output message (:data:`KERNEL_START_ATTEMPTS`, :data:`OUTPUT_TIMEOUT`); a kernel that still
does not start fails the chapter with a :class:`KernelStartError` that says so.

Reproducibility: a chapter that draws random numbers (its code matches
:data:`RANDOM_NUMBERS`) gets one more test item after its cells, ``rerun gives the same
text``: the chapter is executed again in a fresh kernel and the text of every cell's output
(printed text, plain-text and LaTeX results; not figures, HTML or widgets, and with memory
addresses masked) must equal the first run's; a cell whose text legitimately varies (a
timing) carries the tag ``output-varies`` and is run but not compared. ``--no-rerun-check``
skips it (``make test``
does so for its second vehicle).

pytest loads a ``conftest.py`` only for the paths below its folder, and
``pytest notebooks/03-x.md`` never looks into ``tests/``; so ``pyproject.toml`` also loads
this module as a plugin (``-p tests.conftest``, with ``pythonpath = ["."]``). It may thus
be imported twice (as plugin and as conftest): the hooks below register the chapter
collector once, whichever copy comes first. ``tests/`` must stay a plain folder (no
``__init__.py``), or pytest refuses to register the same module twice.
"""

from __future__ import annotations

import difflib
import os
import re
import shutil
import tempfile
from collections import defaultdict
from pathlib import Path
from queue import Empty

import jupytext
import pytest
from nbval.kernel import CURRENT_ENV_KERNEL_NAME, RunningKernel
from nbval.plugin import IPyNbCell, IPyNbFile, find_comment_markers, find_metadata_tags

PLUGIN_NAME = "vtolbook-chapters"

#: How often a chapter's kernel is started before the chapter fails (a start can also fail
#: outright, e.g. on a port another kernel took in between).
KERNEL_START_ATTEMPTS = 2
#: Seconds nbval waits for each output message of a cell that has finished (nbval: 5 s),
#: and for the kernel's first replies once its process is up (nbval: 10 s and 30 s).
OUTPUT_TIMEOUT = 60.0
#: Code that draws random numbers: such a chapter is run twice (see the module docstring).
#: A chapter that draws them some other way must match one of these words.
RANDOM_NUMBERS = re.compile(
    r"\bdefault_rng\b|\bnp\.random\b|\bnumpy\.random\b|\brandom\.|\brng\b"
    r"|\.perturbed\(|\bnoise\s*="
)
#: Tag of a cell whose printed text legitimately differs between runs (a timing).
VARIES_TAG = "output-varies"
#: Output formats compared by the rerun check (figures, HTML and widget views are not).
TEXT_FORMATS = ("text/plain", "text/latex", "text/markdown")
#: Memory addresses in reprs (``<Line2D at 0x7f...>``) differ from run to run.
ADDRESS = re.compile(r"0x[0-9a-fA-F]{6,}")

#: Variables through which a user's setup would reach the test kernels.
LEAKY_ENV_VARS = (
    "JUPYTER_PATH",
    "JUPYTER_CONFIG_PATH",
    "JUPYTER_PLATFORM_DIRS",
    "JUPYTER_PREFER_ENV_PATH",
    "JUPYTER_NO_CONFIG",
    "PYTHONSTARTUP",
)


def pytest_addoption(parser: pytest.Parser) -> None:
    try:
        parser.addoption("--no-rerun-check", action="store_true", default=False,
                         help="vtolbook: do not run the chapters that draw random numbers twice")
    except ValueError:  # this module's other copy (plugin or conftest) added it already
        pass


def pytest_configure(config: pytest.Config) -> None:
    if not config.pluginmanager.has_plugin(PLUGIN_NAME):
        config.pluginmanager.register(ChapterPlugin(), PLUGIN_NAME)


def is_chapter(path: Path, rootpath: Path) -> bool:
    """Tell whether ``path`` is a chapter: a ``.md`` under ``notebooks/`` with a jupytext header."""
    if path.suffix != ".md" or (rootpath / "notebooks") not in path.parents:
        return False
    with path.open(encoding="utf-8") as text:
        if text.readline().rstrip() != "---":
            return False
        for line in text:
            if line.rstrip() == "---":
                return False
            if line.startswith("jupytext:"):
                return True
    return False


class KernelStartError(RuntimeError):
    """The Jupyter kernel for a chapter did not start (no cell of the chapter ran)."""


class PatientKernel(RunningKernel):
    """nbval's kernel, with room for a loaded machine once its process is up."""

    def __init__(self, *args, **kwargs):
        try:
            super().__init__(*args, **kwargs)
        except BaseException:
            if hasattr(self, "km"):  # the process started but never answered: end it
                self.stop()
            raise

    def _ensure_iopub_up(self):
        deadline = OUTPUT_TIMEOUT
        for _ in range(int(deadline)):
            msg_id = self.kc.kernel_info()
            try:
                self.await_reply(msg_id, timeout=deadline)
            except Empty:
                raise RuntimeError(
                    f"the kernel did not answer a kernel_info request within {deadline:g} s"
                ) from None
            try:
                self.await_idle(msg_id, 1)
            except Empty:
                continue
            return
        raise RuntimeError(f"the kernel's output channel was not up after {deadline:g} s")


def start_kernel(name: str, cwd: str, timeout: float, chapter: str) -> RunningKernel:
    """Start a kernel for a chapter, trying :data:`KERNEL_START_ATTEMPTS` times."""
    failures = []
    for attempt in range(1, KERNEL_START_ATTEMPTS + 1):
        try:
            return PatientKernel(name, cwd=cwd, startup_timeout=timeout)
        except Exception as err:  # jupyter_client raises RuntimeError, zmq its own errors
            failures.append(f"attempt {attempt}: {type(err).__name__}: {err}")
    raise KernelStartError(
        f"The Jupyter kernel for {chapter} did not start ({'; '.join(failures)}); each "
        f"attempt waited up to {timeout:g} s. No cell of this chapter ran. A heavily loaded "
        f"machine is the usual cause: run the chapter again, or give the kernel longer with "
        f"--nbval-kernel-startup-timeout=SECONDS."
    )


def text_outputs(outputs) -> list[str]:
    """The comparable text of a cell's outputs (nbval's or nbformat's output dicts)."""
    texts = []
    for out in outputs or ():
        kind = out.get("output_type")
        if kind == "stream" and out.get("name") == "stdout":
            texts.append(out.get("text", ""))
        elif kind in ("display_data", "execute_result"):
            data = out.get("data", {})
            if any(key.startswith("application/vnd.jupyter.widget") for key in data):
                continue
            texts.extend(data[key] for key in TEXT_FORMATS if key in data)
        elif kind == "error":
            texts.append(f"{out.get('ename')}: {out.get('evalue')}")
    # nbval and nbclient split printed text into stream messages differently
    joined = ADDRESS.sub("0x...", "".join(t if isinstance(t, str) else "".join(t)
                                          for t in texts))
    return joined.splitlines()


class ChapterNotebook(IPyNbFile):
    """A chapter, read by jupytext, run by nbval in lax mode on this environment's kernel."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.compare_outputs = False
        self.failed_cell: int | None = None
        #: text outputs of each code cell in this run, for the rerun check
        self.texts: dict[int, list[str]] = {}

    def setup(self):
        # nbval's setup(), with a patient kernel start and a plain message when it fails
        option = self.config.option
        name = option.nbval_kernel_name or self.nb.metadata["kernelspec"]["name"]
        self.kernel = start_kernel(name, str(self.path.parent),
                                   float(option.nbval_kernel_startup_timeout), self.path.name)
        self.setup_sanitize_files()

    def collect(self):
        # nbval's own collect() reads the file with nbformat (.ipynb only); this is the same
        # loop over code cells, on the notebook jupytext reads from the Markdown.
        self.nb = jupytext.read(self.path)
        # IPyNbFile.setup() starts the kernel the notebook names unless told otherwise.
        self.nb.metadata["kernelspec"] = {"name": CURRENT_ENV_KERNEL_NAME, "language": "python"}
        code_cells = (cell for cell in self.nb.cells if cell.cell_type == "code")
        sources: list[str] = []
        for cell_num, cell in enumerate(code_cells):
            sources.append(cell.source)
            options = defaultdict(bool, find_metadata_tags(cell.metadata))
            options.update(find_comment_markers(cell.source))
            options.setdefault("check", self.compare_outputs)
            yield ChapterCell.from_parent(
                self, name=f"Cell {cell_num}", cell_num=cell_num, cell=cell, options=options
            )
        self.n_code_cells = len(sources)
        if draws_random_numbers(sources) and not self.config.option.no_rerun_check:
            yield RerunCheck.from_parent(self, name="rerun gives the same text")


def draws_random_numbers(sources: list[str]) -> bool:
    """Whether a chapter's code draws random numbers (see :data:`RANDOM_NUMBERS`)."""
    return any(RANDOM_NUMBERS.search(source) for source in sources)


class ChapterCell(IPyNbCell):
    """One code cell of a chapter; after a failed cell, the chapter's later cells are skipped.

    (They would fail too, mostly with ``NameError``s that hide the first error.)
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.output_timeout = OUTPUT_TIMEOUT

    def runtest(self):
        if self.parent.failed_cell is not None:
            pytest.skip(f"cell {self.parent.failed_cell} of this chapter failed")
        try:
            super().runtest()
        except Exception:
            self.parent.failed_cell = self.cell_num
            raise
        self.parent.texts[self.cell_num] = text_outputs(self.test_outputs)

    def reportinfo(self):
        # nbval's "path::Cell N" shows as "00-x::md::Cell N" in pytest's verbose lines.
        return self.path, None, f"{self.path.name}, cell {self.cell_num}"


class RerunCheck(pytest.Item):
    """Run the chapter again in a fresh kernel; every cell's text must be the same.

    Catches an unseeded random generator (or anything else that changes between runs: a
    set's order, a timing) in what the chapter prints or returns. The second run sends the
    cells as nbval does (``store_history=False``), so both runs show the same outputs.
    """

    def runtest(self):
        chapter: ChapterNotebook = self.parent
        if chapter.failed_cell is not None or len(chapter.texts) < chapter.n_code_cells:
            pytest.skip("the chapter's first run did not complete")
        option = self.config.option
        name = option.nbval_kernel_name or CURRENT_ENV_KERNEL_NAME
        kernel = start_kernel(name, str(chapter.path.parent),
                              float(option.nbval_kernel_startup_timeout), chapter.path.name)
        differences = []
        try:
            code_cells = [c for c in jupytext.read(chapter.path).cells if c.cell_type == "code"]
            for num, cell in enumerate(code_cells):
                if dict(find_metadata_tags(cell.metadata)).get("skip"):
                    continue
                again = text_outputs(self.execute(kernel, num, cell))
                first = chapter.texts[num]
                if first != again and VARIES_TAG not in cell.metadata.get("tags", []):
                    diff = difflib.unified_diff(first, again, "first run", "second run",
                                                lineterm="", n=1)
                    differences.append(f"cell {num}:\n" + "\n".join(diff))
        finally:
            kernel.stop()
        if differences:
            pytest.fail(
                f"{chapter.path.name} printed different text when run again (an unseeded "
                f"random generator?):\n" + "\n".join(differences[:5]), pytrace=False)

    def execute(self, kernel: RunningKernel, num: int, cell) -> list[dict]:
        """Run one cell as nbval does (same kernel request, same messages kept)."""
        msg_id = kernel.execute_cell_input(cell.source, allow_stdin=False)
        timeout = float(self.config.option.nbval_cell_timeout)
        try:
            kernel.await_reply(msg_id, timeout=timeout)
        except Empty:
            pytest.fail(f"cell {num} did not finish within {timeout:g} s when run again",
                        pytrace=False)
        outputs = []
        while True:
            msg = kernel.get_message(stream="iopub", timeout=OUTPUT_TIMEOUT)
            if msg["parent_header"].get("msg_id") != msg_id:
                continue
            kind, content = msg["msg_type"], msg["content"]
            if kind == "status" and content["execution_state"] == "idle":
                return outputs
            if kind in ("display_data", "execute_result"):
                outputs.append({"output_type": kind, "data": content["data"]})
            elif kind == "stream":
                outputs.append({"output_type": kind, "name": content["name"],
                                "text": content["text"]})
            elif kind == "error":
                if "raises-exception" not in cell.metadata.get("tags", []):
                    pytest.fail(f"cell {num} raised {content['ename']}: {content['evalue']} "
                                f"when run again", pytrace=False)
                outputs.append({"output_type": kind, "ename": content["ename"],
                                "evalue": content["evalue"]})

    def reportinfo(self):
        return self.path, None, f"{self.path.name}, rerun gives the same text"


class ChapterPlugin:
    """Collects the chapters and gives their kernels a clean, isolated environment."""

    def __init__(self) -> None:
        self.saved_env = dict(os.environ)
        self.scratch = Path(tempfile.mkdtemp(prefix="vtolbook-pytest-"))
        for var in LEAKY_ENV_VARS:
            os.environ.pop(var, None)
        # Set before any kernel starts; kernels inherit this process's environment.
        for var, sub in [
            ("JUPYTER_CONFIG_DIR", "jupyter-config"),
            ("JUPYTER_DATA_DIR", "jupyter-data"),
            ("JUPYTER_RUNTIME_DIR", "jupyter-runtime"),
            ("IPYTHONDIR", "ipython"),
            ("MPLCONFIGDIR", "matplotlib"),
        ]:
            (self.scratch / sub).mkdir()
            os.environ[var] = str(self.scratch / sub)
        os.environ["MPLBACKEND"] = "Agg"
        os.environ["VTOLBOOK_TESTING"] = "1"

    def pytest_report_header(self, config: pytest.Config) -> str:
        vehicle = os.environ.get("VTOLBOOK_PARAMS", "(unset: the default vehicle)")
        return f"vtolbook chapters: VTOLBOOK_PARAMS={vehicle}, kernel dirs in {self.scratch}"

    def pytest_collect_file(self, file_path: Path, parent: pytest.Collector):
        if is_chapter(file_path, parent.config.rootpath):
            return ChapterNotebook.from_parent(parent, path=file_path)
        return None

    def pytest_unconfigure(self, config: pytest.Config) -> None:
        os.environ.clear()
        os.environ.update(self.saved_env)
        shutil.rmtree(self.scratch, ignore_errors=True)
