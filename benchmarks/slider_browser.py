"""Slider latency in a real browser: every chapter's panels, vtolbook's panel against ``interact``.

For each chapter in ``notebooks/`` that makes a slider panel (chapters 1-19; or those named
on the command line) this starts JupyterLab on 127.0.0.1 with a token, opens the chapter in
headless Debian Chromium (Playwright), runs all cells and presses an arrow key ``--presses``
times on the first slider of every panel. One latency runs from the key event's timestamp
to the animation frame after the panel's new image has been decoded: the frame that puts
the new figure on screen. It is measured in the page (no polling from Python), once
JupyterLab has rendered every cell (it renders those below the screen on idle time after
"Run All").

The baseline, in the same run: the same chapter with ``vtolbook.widgets.panel`` replaced by
the naive way, ``ipywidgets.interactive(draw, auto_display)`` (what ``@interact`` does):
the returned figure is displayed by the inline backend (full draw, tight bounding box,
default PNG) into an output area that is cleared and re-filled on every move. The floors,
also in the same run: an ``ipywidgets.Image`` swapped between two precomputed PNGs on every
move (comm round trip + decode + paint, no computation at all), sent as the panels send
their figure (a ``data:`` URL), and, for comparison, as raw bytes (which the Image view
turns into a blob URL: the panels' way until 2026-12-24).

It also holds a key down (30 key events a second for 2 s) on each chapter's first panel,
both ways, and reports how many figures were shown and how long after the last key event
the last one came: coalescing keeps that lag within about one redraw.

Goals (issue 9): median <= 50 ms for Part I panels (chapters 1-6), <= 90 ms for the design
panels of Parts II-IV (chapters 7 and later). Exits 1 if a goal is missed, 2 if Chromium or
Playwright is missing (``make browser``). Timings on a loaded machine are not the machine's:
the load average is printed with them.

A chapter that cannot be measured (an error, a panel that never renders) is reported as
such and the run goes on with the next; ``--json`` is rewritten after every chapter. Every
chapter on a quiet 2-core machine takes about 55 s with ``--no-hold`` (both notebooks run,
15 presses each way) and about 70 s with the held-key test: 17-18 and 21-22 minutes for all 19
(``--naive-presses 8`` saves about 5 s a chapter). Progress goes to stderr.

Run: ``.venv/bin/python benchmarks/slider_browser.py [05 ...] [--presses 15] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

# as the Makefile sets it for the kernels (LabServer's kernels inherit it)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jupytext
import nbformat

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "browser"))

import labdriver as lab  # noqa: E402

NAIVE_CELL = '''\
# benchmark baseline: every panel(draw, **controls) of this chapter becomes ipywidgets'
# interactive(draw, **controls) with auto_display, i.e. what @interact does
%matplotlib inline
import ipywidgets as _widgets
import vtolbook.widgets as _vw
_vw.panel = lambda draw, **controls: _widgets.interactive(draw, {"auto_display": True},
                                                          **controls)
'''

FLOOR_NOTEBOOK = '''\
import base64
import io
import ipywidgets as widgets
import numpy as np
from matplotlib.figure import Figure
from vtolbook.widgets import encode_png, FigureImage, slider

fig = Figure(figsize=(10, 3.2)); ax = fig.subplots(); ax.plot(np.sin(np.linspace(0, 9, 200)))
pngs = [FigureImage(fig).render()]
ax.plot(np.cos(np.linspace(0, 9, 200))); pngs.append(FigureImage(fig).render())
control = slider("floor", 50.0, 0.0, 100.0, 1.0)
if {as_url}:   # as a panel sends its figure
    pngs = [b"data:image/png;base64," + base64.b64encode(png) for png in pngs]
image = widgets.Image(value=pngs[0], format="url" if {as_url} else "png")
control.observe(lambda change: setattr(image, "value", pngs[int(change["new"]) % 2]), "value")
box = widgets.VBox([control, image]); box.add_class("vtolbook-panel")
box
'''


#: The floors' notebooks: whether each sends its PNGs as data: URLs (as the panels do).
FLOORS = {"floor": True, "floor-bytes": False}


#: A chapter has a slider panel if a code line calls ``panel(``.
_PANEL_CALL = re.compile(r"^[^#\n]*\bpanel\(", re.MULTILINE)


def has_panel(chapter: Path) -> bool:
    """Whether the chapter makes a slider panel (chapters 20-21, errata and notation, do not)."""
    return bool(_PANEL_CALL.search(chapter.read_text(encoding="utf-8")))


def chapter_paths(selection: list[str]) -> list[Path]:
    """The chapters to measure: those named (by number prefix), else every one with a panel."""
    chapters = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))
    if selection:
        chapters = [c for c in chapters if any(c.name.startswith(s) for s in selection)]
    return [c for c in chapters if has_panel(c)]


def prepare(root: Path, chapters: list[Path]) -> None:
    """Copy the chapters into the server's root and write their naive twins and the floor."""
    for chapter in chapters:
        shutil.copy(chapter, root / chapter.name)
        nb = jupytext.read(chapter)
        nb.cells.insert(0, nbformat.v4.new_code_cell(NAIVE_CELL))
        nbformat.write(nb, root / f"{chapter.stem}.naive.ipynb")
    for name, as_url in FLOORS.items():
        floor = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
            FLOOR_NOTEBOOK.replace("{as_url}", str(as_url)))])
        floor.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                        "language": "python"}
        nbformat.write(floor, root / f"{name}.ipynb")


