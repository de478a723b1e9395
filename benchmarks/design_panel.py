"""Speed of the design panels of Parts II-III and of flying a fleet of perturbed vehicles.

Targets (issue 5 §3, issue 6 §3), kernel side, on the 2-core machine:

* one move of a design slider panel -- new gains, a 20 s nonlinear closed-loop flight at
  dt = 0.01 s (2001 controller calls), redraw -- takes <= 40 ms; the flight alone should
  stay under 25 ms to leave room for the design and the redraw (each is printed). Four
  panels are timed: successive loop closure (the pitch rise time moves), full-state
  feedback (chapter 11: the position pole pair moves; Bass-Gura for both loops and the
  reference gains on every move) and observer-based control with sensor noise, twice (the
  observer speed moves; both gains are redesigned on every move): a generic panel, and
  chapter 13's (its poles and noise, from a wrong initial estimate, the estimate logged
  because it is drawn). The baseline is
  the naive panel: the same design and flight, drawn into a new pyplot figure that is
  rendered whole on every move (what ``interact`` with ``plt.plot`` does).
* 50 perturbed vehicles (``perturbed(0.2)``) flown 20 s each by one design: <= 1 s, with
  :func:`vtolbook.simulate_fleet` (vectorized over the vehicles); the baseline is one
  :func:`vtolbook.simulate` per vehicle.

Run: ``.venv/bin/python benchmarks/design_panel.py [--repeat N]``. Prints medians of this
process's CPU time (what a quiet machine's wall clock shows), the ratios, and the load
average; exits with status 1 if a target is missed. ``simulate_speed.py`` times each
controller kind's flight against the code before the fast paths. On a machine
loaded by other work the times are not the machine's: the script also times a yardstick,
the numpy-array RK4 loop of ``simulate_speed.py`` over 10 s (64 ms on the quiet 2-core
machine, a fifth of that script's 319 ms), and prints each figure scaled by it as well.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the Makefile sets it for the kernels

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from IPython.core.pylabtools import print_figure  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vtolbook import VTOLParams, design, models, signals, simulate, simulate_fleet  # noqa: E402
from vtolbook.controllers import ObserverFeedback, StateFeedback, SuccessiveLoopClosure  # noqa: E402
from vtolbook.widgets import FigureImage  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import simulate_speed  # noqa: E402

T_FINAL, DT = 20.0, 0.01
PANEL_BUDGET_S, FLIGHT_BUDGET_S, FLEET_BUDGET_S = 0.040, 0.025, 1.0
N_FLEET = 50
#: The yardstick's time on the quiet development machine, s (simulate_speed.py: 319 ms / 5).
#: One step of the 50-vehicle fleet below before the batch was made in place (main at
#: 6dbebcf), scaled by the yardstick, us: this script on 2026-12-14 (load 7.6, 715 us raw).
FLEET_STEP_BEFORE_SCALED_US = 181.0
YARDSTICK_QUIET_S = 0.0638

P = VTOLParams.controlbook()
REF = signals.stack(signals.square(1.0, period=20.0, offset=1.0),
                    signals.square(0.5, period=16.0, offset=1.5))


def slc_design(tr_theta: float) -> SuccessiveLoopClosure:
    gains = design.successive_loop_closure(P, tr_h=2.0, tr_theta=tr_theta, separation=7.0)
    return SuccessiveLoopClosure(P, gains, REF)


def slc_fly(ctl):
    return simulate(P, ctl, T_FINAL, dt=DT, log=False)


_LON, _LAT = models.longitudinal(P), models.lateral(P)
_POLES_LON = design.second_order_poles(1.0, 0.707)
_POLES_LAT = np.r_[design.second_order_poles(0.9, 0.707), design.second_order_poles(9.0, 0.707)]


def state_feedback_design(w_z: float) -> StateFeedback:
    """Chapter 11's panel: the poles (omega, zeta per pair) -> K by Bass-Gura, k_r."""
    K_lon = design.bass_gura(_LON.A, _LON.B, _POLES_LON)
    poles_lat = np.r_[design.second_order_poles(w_z, 0.707), _POLES_LAT[2:]]
    return StateFeedback(P, K_lon, design.bass_gura(_LAT.A, _LAT.B, poles_lat), REF)


def state_feedback_fly(ctl):
    return simulate(P, ctl, T_FINAL, dt=DT, log=False)


