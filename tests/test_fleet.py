"""simulate_fleet: one design flown on many vehicles, vectorized, equal to simulate's runs."""

import numpy as np
import pytest
from test_state_space import Design

from vtolbook import (
    SimulationDiverged,
    VTOLParams,
    design,
    dynamics,
    signals,
    simulate,
    simulate_fleet,
)
from vtolbook.controllers import (
    DisturbanceObserverFeedback,
    ObserverFeedback,
    StateFeedback,
    SuccessiveLoopClosure,
)
from vtolbook.forces import rotor_forces

P = VTOLParams.controlbook()
D = Design(P)


@pytest.fixture(autouse=True)
def _batch_path(monkeypatch):
    """Fly every fleet here on the batch path, however small.

    Small fleets of vtolbook's controllers are flown one vehicle at a time; that path is
    tested in tests/test_fast_paths.py.
    """
    monkeypatch.setattr(dynamics, "FLEET_BATCH_MIN", 1)


#: z_r = 2 m, then 0 from t = 3 s; h_r = 1 m from t = 1 s
REF = signals.stack(signals.square(1.0, period=6.0, offset=1.0), signals.step(1.0, start=1.0))
VEHICLES = [P.perturbed(0.2, rng=k) for k in range(6)] + [
    VTOLParams(mc=1.1, Jc=0.005, mr=0.3, ml=0.2, d=0.32, mu=0.12, f_max=10.0)]
