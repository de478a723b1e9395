"""Tests of vtolbook.controllers: the PID and the flying controllers.

Independent references: scipy's bilinear discretization and trapezoidal integration for
the PID's pieces, the closed-loop linear models (python-control) for small flights, and
the steady-state errors predicted by the final-value theorem.
"""

import doctest
import math

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.signal
from vehicles import ASYMMETRIC

from vtolbook import VTOLParams, controllers, design, signals, simulate
from vtolbook.controllers import PID, SuccessiveLoopClosure

DT = 0.01


def test_doctests():
    assert doctest.testmod(controllers).failed == 0


# ------------------------------------------------------------------------------ PID
def run_pid(pid, r, y):
    return np.array([pid.update(rk, yk) for rk, yk in zip(r, y, strict=True)])


def test_dirty_derivative_is_tustin_of_s_over_sigma_s_plus_1():
    dt, sigma = 0.01, 0.05
    t = np.arange(0, 3, dt)
    y = np.sin(2 * t) + 0.3 * t**2
    pid = PID(0.0, 0.0, 1.0, dt=dt, sigma=sigma)
    u = run_pid(pid, np.zeros_like(t), y)
    # u = -kd * ydot_hat; scipy's bilinear transform of s/(sigma s + 1), started at rest
    # from y[0] (the PID's first sample sets the derivative to 0 and remembers y[0])
    num, den, _ = scipy.signal.cont2discrete(([1.0, 0.0], [sigma, 1.0]), dt, method="bilinear")
    expected = scipy.signal.lfilter(num.ravel(), den, y - y[0])
    np.testing.assert_allclose(-u, expected, atol=1e-12)
    # and it tracks the true derivative after a few sigma (lag about sigma)
    # it lags the true derivative by about sigma: error about sigma * max|y''|
    true = 2 * np.cos(2 * t) + 0.6 * t
    yddot_max = 4 + 0.6
    assert np.max(np.abs(-u[t > 0.5] - true[t > 0.5])) < sigma * yddot_max


def test_dirty_derivative_of_a_ramp_is_exact_in_steady_state():
    pid = PID(0.0, 0.0, 1.0, dt=0.02, sigma=0.1)
    t = np.arange(0, 5, 0.02)
    u = run_pid(pid, np.zeros_like(t), 0.7 * t)
    assert -u[-1] == pytest.approx(0.7, rel=1e-9)
    assert pid.derivative == pytest.approx(0.7, rel=1e-9)


def test_integrator_is_trapezoidal_from_zero():
    t = np.arange(0, 4, DT)
    e = np.cos(3 * t) + 0.5
    pid = PID(0.0, 1.0, 0.0, dt=DT)
    u = run_pid(pid, e, np.zeros_like(t))
    np.testing.assert_allclose(u, scipy.integrate.cumulative_trapezoid(e, t, initial=0.0),
                               atol=1e-12)
    assert pid.integrator == pytest.approx(u[-1])


def test_full_pid_output_combines_the_three_terms():
    t = np.arange(0, 2, DT)
    r = np.ones_like(t)
    y = 1 - np.exp(-t)
    kp, ki, kd = 2.0, 0.5, 0.3
    pid = PID(kp, ki, kd, dt=DT, sigma=0.02)
    u = run_pid(pid, r, y)
    p_only = run_pid(PID(kp, 0, 0, dt=DT), r, y)
    i_only = run_pid(PID(0, ki, 0, dt=DT), r, y)
    d_only = run_pid(PID(0, 0, kd, dt=DT, sigma=0.02), r, y)
    np.testing.assert_allclose(u, p_only + i_only + d_only, atol=1e-12)
    np.testing.assert_allclose(p_only, kp * (r - y))


def test_derivative_on_measurement_gives_no_kick_on_a_reference_step():
    pid = PID(1.0, 0.0, 5.0, dt=DT)
    pid.update(0.0, 0.0)
    assert pid.update(1.0, 0.0) == pytest.approx(1.0)  # only k_P e, no k_D de/dt


