"""ShapedLoops' fast path for simulate: the same flight to the bit as its methods give.

``simulate`` flies a controller's ``_flight`` (floats in closures, the reference sampled once)
instead of calling ``__call__``, ``applied`` and ``log`` at each sample. A subclass that
overrides ``__call__`` (here with the same arithmetic) is flown through its methods, so each
case is flown both ways and compared exactly: the altitude compensator with and without a
prefilter, the PD cascade or the shaped lateral cascade, constant, signal and function
references, exact and noisy outputs, with and without the log.
"""

import math

import numpy as np
import pytest

from vtolbook import loopshaping as ls
from vtolbook import models, signals, simulate
from vtolbook.params import VTOLParams


class ByMethods(ls.ShapedLoops):
    """ShapedLoops flown through its methods (an overridden ``__call__`` has no fast path)."""

    def __call__(self, t, y):
        return super().__call__(t, y)


def _lateral(params):
    P_t = models.pitch_tf(params)
    C_t = ls.lead(60.0, 10.0, 1 / abs(P_t(10j)))
    T_t = ls.control.feedback(C_t * P_t, 1)
    P_z = ls.control.tf([-params.g], [1, params.mu / params.total_mass, 0]) * T_t
    return C_t, -ls.lead(60.0, 1.0, 1 / abs(P_z(1j)))


def cases():
    for params in (VTOLParams.seed(), VTOLParams.controlbook()):
        fly = params.hoverable()
        P = models.altitude_tf(fly)
        C = ls.lead(60.0, 1.5, 1 / abs(P(1.5j))) * ls.lag(10.0, 0.15) * ls.low_pass(20.0)
        C_t, C_z = _lateral(fly)
        squares = signals.stack(signals.square(1.0, 0.1), signals.square(2.0, 0.08))
        yield fly, C, (0.0, 3.0), dict(prefilter=ls.prefilter(0.5)), {}
        yield fly, C, squares, {}, dict(noise=(0.01, 0.01, 0.005), rng=3)
        yield fly, C, lambda t: (0.5 * (t > 1), 1.0), dict(pitch=C_t, position=C_z,
                                                           prefilter_z=ls.prefilter(0.3)), {}
        yield fly, C, squares, dict(pitch=C_t, position=C_z), dict(noise=(0.01, 0.01, 0.005))


@pytest.mark.parametrize("log", [True, False])
@pytest.mark.parametrize("case", list(cases()))
def test_shaped_loops_fly_the_same_both_ways(case, log):
    fly, C, reference, options, flight = case
    fast_ctl = ls.ShapedLoops(fly, C, reference, **options)
    assert fast_ctl._flight([0.0, 0.01], True, log) is not None
    assert ByMethods(fly, C, reference, **options)._flight([0.0, 0.01], True, log) is None
    fast = simulate(fly, fast_ctl, 12.0, log=log, **flight)
    slow = simulate(fly, ByMethods(fly, C, reference, **options), 12.0, log=log, **flight)
    for name in ("x", "u", "u_cmd"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert fast.saturated.any() or np.ptp(fast.state("h")) > 0.5        # the flight did something
    assert sorted(fast.log) == sorted(slow.log) == (["F_tilde", "h_f", "theta_r"] if log else [])
    for key in fast.log:
        np.testing.assert_array_equal(fast.log[key], slow.log[key])
    # the state is handed back: the controller's last log is the flight's last sample
    if log:
        assert fast_ctl.log()["F_tilde"] == fast.log["F_tilde"][-1]
        assert math.isnan(fast_ctl.log()["theta_r"]) == ("pitch" not in options)


def test_an_instance_hook_is_flown_through_the_methods():
    fly = VTOLParams.seed().hoverable()
    P = models.altitude_tf(fly)
    ctl = ls.ShapedLoops(fly, ls.lead(60.0, 1.5, 1 / abs(P(1.5j))), (0.0, 1.0))
    calls = []
    ctl.applied = lambda t, u: calls.append(t)
    assert ctl._flight([0.0, 0.01], True, True) is None
    simulate(fly, ctl, 0.05)
    assert len(calls) == 6
