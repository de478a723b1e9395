"""Kernel-side cost of one slider move: vtolbook's panel against the naive ways, in one process.

Two parts, each comparing against baselines in the same run:

1. A typical panel (a 3 s open-loop simulation, two axes), one move redrawn four ways:

   * new figure per move, shown the way the inline backend shows it (``print_figure``
     with a tight bounding box): what one writes first;
   * figure built once, lines updated, ``fig.savefig`` (what ``show_png`` did before);
   * ``vtolbook.widgets.panel``, old form (``show_png`` inside ``draw``): full redraw, fast PNG;
   * ``vtolbook.widgets.panel``, returned figure with ``animated=True`` artists: blitting.

2. Every chapter's panels (``notebooks/NN-*.md``, or those named on the command line): the
   chapter's code runs in this process (an IPython shell, Agg, ``VTOLBOOK_TESTING=1``),
   every panel it makes is recorded, and its first slider is stepped ``--moves`` times.
   Each move is timed as the panel's change callback (draw + render + widget update); the
   same draw is also timed followed by what ``@interact`` would display (the inline
   backend's tight PNG of the returned figure, or ``show_png``'s ``savefig``). A panel
   whose timed moves were not all blits (its ``draw`` touches a static artist, so the
   figure went stale and was redrawn whole) is flagged ``FULL REDRAWS``.
   ``--all-controls`` also steps every other slider of each panel, one row per slider
   (the goal is per panel and per control; the first slider's row is unchanged).

Goals (issue 9, kernel side, quiet process): <= 10 ms per move for Part I panels
(chapters 1-6), <= 40 ms for the design panels of Parts II-IV (chapters 7 and later).
Exits 1 when a goal is missed or the blitting panel is not faster than the baselines.
Times are medians of this process's CPU time by default, which is what the wall clock
shows on a quiet machine and stays meaningful on a loaded one (``--clock wall`` for the
wall clock); the process is single-threaded, so CPU time does not overcount.

Run: ``.venv/bin/python benchmarks/slider_redraw.py [01 05 ...] [--moves 20]``
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("VTOLBOOK_TESTING", "1")
os.environ["MPLBACKEND"] = "Agg"

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the Makefile sets it for the kernels

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from IPython.core.pylabtools import print_figure  # noqa: E402
from IPython.utils.capture import capture_output  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import vtolbook.widgets as vw  # noqa: E402
from vtolbook import VTOLParams, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


#: "cpu": medians of this process's CPU time (what a quiet machine's wall clock would show:
#: on a loaded machine the wall clock also counts the time spent waiting for a core);
#: "wall": medians of the wall clock. Set by --clock.
CLOCK = {"fn": time.process_time}


def median_ms(fn, values) -> float:
    clock = CLOCK["fn"]
    times = []
    for v in values:
        t0 = clock()
        fn(v)
        times.append(clock() - t0)
    return 1e3 * statistics.median(times)


# ------------------------------------------------------------------ 1. the typical panel

def run(p, delta_f):
    f_l, f_r = p.hover_rotor_forces
    return simulate(p, lambda t, x: (f_l - delta_f / 2, f_r + delta_f / 2) if t < 0.5
                    else (f_l, f_r), 3.0)


def new_figure_per_move(p):
    def move(delta_f):
        res = run(p, delta_f)
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
        ax1.plot(res.state("z"), res.state("h"))
        ax2.plot(res.t, np.degrees(res.state("theta")))
        ax1.set(xlabel="z (m)", ylabel="h (m)")
        ax2.set(xlabel="t (s)", ylabel="theta (deg)")
        print_figure(fig, "png", bbox_inches="tight")
        plt.close(fig)
    return move


def persistent_figure(p, animated: bool):
    fig = Figure(figsize=(9, 3.5))
    ax1, ax2 = fig.subplots(1, 2)
    path, = ax1.plot([], [], animated=animated)
    pitch, = ax2.plot([], [], animated=animated)
    ax1.set(xlabel="z (m)", ylabel="h (m)", xlim=(-3, 3), ylim=(-6, 1))
    ax2.set(xlabel="t (s)", ylabel="theta (deg)", xlim=(0, 3), ylim=(-400, 400))

    def update(delta_f):
        res = run(p, delta_f)
        path.set_data(res.state("z"), res.state("h"))
        pitch.set_data(res.t, np.degrees(res.state("theta")))
    return fig, update


def typical_panel(values) -> dict[str, float]:
    p = VTOLParams.controlbook()
    out = {}
    move = new_figure_per_move(p)
    move(0.0)
    out["new figure per move, inline PNG"] = median_ms(move, values)

    fig, update = persistent_figure(p, animated=False)

    def savefig_move(v):
        update(v)
        fig.savefig(io.BytesIO(), format="png", dpi=vw.PANEL_DPI)
    savefig_move(0.0)
    out["persistent figure + savefig"] = median_ms(savefig_move, values)

    fig2, update2 = persistent_figure(p, animated=False)

    def old_form(delta_f=0.0):
        update2(delta_f)
        vw.show_png(fig2)
    box = vw.panel(old_form, delta_f=vw.slider("df", 0.0, -2.0, 2.0, 0.01))
    out["panel, show_png in draw (full redraw)"] = median_ms(
        lambda v: setattr(box.children[0].children[0], "value", v), values)

    fig3, update3 = persistent_figure(p, animated=True)

    def new_form(delta_f=0.0):
        update3(delta_f)
        return fig3
    box3 = vw.panel(new_form, delta_f=vw.slider("df", 0.0, -2.0, 2.0, 0.01))
    out["panel, returned figure, animated (blit)"] = median_ms(
        lambda v: setattr(box3.children[0].children[0], "value", v), values)
    out["  of which the 3 s simulation"] = median_ms(lambda v: run(p, v), values)
    return out


# ------------------------------------------------------------------ 2. chapters' panels

class Recorder:
    """Record every Panel a chapter makes."""

    def __init__(self):
        self.panels: list[vw.Panel] = []
        self._init = vw.Panel.__init__
        recorder = self

        def init(panel_self, *args, **kwargs):
            recorder._init(panel_self, *args, **kwargs)
            recorder.panels.append(panel_self)
        vw.Panel.__init__ = init

    def close(self):
        vw.Panel.__init__ = self._init


def run_chapter(path: Path):
    """Execute a chapter's code cells in an IPython shell in this process."""
    import jupytext
    from IPython.core.interactiveshell import InteractiveShell

    shell = InteractiveShell.instance()
    shell.reset(new_session=False)
    cwd = os.getcwd()
    os.chdir(path.parent)
    try:
        nb = jupytext.read(path)
        for cell in nb.cells:
            if cell.cell_type != "code":
                continue
            with capture_output():
                result = shell.run_cell(cell.source, silent=True)
            if not result.success and "raises-exception" not in cell.metadata.get("tags", []):
                raise RuntimeError(f"{path.name}: a cell failed: {result.error_in_exec!r}")
    finally:
        os.chdir(cwd)
    plt.close("all")


