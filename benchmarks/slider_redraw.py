"""Cost of one slider redraw: persistent figure + ``show_png`` against a new figure per move.

A slider panel redraws on every move, so its draw function must be fast. This measures
one redraw of a typical panel (a 3 s open-loop simulation, two axes) done two ways:

* baseline -- what one writes first: a new ``plt.subplots`` figure per move, shown the
  way the inline backend shows it (``print_figure`` with a tight bounding box);
* ``vtolbook.widgets.show_png`` pattern -- the figure is built once, the draw function
  only replaces the lines' data and renders one PNG at a fixed size.

Both produce the PNG bytes a notebook would receive (the display call itself is left
out). Run: ``.venv/bin/python benchmarks/slider_redraw.py``; exits with status 1 if the
pattern is not faster than the baseline or takes more than 0.1 s.
"""

from __future__ import annotations

import io
import sys
import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from IPython.core.pylabtools import print_figure  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vtolbook import VTOLParams, simulate  # noqa: E402

BUDGET_S = 0.1


def run(p, delta_f):
    f_l, f_r = p.hover_rotor_forces
    return simulate(p, lambda t, x: (f_l - delta_f / 2, f_r + delta_f / 2) if t < 0.5
                    else (f_l, f_r), 3.0)


def baseline(p, delta_f) -> bytes:
    res = run(p, delta_f)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
    ax1.plot(res.state("z"), res.state("h"))
    ax2.plot(res.t, np.degrees(res.state("theta")))
    ax1.set(xlabel="z (m)", ylabel="h (m)")
    ax2.set(xlabel="t (s)", ylabel="theta (deg)")
    png = print_figure(fig, "png", bbox_inches="tight")
    plt.close(fig)
    return png


def make_persistent(p):
    fig = Figure(figsize=(9, 3.5))
    ax1, ax2 = fig.subplots(1, 2)
    path, = ax1.plot([], [])
    pitch, = ax2.plot([], [])
    ax1.set(xlabel="z (m)", ylabel="h (m)")
    ax2.set(xlabel="t (s)", ylabel="theta (deg)")

    def draw(delta_f) -> bytes:
        res = run(p, delta_f)
        path.set_data(res.state("z"), res.state("h"))
        pitch.set_data(res.t, np.degrees(res.state("theta")))
        for ax in (ax1, ax2):
            ax.relim()
            ax.autoscale_view()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=80)  # what vtolbook.widgets.show_png renders
        return buf.getvalue()

    return draw


def median_time(fn, values) -> float:
    times = []
    for v in values:
        t0 = time.perf_counter()
        fn(v)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> int:
    p = VTOLParams.controlbook()
    values = np.linspace(-2.0, 2.0, 15)
    draw = make_persistent(p)
    baseline(p, 0.0)
    draw(0.0)  # warm up both
    t_base = median_time(lambda v: baseline(p, v), values)
    t_fast = median_time(draw, values)
    print(f"one slider redraw (3 s simulation + two axes), median of {len(values)}")
    print(f"  new figure per move (inline style) : {1e3 * t_base:6.1f} ms")
    print(f"  persistent figure + show_png       : {1e3 * t_fast:6.1f} ms")
    print(f"  ratio                              : {t_base / t_fast:6.1f}x  "
          f"(budget {1e3 * BUDGET_S:g} ms)")
    return 0 if (t_fast < t_base and t_fast <= BUDGET_S) else 1


if __name__ == "__main__":
    sys.exit(main())
