"""Drive JupyterLab in headless Chromium: start a server, run a chapter, time its sliders.

Shared by the browser tests (``tests/browser/test_*.py``) and the latency benchmark
(``benchmarks/slider_browser.py``). Needs Playwright (pip, in the ``dev`` extra) and
Debian's Chromium (``make browser``); Playwright's own browser download is never used.

* :class:`LabServer` runs ``jupyter lab`` on 127.0.0.1 with a random token, in this
  environment, with fresh Jupyter/IPython/matplotlib settings (nothing of the user's), and
  with ``expose_app_in_browser`` so that a page can run all cells through
  ``window.jupyterapp``.
* :func:`open_notebook`, :func:`run_all`, :func:`error_outputs`: open a chapter as a
  notebook, run it, list what went wrong.
* :func:`press_latencies` and :func:`hold_key` time a slider in the page itself: from the
  key event's timestamp to the first animation frame after the panel's new image has been
  decoded, i.e. the frame that puts the new figure on screen. No polling from Python.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shlex
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

CHROMIUM = Path(os.environ.get("VTOLBOOK_CHROMIUM", "/usr/bin/chromium"))
ROOT = Path(__file__).resolve().parents[2]
#: Variables through which a user's setup would reach the server and its kernels.
LEAKY_ENV_VARS = ("JUPYTER_PATH", "JUPYTER_CONFIG_PATH", "JUPYTER_PLATFORM_DIRS",
                  "JUPYTER_PREFER_ENV_PATH", "JUPYTER_NO_CONFIG", "PYTHONSTARTUP",
                  "JUPYTER_TOKEN", "JUPYTER_RUNTIME_DIR")


def chromium_available() -> bool:
    """Tell whether Debian's Chromium and Playwright are installed."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return False
    return CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)


def require_browser() -> None:
    """In a test: skip it (or, with ``CI=true``, fail it) when Chromium or Playwright is missing."""
    import pytest

    if chromium_available():
        return
    reason = (f"browser tests need Playwright and {CHROMIUM}: "
              "run `make browser` (installs Debian's chromium)")
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


def free_port() -> int:
    """Return a TCP port on 127.0.0.1 that is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def isolated_env(scratch: Path, extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment without the user's Jupyter/IPython/matplotlib setup."""
    env = {k: v for k, v in os.environ.items() if k not in LEAKY_ENV_VARS}
    for var, sub in (("JUPYTER_CONFIG_DIR", "jupyter-config"), ("JUPYTER_DATA_DIR", "jupyter-data"),
                     ("JUPYTER_RUNTIME_DIR", "jupyter-runtime"), ("IPYTHONDIR", "ipython"),
                     ("MPLCONFIGDIR", "matplotlib")):
        (scratch / sub).mkdir(parents=True, exist_ok=True)
        env[var] = str(scratch / sub)
    env.pop("MPLBACKEND", None)  # the kernels' own default: the inline backend
    env.pop("VTOLBOOK_TESTING", None)
    env.update(extra or {})
    return env