def test_asymmetric_limits():
    pid = PID(10.0, 0.0, 0.0, dt=DT, limit=(-14.7, 5.3))
    assert pid.update(1.0, 0.0) == 5.3
    assert pid.update(-2.0, 0.0) == -14.7
    assert pid.update(0.1, 0.0) == pytest.approx(1.0)
    assert PID(1.0, 0, 0, dt=DT, limit=2.0).limit == (-2.0, 2.0)


@pytest.mark.parametrize("derivative_of", ["measurement", "error"])
@pytest.mark.parametrize("limit", [None, (0.0, 10.0), (-math.inf, 0.5), (-0.5, math.inf)])
def test_pid_repr_rebuilds_the_pid(limit, derivative_of):
    """``repr`` is the constructor call: evaluated, it gives a PID with the same output; the
    limit appears only when there is one (either side finite), ``derivative_of`` only when
    it is not the default."""
    pid = PID(2.5, 0.75, 0.125, dt=DT, sigma=0.05, limit=limit, anti_windup="clamp",
              derivative_of=derivative_of)
    text = repr(pid)
    assert ("limit=" in text) == (limit is not None)
    assert ("derivative_of=" in text) == (derivative_of == "error")
    rebuilt = eval(text, {"PID": PID, "inf": math.inf})
    assert repr(rebuilt) == text
    r = np.sin(np.arange(200) * DT * 3.0)
    np.testing.assert_array_equal(run_pid(rebuilt, r, 0 * r), run_pid(pid, r, 0 * r))


@pytest.mark.parametrize("make", [
    lambda: PID(0.6, 0.8, 0.05, dt=DT, limit=(-0.9, 0.7), anti_windup="clamp"),
    lambda: PID(0.6, 0.8, 0.05, dt=DT, limit=(-0.9, 0.7), anti_windup="back-calculation"),
    lambda: PID(0.6, 1.0, 0.05, dt=DT, limit=(-0.9, 0.7), anti_windup="back-calculation"),
    lambda: PID(0.6, 0.8, 0.05, dt=DT, limit=(-0.4, math.inf), derivative_of="error"),
    lambda: PID(0.6, 0.8, 0.05, dt=DT, limit=(-math.inf, 0.3)),
    lambda: PID(0.6, 0.8, 0.05, dt=DT, limit=(-0.9, 0.7), anti_windup=False),
    lambda: PID(1.0, 0.8, 1.0, dt=DT, limit=(-0.9, 0.7)),  # unit gains are not zero gains
], ids=["clamp", "back-calculation", "back-calculation-ki-1", "error-low-limit", "high-limit",
        "no-anti-windup", "unit-kp-kd"])
def test_the_fleet_twin_of_a_pid_is_n_pids(make):
    """The array PID that flies fleets (``controllers._PIDBatch``) gives, vehicle by vehicle,
    what one PID per vehicle gives, with an actuator limit applied after it that sometimes
    differs from the PID's output by less (0.5x) or more (1.5x) than the rounding tolerance
    ``1e-9 (1 + |u|)``, and sometimes clips harder (at +-0.5)."""
    n, steps = 3, 300
    rng = np.random.default_rng(4)
    y = np.cumsum(rng.normal(scale=0.05, size=(steps, n)), axis=0)
    r = np.sin(np.arange(steps) * DT * 2.0)
    pids = [make() for _ in range(n)]
    twin = controllers._PIDBatch(make(), n)
    for k in range(steps):
        u = np.array([pid.update(r[k], y[k, i]) for i, pid in enumerate(pids)])
        u_twin = twin.update(r[k], y[k])
        np.testing.assert_allclose(u_twin, u, rtol=0, atol=1e-12, err_msg=f"sample {k}")
        factor = (0.5, 1.5)[k % 2] * 1e-9
        applied = u - factor * (1.0 + np.abs(u)) if k % 3 else np.clip(u, -0.5, 0.5)
        for pid, a in zip(pids, applied, strict=True):
            pid.applied(a)
        twin.applied(applied)
    np.testing.assert_allclose(twin.integrator, [pid._I for pid in pids], rtol=0, atol=1e-12)