def observer_design(speed: float) -> ObserverFeedback:
    K_lon = design.bass_gura(_LON.A, _LON.B, _POLES_LON)
    K_lat = design.bass_gura(_LAT.A, _LAT.B, _POLES_LAT)
    L_lon = design.observer_gain(_LON.A, _LON.C, speed * _POLES_LON)
    L_lat = design.observer_gain(_LAT.A, _LAT.C, speed * _POLES_LAT)
    return ObserverFeedback(P, K_lon, K_lat, L_lon, L_lat, REF, xhat0=[0.2, 0, 0, 0, 0, 0])


def observer_fly(ctl):
    return simulate(P, ctl, T_FINAL, dt=DT, noise=(0.002, 0.002, 0.001), rng=0, log=False)


_CH13_POLES_LON = design.second_order_poles(design.natural_frequency(8.0), 0.707)
_CH13_POLES_LAT = np.r_[_CH13_POLES_LON, design.second_order_poles(design.natural_frequency(0.8),
                                                                   0.707)]
_CH13_NOISE = (0.01, 0.01, np.deg2rad(0.5))


def observer_ch13_design(speed: float) -> ObserverFeedback:
    """Chapter 13's panel: the report's poles, observers `speed` x faster, a wrong estimate."""
    K_lon = design.bass_gura(_LON.A, _LON.B, _CH13_POLES_LON)
    K_lat = design.bass_gura(_LAT.A, _LAT.B, _CH13_POLES_LAT)
    L_lon = design.observer_gain(_LON.A, _LON.C, speed * _CH13_POLES_LON)
    L_lat = design.observer_gain(_LAT.A, _LAT.C, speed * _CH13_POLES_LAT)
    return ObserverFeedback(P, K_lon, K_lat, L_lon, L_lat, (0.0, 0.0),
                            xhat0=[0.5, 0.3, np.deg2rad(5.0), 0, 0, 0])


def observer_ch13_fly(ctl):
    """The flight of chapter 13's panel: noisy outputs, the estimate logged (it is drawn)."""
    return simulate(P, ctl, T_FINAL, dt=DT, noise=_CH13_NOISE, rng=7)


def persistent_panel(make, fly):
    """The book's panel: figure built once, animated lines, blitted by FigureImage."""
    fig = Figure(figsize=(9, 3.2))
    ax_pos, ax_rot = fig.subplots(1, 2)
    ax_pos.set(xlim=(0, T_FINAL), ylim=(-0.5, 3.0), xlabel="t (s)", ylabel="position (m)")
    ax_rot.set(xlim=(0, T_FINAL), ylim=(-0.5, P.f_max + 0.5), xlabel="t (s)",
               ylabel="rotor force (N)")
    ax_rot.axhspan(P.f_max, P.f_max + 0.5, color="0.9")
    lines = [ax.plot([], [], animated=True)[0] for ax in (ax_pos, ax_pos, ax_rot, ax_rot)]
    image = FigureImage(fig)

    def move(value) -> bytes:
        res = fly(make(value))
        for line, y in zip(lines, (res.state("z"), res.state("h"), res.u[:, 0], res.u[:, 1]),
                           strict=True):
            line.set_data(res.t, y)
        return image.render()

    return move


def naive_panel(make, fly):
    """The first version one writes: a new pyplot figure per move, rendered whole."""

    def move(value) -> bytes:
        res = fly(make(value))
        fig, (ax_pos, ax_rot) = plt.subplots(1, 2, figsize=(9, 3.2))
        ax_pos.plot(res.t, res.state("z"), res.t, res.state("h"))
        ax_rot.plot(res.t, res.u[:, 0], res.t, res.u[:, 1])
        ax_rot.axhline(P.f_max, color="0.5")
        ax_pos.set(xlabel="t (s)", ylabel="position (m)")
        ax_rot.set(xlabel="t (s)", ylabel="rotor force (N)")
        png = print_figure(fig, "png", bbox_inches="tight")
        plt.close(fig)
        return png

    return move


def yardstick() -> float:
    """Best of 3 runs of simulate_speed's numpy-array RK4 loop over 10 s, CPU s."""
    p = VTOLParams.controlbook()
    control = simulate_speed.make_controller(p)
    best = np.inf
    for _ in range(3):
        t0 = time.process_time()
        simulate_speed.baseline(p, control, 10.0, DT)
        best = min(best, time.process_time() - t0)
    return best


