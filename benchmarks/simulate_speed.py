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
import sys
import time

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
    args = parser.parse_args(argv)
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
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