def test_the_twin_of_a_loop_closure_integrates_what_it_logs_not_the_pitch_error():
    """Each PID integrates its error even with ``ki = 0``; the twin's altitude and position
    PIDs do too (the log shows ``x_I_h``, ``x_I_z``), its pitch PID (a PD whose integral
    nothing reads) keeps 0."""
    p = VTOLParams.controlbook()
    slc = SuccessiveLoopClosure(p, design.successive_loop_closure(p), (1.0, 2.0))
    twin = slc.batch(2)
    Y = np.array([[0.0, 0.0, 0.1], [0.5, 0.5, -0.1]])
    for k in range(3):
        slc(k * DT, Y[0])
        twin(k * DT, Y)
    assert slc.pitch.integrator != 0.0
    np.testing.assert_array_equal(twin.pitch.integrator, [0.0, 0.0])
    for name in ("altitude", "position"):
        assert getattr(slc, name).integrator != 0.0
        assert getattr(twin, name).integrator[0] == getattr(slc, name).integrator


def windup_run(anti_windup, steps=300, applied=None):
    """Constant error 1 into a PI saturated at 1; then the error reverses."""
    pid = PID(0.5, 2.0, 0.0, dt=DT, limit=None if applied else 1.0, anti_windup=anti_windup)
    out = []
    for k in range(steps):
        e = 1.0 if k < steps // 2 else -1.0
        u = pid.update(e, 0.0)
        if applied is not None:
            u = min(max(u, -applied), applied)
            pid.applied(u)
        out.append(u)
    return pid, np.array(out)


def test_without_anti_windup_the_integrator_winds_up():
    pid, u = windup_run(False, steps=200)
    # integral of e = +1 for 1 s then -1 for 1 s, trapezoidal: 0 at the end, max 0.99 s
    assert pid.integrator == pytest.approx(scipy.integrate.trapezoid(
        np.r_[np.ones(100), -np.ones(100)], dx=DT))
    assert u[99] == 1.0 and u[110] == 1.0  # still saturated after the error reversed


def test_clamping_holds_the_integrator_at_the_limit():
    pid, u = windup_run("clamp", steps=200)
    # the integrator grows only until k_P e + k_I x_I reaches the limit 1: x_I = 0.25
    k = PID(0.5, 2.0, 0.0, dt=DT)
    free = run_pid(k, np.ones(100), np.zeros(100))
    first_sat = int(np.argmax(free > 1.0))
    held = k_integrator_after(first_sat)
    assert held < 0.25 + 2 * DT and held >= 0.25 - 2 * DT
    # after the error reverses the output leaves the limit at once
    assert u[100] < 1.0
    assert u[101] < 0.0
    # with an unclamped PI the output would stay at the limit for ~1 s more
    _, u_free = windup_run(False, steps=200)
    assert u_free[101] == 1.0


def k_integrator_after(k_steps):
    pid = PID(0.5, 2.0, 0.0, dt=DT, limit=1.0)
    for _ in range(k_steps + 50):
        pid.update(1.0, 0.0)
    return pid.integrator


def test_back_calculation_makes_the_output_equal_the_applied_value():
    pid = PID(0.5, 2.0, 0.0, dt=DT, limit=1.0, anti_windup="back-calculation")
    for _ in range(100):
        pid.update(1.0, 0.0)
    # k_P e + k_I x_I == 1 exactly after the correction
    assert 0.5 * 1.0 + 2.0 * pid.integrator == pytest.approx(1.0)


def test_applied_drives_anti_windup_when_the_limit_is_elsewhere():
    # no own limit; the "actuator" delivers at most 1
    pid, u = windup_run("clamp", steps=200, applied=1.0)
    pid_own, u_own = windup_run("clamp", steps=200)
    np.testing.assert_allclose(u, u_own)
    assert pid.integrator == pytest.approx(pid_own.integrator)


def test_applied_equal_up_to_rounding_changes_nothing():
    a = PID(1.0, 1.0, 0.0, dt=DT)
    b = PID(1.0, 1.0, 0.0, dt=DT)
    for _ in range(10):
        u = a.update(1.0, 0.0)
        a.applied(u * (1 + 1e-15))
        b.update(1.0, 0.0)
    assert a.integrator == b.integrator


