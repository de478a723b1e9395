"""Speed of ``vtolbook.quadcopter.fly`` (observer and rotor limits) against a straightforward loop.

Both fly chapter 15's slider flight: the report's design, its observer (poles -30/-50), a 1 m
step in x and z, an initial estimation error of 0.5 m, 6 s at dt = 5 ms (1201 samples), each
rotor clipped to [0, T_max]. Both step the plant and the observer exactly over each sample
(the same matrix exponential); the baseline does it the way one would first write it: the
command, the clip, the plant step and the observer step as separate numpy operations.
``fly`` folds the plant, the observer and the next command into one product per sample,
and evaluates each stretch of samples over which the same rotors are clipped at once.
Target: ``fly`` at least 1.5x faster, with the same trajectory. It also prints what one move
of chapter 15's panel computes (two flights, and the gains when not cached) against the
panel budget of 100 ms (printed, not enforced: it depends on the machine's load).

Run: ``.venv/bin/python benchmarks/quadcopter_fly.py [--repeat N]``. Exits with status 1 if
the ratio is under the target or the trajectories differ.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the Makefile sets it for the kernels

import numpy as np
import scipy.linalg

from vtolbook import quadcopter as quad
from vtolbook.design import observer_gain

T_FINAL, DT, TARGET, BUDGET_MS = 6.0, 5e-3, 1.5, 100.0
POLES, OBSERVER_POLES = np.array([-3.0] * 3 + [-5.0] * 3), np.array([-50.0] * 3 + [-30.0] * 3)


def baseline(qp, K, N, L, reference, xhat0):
    """Command, clip, plant step, observer step: separate numpy operations per sample."""
    sys_ = quad.model(qp)
    A, B, C = sys_.A, sys_.B, sys_.C
    aug = np.zeros((16, 16))
    aug[:12, :12] = np.block([[A, np.zeros((6, 6))], [L @ C, A - L @ C]])
    aug[:12, 12:] = np.vstack([B, B])
    step = scipy.linalg.expm(aug * DT)
    Phi, Gam = step[:12, :12], step[:12, 12:]
    lo, hi = qp.thrust_band
    n = int(round(T_FINAL / DT)) + 1
    x, xhat = np.zeros(6), np.asarray(xhat0, float)
    X = np.empty((n, 6))
    Nr = N @ np.asarray(reference, float)
    for k in range(n):
        X[k] = x
        u = np.clip(Nr - K @ xhat, lo, hi)
        w = Phi @ np.concatenate([x, xhat]) + Gam @ u
        x, xhat = w[:6], w[6:]
    return X


def best_of(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args(argv)
    qp = quad.QuadParams.report()
    plant = quad.model(qp)
    K = quad.state_feedback(plant, POLES)
    N = quad.prefilter(plant, K)
    L = observer_gain(plant.A, plant.C, OBSERVER_POLES)
    ref, xhat0 = [1.0, 0.0, 1.0], [-0.5, 0, 0, 0, 0, 0]

    def fast():
        return quad.fly(qp, K, N, ref, T_FINAL, L=L, xhat0=xhat0, dt=DT)

    t_fast, run = best_of(fast, args.repeat)
    t_base, X = best_of(lambda: baseline(qp, K, N, L, ref, xhat0), args.repeat)
    diff = float(np.max(np.abs(run.x - X)))
    ratio = t_base / t_fast

    def gains():
        K_ = quad.state_feedback(plant, 1.05 * POLES)
        return K_, quad.prefilter(plant, K_), observer_gain(plant.A, plant.C, 1.05 * OBSERVER_POLES)

    t_gains, _ = best_of(gains, args.repeat)
    t_lin, _ = best_of(lambda: quad.fly(qp, K, N, ref, T_FINAL, L=L, xhat0=xhat0, dt=DT,
                                        saturate=False), args.repeat)
    move = 1e3 * (t_fast + t_lin)
    print(f"6 s flight with observer and rotor limits, dt = {DT} s, {len(run.t)} samples, "
          f"best of {args.repeat}")
    print(f"  straightforward loop : {1e3 * t_base:7.1f} ms")
    print(f"  quadcopter.fly       : {1e3 * t_fast:7.1f} ms")
    print(f"  ratio                : {ratio:7.2f}x (target >= {TARGET}x); "
          f"largest state difference {diff:.1e}")
    print(f"  panel move: two flights {move:.1f} ms, plus new gains {1e3 * t_gains:.1f} ms "
          f"= {move + 1e3 * t_gains:.1f} ms (budget {BUDGET_MS:.0f} ms with drawing)")
    ok = ratio >= TARGET and diff < 1e-9
    if not ok:
        print("FAILED: " + ("too slow" if ratio < TARGET else "trajectories differ"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