def slider_values(control, moves: int) -> list[float]:
    """``moves`` values one step apart from the control's value, bouncing off its ends."""
    lo, hi, step, v = control.min, control.max, control.step, control.value
    direction = 1 if hi - v >= v - lo else -1
    values = []
    for _ in range(moves):
        if not (lo <= v + direction * step <= hi):
            direction = -direction
        v = v + direction * step
        values.append(v)
    return values


def naive_move(panel: vw.Panel):
    """The same draw, shown as @interact would: inline tight PNG of the returned figure."""
    def move(values):
        with capture_output():
            result = panel._draw(**values)   # show_png outside a panel: savefig + display
            if isinstance(result, Figure):
                print_figure(result, "png", bbox_inches="tight")
    return move


def slider_controls(panel: vw.Panel) -> list[str]:
    """The names of a panel's sliders, in order (a panel may also hold toggles, dropdowns)."""
    return [n for n, c in panel._controls.items()
            if all(hasattr(c, a) for a in ("min", "max", "step"))]


def time_panel(panel: vw.Panel, moves: int, name: str | None = None) -> dict:
    """Time ``moves`` steps of the slider ``name`` (default: the panel's first slider)."""
    name = slider_controls(panel)[0] if name is None else name
    control = panel._controls[name]
    start = control.value
    values = slider_values(control, moves)

    def set_value(v):
        control.value = v

    def counts():
        renderers = list(panel._images.values())
        return (sum(r.blits for r in renderers), sum(r.full_draws for r in renderers))
    blits0, full0 = counts()               # the panel's first draw was a full one
    t_panel = median_ms(set_value, values)
    blits, full = counts()
    blits, full = blits - blits0, full - full0
    kwargs = [dict(panel.values(), **{name: v}) for v in values]
    naive = naive_move(panel)
    t_naive = median_ms(naive, kwargs)
    def draw_only(kw):
        with capture_output(), vw._drawing(panel):  # show_png hands the figure to the panel
            panel._draw(**kw)
    t_draw = median_ms(draw_only, kwargs)
    control.value = start
    return {"label": control.description, "panel_ms": t_panel, "naive_ms": t_naive,
            "draw_ms": t_draw, "full_draws": full,
            "blit_share": blits / (blits + full) if blits + full else float("nan")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("chapters", nargs="*", help="chapter numbers (default: all)")
    parser.add_argument("--moves", type=int, default=20)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="time by this process's CPU time (default) or the wall clock")
    parser.add_argument("--all-controls", action="store_true",
                        help="also step every other slider of each panel (one row each)")
    args = parser.parse_args()
    CLOCK["fn"] = time.process_time if args.clock == "cpu" else time.perf_counter
    failed = False
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; timed by "
          + ("this process's CPU time (the wall clock of a quiet machine; --clock wall for "
             "the wall clock)" if args.clock == "cpu" else "the wall clock"))
    print("1. one move of a typical panel (3 s simulation + two axes), median of "
          f"{args.moves}")
    values = list(np.linspace(-2.0, 2.0, args.moves))
    typical = typical_panel(values)
    for what, ms in typical.items():
        print(f"   {what:42s} {ms:7.1f} ms")
    base = typical["new figure per move, inline PNG"]
    blit = typical["panel, returned figure, animated (blit)"]
    print(f"   ratio new figure / blit: {base / blit:.1f}x")
    failed |= not blit < min(base, typical["persistent figure + savefig"])

    chapters = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))
    if args.chapters:
        chapters = [c for c in chapters if any(c.name.startswith(s) for s in args.chapters)]
    which = "every slider" if args.all_controls else "the first slider"
    print(f"\n2. every chapter's panels: one move of {which}, median of {args.moves}")
    slow_panels = 0
    print(f"   {'chapter':26s} {'first slider':28s} {'panel':>7s} {'draw':>6s} "
          f"{'blit':>5s} {'interact':>8s} {'ratio':>6s}  goal")
    for chapter in chapters:
        recorder = Recorder()
        try:
            run_chapter(chapter)
        finally:
            recorder.close()
        goal = 10.0 if int(chapter.name[:2]) <= 6 else 40.0
        for panel in recorder.panels:
            names = slider_controls(panel)
            for k, name in enumerate(names if args.all_controls else names[:1]):
                r = time_panel(panel, args.moves, name)
                ok = r["panel_ms"] <= goal
                failed |= not ok
                full_redraws = r["full_draws"] > 0
                slow_panels += full_redraws
                where = chapter.name[:26] if k == 0 else "  same panel"
                print(f"   {where:26s} {r['label'][:28]:28s} {r['panel_ms']:6.1f}  "
                      f"{r['draw_ms']:5.1f} {100 * r['blit_share']:4.0f}% {r['naive_ms']:8.1f} "
                      f"{r['naive_ms'] / r['panel_ms']:5.1f}x  {'ok' if ok else 'MISSED'} "
                      f"(<= {goal:g} ms)" + ("  FULL REDRAWS" if full_redraws else ""))
    print("   panel: the change callback (draw + render + widget update); draw: draw() alone; "
          "blit: share of the timed moves that only blitted")
    if slow_panels:
        print(f"   FULL REDRAWS: {slow_panels} panel(s) redrew the whole figure on some moves "
              "(blit < 100 %): draw() changes a static artist (a limit, a tick, set_color "
              "on an artist without animated=True, ...), see vtolbook.widgets' docstring")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