def make_lab_command(lab_args: str = "") -> list[str]:
    """The command line ``make lab LAB_ARGS=...`` runs (read with ``make -n``)."""
    out = subprocess.run(["make", "-n", "-s", "lab", f"LAB_ARGS={lab_args}"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    commands = out.replace("\\\n", " ").splitlines()     # join continued lines
    labs = [c for c in commands if re.search(r"jupyter(-lab)?\s+lab\b", c)]
    if not labs:
        raise RuntimeError(f"`make -n lab` printed no jupyter lab command:\n{out}")
    cmd = shlex.split(labs[-1])
    if not os.path.isabs(cmd[0]) and "/" in cmd[0]:
        cmd[0] = str(ROOT / cmd[0])     # .venv/bin/jupyter, wherever the server runs
    return cmd


class LabServer:
    """``make lab``'s server on 127.0.0.1 with a token, serving ``root_dir``; a context manager.

    The command is the one ``make lab`` runs (its configuration, binding and
    authentication), with a free port, a random token, ``root_dir`` and
    ``expose_app_in_browser`` added.

    Parameters
    ----------
    root_dir : path
        The folder the server shows (``notebooks/`` for the chapters).
    env : dict, optional
        Extra environment variables for the server and its kernels (``VTOLBOOK_PARAMS``).
    startup_s : float, optional
        How long to wait for the server to answer.
    """

    def __init__(self, root_dir: Path | str, env: dict[str, str] | None = None,
                 startup_s: float = 90.0):
        self.root_dir = Path(root_dir)
        self.port = free_port()
        self.token = secrets.token_hex(24)
        self.base = f"http://127.0.0.1:{self.port}"
        self._scratch = Path(tempfile.mkdtemp(prefix="vtolbook-lab-"))
        self._env = isolated_env(self._scratch, env)
        self._startup_s = startup_s
        self._proc: subprocess.Popen | None = None
        self.log_path = self._scratch / "server.log"

    def command(self) -> list[str]:
        """The server's command line: ``make lab``'s, with this server's folder, port and token."""
        cmd = make_lab_command(" ".join([
            "--no-browser", f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
            f"--IdentityProvider.token={self.token}", "--LabApp.expose_app_in_browser=True",
            "--LabApp.news_url=",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]))
        # (traitlets refuses a setting given twice)
        cmd = [arg for arg in cmd if not arg.startswith("--ServerApp.root_dir=")]
        return [*cmd, f"--ServerApp.root_dir={self.root_dir}"]

    def __enter__(self) -> LabServer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        """Start the server and wait until its API answers with the token."""
        log = self.log_path.open("wb")
        self._proc = subprocess.Popen(self.command(), cwd=self.root_dir, env=self._env,
                                      stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + self._startup_s
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited with {self._proc.returncode}:\n"
                                   + self.log_path.read_text(errors="replace")[-3000:])
            if self.status(token=True) == 200:
                return
            time.sleep(0.3)
        self.stop()
        raise RuntimeError(f"jupyter lab did not answer within {self._startup_s} s")

    def status(self, path: str = "/api/status", token: bool = True, method: str = "GET",
               headers: dict[str, str] | None = None, data: bytes | None = None) -> int:
        """HTTP status of a request to the server (with or without the token)."""
        url = self.base + path
        if token:
            url += ("&" if "?" in url else "?") + f"token={self.token}"
        req = urllib.request.Request(url, method=method, headers=headers or {}, data=data)
        try:
            with urllib.request.urlopen(req, timeout=10) as resp:
                return resp.status
        except urllib.error.HTTPError as err:
            return err.code
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            return 0

    def url(self, path: str) -> str:
        """URL of a page of the server, with the token."""
        sep = "&" if "?" in path else "?"
        return f"{self.base}{path}{sep}token={self.token}"

    def stop(self) -> None:
        """Stop the server (and with it its kernels) and remove its scratch folder."""
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._proc = None
        shutil.rmtree(self._scratch, ignore_errors=True)


def launch_chromium(playwright):
    """Headless Debian Chromium (never a browser Playwright downloads)."""
    if not CHROMIUM.is_file():
        raise FileNotFoundError(f"{CHROMIUM} is missing: run `make browser`")
    return playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                                      args=["--no-sandbox", "--disable-gpu"])


class PageLog:
    """Console errors and uncaught exceptions of a page, collected as they happen."""

    #: Console errors that say nothing about the book (JupyterLab probing optional services).
    IGNORED = ("favicon", "Failed to load resource: the server responded with a status of 404")

    def __init__(self, page):
        self.errors: list[str] = []
        #: Requests to any host but this machine's loopback (the book needs none).
        self.remote: list[str] = []
        page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))
        page.on("console", self._console)
        page.on("request", self._request)

    def _request(self, request) -> None:
        from urllib.parse import urlsplit

        parts = urlsplit(request.url)
        if parts.scheme in ("http", "https", "ws", "wss") and parts.hostname not in (
                "127.0.0.1", "localhost", "::1"):
            self.remote.append(request.url)

    def _console(self, msg) -> None:
        if msg.type == "error" and not any(s in msg.text for s in self.IGNORED):
            self.errors.append(f"console: {msg.text}")