def p90(values: list[float]) -> float:
    return statistics.quantiles(values, n=10, method="inclusive")[-1]


def measure_notebook(browser, server, name: str, presses: int, hold: bool) -> dict:
    """Open, run all, time every panel's first slider; shut the kernel down."""
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    log = lab.PageLog(page)
    try:
        lab.open_notebook(page, server, name)
        run_s = lab.run_all(page)
        errors = lab.error_outputs(page)
        n_panels = lab.panel_roots(page, at_least=1)  # every notebook measured has one
        # JupyterLab renders the cells below the screen on idle time after Run All (2.8 s
        # for chapter 8 at load average 11): the slider is timed on the settled page
        rendered_s = lab.wait_cells_rendered(page)
        labels = page.evaluate("""() => window.__vb.roots().map(r => {
            const l = r.querySelector('.widget-label'); return l ? l.textContent : '?'; })""")
        panels = []
        for i in range(n_panels):
            lat = lab.press_latencies(page, i, presses)
            panels.append({"label": labels[i], "median_ms": statistics.median(lat),
                           "p90_ms": p90(lat), "all_ms": [round(x, 1) for x in lat]})
        held = lab.hold_key(page, 0) if (hold and n_panels) else None
        return {"run_all_s": run_s, "rendered_s": rendered_s, "errors": errors + log.errors,
                "panels": panels, "hold": held}
    finally:
        try:
            page.evaluate("window.jupyterapp.shell.currentWidget.sessionContext.shutdown()")
        except Exception:  # noqa: BLE001 - best effort; the server stops its kernels anyway
            pass
        page.close()


