"""Speed of ``vtolbook.simulate`` against a straightforward numpy-array RK4 loop.

Both run the same 50 s closed-loop flight at dt = 0.01 s (5001 samples): the same
controller (PD on altitude and pitch-position about hover, called once per sample),
the same clipping to [0, f_max], the same zero-order hold and RK4 step. The baseline
evaluates the plant with ``vtolbook.dynamics.derivatives`` on numpy arrays, which is
how one would first write it. Target: ``simulate`` at least 3x faster.

Run: ``.venv/bin/python benchmarks/simulate_speed.py [--repeat N]``. Prints the best
time of each, the ratio, and the largest difference between the two trajectories;
exits with status 1 if the ratio is under the target or the trajectories differ.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the Makefile sets it for the kernels

import numpy as np

from vtolbook import VTOLParams, simulate
from vtolbook.dynamics import derivatives
from vtolbook.forces import rotor_forces

T_FINAL, DT, TARGET = 50.0, 0.01, 3.0


def make_controller(p: VTOLParams):
    """Return a PD controller flying to (z, h) = (1, 2) m; plain floats, cheap."""
    F_e = p.hover_force
    M, J = p.total_mass, p.inertia

    def control(t, x):
        z, h, th, zd, hd, thd = x
        F = F_e + M * (1.0 * (2.0 - h) - 1.4 * hd)
        theta_ref = -(0.05 * (1.0 - z) - 0.3 * zd)
        tau = J * (25.0 * (theta_ref - th) - 7.0 * thd)
        return rotor_forces(F, tau, p)

    return control


def baseline(p: VTOLParams, control, t_final: float, dt: float) -> np.ndarray:
    """The straightforward loop: numpy state vector, numpy derivatives, RK4."""
    n = int(round(t_final / dt)) + 1
    X = np.empty((n, 6))
    x = np.zeros(6)
    for i in range(n):
        X[i] = x
        u = np.clip(np.asarray(control(i * dt, x.copy()), dtype=float), 0.0, p.f_max)
        k1 = derivatives(x, u, p)
        k2 = derivatives(x + 0.5 * dt * k1, u, p)
        k3 = derivatives(x + 0.5 * dt * k2, u, p)
        k4 = derivatives(x + dt * k3, u, p)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return X


# ------------------------------------------------ 2. each controller kind: old against new
#: Target of the fast paths: every controller kind of vtolbook.controllers flies a 20 s
#: flight at least this many times faster than the code at 8df9df0 (benchmarks/sim_baseline).
KIND_TARGET = 2.0


def controller_kinds(mod, p: VTOLParams) -> dict:
    """Return ``{name: (make_controller, simulate_kwargs, fast_path)}`` built from ``mod``.

    ``mod`` is :mod:`vtolbook.controllers` or its frozen copy in ``sim_baseline``; the gains
    are those of the design panels (benchmarks/design_panel.py). ``fast_path`` is False for
    the controllers of other modules, which fly the contract's generic path.
    """
    from vtolbook import design, models, signals

    ref = signals.stack(signals.square(1.0, period=20.0, offset=1.0),
                        signals.square(0.5, period=16.0, offset=1.5))
    lon, lat = models.longitudinal(p), models.lateral(p)
    poles_lon = design.second_order_poles(1.0, 0.707)
    poles_lat = np.r_[design.second_order_poles(0.9, 0.707), design.second_order_poles(9.0, 0.707)]
    K_lon = design.bass_gura(lon.A, lon.B, poles_lon)
    K_lat = design.bass_gura(lat.A, lat.B, poles_lat)
    L_lon = design.observer_gain(lon.A, lon.C, 5.0 * poles_lon)
    L_lat = design.observer_gain(lat.A, lat.C, 5.0 * poles_lat)
    A_lon, B_lon = design.augment_integrator(lon.A, lon.B, np.eye(1, 2))
    A_lat, B_lat = design.augment_integrator(lat.A, lat.B, np.eye(1, 4))
    KI_lon = design.bass_gura(A_lon, B_lon, np.r_[poles_lon, -2.0])
    KI_lat = design.bass_gura(A_lat, B_lat, np.r_[poles_lat, -1.0])

    def disturbance_observer_gain(m):
        A = np.block([[m.A, m.B], [np.zeros((1, m.A.shape[0] + 1))]])
        C = np.hstack([m.C, np.zeros((m.C.shape[0], 1))])
        return design.observer_gain(A, C, 5.0 * np.r_[poles_lon if m is lon else poles_lat,
                                                      -1.2])

    Ld_lon, Ld_lat = disturbance_observer_gain(lon), disturbance_observer_gain(lat)
    gains = design.successive_loop_closure(p, tr_h=2.0, tr_theta=0.5, separation=7.0)
    noise = {"noise": (0.002, 0.002, 0.001), "rng": 0}
    wind = {"disturbance": (0.1, -0.2, 0.0)}
    kinds = {
        "SuccessiveLoopClosure": (lambda: mod.SuccessiveLoopClosure(p, gains, ref), {}, True),
        "SuccessiveLoopClosure, integrators": (
            lambda: mod.SuccessiveLoopClosure(p, gains, ref, ki_h=0.5, ki_z=-0.01), wind, True),
        "StateFeedback": (lambda: mod.StateFeedback(p, K_lon, K_lat, ref), {}, True),
        "StateFeedback, integrators": (
            lambda: mod.StateFeedback(p, KI_lon[:, :2], KI_lat[:, :4], ref,
                                      ki_lon=KI_lon[0, 2], ki_lat=KI_lat[0, 4]), wind, True),
        "ObserverFeedback, noise": (
            lambda: mod.ObserverFeedback(p, K_lon, K_lat, L_lon, L_lat, ref,
                                         xhat0=[0.2, 0, 0, 0, 0, 0]), noise, True),
        "DisturbanceObserverFeedback, noise": (
            lambda: mod.DisturbanceObserverFeedback(p, K_lon, K_lat, Ld_lon, Ld_lat, ref),
            {**noise, **wind}, True),
    }
    if mod.__name__ == "vtolbook.controllers" or mod.__name__.endswith("sim_baseline.controllers"):
        from vtolbook import frequency, loopshaping

        C_h = loopshaping.lead(50.0, 2.0, gain=0.5)
        kinds["frequency.Delayed (generic path)"] = (
            lambda: frequency.Delayed(mod.SuccessiveLoopClosure(p, gains, ref), 0.05), {}, False)
        kinds["loopshaping.ShapedLoops (generic path)"] = (
            lambda: loopshaping.ShapedLoops(p, C_h, (1.0, 1.5)), {}, False)
    return kinds


def same_results(a, b) -> bool:
    """Whether two SimResults hold equal arrays (== to the bit, -0.0 equal to 0.0)."""
    for name in ("t", "x", "u", "u_cmd", "r", "y", "disturbance"):
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None) or (
                x is not None and not np.array_equal(x, y, equal_nan=True)):
            return False
    return a.log.keys() == b.log.keys() and all(np.array_equal(a.log[k], b.log[k], equal_nan=True)
                                                  for k in a.log)


def median_cpu_pair(old, new, repeat: int) -> tuple[float, float]:
    """Median CPU times (s) of ``old()`` and ``new()``, run alternately ``repeat`` times."""
    t_old, t_new = [], []
    for _ in range(repeat):
        for fn, out in ((old, t_old), (new, t_new)):
            t0 = time.process_time()
            fn()
            out.append(time.process_time() - t0)
    return statistics.median(t_old), statistics.median(t_new)


def compare_kinds(repeat: int, t_final: float = 20.0) -> bool:
    """Print old against new per controller kind; True if every target is met."""
    import sim_baseline.controllers as old_controllers
    import sim_baseline.dynamics as old_dynamics

    from vtolbook import controllers

    p = VTOLParams.controlbook()
    asymmetric = p.replace(ml=p.ml * 1.2, mr=p.mr * 0.9)
    print(f"\n{t_final:g} s flight per controller kind, dt = {DT} s: the code at 8df9df0 "
          f"(benchmarks/sim_baseline) against this one, median CPU time of {repeat}, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"  {'controller':40s} {'old':>8s} {'new':>8s} {'ratio':>6s}  results")
    ok = True
    old_kinds, new_kinds = controller_kinds(old_controllers, p), controller_kinds(controllers, p)
    for name, (make_new, kwargs, fast) in new_kinds.items():
        make_old = old_kinds[name][0]
        for log in (False, True):
            ctl_old, ctl_new = make_old(), make_new()
            t_old, t_new = median_cpu_pair(
                lambda c=ctl_old, lg=log, kw=kwargs: old_dynamics.simulate(
                    p, c, t_final, dt=DT, log=lg, **kw),
                lambda c=ctl_new, lg=log, kw=kwargs: simulate(p, c, t_final, dt=DT, log=lg,
                                                              **kw),
                repeat)
            # equal results on the panels' vehicle and on one with unequal rotor masses
            same = all(same_results(old_dynamics.simulate(v, make_old(), t_final, dt=DT,
                                                          log=log, **kwargs),
                                    simulate(v, make_new(), t_final, dt=DT, log=log, **kwargs))
                       for v in (p, asymmetric))
            ratio = t_old / t_new
            met = ratio >= KIND_TARGET or not fast
            print(f"  {name + ('' if log else ', log=False'):40s} {1e3 * t_old:6.1f}ms "
                  f"{1e3 * t_new:6.1f}ms {ratio:5.2f}x  {'equal' if same else 'DIFFERENT'}"
                  f"{'' if met else f'  (target >= {KIND_TARGET:g}x)'}")
            ok &= same and met
    return ok


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--kinds-only", action="store_true",
                        help="time only the controller kinds, old against new")
    args = parser.parse_args(argv)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    if args.kinds_only:
        return 0 if compare_kinds(max(args.repeat, 5)) else 1
    p = VTOLParams.controlbook()
    control = make_controller(p)
    t_fast, res = best_of(lambda: simulate(p, control, T_FINAL, dt=DT), args.repeat)
    t_base, X = best_of(lambda: baseline(p, control, T_FINAL, DT), args.repeat)
    diff = float(np.max(np.abs(res.x - X)))
    ratio = t_base / t_fast
    print(f"50 s closed loop, dt = {DT} s, {len(res.t)} samples, best of {args.repeat}")
    print(f"  numpy-array RK4 baseline : {1e3 * t_base:7.1f} ms")
    print(f"  vtolbook.simulate        : {1e3 * t_fast:7.1f} ms")
    print(f"  ratio                    : {ratio:7.1f}x  (target >= {TARGET:g}x)")
    print(f"  max |x_fast - x_base|    : {diff:.1e}")
    ok = ratio >= TARGET and diff < 1e-9
    ok &= compare_kinds(max(args.repeat, 5))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