def open_notebook(page, server: LabServer, path: str, timeout_s: float = 120.0) -> None:
    """Open ``path`` (relative to the server's root) in a fresh JupyterLab workspace."""
    workspace = f"w{secrets.token_hex(4)}"
    page.goto(server.url(f"/lab/workspaces/{workspace}/tree/{path}") + "&reset",
              timeout=timeout_s * 1000)
    page.wait_for_selector(".jp-NotebookPanel .jp-Cell", timeout=timeout_s * 1000)
    wait_kernel_idle(page, timeout_s)


def wait_kernel_idle(page, timeout_s: float = 120.0) -> None:
    """Wait until the current notebook's kernel is started and idle."""
    page.wait_for_function(
        """() => { const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
                   const k = w && w.sessionContext && w.sessionContext.session
                             && w.sessionContext.session.kernel;
                   return k && k.status === 'idle'; }""", timeout=timeout_s * 1000,
        polling=200)


_CELL_STATE = """() => {
  const w = window.jupyterapp.shell.currentWidget;
  const cells = w.content.widgets.filter(c => c.model.type === 'code');
  const busy = cells.filter(c => c.promptNode && c.promptNode.textContent.includes('*')).length;
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  return {n: cells.length, done: cells.filter(c => c.model.executionCount !== null).length,
          busy: busy, idle: !!k && k.status === 'idle'};
}"""


def run_all(page, timeout_s: float = 300.0, quiet_s: float = 3.0) -> float:
    """Run every cell of the current notebook; return the time it took (s).

    Returns once every code cell has an execution count and the kernel is idle, or once the
    kernel has been idle with no cell queued for ``quiet_s`` (JupyterLab stops running the
    cells after one that raised): check :func:`error_outputs` and :func:`cells_not_run`.
    """
    t0 = time.monotonic()
    page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
    deadline = t0 + timeout_s
    quiet_since = None
    while time.monotonic() < deadline:
        time.sleep(0.25)
        state = page.evaluate(_CELL_STATE)
        settled = state["busy"] == 0 and state["idle"]
        if settled and state["done"] == state["n"]:
            return time.monotonic() - t0
        if settled and time.monotonic() - t0 > quiet_s:
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since >= quiet_s:
                return time.monotonic() - t0
        else:
            quiet_since = None
    raise TimeoutError(f"run all did not finish in {timeout_s} s: {state}")


def wait_cells_rendered(page, timeout_s: float = 60.0) -> float:
    """Wait until JupyterLab has rendered every cell of the current notebook; return the wait (s).

    In its "defer" windowing mode JupyterLab first shows placeholders for the cells below
    the screen and renders them one by one when the page is idle, for a while after "Run
    All" has finished (seconds for a long chapter). A slider timed meanwhile shares the
    page's main thread with that rendering. JupyterLab 4.7's default mode,
    "contentVisibility", makes no placeholders: then this returns at once. Returns after
    ``timeout_s`` regardless.
    """
    t0 = time.monotonic()
    try:
        page.wait_for_function(
            """() => window.jupyterapp.shell.currentWidget.content.widgets.every(
                   c => !(typeof c.isPlaceholder === 'function' && c.isPlaceholder()))""",
            timeout=timeout_s * 1000, polling=250)
    except Exception:  # noqa: BLE001 - a timeout: time the slider anyway
        pass
    return time.monotonic() - t0


def cells_not_run(page) -> list[str]:
    """First lines of the code cells that have no execution count."""
    return page.evaluate("""() => window.jupyterapp.shell.currentWidget.content.widgets
        .filter(c => c.model.type === 'code' && c.model.executionCount === null)
        .map(c => c.model.sharedModel.source.split('\\n')[0].slice(0, 100))""")


def error_outputs(page) -> list[str]:
    """Texts of the error and stderr outputs in the current notebook (and in panels).

    (JupyterLab renders a traceback as a stderr output.)
    """
    return page.evaluate("""() => [...document.querySelectorAll(
        '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.error"],' +
        '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]')]
        .map(e => e.textContent.slice(0, 500))""")


# --------------------------------------------------------------------- timing in the page