def test_reset():
    pid = PID(1.0, 1.0, 1.0, dt=DT)
    first = [pid.update(1.0, 0.1 * k) for k in range(20)]
    assert pid.derivative != 0.0 and pid.integrator != 0.0
    pid.reset()
    assert pid.derivative == 0.0 and pid.integrator == 0.0
    again = [pid.update(1.0, 0.1 * k) for k in range(20)]
    assert first == again


@pytest.mark.parametrize("kwargs, match", [
    (dict(kp=math.nan), "kp must be a finite"),
    (dict(ki=math.inf), "ki must be a finite"),
    (dict(kd="1"), "kd must be a finite"),
    (dict(dt=0.0), "dt must be a positive"),
    (dict(sigma=-0.1), "sigma must be a positive"),
    (dict(limit=-1.0), "limit must be a positive"),
    (dict(limit=(2.0, 1.0)), "low < high"),
    (dict(limit="big"), "limit must be None"),
    (dict(anti_windup="yes"), "anti_windup must be"),
])
def test_pid_bad_input(kwargs, match):
    args = dict(kp=1.0, ki=0.0, kd=0.0, dt=DT) | kwargs
    kp, ki, kd = args.pop("kp"), args.pop("ki"), args.pop("kd")
    with pytest.raises(ValueError, match=match):
        PID(kp, ki, kd, **args)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=0.0), "dt must be a positive number of s, got 0.0"),
    (dict(dt=math.nan), "dt must be a finite number, got nan"),
    (dict(dt=True), "dt must be a finite number, got True"),
    (dict(kp="1"), "kp must be a finite number, got '1'"),
    (dict(limit=-1.0), "limit must be a positive number of units of the output, got -1.0"),
    (dict(limit=(1.0, 1.0)), "limit (low, high) needs low < high, got (1.0, 1.0)"),
    (dict(limit=(math.nan, 1.0)), "limit (low, high) needs low < high, got (nan, 1.0)"),
    (dict(limit=(0.0, math.nan)), "limit (low, high) needs low < high, got (0.0, nan)"),
])
def test_pid_bad_number_is_named_with_its_unit(kwargs, message):
    args = dict(kp=1.0, ki=0.0, kd=0.0, dt=DT) | kwargs
    kp, ki, kd = args.pop("kp"), args.pop("ki"), args.pop("kd")
    with pytest.raises(ValueError) as info:
        PID(kp, ki, kd, **args)
    assert str(info.value) == message


def test_the_default_dirty_derivative_time_constant_is_50_ms():
    pid = PID(0.0, 0.0, 1.0, dt=DT)
    assert pid.sigma == 0.05  # as documented
    y = np.arange(30) * DT  # a unit ramp: the estimate rises as 1 - a1^k, a1 from sigma
    np.testing.assert_array_equal(run_pid(pid, 0 * y, y),
                                  run_pid(PID(0.0, 0.0, 1.0, dt=DT, sigma=0.05), 0 * y, y))


def _pid_paths(pid, fast):
    """``(update, applied, integrator)`` of a PID: its methods, or its fast path's closures."""
    if fast:
        update, applied, integrator, _ = pid._stepper()
        return update, applied, integrator
    return pid.update, pid.applied, lambda: pid.integrator


@pytest.mark.parametrize("fast", [False, True], ids=["methods", "stepper"])
@pytest.mark.parametrize("scheme", ["clamp", "back-calculation"])
def test_anti_windup_ignores_an_excess_within_rounding_and_acts_beyond_it(scheme, fast):
    """``applied`` treats ``|u_unsat - u| <= 1e-9 (1 + |u|)`` as rounding (nothing to undo);
    beyond it the anti-windup acts: clamping undoes the sample's integration,
    back-calculation sets the integrator that makes the output ``u``."""
    for kp, r, share, acts in [(1000.0, 0.01, 0.5, False),  # |u| near 10: 0.5 tolerance
                               (1.0, 1e-3, 1.5, True)]:     # |u| near 0: 1.5 tolerances
        pid = PID(kp, 1.0, 0.0, dt=DT, anti_windup=scheme)
        update, applied, integrator = _pid_paths(pid, fast)
        update(r, 0.0)
        u = update(r, 0.0)  # the second sample integrates dI = DT r
        held = integrator()
        assert held == pytest.approx(DT * r, rel=1e-12)
        u_applied = u - share * 1e-9 * (1.0 + abs(u))
        applied(u_applied)
        if not acts:
            assert integrator() == held
        elif scheme == "clamp":
            assert integrator() == 0.0  # this sample's integration undone
        else:
            assert kp * r + integrator() == pytest.approx(u_applied, rel=0, abs=1e-15)
            assert integrator() != held


