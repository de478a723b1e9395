"""simulate's numerics: the RK4 order, the divergence check, time-span boundaries, clipping.

test_dynamics.py checks the physics a run shows (free fall, hover, torque sign); this file
checks the machinery that could be wrong while those still pass: an integrator that has
silently become second order, a divergence check that lets NaN through, the first and the
last sample of a run, and both ends of each rotor's range.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vehicles import ASYMMETRIC, VEHICLES

from vtolbook import SimulationDiverged, VTOLParams, dynamics, simulate
from vtolbook.dynamics import DIVERGENCE_LIMIT, STATE_NAMES, derivatives


def off(t, x):
    return 0.0, 0.0


def constant(u):
    return lambda t, x: u


# ------------------------------------------------------------------ order of accuracy
# A manoeuvre that exercises every term of the plant: the asymmetric vehicle (pitch,
# altitude and sideways motion coupled through the mass matrix), drag, a pitch rate large
# enough that sin/cos are far from linear, and unequal rotor forces (a torque).
MANOEUVRE_X0 = np.array([0.0, 1.0, 0.3, 1.0, 0.5, 2.0])
MANOEUVRE_T = 2.0


def _manoeuvre_u(p):
    f_l, f_r = p.hover_rotor_forces
    return (0.8 * f_l, 1.1 * f_r)


@pytest.fixture(scope="module")
def reference():
    """The manoeuvre's end state from an 8th-order adaptive integrator at tolerance 1e-13."""
    u = np.array(_manoeuvre_u(ASYMMETRIC))
    calls = []

    def plant(t, x):
        # the plant needs 1622 evaluations: a wrong one (e.g. F / cos(theta), singular on
        # the way) would have the solver creep for minutes instead of failing
        calls.append(t)
        if len(calls) > REFERENCE_EVALUATIONS:
            raise RuntimeError(f"the reference took more than {REFERENCE_EVALUATIONS} "
                               f"evaluations of the plant (stuck at t = {t} s)")
        return derivatives(x, u, ASYMMETRIC)

    sol = solve_ivp(plant, (0.0, MANOEUVRE_T), MANOEUVRE_X0, method="DOP853", rtol=1e-13,
                    atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


#: Ten times what the manoeuvre's reference takes (1622 evaluations).
REFERENCE_EVALUATIONS = 16220


def _end_error(dt, reference):
    res = simulate(ASYMMETRIC, constant(_manoeuvre_u(ASYMMETRIC)), MANOEUVRE_T,
                   x0=MANOEUVRE_X0, dt=dt)
    assert res.t[-1] == pytest.approx(MANOEUVRE_T)
    return np.max(np.abs(res.x[-1] - reference))


def test_rk4_global_error_falls_sixteenfold_when_dt_halves(reference):
    """Fourth order: halving dt divides the end-point error by 2**4 = 16.

    A wrong stage (a sign, a half step where a full one belongs) keeps the integrator
    consistent but drops its order, so the ratio falls to about 4 or 2.
    """
    errors = [_end_error(dt, reference) for dt in (0.04, 0.02, 0.01)]
    # each error far above the reference's own accuracy, so the ratios measure RK4 alone
    assert min(errors) > 1e-9
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    order = np.log2(ratios)
    np.testing.assert_allclose(order, 4.0, atol=0.3)


def test_rk4_is_accurate_at_the_default_step(reference):
    # the chapters' dt = 0.01 s: error of the 2 s manoeuvre in the 1e-6 range (m, rad, m/s)
    assert _end_error(0.01, reference) < 1e-5


# ----------------------------------------------------------------- divergence check
# An infinite pitch acceleration makes the next RK4 stage call math.sin(inf), which raises
# "ValueError: math domain error" before the check runs (NaN passes through math.sin).
# Reachable only with absurd vehicles (f_max ~ 1e308 N); reported to the owner of dynamics.py.
@pytest.mark.parametrize("which, bad", [
    (which, bad) for which in range(3) for bad in (math.nan, math.inf, -math.inf)
], ids=[f"{a}-{b}" for a in ("zddot", "hddot", "thetaddot") for b in ("nan", "inf", "-inf")])
def test_divergence_check_catches_nan_and_inf_from_the_plant(monkeypatch, bad, which):
    """A plant that returns NaN or +-inf from the 4th step on stops the run at that step."""
    p = VTOLParams.controlbook()
    hover = constant(p.hover_rotor_forces)
    clean = simulate(p, hover, 0.03, x0=MANOEUVRE_X0)  # the samples before it goes bad
    real_stepper = dynamics._rk4_stepper  # simulate's plant, built once per run
    calls = []

    def stepper(k, dt):
        step = real_stepper(k, dt)

        def plant(*args):
            calls.append(1)
            out = list(step(*args))
            if len(calls) > 3:  # bad from step 3 (0.03 s) on: the acceleration's velocity
                out[3 + which] = bad
            return tuple(out)

        return plant

    monkeypatch.setattr(dynamics, "_rk4_stepper", stepper)
    with pytest.raises(SimulationDiverged, match="NaN or exceeded") as info:
        simulate(p, hover, 1.0, x0=MANOEUVRE_X0)
    assert info.value.t == pytest.approx(clean.t[-1])
    np.testing.assert_array_equal(info.value.x, clean.x[-1])
    assert "between t = 0.030 s and t = 0.040 s" in str(info.value)


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["+", "-"])
@pytest.mark.parametrize("component", range(6), ids=STATE_NAMES)
def test_a_component_at_the_divergence_limit_counts_as_diverged(component, sign):
    """Each of the 12 bounds is checked, and the limit itself is outside the plausible range.

    The vehicle hovers without drag, so the chosen component stays at the limit while every
    other one stays far inside it (a velocity at the limit moves its position only to
    limit * dt).
    """
    p = VTOLParams.controlbook().replace(mu=0.0)
    x0 = np.zeros(6)
    x0[component] = sign * DIVERGENCE_LIMIT
    with pytest.raises(SimulationDiverged) as info:
        simulate(p, constant(p.hover_rotor_forces), 0.05, x0=x0)
    assert info.value.t == 0.0
    np.testing.assert_array_equal(info.value.x, x0)