CONTROLLERS = {
    "slc": lambda: SuccessiveLoopClosure(P, design.successive_loop_closure(P), REF, ki_h=0.02,
                                         ki_z=-0.001, theta_max=0.3),
    "state": lambda: StateFeedback(P, D.KI_lon, D.KI_lat, REF, ki_lon=D.ki_lon,
                                   ki_lat=D.ki_lat),
    "observer": lambda: ObserverFeedback(P, D.K_lon, D.K_lat, D.L_lon, D.L_lat, REF,
                                         xhat0=[0.1, 0, 0, 0, 0, 0]),
    "dob": lambda: DisturbanceObserverFeedback(P, D.K_lon, D.K_lat, *D.disturbance_observer(),
                                               REF, E_lat="input"),
}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_fleet_equals_one_simulate_per_vehicle(name):
    ctl = CONTROLLERS[name]()
    noise = None if name == "state" else (0.002, 0.002, 0.001)
    kwargs = dict(noise=noise, rng=7, disturbance=lambda t: (0.1, 0.2 * (t > 2), 0.001),
                  reference=REF)
    # 4 s: the h step at 1 s, the gust from 2 s, the z step back at 3 s
    fleet = simulate_fleet(VEHICLES, ctl, 4.0, **kwargs)
    gens = np.random.default_rng(7).spawn(len(VEHICLES))
    assert len(fleet) == len(VEHICLES)
    for k, (run, v) in enumerate(zip(fleet, VEHICLES, strict=True)):
        kw = dict(kwargs, rng=gens[k])
        alone = simulate(v, ctl, 4.0, **kw)
        assert run.params is v
        np.testing.assert_allclose(run.x, alone.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(run.u, alone.u, rtol=0, atol=1e-10)
        np.testing.assert_allclose(run.u_cmd, alone.u_cmd, rtol=0, atol=1e-10)
        np.testing.assert_allclose(run.y, alone.y, rtol=0, atol=1e-10)
        np.testing.assert_allclose(run.r, alone.r)
        np.testing.assert_array_equal(run.disturbance, alone.disturbance)
        assert set(run.log) == set(alone.log)
        for key in run.log:
            np.testing.assert_allclose(run.log[key], alone.log[key], rtol=0, atol=1e-9)


def test_plain_function_controller_falls_back_to_simulate():
    calls = []

    def hover(t, x):
        calls.append(x.shape)
        return P.hover_rotor_forces

    x0 = np.array([[0, 1, 0, 0, 0, 0], [0, 2, 0, 0, 0, 0]], dtype=float)
    runs = simulate_fleet([P, P], hover, 1.0, x0=x0)
    assert [r.x[0, 1] for r in runs] == [1.0, 2.0]
    assert len(calls) == 2 * len(runs[0].t) and set(calls) == {(6,)}


def test_fleet_x0_broadcast_and_per_vehicle():
    ctl = CONTROLLERS["slc"]()
    runs = simulate_fleet(VEHICLES[:2], ctl, 0.5, x0=[0, 1, 0, 0, 0, 0])
    assert all(r.x[0, 1] == 1.0 and r.disturbance is None for r in runs)
    assert runs[0].log and simulate_fleet(VEHICLES[:2], ctl, 0.1, log=False)[0].log == {}
    with pytest.raises(ValueError, match=r"one row of 6 per vehicle, shape \(2, 6\); got "
                                         r"shape \(3, 6\)$"):
        simulate_fleet(VEHICLES[:2], ctl, 0.5, x0=np.zeros((3, 6)))


def test_fleet_divergence_names_the_vehicle():
    class Runaway(SuccessiveLoopClosure):
        pass

    g = design.successive_loop_closure(P)
    # twenty times the pitch gain with the wrong sign: without saturation the pitch loop
    # runs away in 2 s (with the gain's own size, in 13 s)
    bad = design.SLCGains(**{**g.__dict__, "kp_theta": -20.0 * g.kp_theta})
    ctl = Runaway(P, bad, (0.0, 0.0))
    far = P.replace(f_max=1e7)  # no saturation
    with pytest.raises(SimulationDiverged, match=r"vehicle 1 diverged between t = ") as info:
        simulate_fleet([P, far], ctl, 10.0, x0=[0, 0, 0.01, 0, 0, 0])
    assert 0 < info.value.t < 10.0


def test_fleet_bad_input_and_dt():
    ctl = CONTROLLERS["slc"]()
    with pytest.raises(ValueError, match="^vehicles must be a non-empty sequence of VTOLParams$"):
        simulate_fleet([], ctl, 1.0)
    with pytest.raises(ValueError, match="non-empty sequence of VTOLParams"):
        simulate_fleet(["seed"], ctl, 1.0)
    with pytest.raises(ValueError, match="standard deviations must be >= 0"):
        simulate_fleet([P], ctl, 1.0, noise=(0.01, -0.01, 0.01))
    with pytest.raises(ValueError, match="dt = 0.01 s, but simulate runs with dt = 0.02 s"):
        simulate_fleet([P], ctl, 1.0, dt=0.02)
    with pytest.raises(ValueError, match="needs the full state"):
        simulate_fleet([P], CONTROLLERS["state"](), 1.0, noise=(0.01, 0.01, 0.01))


def test_fleet_clips_each_rotor():
    class Greedy:
        def batch(self, n):
            return self

        def reset(self):
            pass

        def __call__(self, t, Y):
            return rotor_forces(np.full(len(Y), 100.0), np.zeros(len(Y)), P)

    runs = simulate_fleet([P, P.replace(f_max=12.0)], Greedy(), 0.2)
    assert np.all(runs[0].u == P.f_max) and np.all(runs[1].u == 12.0)
    assert np.all(runs[1].u_cmd == 50.0) and runs[1].saturated.all()


# the batch arithmetic's corners: saturated climbs (anti-windup of each kind), the dirty
# derivative of the error, zero gains (integrators logged but not used), a constant
# disturbance; 8 vehicles, which saturate at different times, for 6 s: each saturating
# controller saturates some vehicle by t = 4.3 s (and clamping ends by 4.5 s)
SATURATING = {
    "slc_pd": lambda: SuccessiveLoopClosure(P, design.successive_loop_closure(P), (2.0, 10.0),
                                            theta_max=0.2),
    "slc_back_calculation": lambda: SuccessiveLoopClosure(
        P, design.successive_loop_closure(P), (3.0, 30.0), ki_h=0.5, ki_z=-0.01,
        anti_windup="back-calculation", derivative_of="error"),
    "slc_no_anti_windup": lambda: SuccessiveLoopClosure(
        P, design.successive_loop_closure(P), REF, ki_h=0.3, ki_z=-0.01, anti_windup=False),
    "state_ki_zero": lambda: StateFeedback(P, D.KI_lon, D.KI_lat, (8.0, 40.0), ki_lon=0.0,
                                           ki_lat=D.ki_lat, anti_windup="back-calculation"),
    "state_clamp": lambda: StateFeedback(P, D.KI_lon, D.KI_lat, (8.0, 40.0), ki_lon=D.ki_lon,
                                         ki_lat=D.ki_lat),
}


@pytest.mark.parametrize("name", SATURATING)
def test_fleet_equals_simulate_when_saturated(name):
    vehicles = VEHICLES + [P.perturbed(0.3, rng=11)]
    ctl = SATURATING[name]()
    fleet = simulate_fleet(vehicles, ctl, 6.0, disturbance=(0.3, -0.2, 0.01))
    if name != "state_ki_zero":  # with ki_lon = 0 the climb never reaches the altitude loop
        assert any(run.saturated.any() for run in fleet)
    for run, v in zip(fleet, vehicles, strict=True):
        alone = simulate(v, ctl, 6.0, disturbance=(0.3, -0.2, 0.01))
        np.testing.assert_array_equal(run.disturbance, alone.disturbance)
        np.testing.assert_allclose(run.x, alone.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(run.u_cmd, alone.u_cmd, rtol=0, atol=1e-9)
        np.testing.assert_allclose(run.u, alone.u, rtol=0, atol=1e-9)
        assert set(run.log) == set(alone.log)
        for key in run.log:
            np.testing.assert_allclose(run.log[key], alone.log[key], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_twins_log_after_reset_is_n_copies_of_its_controllers(name):
    ctl = CONTROLLERS[name]()
    ctl.reset()
    twin = ctl.batch(3)
    twin.reset()
    single, many = ctl.log(), twin.log()
    assert set(many) == set(single)
    for key, value in single.items():
        expected = np.broadcast_to(np.asarray(value, float), (3, *np.shape(value)))
        np.testing.assert_array_equal(many[key], expected, err_msg=key)


@pytest.mark.parametrize("column, vehicle", [(1, 1), (0, 2)])       # h: F, z: tau
def test_a_twin_names_the_vehicle_whose_command_diverged(column, vehicle):
    twin = CONTROLLERS["state"]().batch(3)
    twin.reset()
    Y = np.zeros((3, 6))
    Y[vehicle, column] = 1e12
    with pytest.raises(SimulationDiverged, match=rf"^StateFeedback diverged on vehicle {vehicle} "
                       r"at t = 0.250 s \(an unstable design\?\)$") as error:
        twin(0.25, Y)
    assert error.value.t == 0.25
    np.testing.assert_array_equal(error.value.x, Y[vehicle])
    with pytest.raises(ValueError, match=r"^StateFeedback needs the full state \(z, h, theta, "
                       r"zdot, hdot, thetadot\) of each vehicle; use ObserverFeedback with "
                       r"noise$"):
        twin(0.25, Y[:, :3])


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("loop", ["lon", "lat"])
def test_a_twin_counts_a_command_of_exactly_the_limit_as_diverged(loop, sign):
    # F = F_e + h_r - h and tau = tau_e + z_r - z (unit gains): vehicle 1, at rest at 0,
    # commands exactly +-1e9 N (or N m); vehicles 0 and 2, 1 m and 2 m beyond it, less
    limit = sign * 1e9
    h_r, z_r = (limit - P.hover_force, 0.0) if loop == "lon" else (0.0, limit - P.hover_torque)
    assert P.hover_force + h_r == limit or P.hover_torque + z_r == limit
    twin = StateFeedback(P, np.array([[1.0, 0.0]]), np.array([[1.0, 0.0, 0.0, 0.0]]),
                         (z_r, h_r), kr_lon=1.0, kr_lat=1.0).batch(3)
    twin.reset()
    Y = np.zeros((3, 6))
    Y[:, 1 if loop == "lon" else 0] = [sign, 0.0, 2.0 * sign]
    with pytest.raises(SimulationDiverged, match=r"^StateFeedback diverged on vehicle 1 "):
        twin(0.0, Y)


def test_fleet_noise_is_drawn_from_seed_0_by_default():
    ctl = CONTROLLERS["slc"]()
    noise = (0.01, 0.02, 0.001)
    default = simulate_fleet(VEHICLES[:2], ctl, 0.1, noise=noise)
    for rng in (0, np.random.default_rng(0)):
        for run, same in zip(default, simulate_fleet(VEHICLES[:2], ctl, 0.1, noise=noise, rng=rng),
                             strict=True):
            np.testing.assert_array_equal(run.y, same.y)
    other = simulate_fleet(VEHICLES[:2], ctl, 0.1, noise=noise, rng=1)
    assert not np.array_equal(default[0].y, other[0].y)


def test_a_fleet_starting_beyond_the_limit_diverges_in_its_first_step():
    """As simulate: the initial state is not checked, the first step's result is."""
    ctl = CONTROLLERS["slc"]()
    x0 = [2.0 * dynamics.DIVERGENCE_LIMIT, 0.0, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(SimulationDiverged) as alone:
        simulate(P, ctl, 0.1, x0=x0)
    with pytest.raises(SimulationDiverged,
                       match=r"^vehicle 1 diverged between t = 0\.000 s and t = 0\.010 s") as info:
        simulate_fleet([P, P], ctl, 0.1, x0=[[0.0] * 6, x0])
    assert info.value.t == alone.value.t == 0.0
    np.testing.assert_array_equal(info.value.x, x0)
    np.testing.assert_array_equal(alone.value.x, x0)


class HoverBatch:
    """A batch controller without a fast path (so the batch path flies it): hover forces."""

    dt = 0.01

    def __init__(self, f=P.hover_rotor_forces):
        self.f, self.applied_at = f, []

    def batch(self, n):
        return self

    def reset(self):
        pass

    def __call__(self, t, Y):
        return np.full(len(Y), self.f[0]), np.full(len(Y), self.f[1])

    def applied(self, t, U):
        self.applied_at.append(t)


def test_a_batch_fleet_records_what_simulate_records():
    """Times, a plain function's reference (integers read as floats), the disturbance."""
    kwargs = dict(reference=lambda t: (int(t > 0.05), 2), disturbance=lambda t: (0.1, t, 0.0))
    ctl = HoverBatch()
    runs = simulate_fleet([P, P], ctl, 0.1, **kwargs)
    assert ctl.applied_at == runs[0].t.tolist()
    def hover(t, x):
        return P.hover_rotor_forces

    alone = simulate(P, hover, 0.1, **kwargs)
    for name in ("t", "r", "disturbance"):
        assert getattr(runs[1], name).dtype == np.float64
        np.testing.assert_array_equal(getattr(runs[1], name), getattr(alone, name), name)
    assert simulate_fleet([P], HoverBatch(), 0.1)[0].r is None
    # a signal is evaluated on all the times at once, as simulate does (before its start
    # this ramp is -0.0 so, +0.0 called at one time)
    ref = signals.stack(signals.ramp(-1.0, start=1.0, offset=-0.0), 1.0)
    fleet_r = simulate_fleet([P], HoverBatch(), 0.1, reference=ref)[0].r
    assert fleet_r.tobytes() == simulate(P, hover, 0.1, reference=ref).r.tobytes()


def test_a_batch_fleet_counts_a_state_at_the_limit_as_diverged():
    """As simulate: each component must lie strictly inside the limit."""
    lim = dynamics.DIVERGENCE_LIMIT
    x0 = [lim, 0.0, 0.0, 0.0, 0.0, 0.0]  # at rest at hover: it stays exactly there
    with pytest.raises(SimulationDiverged):
        simulate(P, lambda t, x: P.hover_rotor_forces, 0.1, x0=x0)
    with pytest.raises(SimulationDiverged, match="^vehicle 1 diverged between t = 0.000 s"):
        simulate_fleet([P, P], HoverBatch(), 0.1, x0=[[0.0] * 6, x0])


def test_a_batch_fleet_refuses_non_finite_rotor_forces():
    with pytest.raises(ValueError, match=r"^the controller returned non-finite rotor forces at "
                                         r"t = 0\.000 s$"):
        simulate_fleet([P, P], HoverBatch((np.nan, 1.0)), 0.1)


def test_a_batch_fleet_names_the_sample_of_a_bad_log():
    class Logging(HoverBatch):
        calls = 0

        def log(self):
            self.calls += 1
            return {"a": 1.0} if self.calls < 3 else {"b": 1.0}

    with pytest.raises(ValueError, match=r"at t = 0\.020 s it returned \{'b': 1\.0\}"):
        simulate_fleet([P], Logging(), 0.1)