@pytest.mark.parametrize("fast", [False, True], ids=["methods", "stepper"])
def test_an_excess_of_exactly_the_rounding_tolerance_changes_nothing(fast):
    # u_unsat = 1e-9 exactly, applied 0.0: the excess 1e-9 equals 1e-9 (1 + 0) to the bit
    pid = PID(1.0, 1.0, 0.0, dt=DT, anti_windup="back-calculation")
    update, applied, integrator = _pid_paths(pid, fast)
    assert update(1e-9, 0.0) == 1e-9
    applied(0.0)
    assert integrator() == 0.0
    applied(-1e-12)  # just beyond: back-calculation makes the output -1e-12
    assert integrator() == pytest.approx(-1e-12 - 1e-9, rel=1e-12)


def test_the_array_pid_leaves_a_vehicle_exactly_at_the_rounding_tolerance_alone():
    # vehicle 0 as above (excess 1e-9 = 1e-9 (1 + 0) to the bit); vehicle 1 far beyond it,
    # so the fleet gets past the all-within-rounding shortcut
    twin = controllers._PIDBatch(PID(1.0, 1.0, 0.0, dt=DT, anti_windup="back-calculation"), 2)
    np.testing.assert_array_equal(twin.update(0.0, np.array([-1e-9, -1.0])), [1e-9, 1.0])
    twin.applied(np.zeros(2))
    np.testing.assert_array_equal(twin.integrator, [0.0, -1.0])


def _three_pid_paths(make):
    """``(update, integrator)`` pairs of one PID: its methods, its fast stepper, its fleet
    twin of one vehicle (floats in, floats out)."""
    pid, fast, twin = make(), make(), controllers._PIDBatch(make(), 1)
    update, _, integrator, _ = fast._stepper()
    return [(pid.update, lambda: pid.integrator), (update, integrator),
            (lambda r, y: twin.update(r, np.array([y]))[0], lambda: twin.integrator[0])]


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
def test_clamping_undoes_a_sample_that_pushed_an_infinite_output_into_the_limit():
    # kp e = 1e308 x 10 overflows to inf: the excess over the limit 1 is inf, not NaN
    for update, integrator in _three_pid_paths(
            lambda: PID(1e308, 1.0, 0.0, dt=DT, limit=1.0, anti_windup="clamp")):
        assert update(10.0, 0.0) == 1.0
        assert update(10.0, 0.0) == 1.0  # integrates dI = 10 DT, then undoes it
        assert integrator() == 0.0


def test_clamping_keeps_a_sample_whose_sign_test_underflows_to_zero():
    # ki dI excess = 1e-300 x 1e-30 x 99.5 underflows to 0.0, which is not > 0: nothing
    # undone, although dI (1e-30) is not 0
    for update, integrator in _three_pid_paths(
            lambda: PID(1e30, 1e-300, 0.0, dt=DT, limit=0.5, anti_windup="clamp")):
        assert update(1e-28, 0.0) == 0.5
        assert update(1e-28, 0.0) == 0.5
        assert integrator() == 0.5 * DT * (1e-28 + 1e-28)


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_an_unlimited_pid_with_an_infinite_output_leaves_its_integrator_alone(sign):
    # the output inf is not beyond the limit inf, so there is no excess (inf - inf) to unwind
    for update, integrator in _three_pid_paths(
            lambda: PID(1e308, 1.0, 0.0, dt=DT, anti_windup="back-calculation")):
        assert update(sign * 10.0, 0.0) == sign * math.inf
        assert integrator() == 0.0


