"""A chapter in JupyterLab, in headless Chromium: opens as a notebook, runs, and its slider answers.

One page for the module (opening and running a chapter is the slow part): the tests below
look at that page in order: the chapter opened as a notebook on double-click, every cell
ran without an error output, the "In the report" callouts are boxes, neither the toolbar
nor the favicon redraws when a slider move makes the kernel busy (make lab's settings), a
key press on a slider changes the figure, and no console error appeared. A last test
holds a key down on a deliberately slow panel, added to the same notebook, and checks that
the figure catches up at once when the key is released.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import labdriver
import pytest

#: The chapter opened: short to run, with a slider panel and "In the report" callouts.
CHAPTER = "05-transfer-functions.md"
#: A panel whose draw takes 100 ms, for the held-key test.
SLOW_PANEL = Path(__file__).parent / "notebooks" / "slow-panel.md"

@pytest.fixture(scope="module")
def chapter(lab_server, chromium):
    """The chapter opened by double-click in a fresh JupyterLab workspace, then run."""
    page = chromium.new_page(viewport={"width": 1400, "height": 1000})
    log = labdriver.PageLog(page)
    page.goto(lab_server.url("/lab/workspaces/browser-test") + "&reset")
    item = page.locator(".jp-DirListing-item", has_text=CHAPTER)
    item.wait_for(timeout=60_000)
    item.dblclick()
    page.wait_for_selector(".jp-NotebookPanel .jp-Cell", timeout=60_000)
    opened = page.evaluate("""() => { const w = window.jupyterapp.shell.currentWidget;
        return {title: w.title.label, notebook: w.hasClass('jp-NotebookPanel'),
                editor: !!w.node.querySelector('.jp-FileEditor')}; }""")
    labdriver.wait_kernel_idle(page)
    run_s = labdriver.run_all(page, timeout_s=240)
    yield {"page": page, "log": log, "opened": opened, "run_s": run_s}
    page.evaluate("window.jupyterapp.shell.currentWidget.sessionContext.shutdown()")
    page.close()


def test_chapter_opens_as_a_notebook_on_double_click(chapter):
    opened = chapter["opened"]
    assert opened["title"] == CHAPTER
    assert opened["notebook"] and not opened["editor"], opened


def test_every_cell_runs_without_error_output(chapter):
    page = chapter["page"]
    assert labdriver.error_outputs(page) == []
    assert labdriver.cells_not_run(page) == []


def test_in_the_report_callouts_render_as_boxes(chapter):
    page = chapter["page"]
    boxes = page.evaluate("""() => [...document.querySelectorAll('aside.in-the-report')]
        .map(b => { const s = getComputedStyle(b), r = b.getBoundingClientRect();
                    const h = b.querySelector('.myst-admonition-header');
                    return {title: h ? h.textContent.trim() : '', border: s.borderLeftWidth,
                            height: r.height, width: r.width}; })""")
    expected = (labdriver.ROOT / "notebooks" / CHAPTER).read_text().count(
        ":class: in-the-report")
    assert expected >= 1 and len(boxes) == expected, boxes
    for box in boxes:
        assert box["title"].startswith("In the report"), box
        assert box["border"] not in ("", "0px") and box["height"] > 40, box
    # and no callout left as raw MyST text in a rendered Markdown cell
    raw = page.evaluate("""() => [...document.querySelectorAll('.jp-MarkdownOutput')]
        .filter(e => e.textContent.includes(':::{admonition}')).length""")
    assert raw == 0


def test_the_kernel_busy_indicators_that_cost_a_slider_move_are_off(chapter):
    # make lab's settings (jupyter/): every move makes the kernel busy and idle again, and
    # the toolbar's execution indicator and the busy favicon redraw on both (README)
    page = chapter["page"]
    page.evaluate("""() => { window.__favicon = [];
        new MutationObserver(r => window.__favicon.push(...r.map(m => m.target.rel)))
            .observe(document.head, {subtree: true, attributes: true, attributeFilter: ['rel']});
    }""")
    labdriver.press_latencies(page, 0, presses=2, pause_s=0.2)
    got = page.evaluate("""() => { const w = window.jupyterapp.shell.currentWidget;
        const status = [...document.querySelectorAll('#jp-main-statusbar *')]
            .map(e => e.textContent).filter(t => /\\| (Idle|Busy)/.test(t));
        return {toolbar: [...w.toolbar.names()], swaps: window.__favicon,
                favicons: document.querySelectorAll('link.favicon').length,
                statusBar: status.length > 0}; }""")
    assert "kernelName" in got["toolbar"] and "executionProgress" not in got["toolbar"], got
    assert got["favicons"] >= 2 and got["swaps"] == [], got   # idle and busy icons, not swapped
    assert got["statusBar"], got    # the kernel's state is still on screen


def test_slider_key_press_changes_the_figure(chapter):
    page = chapter["page"]
    assert labdriver.panel_roots(page, at_least=1) >= 1
    before = page.evaluate("() => window.__vb.image(window.__vb.roots()[0]).src")
    value = labdriver.slider_value(page, 0)
    latencies = labdriver.press_latencies(page, 0, presses=5, pause_s=0.2)
    after = page.evaluate("() => window.__vb.image(window.__vb.roots()[0]).src")
    assert after != before and labdriver.slider_value(page, 0) != value
    assert len(latencies) == 5 and statistics.median(latencies) < 5000
    # the new image is a real picture, not a broken one
    size = page.evaluate("""() => { const i = window.__vb.image(window.__vb.roots()[0]);
        return [i.naturalWidth, i.naturalHeight]; }""")
    assert size[0] > 300 and size[1] > 100
    assert labdriver.error_outputs(page) == []


def test_no_console_error_and_no_remote_request(chapter):
    log = chapter["log"]
    assert log.errors == []
    assert log.remote == []


def run_new_cell(page, source: str, timeout_s: float = 60.0) -> None:
    """Append a code cell with ``source`` to the open notebook and run it."""
    page.evaluate("""(source) => { const app = window.jupyterapp;
        const nb = app.shell.currentWidget.content;
        nb.activeCellIndex = nb.widgets.length - 1;
        return app.commands.execute('notebook:insert-cell-below').then(() => {
            nb.activeCell.model.sharedModel.setSource(source);
            return app.commands.execute('notebook:run-cell'); }); }""", source)
    page.wait_for_function("""() => { const c = window.jupyterapp.shell.currentWidget.content;
        const cell = c.widgets[c.widgets.length - 1];
        return cell.model.executionCount !== null && cell.promptNode
               && !cell.promptNode.textContent.includes('*'); }""",
                           timeout=timeout_s * 1000, polling=200)


def last_stdout(page) -> str:
    return page.evaluate("""() => [...document.querySelectorAll(
        '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stdout"]')]
        .pop().textContent""")


def test_held_key_does_not_queue_a_backlog(chapter):
    # A panel whose draw takes 100 ms, added to the chapter's notebook: 60 key events in
    # 2 s would queue 6 s of redraws without coalescing. With it, the figure follows at
    # about one redraw per round trip and shows the final value within a few redraws.
    page, log = chapter["page"], chapter["log"]
    source = SLOW_PANEL.read_text().split("```{code-cell} ipython3\n", 1)[1].split("```")[0]
    panels = labdriver.panel_roots(page, at_least=1)
    run_new_cell(page, source)
    assert labdriver.error_outputs(page) == []
    last = labdriver.panel_roots(page, at_least=panels + 1) - 1
    start = labdriver.slider_value(page, last)
    held = labdriver.hold_key(page, last, hold_s=2.0, rate_hz=30.0, settle_s=2.0)
    end = labdriver.slider_value(page, last)
    assert end == pytest.approx(start + 0.01 * held["keys"], abs=1e-6), (start, end, held)
    assert not held["still_changing"], held
    assert held["lag_ms"] < 1000, held             # a backlog would be ~4000 ms
    assert 2 <= held["figures"] < held["keys"] / 2, held
    # the kernel drew the final value, and far fewer times than there were key events
    run_new_cell(page, 'print(len(seen), seen[-1], slow.values()["a"])')
    draws, drawn, value = last_stdout(page).split()
    assert float(drawn) == pytest.approx(end) and float(value) == pytest.approx(end)
    # (two images arriving within one frame count as one figure shown)
    assert held["figures"] <= int(draws) - 1 < held["keys"] / 2, (draws, held)
    assert log.errors == []
