"""Where a slider move's time goes in the browser: a timeline of one key press, per stage.

Opens each notebook given (chapters of ``notebooks/``, by number, or ``floor`` /
``floor-bytes`` for ``slider_browser.py``'s floors) in JupyterLab in headless Chromium, runs
it, and presses an arrow key ``--presses`` times on the first panel's first slider. For
each press it records, in the page, with one clock (the system clock:
``performance.timeOrigin + performance.now()`` in the page, the kernel's message headers'
``date``):

* ``key``: the key event's timestamp;
* ``sent``: the widget's ``comm_msg`` (update) handed to the kernel connection;
* kernel side, from the headers of the messages it sends: ``busy`` (the kernel took the
  message), ``echo`` (ipywidgets' ``echo_update``), ``image`` (the update that carries the
  new image), ``idle``;
* browser side again: ``recv`` (the image message arrived at the connection), ``src``
  (the ``<img>``'s ``src`` changed), ``loaded`` (its load event), ``decoded``
  (``img.decode()`` resolved) and ``frame`` (the next animation frame: what
  ``slider_browser.py`` counts as shown);

and prints the median of each stage's duration, the bytes of the image message and of
everything else the kernel sent per move, the kernel's own wall and CPU time per redraw,
and the CPU time per press of each process (Chromium's renderer, browser and GPU
processes, the server, the kernels): load-robust where the wall clock is not.
``--variants blob,data`` switches the panels between sending raw bytes (a blob URL in the
page) and a ``data:`` URL, interleaved in the same page (``--rounds``). ``--trace DIR``
writes a Chrome trace (CDP: input, scripts, layout, paint, image decode) per notebook
and variant of the last round and prints the CPU time per press of Chromium's threads.
The tracing itself costs time; take timings from runs without it.

Run: ``.venv/bin/python benchmarks/slider_trace.py 01 05 08 floor [--presses 15]``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "browser"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import labdriver as lab  # noqa: E402
import slider_browser  # noqa: E402

_HOOK_JS = """() => {
  const vb = window.__vb;
  if (vb.hooked) return;
  vb.hooked = true;
  const w = window.jupyterapp.shell.currentWidget;
  const kernel = w.sessionContext.session.kernel;
  const now = () => performance.timeOrigin + performance.now();
  vb.msgs = [];
  vb.keys = [];
  document.addEventListener('keydown', e => vb.keys.push(performance.timeOrigin + e.timeStamp),
                            true);
  const size = m => {
    let n = 0;
    for (const b of (m.buffers || [])) n += b.byteLength || (b.buffer && b.buffer.byteLength) || 0;
    return n + JSON.stringify(m.content).length;
  };
  // the header's date has microseconds; Date.parse keeps milliseconds
  const micro = d => parseFloat(((d.match(/\\.(\\d+)/) || ['', '0'])[1] + '000000')
                                  .slice(3, 6)) / 1000;
  kernel.anyMessage.connect((_, args) => {
    const m = args.msg, c = m.content || {};
    const data = c.data || {};
    const state = (data.state ? Object.keys(data.state) : []).concat(
        (data.buffer_paths || []).map(p => p.join('.')));
    vb.msgs.push({t: now(), dir: args.direction, type: m.header.msg_type,
                  date: Date.parse(m.header.date) + micro(m.header.date),
                  method: data.method || null, state: state,
                  exec: c.execution_state || null, bytes: size(m)});
  });
  vb.imgs = [];
  const root = vb.roots()[0];
  new MutationObserver(records => {
    for (const r of records) {
      if (r.attributeName !== 'src' || r.target.tagName !== 'IMG') continue;
      const img = r.target, t = now();
      const rec = {src: t};
      vb.imgs.push(rec);
      img.addEventListener('load', () => { rec.loaded = now();
        requestAnimationFrame(() => { rec.loadframe = now(); }); }, {once: true});
      img.decode().then(() => { rec.decoded = now();
        requestAnimationFrame(() => { rec.frame = now(); }); }, () => {});
    }
  }).observe(root, {subtree: true, attributes: true, attributeFilter: ['src']});
}"""


_KERNEL_PATCH = """
import time as _t, gc as _gc, statistics as _st
import vtolbook.widgets as _vw
if not hasattr(_vw.Panel, '_traced'):
    _vw.Panel._traced = _vw.Panel._update
    _vw.Panel._trace_log = []
    def _update(self, first, _orig=_vw.Panel._traced):
        w, c = _t.perf_counter(), _t.process_time()
        _orig(self, first)
        _vw.Panel._trace_log.append(((_t.perf_counter() - w) * 1e3, (_t.process_time() - c) * 1e3))
    _vw.Panel._update = _update