# ----------------------------------------------------------- SuccessiveLoopClosure
VEHICLES = {"seed": VTOLParams.seed().hoverable(), "controlbook": VTOLParams.controlbook()}


@pytest.fixture(params=list(VEHICLES))
def vehicle(request):
    return VEHICLES[request.param]


def test_slc_tracks_a_constant_reference(vehicle):
    g = design.successive_loop_closure(vehicle)
    ctl = SuccessiveLoopClosure(vehicle, g, (1.0, 2.0))
    res = simulate(vehicle, ctl, 40.0)
    np.testing.assert_allclose(res.x[-1, :3], [1.0, 2.0, 0.0], atol=2e-3)
    assert not res.saturated.any()


def test_slc_altitude_step_matches_the_linear_closed_loop(vehicle):
    """Small altitude step: nonlinear flight vs kp/(M s^2 + kd s + kp) (PD on the output)."""
    g = design.successive_loop_closure(vehicle, tr_h=2.0)
    ctl = SuccessiveLoopClosure(vehicle, g, (0.0, 0.2), sigma=0.01)
    res = simulate(vehicle, ctl, 10.0)
    M = vehicle.total_mass
    cl = control.tf([g.kp_h], [M, g.kd_h, g.kp_h])
    _, h_lin = control.forced_response(cl, res.t, 0.2 * np.ones_like(res.t))
    assert np.max(np.abs(res.state("h") - h_lin)) < 0.01 * 0.2


def test_slc_reads_only_the_outputs(vehicle):
    g = design.successive_loop_closure(vehicle)
    ref = signals.stack(signals.square(1.0, period=8.0), signals.step(1.0))
    a = SuccessiveLoopClosure(vehicle, g, ref)
    b = SuccessiveLoopClosure(vehicle, g, ref)
    rng = np.random.default_rng(1)
    for k in range(50):
        x = rng.normal(size=6)
        x3 = x[:3].copy()
        assert a(k * DT, x) == b(k * DT, x3)
    # any sequence of floats will do: a list or tuple of the state or of the outputs
    for as_sequence in (list, tuple):
        a.reset()
        b.reset()
        for k, y in enumerate((x, x3, x)):
            assert a(k * DT, as_sequence(y.tolist())) == b(k * DT, y)


def test_slc_mass_error_gives_the_predicted_steady_state_error():
    """PD with the design's hover thrust on a heavier vehicle: e_h = (M' - M) g / kp_h."""
    p = VTOLParams.controlbook()
    heavy = p.replace(mc=1.1 * p.mc)
    g = design.successive_loop_closure(p, tr_h=3.0)
    res = simulate(heavy, SuccessiveLoopClosure(p, g, (0.0, 1.0)), 20.0)  # within 1e-5 m
    expected = 1.0 - (heavy.weight - p.weight) / g.kp_h
    assert res.state("h")[-1] == pytest.approx(expected, abs=1e-3)
    # an integrator removes it
    res_i = simulate(heavy, SuccessiveLoopClosure(p, g, (0.0, 1.0), ki_h=0.3), 60.0)
    assert res_i.state("h")[-1] == pytest.approx(1.0, abs=2e-3)


def stable_integral_gains(p, g, fraction=0.3):
    """Integral gains at a fraction of the Routh-Hurwitz limit of each loop.

    Altitude: M s^3 + kd s^2 + kp s + ki is stable for ki < kd kp / M. Position (inner
    loop as its DC gain 1): s^3 + (mu/M - g kd) s^2 - g kp s - g ki, stable for
    -ki < (mu/M - g kd)(-g kp) / g.
    """
    M = p.total_mass
    ki_h = fraction * g.kd_h * g.kp_h / M
    ki_z = -fraction * (p.mu / M - p.g * g.kd_z) * (-p.g * g.kp_z) / p.g
    return ki_h, ki_z