#: Installed once per page: per panel root, an "armed" measurement that resolves with the
#: time from the last key event to the frame after the panel's image changed and decoded.
_TIMER_JS = """() => {
  if (window.__vb) return;
  const vb = window.__vb = {lastKey: null, changes: []};
  document.addEventListener('keydown', e => { vb.lastKey = e.timeStamp; }, true);
  vb.roots = () => [...document.querySelectorAll('.vtolbook-panel, .widget-interact')];
  vb.image = root => root.querySelector('img');
  vb.sig = img => img ? img.src : null;
  vb.watch = (i) => {
    if (vb.observer) vb.observer.disconnect();
    const root = vb.roots()[i];
    let img = vb.image(root), sig = vb.sig(img);
    vb.changes = [];
    vb.lastMove = null;
    vb.observer = new MutationObserver(records => {
      if (records.some(r => r.attributeName === 'aria-valuenow')) vb.lastMove = performance.now();
      const now = vb.image(root), s = vb.sig(now);
      if (now === img && s === sig) return;
      img = now; sig = s;
      const key = vb.lastKey;
      const done = () => requestAnimationFrame(() =>
          vb.changes.push({key: key, shown: performance.now()}));
      (now && now.decode ? now.decode() : Promise.resolve()).then(done, done);
    });
    vb.observer.observe(root, {subtree: true, childList: true, attributes: true,
                               attributeFilter: ['src', 'aria-valuenow']});
  };
}"""


def panel_roots(page, at_least: int = 0, timeout_s: float = 120.0) -> int:
    """Number of slider panels on the page (vtolbook panels or ``interact`` boxes).

    With ``at_least``, first wait up to ``timeout_s`` until that many are on the page: the
    widget manager draws a panel after the kernel went idle (seconds later on a loaded
    machine), and raises ``TimeoutError`` saying how many there were if they do not come.
    """
    page.evaluate(_TIMER_JS)
    count = "() => window.__vb.roots().length"
    deadline = time.monotonic() + timeout_s
    while (n := page.evaluate(count)) < at_least:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{n} slider panel(s) on the page after {timeout_s:g} s; "
                               f"expected at least {at_least} (the widgets did not render)")
        time.sleep(0.2)
    return n


#: Scroll a panel into view (the whole panel if it fits the window, else its figure: what the
#: reader watches while moving a slider), then focus a slider handle without scrolling again.
_FOCUS_JS = """([i, j]) => {
  const root = window.__vb.roots()[i];
  const handle = root.querySelectorAll('.noUi-handle')[j];
  const img = window.__vb.image(root);
  const fits = root.getBoundingClientRect().height <= window.innerHeight;
  (fits || !img ? root : img).scrollIntoView({block: 'nearest'});
  handle.focus({preventScroll: true});
}"""


def focus_slider(page, panel: int, slider: int = 0) -> str:
    """Focus a panel's slider handle, with its figure on screen; return the arrow key to press.

    The panel is scrolled into view first (its figure, if the whole panel does not fit): a
    handle scrolled into view on its own can leave the figure below the window, and a figure
    off screen is cheaper for the browser to change than the one a reader watches. The key
    is the arrow towards the farther end of the slider.
    """
    page.evaluate(_TIMER_JS)
    handle = page.locator(".vtolbook-panel, .widget-interact").nth(panel).locator(
        ".noUi-handle").nth(slider)
    handle.wait_for(state="attached")
    page.evaluate(_FOCUS_JS, [panel, slider])
    low, now, top = (float(handle.get_attribute(a))
                     for a in ("aria-valuemin", "aria-valuenow", "aria-valuemax"))
    return "ArrowLeft" if now - low > top - now else "ArrowRight"