_vw.Panel._trace_log.clear()
def _panels():
    return [p for p in _gc.get_objects() if isinstance(p, _vw.Panel)]
"""

_KERNEL_REPORT = """
import json as _json
_log = _vw.Panel._trace_log
_imgs = [fi for p in _gc.get_objects() if isinstance(p, _vw.Panel) for fi in p._images.values()]
print(_json.dumps({"updates": len(_log),
    "wall_ms": _st.median(w for w, c in _log) if _log else None,
    "cpu_ms": _st.median(c for w, c in _log) if _log else None,
    "images": [(fi.size, fi.full_draws, fi.blits) for fi in _imgs if fi._size]}))
"""

_EXEC_JS = """code => new Promise(resolve => {
  const k = window.jupyterapp.shell.currentWidget.sessionContext.session.kernel;
  const f = k.requestExecute({code: code, silent: false, store_history: false});
  let text = '';
  f.onIOPub = m => { if (m.header.msg_type === 'stream') text += m.content.text;
                     if (m.header.msg_type === 'error') text += m.content.evalue; };
  f.done.then(() => resolve(text), () => resolve(text));
})"""


def kernel_exec(page, code: str) -> str:
    return page.evaluate(_EXEC_JS, code)


#: Kernel code that switches every panel of the page to one way of sending its image.
VARIANTS = {
    "default": "",
    "blob": "for _p in _panels(): _p._transport = 'blob'",
    "data": "for _p in _panels(): _p._transport = 'data'",
}


_CELLS_JS = """() => { const cells = window.jupyterapp.shell.currentWidget.content.widgets;
  return {cells: cells.length, attached: cells.filter(c => c.isAttached).length,
          placeholders: cells.filter(c => typeof c.isPlaceholder === 'function'
                                          && c.isPlaceholder()).length}; }"""


WAIT_RENDERED = False


def timeline(page, presses: int, pause_s: float, variant: str = "default") -> list[dict]:
    print("cells before the presses:", page.evaluate(_CELLS_JS), flush=True)
    if WAIT_RENDERED:
        waited = lab.wait_cells_rendered(page)
        print(f"  after {waited:.1f} s:", page.evaluate(_CELLS_JS), flush=True)
    key = lab.focus_slider(page, 0)
    kernel_exec(page, _KERNEL_PATCH)
    print(kernel_exec(page, VARIANTS[variant]), end="")
    page.evaluate(_HOOK_JS)
    time.sleep(0.5)
    rows = []
    for i in range(presses + 1):
        page.evaluate("() => { window.__vb.msgs = []; window.__vb.imgs = []; "
                      "window.__vb.keys = []; }")
        page.keyboard.press(key)
        page.wait_for_function("() => window.__vb.imgs.some(r => r.frame)", timeout=10000,
                               polling="raf")
        time.sleep(pause_s)
        keys, msgs, imgs = page.evaluate("() => [window.__vb.keys, window.__vb.msgs, "
                                         "window.__vb.imgs]")
        if i:  # the first press after a switch is a warm-up
            rows.append(stages(keys[0], msgs, imgs[0]))
    report = kernel_exec(page, _KERNEL_REPORT)
    print("kernel:", report.strip(), flush=True)
    return rows


def stages(key: float, msgs: list[dict], img: dict) -> dict:
    sent = next(m for m in msgs if m["dir"] == "send" and m["type"] == "comm_msg")
    recv = [m for m in msgs if m["dir"] == "recv"]
    busy = next(m for m in recv if m["exec"] == "busy")
    idle = next(m for m in recv if m["exec"] == "idle")
    echo = next((m for m in recv if m["method"] == "echo_update"), None)
    image = next(m for m in recv if m["method"] == "update" and "value" in m["state"])
    other = [m for m in recv if m is not image]
    return {
        "key": key, "sent": sent["t"], "busy_k": busy["date"], "echo_k": echo and echo["date"],
        "image_k": image["date"], "idle_k": idle["date"], "recv": image["t"],
        "idle_recv": idle["t"], "src": img["src"], "decoded": img["decoded"],
        "frame": img["frame"], "loaded": img.get("loaded"), "loadframe": img.get("loadframe"),
        "image_bytes": image["bytes"],
        "other_bytes": sum(m["bytes"] for m in other),
        "other": [f"{m['type']}:{m['method'] or m['exec'] or ''}:{','.join(m['state'])}"
                  for m in other]}


SPANS = [("key -> sent (front end: key, slider, model, send)", "key", "sent"),
         ("sent -> kernel busy (websocket, server, zmq)", "sent", "busy_k"),
         ("busy -> echo_update sent", "busy_k", "echo_k"),
         ("busy -> image message made (kernel's work)", "busy_k", "image_k"),
         ("image made -> received (zmq, server, websocket)", "image_k", "recv"),
         ("received -> img src set (model, view, blob)", "recv", "src"),
         ("src -> decoded", "src", "decoded"),
         ("decoded -> next frame", "decoded", "frame"),
         ("src -> load event", "src", "loaded"),
         ("key -> frame after the load event", "key", "loadframe"),
         ("image made -> idle made", "image_k", "idle_k"),
         ("key -> frame (total)", "key", "frame")]


def summary(name: str, rows: list[dict]) -> dict:
    out = {}
    print(f"{name}: {len(rows)} presses, medians (ms)")
    for label, a, b in SPANS:
        vals = [r[b] - r[a] for r in rows if r[a] is not None and r[b] is not None]
        if vals:
            out[label] = statistics.median(vals)
            print(f"  {label:55s} {statistics.median(vals):7.1f}  "
                  f"(min {min(vals):6.1f}, max {max(vals):6.1f})")
    print(f"  image message {statistics.median(r['image_bytes'] for r in rows) / 1000:.1f} kB; "
          f"other messages {statistics.median(r['other_bytes'] for r in rows) / 1000:.1f} kB: "
          f"{rows[0]['other']}")
    return out


def remote(name: str, ev: dict) -> None:
    from urllib.parse import urlsplit

    url = ev["request"]["url"]
    host = urlsplit(url).hostname
    if host not in (None, "127.0.0.1", "localhost", "::1"):
        print(f"{name}: REMOTE request {ev.get('requestId')} {url} type {ev.get('type')} "
              f"initiator {json.dumps(ev.get('initiator'))[:1500]}", flush=True)


def thread_cpu_ms(path: Path) -> dict[str, float]:
    """CPU time (ms) per thread name in a Chrome trace: the top-level slices' thread time."""
    data = json.loads(path.read_text())
    events = data["traceEvents"] if isinstance(data, dict) else data
    names = {(e["pid"], e["tid"]): e["args"]["name"] for e in events
             if e.get("ph") == "M" and e.get("name") == "thread_name"}
    slices: dict = {}
    for e in events:
        if e.get("ph") == "X" and "tdur" in e:
            slices.setdefault((e["pid"], e["tid"]), []).append((e["ts"], e["dur"], e["tdur"]))
    cpu: dict[str, float] = {}
    for thread, spans in slices.items():
        end = -1.0
        for ts, dur, tdur in sorted(spans):
            if ts >= end:                       # not inside the previous top-level slice
                name = names.get(thread, "?")
                cpu[name] = cpu.get(name, 0.0) + tdur / 1000
                end = ts + dur
    return cpu