def goal_ms(chapter: Path) -> float:
    return 50.0 if int(chapter.name[:2]) <= 6 else 90.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("chapters", nargs="*", help="chapter numbers (default: all)")
    parser.add_argument("--presses", type=int, default=15, help="key presses per panel")
    parser.add_argument("--naive-presses", type=int, default=None,
                        help="key presses per panel of the @interact baseline "
                             "(default: --presses)")
    parser.add_argument("--no-hold", action="store_true", help="skip the held-key test")
    parser.add_argument("--json", type=Path, help="write every measurement here")
    args = parser.parse_args()
    if args.naive_presses is None:
        args.naive_presses = args.presses
    if not lab.chromium_available():
        print("slider_browser: needs Playwright and /usr/bin/chromium (make browser)",
              file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    chapters = chapter_paths(args.chapters)
    if not chapters:
        print(f"slider_browser: no chapter with a slider panel matches {args.chapters}",
              file=sys.stderr)
        return 2
    t_start = time.monotonic()
    root = Path(tempfile.mkdtemp(prefix="vtolbook-bench-"))
    results: dict = {"load_before": os.getloadavg(), "chapters": {}}
    prepare(root, chapters)
    failed = False
    try:
        with lab.LabServer(root) as server, sync_playwright() as pw:
            browser = lab.launch_chromium(pw)
            for name in FLOORS:
                results[name] = measure_notebook(browser, server, f"{name}.ipynb",
                                                 args.presses, hold=False)
            for n, chapter in enumerate(chapters, 1):
                entry = results["chapters"][chapter.name] = {"goal_ms": goal_ms(chapter)}
                for way, name, presses in (
                        ("panel", chapter.name, args.presses),
                        ("interact", f"{chapter.stem}.naive.ipynb", args.naive_presses)):
                    try:
                        entry[way] = measure_notebook(browser, server, name, presses,
                                                      hold=not args.no_hold)
                    except Exception as exc:  # noqa: BLE001 - one chapter must not end the run
                        entry[way] = {"failed": f"{type(exc).__name__}: {exc}"[:500]}
                print(f"[{time.monotonic() - t_start:6.0f} s] {n}/{len(chapters)} {chapter.name} "
                      f"(load {os.getloadavg()[0]:.1f})", file=sys.stderr, flush=True)
                if args.json:   # what is measured so far survives a run cut short
                    args.json.write_text(json.dumps(results, indent=1))
            browser.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    results["load_after"] = os.getloadavg()
    results["elapsed_s"] = time.monotonic() - t_start

    floor = results["floor"]["panels"][0]
    print(f"slider latency, key press -> new figure on screen, {args.presses} presses per "
          f"panel (load average {results['load_before'][0]:.1f} before, "
          f"{results['load_after'][0]:.1f} after, {os.cpu_count()} cores; "
          f"{len(chapters)} chapters in {results['elapsed_s'] / 60:.1f} min)")
    raw = results["floor-bytes"]["panels"][0]
    print(f"floor (Image widget, precomputed PNG as a data: URL): median "
          f"{floor['median_ms']:.0f} ms, p90 {floor['p90_ms']:.0f} ms; as raw bytes (blob URL): "
          f"median {raw['median_ms']:.0f} ms, p90 {raw['p90_ms']:.0f} ms")
    print(f"{'chapter':28s} {'panel (first slider)':28s} {'median':>7s} {'p90':>6s}  "
          f"{'interact':>8s} {'p90':>6s}  {'ratio':>5s}  goal")
    for name, res in results["chapters"].items():
        fast, naive = res["panel"], res["interact"]
        for way, got in (("panel", fast), ("interact", naive)):
            if "failed" in got:
                print(f"{name}: the {way} notebook could not be measured: {got['failed']}")
                failed = True
        if "failed" in fast:
            continue
        if "failed" in naive:
            naive = {"errors": [], "panels": [], "hold": None}
        errors = list(dict.fromkeys(fast["errors"] + naive["errors"]))   # unique, in order
        if errors:
            shown = "; ".join(e.replace("\n", " ")[:160] for e in errors[:3])
            print(f"{name}: {len(errors)} distinct errors in the page: {shown}")
            failed = True
        for k, p in enumerate(fast["panels"]):
            q = naive["panels"][k] if k < len(naive["panels"]) else None
            ok = p["median_ms"] <= res["goal_ms"]
            failed |= not ok
            ratio = f"{q['median_ms'] / p['median_ms']:5.1f}" if q else "  -  "
            naive_txt = f"{q['median_ms']:8.0f} {q['p90_ms']:6.0f}" if q else f"{'-':>8s} {'-':>6s}"
            print(f"{name[:28]:28s} {p['label'][:28]:28s} {p['median_ms']:7.0f} "
                  f"{p['p90_ms']:6.0f}  {naive_txt}  {ratio}  "
                  f"{'ok' if ok else 'MISSED'} (<= {res['goal_ms']:.0f})")
        for way, got in (("panel", fast), ("interact", naive)):
            held = got["hold"]
            if held:
                print(f"{'':28s} held key, {way:8s}: {held['keys']} key events -> "
                      f"{held['figures']} figures, last one {held['lag_ms']:.0f} ms after the "
                      f"last key{' (STILL CHANGING: backlog)' if held['still_changing'] else ''}")
                failed |= way == "panel" and held["still_changing"]
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
