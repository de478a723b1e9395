"""Speed of ``vtolbook.animation.animate`` against plain ``FuncAnimation.to_jshtml``.

Both turn the same 20 s closed-loop flight (2001 samples) into an HTML/JavaScript player
with the same frames (``frame_indices`` default: at most 150), the same figure size and
resolution. The baseline is the first thing one would write: draw the vehicle with
``draw_vehicle``, let ``FuncAnimation`` call ``update`` per frame, and ``to_jshtml()``,
which redraws the whole figure (axes, ticks, grid) for every frame. ``animate`` renders
the static axes once as a pixel background. Target: a 20 s run in a few seconds, and
faster than the baseline.

Run: ``.venv/bin/python benchmarks/animation_speed.py``. Exits with status 1 if
``animate`` takes more than 5 s or is not faster than the baseline.
"""

from __future__ import annotations

import sys
import time

import matplotlib

matplotlib.use("Agg")

from matplotlib.animation import FuncAnimation  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from simulate_speed import make_controller  # noqa: E402

from vtolbook import VTOLParams, simulate  # noqa: E402
from vtolbook.animation import animate, draw_vehicle, frame_indices  # noqa: E402

T_FINAL, BUDGET_S = 20.0, 5.0


def baseline(result, frames, fps=20.0, figsize=(6.0, 4.5), dpi=80.0) -> str:
    fig = Figure(figsize=figsize, dpi=dpi)
    ax = fig.subplots()
    z, h = result.state("z"), result.state("h")
    pad = 3 * result.params.d
    ax.set(xlim=(z.min() - pad, z.max() + pad), ylim=(h.min() - pad, h.max() + pad),
           aspect="equal", xlabel="z (m)", ylabel="h (m)")
    ax.grid(True)
    vehicle = draw_vehicle(ax, result.x[0], result.u[0], result.params)
    label = ax.set_title("")

    def update(k):
        i = frames[k]
        label.set_text(f"t = {result.t[i]:.2f} s")
        return vehicle.update(result.x[i], result.u[i])

    anim = FuncAnimation(fig, update, frames=len(frames), interval=1000 / fps, blit=False)
    return anim.to_jshtml()


def main() -> int:
    p = VTOLParams.controlbook()
    result = simulate(p, make_controller(p), T_FINAL)
    frames = frame_indices(result.t)
    t0 = time.perf_counter()
    html = animate(result).data
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    html_base = baseline(result, frames)
    t_base = time.perf_counter() - t0
    print(f"20 s run, {len(result.t)} samples, {len(frames)} frames")
    print(f"  FuncAnimation.to_jshtml baseline : {t_base:5.2f} s  ({len(html_base) / 1e6:.1f} MB)")
    print(f"  vtolbook.animation.animate       : {t_fast:5.2f} s  ({len(html) / 1e6:.1f} MB)")
    print(f"  ratio                            : {t_base / t_fast:5.1f}x  (budget {BUDGET_S:g} s)")
    return 0 if (t_fast <= BUDGET_S and t_fast < t_base) else 1


if __name__ == "__main__":
    sys.exit(main())