def test_slc_without_integrators_leaves_the_predicted_z_error_on_an_asymmetric_vehicle():
    """Unequal rotor masses need a hover torque the design does not feed forward.

    The PD pitch loop supplies it at theta = 0 with theta_r = tau_err / kp_theta, which the
    outer loop can only hold with z_r - z = theta_r / kp_z.
    """
    p = VTOLParams.controlbook()
    other = p.replace(ml=0.9 * p.ml, mr=1.1 * p.mr)
    g = design.successive_loop_closure(p, tr_theta=0.5, separation=5.0)
    res = simulate(other, SuccessiveLoopClosure(p, g, (1.0, 1.0)), 20.0)  # within 2e-4
    tau_err = other.hover_torque - p.hover_torque
    theta_r = tau_err / g.kp_theta
    assert res.log["theta_r"][-1] == pytest.approx(theta_r, rel=0.02)
    assert res.state("z")[-1] == pytest.approx(1.0 - theta_r / g.kp_z, rel=0.02)


@pytest.mark.parametrize("seed", range(4))
def test_slc_designed_on_one_vehicle_flies_perturbed_ones(seed):
    p = VTOLParams.controlbook()
    g = design.successive_loop_closure(p, tr_h=2.0, tr_theta=0.5, separation=5.0)
    other = p.perturbed(0.2, rng=seed)
    ki_h, ki_z = stable_integral_gains(p, g)
    ctl = SuccessiveLoopClosure(p, g, (1.0, 1.0), ki_h=ki_h, ki_z=ki_z)
    res = simulate(other, ctl, 30.0)  # within 3e-4 m
    np.testing.assert_allclose(res.x[-1, :2], [1.0, 1.0], atol=0.01)


def test_slc_flies_an_asymmetric_vehicle_with_integrators():
    design_vehicle = VTOLParams(mc=1.2, Jc=0.006, mr=0.3, ml=0.3, d=0.35, mu=0.2, f_max=20.0)
    g = design.successive_loop_closure(design_vehicle, tr_h=2.0, tr_theta=0.5, separation=5.0)
    ki_h, ki_z = stable_integral_gains(design_vehicle, g)
    ctl = SuccessiveLoopClosure(design_vehicle, g, (0.5, 1.0), ki_h=ki_h, ki_z=ki_z)
    res = simulate(ASYMMETRIC, ctl, 30.0)  # within 1e-4 m
    np.testing.assert_allclose(res.x[-1, :2], [0.5, 1.0], atol=0.01)


def test_slc_applied_keeps_the_altitude_integrator_from_winding_up():
    """A climb the rotors cannot follow: with anti-windup the integrator stays small."""
    p = VTOLParams.controlbook()
    g = design.successive_loop_closure(p, tr_h=1.0)
    ki_h, _ = stable_integral_gains(p, g)
    runs = {}
    for aw in (True, False):
        ctl = SuccessiveLoopClosure(p, g, (0.0, 10.0), ki_h=ki_h, anti_windup=aw)
        runs[aw] = simulate(p, ctl, 15.0)
    # full thrust: both rotors at f_max during the climb
    assert np.max(runs[True].log["F"]) == pytest.approx(2 * p.f_max)
    wound = np.max(runs[False].log["x_I_h"])
    held = np.max(runs[True].log["x_I_h"])
    assert held < 0.5 * wound
    # and the overshoot is smaller
    assert np.max(runs[True].state("h")) < np.max(runs[False].state("h"))


def test_slc_integrators_unwind_by_clamping_unless_told_otherwise():
    p = VTOLParams.controlbook()
    ctl = SuccessiveLoopClosure(p, design.successive_loop_closure(p), (0.0, 1.0), ki_h=1.0,
                                ki_z=-0.01)
    assert ctl.altitude.anti_windup == ctl.position.anti_windup == "clamp"