def median_time(fn, values, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        for v in values:
            t0 = time.process_time()
            fn(v)
            times.append(time.process_time() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--fleet-only", action="store_true", help="time only the fleet")
    args = parser.parse_args(argv)
    ok = True
    scale = YARDSTICK_QUIET_S / yardstick()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; yardstick "
          f"{YARDSTICK_QUIET_S / scale * 1e3:.0f} ms (quiet: {YARDSTICK_QUIET_S * 1e3:.0f} ms), "
          f"so [scaled] figures are x {scale:.2f}")

    def ms(seconds: float) -> str:
        return f"{1e3 * seconds:7.1f} ms [scaled {1e3 * seconds * scale:6.1f} ms]"

    panels = {"successive loop closure (t_r,theta)":
              (slc_design, slc_fly, [0.4, 0.5, 0.6, 0.7, 0.8]),
              "full-state feedback (position pole pair omega_z)":
              (state_feedback_design, state_feedback_fly, [0.5, 1.0, 1.5, 2.0, 3.0]),
              "observer-based, noisy outputs (observer speed)":
              (observer_design, observer_fly, [3.0, 4.0, 5.0, 6.0]),
              "chapter 13: observer speed, wrong initial estimate, x-hat logged":
              (observer_ch13_design, observer_ch13_fly, [8.0, 9.0, 10.0, 11.0, 12.0])}
    for name, (make, fly, values) in ({} if args.fleet_only else panels).items():
        move = persistent_panel(make, fly)
        move(values[0])  # the first render draws the static background
        controllers = [make(v) for v in values]
        t_design = median_time(make, values, args.repeat)
        t_flight = median_time(fly, controllers, args.repeat)
        t_panel = median_time(move, values, args.repeat)
        t_naive = median_time(naive_panel(make, fly), values, args.repeat)
        print(f"panel: {name}, 20 s flight at dt = {DT} s per move (median)")
        print(f"  design (gains, controller): {ms(t_design)}")
        print(f"  flight (simulate)         : {ms(t_flight)}  "
              f"(budget {1e3 * FLIGHT_BUDGET_S:.0f} ms)")
        print(f"  naive panel (new figure)  : {ms(t_naive)}")
        print(f"  vtolbook panel (blit)     : {ms(t_panel)}  "
              f"(budget {1e3 * PANEL_BUDGET_S:.0f} ms)")
        print(f"  ratio                     : {t_naive / t_panel:6.1f}x")
        ok &= t_panel <= PANEL_BUDGET_S and t_flight <= FLIGHT_BUDGET_S

    vehicles = [P.perturbed(0.2, rng=k) for k in range(N_FLEET)]
    gains = design.successive_loop_closure(P, tr_h=2.0, tr_theta=0.5, separation=7.0)
    ctl = SuccessiveLoopClosure(P, gains, REF, ki_h=0.05, ki_z=-0.002)
    best_fleet, best_loop = np.inf, np.inf
    for _ in range(args.repeat):
        t0 = time.process_time()
        fleet = simulate_fleet(vehicles, ctl, T_FINAL, dt=DT)
        best_fleet = min(best_fleet, time.process_time() - t0)
    t0 = time.process_time()
    loop = [simulate(v, ctl, T_FINAL, dt=DT) for v in vehicles]
    best_loop = time.process_time() - t0
    diff = max(float(np.max(np.abs(a.x - b.x))) for a, b in zip(fleet, loop, strict=True))
    print(f"{N_FLEET} perturbed vehicles (alpha = 0.2), 20 s each, successive loop closure")
    print(f"  one simulate per vehicle  : {ms(best_loop)}")
    print(f"  simulate_fleet            : {ms(best_fleet)}  "
          f"(budget {1e3 * FLEET_BUDGET_S:.0f} ms)")
    print(f"  ratio                     : {best_loop / best_fleet:6.1f}x")
    print(f"  max |x_fleet - x_loop|    : {diff:.1e}")
    # the fixed cost of a batch step, against one simulate: a fleet of one
    best_one, best_sim = np.inf, np.inf
    for _ in range(args.repeat):
        t0 = time.process_time()
        simulate_fleet(vehicles[:1], ctl, T_FINAL, dt=DT)
        best_one = min(best_one, time.process_time() - t0)
        t0 = time.process_time()
        simulate(vehicles[0], ctl, T_FINAL, dt=DT)
        best_sim = min(best_sim, time.process_time() - t0)
    steps = int(round(T_FINAL / DT))
    print(f"  one fleet step, {N_FLEET} vehicles: {1e6 * best_fleet / steps:6.1f} us [scaled "
          f"{1e6 * best_fleet * scale / steps:6.1f} us]; before the in-place batch "
          f"(2026-12-14): {FLEET_STEP_BEFORE_SCALED_US:.0f} us scaled")
    print(f"  a fleet of one / simulate : {best_one / best_sim:6.1f}x "
          f"({ms(best_one)} against {ms(best_sim)})")
    ok &= best_fleet <= FLEET_BUDGET_S and diff < 1e-9
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
