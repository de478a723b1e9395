import math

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
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(VTOLParams.controlbook(), off, **kwargs)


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