#: What a key press on a slider depends on: where the focus is, the slider's value, the kernel.
_STATE_JS = """([i, j]) => {
  const root = window.__vb.roots()[i], a = document.activeElement;
  const handle = root.querySelectorAll('.noUi-handle')[j];
  // JupyterLab's notebook, if this is JupyterLab (the demo's Voila page has none)
  const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  const s = w && w.sessionContext && w.sessionContext.session;
  return {focus: a ? `${a.tagName}.${[...a.classList].join('.')}` : null,
          focusOnHandle: a === handle, value: handle.getAttribute('aria-valuenow'),
          min: handle.getAttribute('aria-valuemin'), max: handle.getAttribute('aria-valuemax'),
          rootAttached: root.isConnected, roots: window.__vb.roots().length,
          kernel: s && s.kernel ? s.kernel.status : null,
          mode: w && w.content ? w.content.mode : null};
}"""


def press_latencies(page, panel: int, presses: int = 15, pause_s: float = 0.25,
                    slider: int = 0, timeout_s: float = 10.0) -> list[float]:
    """Press an arrow key on a panel's slider ``presses`` times; each latency in ms.

    Each latency runs from the key event's timestamp to the animation frame after the
    panel's new image was decoded. Between presses the page rests ``pause_s``. The key is
    the arrow towards the slider's farther end, and the other arrow once the slider is at
    the end (a slider a few steps long takes any number of presses).
    """
    key = focus_slider(page, panel, slider)
    page.evaluate("i => window.__vb.watch(i)", panel)
    time.sleep(0.3)
    latencies = []
    for _ in range(presses):
        page.evaluate("() => { window.__vb.changes = []; }")
        before = page.evaluate(_STATE_JS, [panel, slider])
        now, low, top = (float(before[k]) for k in ("value", "min", "max"))
        if (now >= top) if key == "ArrowRight" else (now <= low):
            # at the end it moves towards: the key would not move the slider (chapter 10's
            # k_I is 8 steps from its end, and 15 presses were asked for)
            key = "ArrowLeft" if key == "ArrowRight" else "ArrowRight"
        page.keyboard.press(key)
        try:
            page.wait_for_function("() => window.__vb.changes.length > 0",
                                   timeout=timeout_s * 1000, polling="raf")
        except Exception as exc:  # noqa: BLE001 - say what the page looked like
            after = page.evaluate(_STATE_JS, [panel, slider])
            raise TimeoutError(f"no new figure {timeout_s:g} s after pressing {key} on panel "
                               f"{panel}'s slider {slider}: before the press {before}, "
                               f"after {after}") from exc
        change = page.evaluate("() => window.__vb.changes[0]")
        latencies.append(change["shown"] - change["key"])
        time.sleep(pause_s)
    return latencies


def hold_key(page, panel: int, hold_s: float = 2.0, rate_hz: float = 30.0, slider: int = 0,
             settle_s: float = 3.0) -> dict:
    """Hold an arrow key on a slider (auto-repeat at ``rate_hz``) and see the figure follow.

    Returns the number of key events, the number of new figures shown, and the lag from
    the last key event that moved the slider to the last new figure (ms): with a backlog
    the lag grows with the number of presses, with coalescing it stays within about one
    redraw.
    """
    key = focus_slider(page, panel, slider)
    page.evaluate("i => window.__vb.watch(i)", panel)
    time.sleep(0.3)
    n = int(hold_s * rate_hz)
    t_next = time.perf_counter()
    for _ in range(n):
        page.keyboard.down(key)           # repeated down events: auto-repeat
        t_next += 1.0 / rate_hz
        time.sleep(max(0.0, t_next - time.perf_counter()))
    page.keyboard.up(key)
    time.sleep(settle_s)
    last_move, changes = page.evaluate("() => [window.__vb.lastMove, window.__vb.changes]")
    shown = [c["shown"] for c in changes]
    lag = (max(shown) - last_move) if (shown and last_move is not None) else None
    return {"keys": n, "figures": len(shown), "lag_ms": lag,
            "still_changing": lag is not None and lag > 1000 * (settle_s - 0.5)}


def slider_value(page, panel: int, slider: int = 0) -> float:
    """The value a panel's slider shows in its readout (as its readout format prints it)."""
    readout = page.locator(".vtolbook-panel, .widget-interact").nth(panel).locator(
        ".widget-readout").nth(slider)
    return float(readout.text_content())


def dump(obj) -> str:
    """JSON, for messages."""
    return json.dumps(obj, indent=1, default=str)