def process_cpu_s() -> dict[str, float]:
    """CPU seconds (user + system) of this process's descendants, by role."""
    import psutil

    roles: dict[str, float] = {}
    for proc in psutil.Process().children(recursive=True):
        try:
            cmd = " ".join(proc.cmdline())
            t = proc.cpu_times()
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        if "chrom" in cmd:
            kind = next((a.split("=", 1)[1] for a in proc.cmdline() if a.startswith("--type=")),
                        "browser")
            role = f"chromium {kind}"
        elif "ipykernel" in cmd:
            role = "kernels"
        elif "jupyter" in cmd and " lab" in cmd:
            role = "jupyter server"
        else:
            role = "other"
        roles[role] = roles.get(role, 0.0) + t.user + t.system
    return roles


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebooks", nargs="+",
                        help="chapter numbers, or 'floor' / 'floor-bytes' (slider_browser's)")
    parser.add_argument("--presses", type=int, default=15)
    parser.add_argument("--pause", type=float, default=0.3, help="rest between presses (s)")
    parser.add_argument("--rounds", type=int, default=1, help="interleaved rounds")
    parser.add_argument("--variants", default="default",
                        help=f"comma-separated, interleaved: {', '.join(VARIANTS)}")
    parser.add_argument("--trace", type=Path,
                        help="folder: a Chrome trace of each notebook and variant (last round)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--wait-rendered", action="store_true",
                        help="before the presses, wait until JupyterLab rendered every cell")
    args = parser.parse_args()
    global WAIT_RENDERED
    WAIT_RENDERED = args.wait_rendered
    if not lab.chromium_available():
        print("slider_trace: needs Playwright and Chromium (make browser)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    floors = slider_browser.FLOORS
    chapters = slider_browser.chapter_paths([n for n in args.notebooks if n not in floors])
    names = {n: (f"{n}.ipynb" if n in floors else
                 next(c.name for c in chapters if c.name.startswith(n))) for n in args.notebooks}
    root = Path(tempfile.mkdtemp(prefix="vtolbook-trace-"))
    slider_browser.prepare(root, chapters)
    results: dict = {"load_before": os.getloadavg(), "rows": {}, "cpu": {}}
    try:
        with lab.LabServer(root) as server, sync_playwright() as pw:
            browser = lab.launch_chromium(pw)
            pages = {}
            for n, name in names.items():
                page = browser.new_page(viewport={"width": 1400, "height": 1000})
                lab.PageLog(page)
                cdp = page.context.new_cdp_session(page)
                cdp.send("Network.enable")
                cdp.on("Network.requestWillBeSent", lambda ev, name=name: remote(name, ev))
                cdp.on("Network.loadingFailed", lambda ev, name=name: print(
                    f"{name}: FAILED {ev.get('errorText')} request {ev.get('requestId')}",
                    flush=True))
                lab.open_notebook(page, server, name)
                lab.run_all(page)
                lab.panel_roots(page, at_least=1)
                pages[n] = page
            variants = args.variants.split(",")
            for r in range(args.rounds):
                for (n, page), variant in ((p, v) for p in pages.items() for v in variants):
                    page.bring_to_front()
                    tracing = args.trace and r == args.rounds - 1
                    if tracing:
                        args.trace.mkdir(parents=True, exist_ok=True)
                        path = args.trace / f"{n}-{variant}.json"
                        browser.start_tracing(page=page, path=str(path), screenshots=False,
                                              categories=["devtools.timeline", "blink", "cc",
                                                          "gpu", "viz", "input", "toplevel",
                                                          "disabled-by-default-devtools.timeline"])
                    before = process_cpu_s()
                    rows = timeline(page, args.presses, args.pause, variant)
                    after = process_cpu_s()
                    label = names[n] + ("" if variant == "default" else f" [{variant}]")
                    cpu = results["cpu"].setdefault(label, {})
                    for role, t in after.items():
                        cpu[role] = cpu.get(role, 0.0) + (t - before.get(role, 0.0)) * 1000 / (
                            args.presses + 1)
                    if tracing:
                        browser.stop_tracing()
                        cpu = thread_cpu_ms(path)
                        top = sorted(cpu.items(), key=lambda kv: -kv[1])[:6]
                        print(f"browser CPU per press, {n} [{variant}]: " + ", ".join(
                            f"{k} {v / (args.presses + 1):.1f} ms" for k, v in top), flush=True)
                    results["rows"].setdefault(label, []).extend(rows)
            browser.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    results["load_after"] = os.getloadavg()
    print(f"load average {results['load_before'][0]:.1f} before, "
          f"{results['load_after'][0]:.1f} after")
    results["summary"] = {name: summary(name, rows) for name, rows in results["rows"].items()}
    print("CPU per press (ms, summed over the rounds' blocks; the kernel-exec calls included):")
    for label, cpu in results["cpu"].items():
        cpu = {k: v / args.rounds for k, v in cpu.items()}
        print(f"  {label:40s} " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(
            cpu.items(), key=lambda kv: -kv[1]) if v >= 0.5))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