def test_slc_log_and_dt_check(vehicle):
    g = design.successive_loop_closure(vehicle)
    ref = signals.stack(signals.square(1.0, period=10.0), 1.0)
    ctl = SuccessiveLoopClosure(vehicle, g, ref)
    res = simulate(vehicle, ctl, 5.0, reference=ref)
    assert set(res.log) == {"z_r", "h_r", "theta_r", "F", "tau", "x_I_h", "x_I_z"}
    np.testing.assert_allclose(res.log["z_r"], res.r[:, 0])
    # commanded F, tau are the mixer's image of the commanded rotor forces
    F, tau = res.u_cmd.sum(axis=1), vehicle.d * (res.u_cmd[:, 1] - res.u_cmd[:, 0])
    np.testing.assert_allclose(res.log["F"], F)
    np.testing.assert_allclose(res.log["tau"], tau, atol=1e-12)
    with pytest.raises(ValueError, match="dt = 0.02 s, but simulate runs with dt = 0.01"):
        simulate(vehicle, SuccessiveLoopClosure(vehicle, g, ref, dt=0.02), 1.0)


def test_slc_with_noise_reads_three_outputs():
    p = VTOLParams.controlbook()
    ctl = SuccessiveLoopClosure(p, design.successive_loop_closure(p), (0.5, 1.0))
    res = simulate(p, ctl, 30.0, noise=(0.002, 0.002, 0.001), rng=0)
    np.testing.assert_allclose(res.x[-1, :2], [0.5, 1.0], atol=0.02)


@pytest.mark.parametrize("kwargs, match", [
    (dict(gains=(1, 2, 3)), "gains must be an SLCGains"),
    (dict(reference="up"), "reference must be a callable"),
    (dict(params="controlbook"), r"params must be a VTOLParams \(the design vehicle\), got str$"),
    (dict(dt=-0.01), "dt must be a positive"),
])
def test_slc_bad_input(kwargs, match):
    p = VTOLParams.controlbook()
    args = dict(params=p, gains=design.successive_loop_closure(p), reference=(0, 0)) | kwargs
    with pytest.raises(ValueError, match=match):
        SuccessiveLoopClosure(args.pop("params"), args.pop("gains"), args.pop("reference"),
                              **args)


def test_derivative_of_the_error_kicks_on_a_reference_step():
    dt, sigma, kd = 0.01, 0.05, 2.0
    pid = PID(1.0, 0.0, kd, dt=dt, sigma=sigma, derivative_of="error")
    pid.update(0.0, 0.0)
    # Tustin dirty derivative of a unit step in e: 2 / (2 sigma + dt) at the step
    assert pid.update(1.0, 0.0) == pytest.approx(1.0 + kd * 2 / (2 * sigma + dt))
    assert pid.derivative == pytest.approx(2 / (2 * sigma + dt))
    on_y = PID(1.0, 0.0, kd, dt=dt, sigma=sigma)
    on_y.update(0.0, 0.0)
    assert on_y.update(1.0, 0.0) == pytest.approx(1.0)


def test_derivative_of_error_or_measurement_agree_for_a_constant_reference():
    t = np.arange(0, 2, DT)
    y = np.sin(3 * t)
    a = run_pid(PID(1.0, 0.5, 0.3, dt=DT, derivative_of="error"), np.ones_like(t), y)
    b = run_pid(PID(1.0, 0.5, 0.3, dt=DT), np.ones_like(t), y)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_slc_derivative_of_the_error_tracks_a_ramp_without_the_kd_over_kp_lag():
    """Altitude ramp: PD on the error has zero ramp error in steady state (type 2 loop with a
    zero); PD with the derivative on the output lags by v k_D / k_P (chapter 9)."""
    p = VTOLParams.controlbook()
    g = design.successive_loop_closure(p, tr_h=2.0)
    v = 0.2
    ref = signals.stack(0.0, signals.ramp(v))
    lag = {}
    for where in ("measurement", "error"):
        res = simulate(p, SuccessiveLoopClosure(p, g, ref, derivative_of=where, sigma=0.01),
                       30.0)
        lag[where] = v * res.t[-1] - res.state("h")[-1]
    assert lag["measurement"] == pytest.approx(v * g.kd_h / g.kp_h, rel=0.02)
    assert abs(lag["error"]) < 0.02 * lag["measurement"]
    with pytest.raises(ValueError, match="derivative_of must be"):
        PID(1.0, 0.0, 0.0, dt=DT, derivative_of="output")