def test_a_state_just_inside_the_limit_is_not_diverged():
    p = VTOLParams.controlbook().replace(mu=0.0)
    x0 = np.full(6, 0.999 * DIVERGENCE_LIMIT)
    x0[[2, 5]] = 0.0  # level and not spinning, so the hover forces keep it on course
    x0[[3, 4]] = 0.0  # at rest: positions stay where they are
    res = simulate(p, constant(p.hover_rotor_forces), 0.05, x0=x0)
    np.testing.assert_allclose(res.x[-1], x0, atol=1e-9)


def test_divergence_reports_the_last_finite_sample():
    p = VTOLParams.controlbook()

    def unstable(t, x):  # pitch positive feedback
        return p.hover_rotor_forces[0] - 5 * x[2], p.hover_rotor_forces[1] + 5 * x[2]

    with pytest.raises(SimulationDiverged) as info:
        simulate(p, unstable, 500.0, x0=[0, 0, 0.01, 0, 0, 0], dt=0.05)
    err = info.value
    # the exception's state is the recorded sample at err.t: rerun up to it without failing
    upto = simulate(p, unstable, err.t, x0=[0, 0, 0.01, 0, 0, 0], dt=0.05)
    np.testing.assert_array_equal(err.x, upto.x[-1])
    assert np.all(np.abs(err.x) < DIVERGENCE_LIMIT)
    message = str(err)
    assert f"between t = {err.t:.3f} s and t = {err.t + 0.05:.3f} s" in message
    assert np.array2string(err.x, precision=3) in message


# ------------------------------------------------------------------ time-span edges
def test_a_run_of_one_step_has_two_samples():
    """dt == t_final: the initial sample and one step (the shortest run allowed)."""
    p = VTOLParams.controlbook()
    calls = []

    def ctl(t, x):
        calls.append(t)
        return 0.0, 0.0

    dt = 0.25
    x0 = [1.0, 10.0, 0.0, 0.0, 2.0, 0.0]
    res = simulate(p, ctl, dt, x0=x0, dt=dt)
    np.testing.assert_array_equal(res.t, [0.0, dt])
    assert calls == [0.0, dt] and res.u.shape == (2, 2) and res.x.shape == (2, 6)
    np.testing.assert_array_equal(res.x[0], x0)
    # free fall: RK4 integrates the parabola exactly, even in one long step
    assert res.x[1, 1] == pytest.approx(10.0 + 2.0 * dt - 0.5 * p.g * dt**2, abs=1e-12)
    assert res.x[1, 4] == pytest.approx(2.0 - p.g * dt, abs=1e-12)


