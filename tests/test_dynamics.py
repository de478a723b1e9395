import math
import re

import numpy as np
import pytest
from vehicles import VEHICLES

from vtolbook import SimulationDiverged, VTOLParams, simulate
from vtolbook.dynamics import derivatives, hover_state
from vtolbook.forces import rotor_forces


def off(t, x):
    return 0.0, 0.0


def test_free_fall_is_exact():
    p = VTOLParams.controlbook()
    x0 = [1.0, 10.0, 0.0, 0.5, 2.0, 0.0]
    res = simulate(p, off, 3.0, x0=x0)
    t = res.t
    # no thrust: h is a parabola, z decays with the drag (RK4 is exact for the parabola)
    np.testing.assert_allclose(res.state("h"), 10.0 + 2.0 * t - 0.5 * p.g * t**2, atol=1e-9)
    k = p.mu / p.total_mass
    np.testing.assert_allclose(res.state("z"), 1.0 + 0.5 / k * (1 - np.exp(-k * t)), atol=1e-9)
    np.testing.assert_allclose(res.state("theta"), 0.0)


@pytest.mark.parametrize("name", VEHICLES)
def test_hover_stays_put(name):
    p = VEHICLES[name].hoverable()
    u = p.hover_rotor_forces
    res = simulate(p, lambda t, x: u, 10.0, x0=hover_state(2.0, 5.0))
    np.testing.assert_allclose(res.x[-1], [2.0, 5.0, 0, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(res.u, np.tile(u, (len(res.t), 1)))


def test_seed_vehicle_falls_at_full_throttle():
    p = VTOLParams.seed()
    res = simulate(p, lambda t, x: (p.f_max, p.f_max), 2.0)
    a = 2 * p.f_max / p.total_mass - p.g
    assert a < 0
    np.testing.assert_allclose(res.state("h"), 0.5 * a * res.t**2, atol=1e-9)


def test_saturation_is_applied():
    p = VTOLParams.controlbook()
    res = simulate(p, lambda t, x: (-5.0, 3 * p.f_max), 0.5)
    np.testing.assert_array_equal(res.u[:, 0], 0.0)
    np.testing.assert_array_equal(res.u[:, 1], p.f_max)
    np.testing.assert_array_equal(res.u_cmd, np.tile([-5.0, 3 * p.f_max], (len(res.t), 1)))
    assert res.saturated.all()


def test_torque_sign_right_rotor_pitches_up_and_drives_negative_z():
    p = VTOLParams.controlbook()
    F, tau = p.hover_force, 0.05
    u = rotor_forces(F, tau, p)
    res = simulate(p, lambda t, x: u, 1.0)
    theta = res.state("theta")
    # constant torque from rest: theta = tau t^2 / (2 J) (the vehicle is symmetric)
    np.testing.assert_allclose(theta, tau * res.t**2 / (2 * p.inertia), rtol=1e-9, atol=1e-12)
    assert res.state("z")[-1] < 0  # thrust tilts towards -z


def test_controller_called_once_per_sample_with_held_input():
    p = VTOLParams.controlbook()
    calls = []

    def ctl(t, x):
        calls.append(t)
        return p.hover_rotor_forces

    res = simulate(p, ctl, 1.0, dt=0.1)
    assert len(calls) == len(res.t) == 11
    np.testing.assert_allclose(calls, res.t)


def test_zero_order_hold_between_samples():
    """A step in the command at t = 0.05 acts only from the next sample on."""
    p = VTOLParams.controlbook()
    f0 = p.hover_rotor_forces[0]
    res = simulate(p, lambda t, x: (f0 + 1.0, f0 + 1.0) if t >= 0.05 else (f0, f0), 0.3, dt=0.1)
    # hdot still zero at t = 0.1: the input held over the first sample was hover
    assert res.x[1, 4] == pytest.approx(0.0, abs=1e-12)
    assert res.x[2, 4] == pytest.approx(2.0 / p.total_mass * 0.1)


def test_reference_is_recorded():
    p = VTOLParams.controlbook()
    res = simulate(p, lambda t, x: p.hover_rotor_forces, 1.0, reference=lambda t: (t, 2 * t))
    assert res.r.shape == (len(res.t), 2)
    np.testing.assert_allclose(res.r[:, 1], 2 * res.t)
    # a scalar reference is one column, of floats even when it gives integers
    res = simulate(p, off, 0.05, reference=lambda t: 3 if t > 0.015 else 0)
    assert res.r.dtype == np.float64
    np.testing.assert_array_equal(res.r, [[0.0], [0.0], [3.0], [3.0], [3.0], [3.0]])


def test_force_torque_of_result():
    p = VTOLParams.controlbook()
    res = simulate(p, lambda t, x: (1.0, 2.0), 0.1)
    F, tau = res.force_torque
    np.testing.assert_allclose(F, 3.0)
    np.testing.assert_allclose(tau, p.d)


def test_divergence_is_reported_with_time():
    p = VTOLParams.controlbook()

    def unstable(t, x):  # positive feedback on pitch
        F, tau = p.hover_force, 50.0 * x[2] + 10.0 * x[5]
        return rotor_forces(F, tau, p)

    with pytest.raises(SimulationDiverged, match=r"diverged between t = .* s") as info:
        simulate(p, unstable, 200.0, x0=[0, 0, 0.01, 0, 0, 0], dt=0.05)
    assert 0 < info.value.t < 200.0


def test_bad_controller_output():
    p = VTOLParams.controlbook()
    with pytest.raises(ValueError, match="two rotor forces"):
        simulate(p, lambda t, x: 3.0, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        simulate(p, lambda t, x: (math.nan, 1.0), 1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_final=-1.0), "t_final"),
    (dict(t_final=1.0, dt=0.0), "dt"),
    (dict(t_final=0.01, dt=0.1), "longer than"),
    (dict(t_final=1.0, x0=[0, 0, 0]), "x0"),
    (dict(t_final=1.0, x0=[0, 0, np.nan, 0, 0, 0]), "x0"),
    # not numbers: the same message, not numpy's
    (dict(t_final=1.0, x0=["up", 0, 0, 0, 0, 0]),
     r"^x0 must be 6 finite numbers \(z, h, theta, zdot, hdot, thetadot\), got \['up', 0"),
    (dict(t_final=1.0, x0=[1j, 0, 0, 0, 0, 0]), r"^x0 must be 6 finite numbers .*, got \[1j, 0"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(VTOLParams.controlbook(), off, **kwargs)


def test_x0_may_be_a_column():
    p = VTOLParams.controlbook()
    x0 = [0.5, 1.0, 0.1, 0.0, 0.2, 0.0]
    column = simulate(p, off, 0.05, x0=np.array(x0)[:, None])
    np.testing.assert_array_equal(column.x, simulate(p, off, 0.05, x0=x0).x)


@pytest.mark.parametrize("u", [(-math.inf, 1.0), (math.inf, 1.0), (1.0, -math.inf),
                               (1.0, math.inf), (math.nan, 1.0), (1.0, math.nan)])
def test_non_finite_rotor_forces_are_refused_at_the_sample(u):
    p = VTOLParams.controlbook()

    def late(t, x):  # finite until the third sample
        return u if t > 0.015 else p.hover_rotor_forces

    with pytest.raises(ValueError, match=rf"^the controller returned non-finite rotor forces "
                       rf"\({re.escape(str(u[0]))}, {re.escape(str(u[1]))}\) at t = 0\.020 s$"):
        simulate(p, late, 0.1)


def test_a_command_within_the_limits_is_applied_to_the_bit():
    """Clipping changes only forces outside [0, f_max]: -0.0 and f_max are applied as given."""
    p = VTOLParams.controlbook()
    res = simulate(p, lambda t, x: (-0.0, p.f_max) if t < 0.015 else (p.f_max, -0.0), 0.05)
    assert res.u.tobytes() == res.u_cmd.tobytes()
    assert np.signbit(res.u[0, 0]) and np.signbit(res.u[-1, 1])


def test_a_pitch_overflowing_inside_a_step_is_a_divergence():
    # 1e308 N m: the pitch acceleration overflows, so does a stage's pitch, whose sine
    # raises inside the step
    p = VTOLParams.controlbook()
    with pytest.raises(SimulationDiverged,
                       match=r"^simulation diverged between t = 0\.000 s and t = 0\.010 s"):
        simulate(p, off, 0.1, disturbance=(0.0, 0.0, 1e308))


def test_the_noise_seed_defaults_to_zero():
    p = VTOLParams.controlbook()
    sigma = (0.01, 0.02, 0.005)
    default = simulate(p, off, 0.05, noise=sigma)
    np.testing.assert_array_equal(default.y, simulate(p, off, 0.05, noise=sigma, rng=0).y)
    assert not np.array_equal(default.y, simulate(p, off, 0.05, noise=sigma, rng=1).y)


def test_derivatives_dimension_errors_and_batching():
    p = VTOLParams.controlbook()
    with pytest.raises(ValueError, match="6 components"):
        derivatives(np.zeros(4), np.zeros(2), p)
    with pytest.raises(ValueError, match="2 components"):
        derivatives(np.zeros(6), np.zeros(3), p)
    X = np.random.default_rng(0).normal(size=(5, 6))
    U = np.random.default_rng(1).uniform(0, 5, size=(5, 2))
    batch = derivatives(X, U, p)
    for i in range(5):
        np.testing.assert_allclose(batch[i], derivatives(X[i], U[i], p))


# ------------------------------------------------- the controller contract (issue 5 §1)
class Recorder:
    """A controller that records what simulate gives it and calls back."""

    def __init__(self, u, dt=None):
        self.u = u
        if dt is not None:
            self.dt = dt
        self.seen, self.applied_calls, self.resets = [], [], 0

    def __call__(self, t, y):
        self.seen.append(np.array(y))
        return self.u

    def applied(self, t, u):
        self.applied_calls.append((t, u))

    def reset(self):
        self.resets += 1
        self.seen.clear()

    def log(self):
        return {"n": float(len(self.seen)), "pair": (1.0, 2.0)}


def test_without_noise_the_controller_sees_the_state_and_y_is_x():
    p = VTOLParams.controlbook()
    ctl = Recorder(p.hover_rotor_forces)
    res = simulate(p, ctl, 0.5, x0=[1, 2, 0.1, 0, 0, 0])
    assert all(y.shape == (6,) for y in ctl.seen)
    np.testing.assert_array_equal(np.array(ctl.seen), res.x)
    assert res.y is res.x
    assert res.disturbance is None


def test_noise_gives_measured_outputs_reproducibly():
    p = VTOLParams.controlbook()
    sigma = (0.01, 0.02, 0.005)
    ctl = Recorder(p.hover_rotor_forces)
    res = simulate(p, ctl, 20.0, noise=sigma, rng=3)
    assert res.y.shape == (len(res.t), 3)
    assert all(y.shape == (3,) for y in ctl.seen)
    np.testing.assert_array_equal(np.array(ctl.seen), res.y)
    err = res.y - res.x[:, :3]
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.1)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=3 * max(sigma) / np.sqrt(len(err)))
    again = simulate(p, Recorder(p.hover_rotor_forces), 20.0, noise=sigma, rng=3)
    np.testing.assert_array_equal(again.y, res.y)
    other = simulate(p, Recorder(p.hover_rotor_forces), 20.0, noise=sigma, rng=4)
    assert not np.allclose(other.y, res.y)
    gen = simulate(p, Recorder(p.hover_rotor_forces), 20.0, noise=sigma,
                   rng=np.random.default_rng(3))
    np.testing.assert_array_equal(gen.y, res.y)
    # the default is reproducible too
    d1 = simulate(p, Recorder(p.hover_rotor_forces), 1.0, noise=sigma)
    d2 = simulate(p, Recorder(p.hover_rotor_forces), 1.0, noise=sigma)
    np.testing.assert_array_equal(d1.y, d2.y)


def test_zero_noise_gives_exact_outputs():
    p = VTOLParams.controlbook()
    res = simulate(p, Recorder(p.hover_rotor_forces), 1.0, x0=[1, 2, 0.1, 0, 0.3, 0],
                   noise=(0, 0, 0))
    np.testing.assert_array_equal(res.y, res.x[:, :3])


def test_applied_receives_the_clipped_forces_each_sample():
    p = VTOLParams.controlbook()
    ctl = Recorder((-1.0, 2 * p.f_max))
    res = simulate(p, ctl, 0.3, dt=0.1)
    assert [t for t, _ in ctl.applied_calls] == pytest.approx(list(res.t))
    assert all(u == (0.0, p.f_max) for _, u in ctl.applied_calls)
    assert all(type(f) is float for _, u in ctl.applied_calls for f in u)


def test_reset_is_called_once_and_log_is_recorded():
    p = VTOLParams.controlbook()
    ctl = Recorder(p.hover_rotor_forces)
    ctl.seen.append("stale")
    res = simulate(p, ctl, 0.5, dt=0.1)
    assert ctl.resets == 1
    np.testing.assert_array_equal(res.log["n"], np.arange(1, 7))
    assert res.log["pair"].shape == (6, 2)


def test_a_log_that_is_not_a_dict_at_the_first_sample_is_named():
    p = VTOLParams.controlbook()
    calls = []

    class Late:
        def __call__(self, t, y):
            return p.hover_rotor_forces

        def log(self):  # a dict from the second sample on
            calls.append(1)
            return None if len(calls) == 1 else {"a": 1.0}

    with pytest.raises(ValueError, match=r"^control\.log\(\) must return a dict, got None$"):
        simulate(p, Late(), 0.05)


def test_log_with_changing_keys_is_refused():
    p = VTOLParams.controlbook()
    calls = []

    class Bad:
        def __call__(self, t, y):
            return p.hover_rotor_forces

        def log(self):
            calls.append(1)
            return {"a": 1.0} if len(calls) == 1 else {"b": 2.0}

    with pytest.raises(ValueError, match="same keys at every sample"):
        simulate(p, Bad(), 0.1)


def test_controller_dt_must_match():
    p = VTOLParams.controlbook()
    with pytest.raises(ValueError, match=r"dt = 0.02 s, but simulate runs with dt = 0.01 s"):
        simulate(p, Recorder(p.hover_rotor_forces, dt=0.02), 1.0)
    simulate(p, Recorder(p.hover_rotor_forces, dt=0.02), 1.0, dt=0.02)  # fine


def test_constant_disturbances_match_closed_form():
    p = VTOLParams.controlbook()
    M, J = p.total_mass, p.inertia
    hover = p.hover_rotor_forces
    Fz, Fh, tau_d = 0.4, 0.3, 0.002
    # a gust on h from hover: h = Fh t^2 / (2M)
    res = simulate(p, lambda t, x: hover, 2.0, disturbance=(0.0, Fh, 0.0))
    np.testing.assert_allclose(res.state("h"), Fh * res.t**2 / (2 * M), atol=1e-9)
    np.testing.assert_array_equal(res.disturbance, np.tile([0.0, Fh, 0.0], (len(res.t), 1)))
    # wind on z against the drag: M z'' = Fz - mu z'
    res = simulate(p, lambda t, x: hover, 5.0, disturbance=(Fz, 0.0, 0.0))
    k = p.mu / M
    z = Fz / p.mu * (res.t - (1 - np.exp(-k * res.t)) / k)
    np.testing.assert_allclose(res.state("z"), z, atol=1e-9)
    np.testing.assert_allclose(res.state("h"), 0.0, atol=1e-12)
    # a torque: theta = tau t^2 / (2 J) (symmetric vehicle)
    res = simulate(p, lambda t, x: hover, 0.5, disturbance=(0.0, 0.0, tau_d))
    np.testing.assert_allclose(res.state("theta"), tau_d * res.t**2 / (2 * J), rtol=1e-7,
                               atol=1e-12)


def test_disturbance_callable_is_sampled_and_held():
    p = VTOLParams.controlbook()
    hover = p.hover_rotor_forces
    calls = []

    def gust(t):
        calls.append(t)
        return (0.0, 1.0 if t >= 0.5 else 0.0, 0.0)

    res = simulate(p, lambda t, x: hover, 1.0, dt=0.1, disturbance=gust)
    assert len(calls) == len(res.t)
    np.testing.assert_array_equal(res.disturbance[:, 1], (res.t >= 0.5 - 1e-12) * 1.0)
    # h moves only after the sample at t = 0.5
    assert res.state("h")[5] == pytest.approx(0.0, abs=1e-15)
    assert res.state("h")[-1] == pytest.approx(1.0 * 0.5**2 / (2 * p.total_mass), rel=1e-9)


def test_derivatives_of_a_tilted_symmetric_vehicle_are_the_closed_form():
    """Equal rotor masses: M zddot = -F sin(theta) - mu zdot, M hddot = F cos(theta) - M g,
    J thetaddot = d (f_r - f_l), at a pitch where sin and cos are far from 0 and 1."""
    p = VTOLParams.controlbook()
    theta, zdot, thetadot, (f_l, f_r) = math.pi / 3, 0.5, 0.7, (3.0, 5.0)
    xdot = derivatives(np.array([0.0, 0.0, theta, zdot, 0.0, thetadot]), np.array([f_l, f_r]), p)
    M, F = p.total_mass, f_l + f_r
    np.testing.assert_allclose(xdot, [zdot, 0.0, thetadot,
                                      (-F * math.sin(theta) - p.mu * zdot) / M,
                                      F * math.cos(theta) / M - p.g,
                                      p.d * (f_r - f_l) / p.inertia], rtol=1e-12)


def test_derivatives_with_disturbance():
    p = VTOLParams.controlbook()
    x = np.array([0, 0, 0.2, 0.1, 0, 0.3])
    u = np.array([3.0, 4.0])
    d = np.array([0.5, -0.2, 0.01])
    base = derivatives(x, u, p)
    with_d = derivatives(x, u, p, disturbance=d)
    M, J = p.total_mass, p.inertia
    np.testing.assert_allclose(with_d - base, [0, 0, 0, d[0] / M, d[1] / M, d[2] / J],
                               atol=1e-14)
    with pytest.raises(ValueError, match="disturbance must have 3 components"):
        derivatives(x, u, p, disturbance=[1.0, 2.0])
    # one row per state, as documented: (n, 6) states, (n, 2) inputs, (n, 3) disturbances
    X = np.array([x, 2 * x, -x])
    U = np.array([u, u[::-1], 2 * u])
    D = np.array([d, -d, 3 * d])
    rows = derivatives(X, U, p, disturbance=D)
    assert rows.shape == (3, 6)
    for k in range(3):
        np.testing.assert_array_equal(rows[k], derivatives(X[k], U[k], p, disturbance=D[k]))


NOISE_UNITS = re.escape("(sigma_z, sigma_h, sigma_theta) in (m, m, rad)")
DISTURBANCE_UNITS = re.escape("(F_z, F_h, tau_d) in (N, N, N m)")


@pytest.mark.parametrize("kwargs, match", [
    # the whole message: what is wrong, the components and their units, the value given
    (dict(noise=(0.1, 0.1)), rf"^noise must be three numbers {NOISE_UNITS}, got \(0\.1, 0\.1\)$"),
    (dict(noise=(0.1, -0.1, 0.1)), "standard deviations must be >= 0"),
    (dict(noise=(0.1, np.nan, 0.1)), "noise must be finite"),
    (dict(disturbance=(1.0, 2.0)),
     rf"^disturbance must be three numbers {DISTURBANCE_UNITS}, got \(1\.0, 2\.0\)$"),
    (dict(disturbance="wind"),
     rf"^disturbance must be three numbers {DISTURBANCE_UNITS}, got 'wind'$"),
    # complex numbers are not forces or standard deviations (numpy would drop the imaginary
    # part with a warning, not refuse them)
    (dict(disturbance=(0.3 + 0.1j, 0.0, 0.0)), "^disturbance must be three numbers "),
    (dict(noise=(0.01, 0.01j, 0.0)), "^noise must be three numbers "),
    (dict(disturbance=lambda t: 1.0), r"disturbance\(t\) must return three numbers"),
    (dict(disturbance=lambda t: (0, np.inf, 0)), "non-finite"),
])
def test_bad_noise_and_disturbance(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(VTOLParams.controlbook(), off, 1.0, **kwargs)


def test_log_false_skips_the_log():
    p = VTOLParams.controlbook()

    class Counting(Recorder):
        calls = 0

        def log(self):
            Counting.calls += 1
            return {"n": 1.0}

    res = simulate(p, Counting(p.hover_rotor_forces), 0.5, log=False)
    assert res.log == {} and Counting.calls == 0
    res = simulate(p, Counting(p.hover_rotor_forces), 0.5)
    assert Counting.calls == len(res.t)


def test_log_values_that_do_not_stack_are_refused():
    p = VTOLParams.controlbook()
    sizes = iter(range(1, 1000))

    class Ragged:
        def __call__(self, t, y):
            return p.hover_rotor_forces

        def log(self):
            return {"a": tuple(range(next(sizes)))}

    with pytest.raises(ValueError, match=r"^control\.log\(\) returned values that do not stack "
                       r"into arrays \(each key needs numbers of the same shape at every "
                       r"sample\)$"):
        simulate(p, Ragged(), 0.1)


class Fast:
    """A controller with a fast path (as vtolbook's have): simulate flies that, not the calls."""

    dt = 0.01

    def __init__(self, reads_outputs_only=False):
        self.flights, self.logged, self.closed = [], 0, 0
        self.reads_outputs_only = reads_outputs_only

    def __call__(self, t, y):  # pragma: no cover - the fast path flies instead
        raise AssertionError("flown through its __call__")

    def _flight(self, times, state_measured, log):
        self.flights.append((times, state_measured, log))
        outer = self

        class Flight:
            reads_outputs_only = self.reads_outputs_only
            applied = None

            def command(self, i, *y):
                return (1.0 + i, float(len(y)))

            def log_row(self):
                outer.logged += 1
                return outer.logged

            def log_arrays(self, rows):
                return {"rows": np.array(rows, dtype=float)}

            def close(self):
                outer.closed += 1

        return Flight()


def test_simulate_flies_a_controllers_fast_path():
    p = VTOLParams.controlbook()
    ctl = Fast()
    res = simulate(p, ctl, 0.03)
    assert ctl.flights == [([0.0, 0.01, 0.02, 0.03], True, True)]
    assert type(ctl.flights[0][1]) is bool
    np.testing.assert_array_equal(res.u_cmd, [[1.0, 6.0], [2.0, 6.0], [3.0, 6.0], [4.0, 6.0]])
    np.testing.assert_array_equal(res.log["rows"], [1.0, 2.0, 3.0, 4.0])
    assert ctl.closed == 1
    # with noise the state is not measured; without a log no row is asked for
    ctl = Fast()
    res = simulate(p, ctl, 0.03, noise=(0.0, 0.0, 0.0), log=False)
    assert ctl.flights[0][1:] == (False, False) and type(ctl.flights[0][1]) is bool
    assert ctl.logged == 0 and res.log == {}
    np.testing.assert_array_equal(res.u_cmd[:, 1], 3.0)  # the three outputs
    res = simulate(p, Fast(reads_outputs_only=True), 0.03)
    np.testing.assert_array_equal(res.u_cmd[:, 1], 3.0)


def test_noise_and_disturbance_may_be_columns():
    """A (3, 1) column, as numpy writes a vector in control code, is the same triple."""
    p = VTOLParams.controlbook()
    u = p.hover_rotor_forces
    flat = simulate(p, lambda t, y: u, 0.5, disturbance=(0.3, -0.2, 0.01),
                    noise=(0.01, 0.02, 0.003))
    column = simulate(p, lambda t, y: u, 0.5, disturbance=np.array([[0.3], [-0.2], [0.01]]),
                      noise=np.array([[0.01], [0.02], [0.003]]))
    np.testing.assert_array_equal(column.x, flat.x)
    np.testing.assert_array_equal(column.y, flat.y)
    np.testing.assert_array_equal(column.disturbance, flat.disturbance)
    assert flat.x[-1, 3] != 0.0  # the disturbance acted


def test_derivatives_take_the_sympy_hover_point():
    """The hover forces of the sympy derivation (chapter 4) plug into the numeric plant.

    Sympy numbers are objects to numpy: only ``dtype=float`` makes them numbers the plant's
    ``sin`` and arithmetic accept.
    """
    import sympy as sp

    from vtolbook import mechanics

    s = mechanics.symbols()
    for p in VEHICLES.values():
        op = mechanics.hover_operating_point()
        values = mechanics.param_values(p)
        u = [op[s.f_l].subs(values), op[s.f_r].subs(values)]
        assert all(isinstance(f, sp.Basic) for f in u)
        xdot = derivatives([sp.Integer(0)] * 6, u, p)
        assert xdot.dtype == np.float64
        np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
        # and a disturbance written with sympy numbers
        d = [sp.Float(0.3), sp.Integer(0), sp.Rational(1, 100)]
        pushed = derivatives(np.zeros(6), [float(f) for f in u], p, disturbance=d)
        assert pushed.dtype == np.float64
        np.testing.assert_array_equal(
            pushed, derivatives(np.zeros(6), [float(f) for f in u], p,
                                disturbance=[0.3, 0.0, 0.01]))