def test_dt_longer_than_t_final_is_refused_but_equal_is_allowed():
    p = VTOLParams.controlbook()
    assert len(simulate(p, off, 0.1, dt=0.1).t) == 2
    with pytest.raises(ValueError, match="longer than"):
        simulate(p, off, 0.1, dt=0.1 + 1e-12)


@pytest.mark.parametrize("t_final, dt", [(1.0, 0.3), (0.05, 0.03), (2.0, 0.01), (0.7, 0.7)])
def test_samples_are_multiples_of_dt_ending_within_half_a_step_of_t_final(t_final, dt):
    res = simulate(VTOLParams.controlbook(), off, t_final, dt=dt)
    np.testing.assert_allclose(np.diff(res.t), dt)
    assert res.t[0] == 0.0 and abs(res.t[-1] - t_final) <= dt / 2


def test_the_last_sample_is_not_stepped_past():
    """The run ends at its last sample: no step beyond it is taken (and so none can diverge).

    Without drag the vehicle coasts at 100 m/s from 1.5 steps short of the divergence
    limit: the returned sample is inside it, the next one would be outside.
    """
    p = VTOLParams.controlbook().replace(mu=0.0)
    dt, v = 0.01, 100.0
    x0 = [DIVERGENCE_LIMIT - 1.5 * v * dt, 0.0, 0.0, v, 0.0, 0.0]
    res = simulate(p, constant(p.hover_rotor_forces), dt, x0=x0, dt=dt)
    assert res.x[-1, 0] == pytest.approx(x0[0] + v * dt)
    with pytest.raises(SimulationDiverged):
        simulate(p, constant(p.hover_rotor_forces), 2 * dt, x0=x0, dt=dt)


def test_initial_state_accepts_any_sequence_of_six_numbers():
    p = VTOLParams.controlbook()
    hover = constant(p.hover_rotor_forces)
    as_floats = simulate(p, hover, 0.1, x0=np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0]))
    for x0 in ([1, 2, 0, 0, 0, 0], (1, 2, 0, 0, 0, 0), np.array([[1, 2, 0], [0, 0, 0]])):
        res = simulate(p, hover, 0.1, x0=x0)
        np.testing.assert_array_equal(res.x, as_floats.x)


# ------------------------------------------------------------------------ clipping
@pytest.mark.parametrize("name", VEHICLES)
def test_each_rotor_is_clipped_at_both_ends_of_its_range(name):
    p = VEHICLES[name]
    top = p.f_max
    commands = [(-5.0, 3 * top), (3 * top, -5.0), (-1e-9, top + 1e-9)]
    for cmd in commands:
        res = simulate(p, constant(cmd), 0.02)
        clipped = np.clip(cmd, 0.0, top)
        np.testing.assert_array_equal(res.u, np.tile(clipped, (len(res.t), 1)))
        np.testing.assert_array_equal(res.u_cmd, np.tile(cmd, (len(res.t), 1)))
        assert res.saturated.all()


def test_commands_inside_the_range_pass_unchanged():
    p = VTOLParams.controlbook()
    for cmd in [(0.0, p.f_max), (p.f_max, 0.0), (0.5, 0.25), (p.f_max - 0.5, 1e-6)]:
        res = simulate(p, constant(cmd), 0.02)
        np.testing.assert_array_equal(res.u, np.tile(cmd, (len(res.t), 1)))
        assert not res.saturated.any()


# ------------------------------------------------------------------ messages and results
@pytest.mark.parametrize("kwargs, name", [(dict(t_final=0.0), "t_final"),
                                          (dict(t_final=1.0, dt=math.inf), "dt")])
def test_a_bad_time_span_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be a positive number of seconds"):
        simulate(VTOLParams.controlbook(), off, **kwargs)


def test_unknown_state_name_lists_the_states():
    res = simulate(VTOLParams.controlbook(), off, 0.1)
    with pytest.raises(ValueError, match=r"unknown state 'x'; states are \('z', 'h', 'theta'"):
        res.state("x")


def test_saturation_is_unknown_without_commands():
    res = simulate(VTOLParams.controlbook(), off, 0.1)
    bare = dynamics.SimResult(t=res.t, x=res.x, u=res.u, r=None, params=res.params)
    assert bare.saturated is None
    assert res.saturated.shape == res.u.shape and not res.saturated.any()
