"""Tests of the state-space controllers of vtolbook.controllers (issue 6).

Independent references: python-control's closed-loop simulation of the linear design
model, scipy's zero-order-hold discretization of the observer, eigenvalues of the
combined plant-and-observer matrix, and steady states worked out by hand.
"""

import ast

import control
import numpy as np
import pytest
import scipy.signal

from vtolbook import SimulationDiverged, VTOLParams, models, simulate
from vtolbook.controllers import DisturbanceObserverFeedback, ObserverFeedback, StateFeedback
from vtolbook.design import (
    augment_integrator,
    bass_gura,
    observer_gain,
    reference_gain,
    second_order_poles,
)

DT = 0.01
VEHICLES = {"seed": VTOLParams.seed().hoverable(), "controlbook": VTOLParams.controlbook()}


class Design:
    """A full-state, integral and observer design for one vehicle, as the chapters make it."""

    def __init__(self, p, w_h=1.0, w_z=0.9, w_th=9.0, zeta=0.707, obs=5.0):
        self.p = p
        self.lon, self.lat = models.longitudinal(p), models.lateral(p)
        self.lon_poles = second_order_poles(w_h, zeta)
        self.lat_poles = np.r_[second_order_poles(w_z, zeta), second_order_poles(w_th, zeta)]
        self.K_lon = bass_gura(self.lon.A, self.lon.B, self.lon_poles)
        self.K_lat = bass_gura(self.lat.A, self.lat.B, self.lat_poles)
        self.L_lon = observer_gain(self.lon.A, self.lon.C, obs * self.lon_poles)
        self.L_lat = observer_gain(self.lat.A, self.lat.C, obs * self.lat_poles)
        # integral action: one more pole per loop
        A_I, B_I = augment_integrator(self.lon.A, self.lon.B, self.lon.C)
        KI = bass_gura(A_I, B_I, np.r_[self.lon_poles, -0.5 * w_h])
        self.KI_lon, self.ki_lon = KI[:, :2], KI[0, 2]
        A_I, B_I = augment_integrator(self.lat.A, self.lat.B, self.lat.C[:1])
        KI = bass_gura(A_I, B_I, np.r_[self.lat_poles, -0.5 * w_z])
        self.KI_lat, self.ki_lat = KI[:, :4], KI[0, 4]

    def disturbance_observer(self, E_lat=None, obs=5.0, d_pole=-5.0):
        def augmented(sys, E):
            n, q = sys.A.shape[0], sys.C.shape[0]
            return (np.block([[sys.A, E], [np.zeros((1, n + 1))]]),
                    np.hstack([sys.C, np.zeros((q, 1))]))

        A, C = augmented(self.lon, self.lon.B)
        L_lon = observer_gain(A, C, np.r_[obs * self.lon_poles, d_pole])
        E = self.lat.B if E_lat is None else E_lat
        A, C = augmented(self.lat, E)
        L_lat = observer_gain(A, C, np.r_[obs * self.lat_poles, d_pole])
        return L_lon, L_lat


@pytest.fixture(params=list(VEHICLES), scope="module")
def d(request):
    return Design(VEHICLES[request.param])


# --------------------------------------------------------------------- StateFeedback
def test_state_feedback_small_steps_match_the_linear_closed_loop(d):
    """Small steps in h and z: the nonlinear flight follows x' = (A - B K) x + B k_r r."""
    ctl = StateFeedback(d.p, d.K_lon, d.K_lat, (0.05, 0.1))
    res = simulate(d.p, ctl, 12.0)
    for sys, K, idx, r in ((d.lon, d.K_lon, [1, 4], 0.1), (d.lat, d.K_lat, [0, 2, 3, 5], 0.05)):
        kr = reference_gain(sys.A, sys.B, np.eye(1, sys.A.shape[0]), K)
        cl = control.ss(sys.A - sys.B @ K, sys.B * kr, np.eye(sys.A.shape[0]), 0)
        _, x_lin = control.forced_response(cl, res.t, r * np.ones_like(res.t))
        err = np.max(np.abs(res.x[:, idx] - x_lin.T))
        assert err < 0.02 * r, err


def test_state_feedback_default_reference_gain_is_the_formula(d):
    ctl = StateFeedback(d.p, d.K_lon, d.K_lat, (0, 0))
    assert ctl.lon.kr == pytest.approx(d.K_lon[0, 0])  # double integrator: k_r = k_1
    assert ctl.lat.kr == pytest.approx(
        -1 / (np.eye(1, 4) @ np.linalg.solve(d.lat.A - d.lat.B @ d.K_lat, d.lat.B)).item())


def test_state_feedback_refuses_three_outputs(d):
    ctl = StateFeedback(d.p, d.K_lon, d.K_lat, (0, 1))
    with pytest.raises(ValueError, match=r"needs the full state.*given 3 values.*ObserverFeedback"):
        simulate(d.p, ctl, 1.0, noise=(0.001, 0.001, 0.001))


def test_state_feedback_mass_error_and_integral_action(d):
    """Heavier vehicle: without k_I, h settles short by (W' - W) / k_1; with it, on target."""
    heavy = d.p.replace(mc=1.15 * d.p.mc)
    # 15 s and 25 s: within 1e-5 m of the steady states (the integrator's pole is -0.5 1/s)
    res = simulate(heavy, StateFeedback(d.p, d.K_lon, d.K_lat, (0.0, 1.0)), 15.0)
    expected = 1.0 - (heavy.weight - d.p.weight) / d.K_lon[0, 0]
    assert res.state("h")[-1] == pytest.approx(expected, abs=1e-4)
    ctl = StateFeedback(d.p, d.KI_lon, d.KI_lat, (0.0, 1.0), ki_lon=d.ki_lon, ki_lat=d.ki_lat)
    res = simulate(heavy, ctl, 25.0)
    assert res.state("h")[-1] == pytest.approx(1.0, abs=1e-3)
    assert res.log["x_I"].shape == (len(res.t), 2)
    # at rest on h_r = 1 the integrator supplies what K x asks back plus the missing weight
    expected_I = heavy.weight - d.p.weight + d.KI_lon[0, 0] * 1.0
    assert -d.ki_lon * res.log["x_I"][-1, 0] == pytest.approx(expected_I, rel=1e-3)


def test_state_feedback_integral_anti_windup(d):
    """A vehicle heavier than designed, near its thrust limit, climbs 2 m.

    The rotors saturate; clamping keeps the integrator and the overshoot down.
    """
    heavy = d.p.replace(mc=d.p.mc + 0.9 * (2 * d.p.f_max - d.p.weight) / d.p.g)
    runs = {aw: simulate(heavy, StateFeedback(d.p, d.KI_lon, d.KI_lat, (0.0, 2.0),
                                              ki_lon=d.ki_lon, ki_lat=d.ki_lat, anti_windup=aw),
                         40.0)  # settled within 1e-4 m by then
            for aw in (True, False)}
    assert runs[True].saturated.any() and runs[False].saturated.any()
    assert np.max(runs[True].state("h")) < 2.05  # barely overshoots
    assert runs[True].state("h")[-1] == pytest.approx(2.0, abs=1e-3)
    assert np.max(runs[True].log["x_I"][:, 0]) < 0.7 * np.max(runs[False].log["x_I"][:, 0])
    assert np.max(runs[True].state("h")) < np.max(runs[False].state("h"))


def test_state_feedback_poles(d):
    ctl = StateFeedback(d.p, d.KI_lon, d.KI_lat, (0, 0), ki_lon=d.ki_lon, ki_lat=d.ki_lat)
    poles = ctl.poles()
    np.testing.assert_allclose(poles["lon_control"],
                               np.sort_complex(np.r_[d.lon_poles, -0.5]), atol=1e-8)
    assert set(poles) == {"lon_control", "lat_control"}


# ------------------------------------------------------------------ ObserverFeedback
def test_observer_matches_scipy_zoh_discretization(d):
    """The logged estimate equals an independent discrete observer fed the same signals."""
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0.3, 0.5),
                           xhat0=[0.1, -0.2, 0.02, 0, 0.1, 0])
    res = simulate(d.p, ctl, 5.0, noise=(0.002, 0.002, 0.001), rng=1)
    F, tau = res.force_torque
    inputs = {"lon": F - d.p.hover_force, "lat": tau - d.p.hover_torque}
    outputs = {"lon": res.y[:, [1]], "lat": res.y[:, [0, 2]]}
    idx = {"lon": [1, 4], "lat": [0, 2, 3, 5]}
    for key, sys, L in (("lon", d.lon, d.L_lon), ("lat", d.lat, d.L_lat)):
        n = sys.A.shape[0]
        Ad, Bd, *_ = scipy.signal.cont2discrete(
            (sys.A - L @ sys.C, np.hstack([sys.B, L]), np.eye(n), 0), DT, method="zoh")
        xhat = np.empty((len(res.t), n))
        xhat[0] = res.log["xhat"][0, idx[key]]
        for k in range(1, len(res.t)):
            w = np.r_[inputs[key][k - 1], outputs[key][k]]  # u of the last sample, newest y
            xhat[k] = Ad @ xhat[k - 1] + Bd @ w
        np.testing.assert_allclose(res.log["xhat"][:, idx[key]], xhat, atol=1e-10)


def test_observer_estimation_error_decays(d):
    x0 = [0.2, 0.3, 0.05, 0.1, -0.1, 0.0]
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0.0, 0.0))
    res = simulate(d.p, ctl, 6.0, x0=x0)
    err = np.abs(res.log["xhat"] - res.x)
    np.testing.assert_allclose(err[0], np.abs(x0))
    slowest = np.min(-np.real(np.r_[5 * d.lon_poles, 5 * d.lat_poles]))  # decay rate, 1/s
    late = res.t > 5 / slowest
    assert np.max(err[late]) < 0.02 * np.max(np.abs(x0))


def test_separation_principle_on_the_design_model(d):
    """Plant + observer + feedback of the linear model has the control and observer poles."""
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0, 0))
    poles = ctl.poles()
    for key, sys, K, L in (("lon", d.lon, d.K_lon, d.L_lon), ("lat", d.lat, d.K_lat, d.L_lat)):
        A, B, C = sys.A, sys.B, sys.C
        big = np.block([[A, -B @ K], [L @ C, A - B @ K - L @ C]])
        expected = np.sort_complex(np.r_[poles[f"{key}_control"], poles[f"{key}_observer"]])
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(big)), expected, atol=1e-6)


def test_observer_feedback_flies_with_noise_and_both_shapes(d):
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (1.0, 1.5))
    res = simulate(d.p, ctl, 20.0, noise=(0.005, 0.005, 0.002), rng=2)
    assert np.all(np.abs(res.x[-200:, :2] - [1.0, 1.5]) < 0.05)
    # the same controller, given the state, reads only its first three entries
    a = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (1.0, 1.5))
    b = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (1.0, 1.5))
    x = np.array([0.1, 0.2, 0.01, 5.0, 6.0, 7.0])
    for k in range(5):
        assert a(k * DT, x) == b(k * DT, x[:3])


@pytest.mark.parametrize("seed", range(3))
def test_observer_with_integrators_flies_perturbed_vehicles(seed):
    d = Design(VTOLParams.controlbook())
    other = d.p.perturbed(0.2, rng=seed)
    ctl = ObserverFeedback(d.p, d.KI_lon, d.KI_lat, d.L_lon, d.L_lat, (1.0, 1.0),
                           ki_lon=d.ki_lon, ki_lat=d.ki_lat)
    res = simulate(other, ctl, 20.0, noise=(0.001, 0.001, 0.0005))  # within 0.008 m by 15 s
    assert np.all(np.abs(res.x[-100:, :2] - 1.0) < 0.02)


# -------------------------------------------------------- DisturbanceObserverFeedback
def test_the_disturbance_estimate_starts_at_zero(d):
    """xhat0 sets the six states; the disturbance estimates start at 0."""
    xhat0 = [0.1, 0.2, 0.03, 0.0, -0.1, 0.0]
    ctl = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, *d.disturbance_observer(), (0, 0),
                                      xhat0=xhat0)
    ctl.reset()
    np.testing.assert_array_equal(ctl.dhat, [0.0, 0.0])
    np.testing.assert_array_equal(ctl.xhat, xhat0)


def test_input_disturbances_are_estimated_and_cancelled(d):
    L_lon, L_lat = d.disturbance_observer()
    dist = (0.0, 0.4, 0.01)  # a gust on h (N) and a torque (N m): both enter at the inputs
    # 20 s: the state within 1e-5 of its steady state
    plain = simulate(d.p, ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (1.0, 2.0)),
                     20.0, disturbance=dist)
    ctl = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_lat, (1.0, 2.0))
    assert ctl.disturbance_gains == pytest.approx((-1.0, -1.0))
    res = simulate(d.p, ctl, 20.0, disturbance=dist)
    np.testing.assert_allclose(res.log["dhat"][-1], [0.4, 0.01], rtol=1e-3)
    # the properties read the controller's current estimates: the last logged ones
    np.testing.assert_array_equal(ctl.dhat, res.log["dhat"][-1])
    np.testing.assert_array_equal(ctl.xhat, res.log["xhat"][-1])
    assert StateFeedback(d.p, d.K_lon, d.K_lat, (1.0, 2.0)).xhat is None
    np.testing.assert_allclose(res.x[-1, :3], [1.0, 2.0, 0.0], atol=1e-4)
    # without the disturbance estimate the steady state of plant, observer and feedback,
    # solved by hand: hhat_dot + l1 e = 0, u/M + l2 e = 0 (e = h - hhat), u = -F_h,
    # u = -k1 hhat - k2 hhat_dot + k_r h_r
    (l1,), (l2,) = d.L_lon
    k1, k2 = d.K_lon[0]
    M, F_h, h_r = d.p.total_mass, 0.4, 2.0
    u = -F_h
    e = -u / (M * l2)
    hhat_dot = -l1 * e
    hhat = (k1 * h_r - k2 * hhat_dot - u) / k1
    assert plain.state("h")[-1] == pytest.approx(hhat + e, rel=1e-4)
    assert abs(plain.state("z")[-1] - 1.0) > 100 * abs(res.state("z")[-1] - 1.0)


@pytest.mark.parametrize("kind", ["state", "observer", "disturbance"])
def test_every_option_reaches_the_loops(d, kind):
    """kr, ki, dt, anti_windup (and xhat0 for an observer) given to a controller class are
    the ones its two loops use."""
    L = {"state": (), "observer": (d.L_lon, d.L_lat),
         "disturbance": d.disturbance_observer()}[kind]
    cls = {"state": StateFeedback, "observer": ObserverFeedback,
           "disturbance": DisturbanceObserverFeedback}[kind]
    xhat0 = [0.1, 0.2, 0.03, 0.0, -0.1, 0.0]
    extra = {} if kind == "state" else {"xhat0": xhat0}
    ctl = cls(d.p, d.K_lon, d.K_lat, *L, (0.0, 0.0), kr_lon=2.0, kr_lat=3.0, dt=0.02, **extra)
    assert (ctl.lon.kr, ctl.lat.kr) == (2.0, 3.0) and ctl.dt == 0.02
    if kind == "state":
        assert ctl.xhat is None
    else:
        np.testing.assert_array_equal(ctl.xhat, xhat0)
    ctl = cls(d.p, d.KI_lon, d.KI_lat, *L, (0.0, 0.0), ki_lon=d.ki_lon, ki_lat=d.ki_lat,
              dt=0.02, anti_windup=False)
    assert (ctl.lon.integ.ki, ctl.lat.integ.ki) == (-d.ki_lon, -d.ki_lat)
    assert ctl.lon.integ.dt == ctl.lat.integ.dt == 0.02
    assert ctl.lon.integ.anti_windup is None and ctl.lat.integ.anti_windup is None
    default = cls(d.p, d.KI_lon, d.KI_lat, *L, (0.0, 0.0), ki_lon=d.ki_lon, ki_lat=d.ki_lat)
    assert default.lon.integ.anti_windup == default.lat.integ.anti_windup == "clamp"
    assert default.dt == 0.01


def test_disturbance_input_column_scales_the_disturbance_gain(d):
    """A disturbance that enters the altitude loop twice as strongly as the thrust is
    cancelled with twice the gain."""
    L_lon, L_lat = d.disturbance_observer()
    twice = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_lat, (0.0, 0.0),
                                        E_lon=2.0 * np.asarray(d.lon.B).ravel())
    plain = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_lat, (0.0, 0.0))
    assert twice.disturbance_gains[0] == pytest.approx(2.0 * plain.disturbance_gains[0])
    assert twice.disturbance_gains[1] == plain.disturbance_gains[1]


def test_state_feedback_takes_any_sequence_and_names_the_wrong_one(d):
    ctl = StateFeedback(d.p, d.K_lon, d.K_lat, (0.5, 1.0))
    y = np.array([0.1, 0.2, 0.01, 0.0, -0.1, 0.02])
    expected = ctl(0.0, y)
    ctl.reset()
    assert ctl(0.0, tuple(y.tolist())) == expected
    ctl.reset()
    assert ctl(0.0, list(y)) == expected
    with pytest.raises(ValueError, match=r"^StateFeedback needs the full state \(z, h, theta, "
                       r"zdot, hdot, thetadot\), but was given 3 values at t = 0.500 s: with "
                       r"simulate\(..., noise=...\) a controller sees only the outputs "
                       r"\(z, h, theta\); use ObserverFeedback$"):
        ctl(0.5, y[:3])


def test_a_command_beyond_any_rotor_is_a_divergence_with_its_time_and_state(d):
    ctl = StateFeedback(d.p, d.K_lon, d.K_lat, (0.0, 0.0))
    y = np.array([0.0, 1e12, 0.0, 0.0, 0.0, 0.0])                 # h = 1e12 m
    with pytest.raises(SimulationDiverged, match=r"^StateFeedback diverged at t = 0.250 s: "
                       r"it commands F = ") as error:
        ctl(0.25, y)
    assert error.value.t == 0.25
    np.testing.assert_array_equal(error.value.x, y)
    # the message names the design's poles to three decimals
    named = ast.literal_eval(str(error.value).split("whose poles are ", 1)[1])
    poles = ctl.poles()
    assert named.keys() == poles.keys()
    for key, values in poles.items():
        for part in (np.real, np.imag):
            np.testing.assert_allclose(part(named[key]), part(values), rtol=0, atol=5e-4 + 1e-12)
        np.testing.assert_array_equal(np.round(named[key], 3), named[key])  # no 4th decimal
    assert any(np.any(np.round(v, 4) != np.round(v, 3)) for v in poles.values())  # it has one
    # a state given as integers is reported as floats
    with pytest.raises(SimulationDiverged) as error:
        ctl(0.25, (0, 10**12, 0, 0, 0, 0))
    assert error.value.x.dtype == float


def test_observer_takes_any_sequence_a_column_xhat0_and_names_a_divergence(d):
    xhat0 = np.array([0.1, 0.2, 0.03, 0.0, -0.1, 0.0])
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0.5, 1.0),
                           xhat0=xhat0.reshape(6, 1))                # a column is 6 numbers too
    np.testing.assert_array_equal(ctl.xhat, xhat0)
    y = np.array([0.1, 0.2, 0.01, 0.0, -0.1, 0.02])
    first = [ctl(0.0, y), ctl(0.01, y)]
    for as_sequence in (tuple, list):
        ctl.reset()
        assert [ctl(0.0, as_sequence(y.tolist())), ctl(0.01, as_sequence(y.tolist()))] == first
    ctl.reset()
    huge = np.array([0.0, 1e12, 0.0])
    ctl(0.0, huge)                          # the first sample's estimate is xhat0
    with pytest.raises(SimulationDiverged, match=r"^ObserverFeedback diverged at t = 0.010 s") \
            as error:
        ctl(0.01, huge)
    np.testing.assert_array_equal(error.value.x, huge)


def test_wind_on_z_needs_the_wind_model(d):
    """A force on z is not matched by tau: estimating it at the input leaves the z error;
    modelled where it enters (E_lat='wind'), the vehicle tilts into it and holds z."""
    F_z = 0.3
    ref = (1.0, 2.0)
    L_lon, L_in = d.disturbance_observer()
    E = np.array([[0.0], [0.0], [1.0 / d.p.total_mass], [0.0]])
    _, L_wind = d.disturbance_observer(E_lat=E)
    # 20 s: the slowest pole (0.64 1/s) has brought z within 4e-6 m of its steady state
    plain = simulate(d.p, ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, ref), 20.0,
                     disturbance=(F_z, 0, 0))
    at_input = simulate(d.p, DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_in,
                                                         ref), 20.0, disturbance=(F_z, 0, 0))
    ctl = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_wind, ref, E_lat="wind")
    wind = simulate(d.p, ctl, 20.0, disturbance=(F_z, 0, 0))
    e_plain = plain.state("z")[-1] - 1.0
    assert abs(e_plain) > 0.05
    assert abs(at_input.state("z")[-1] - 1.0) > 0.5 * abs(e_plain)  # not removed
    assert wind.state("z")[-1] == pytest.approx(1.0, abs=1e-4)       # removed
    assert wind.log["dhat"][-1, 1] == pytest.approx(F_z, rel=1e-2)
    # at rest the rotors' sideways thrust balances the wind: F sin(theta) = F_z
    F = wind.log["F"][-1]
    assert np.sin(wind.state("theta")[-1]) * F == pytest.approx(F_z, rel=1e-3)
    # the design's steady state tilts by F_z / (M g) per unit estimate
    assert ctl.disturbance_gains[1] != -1.0


def test_string_and_array_E_agree(d):
    L_lon, L_wind = d.disturbance_observer(
        E_lat=np.array([[0.0], [0.0], [1.0 / d.p.total_mass], [0.0]]))
    a = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_wind, (0, 0), E_lat="wind")
    b = DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, L_lon, L_wind, (0, 0),
                                    E_lat=[0, 0, 1 / d.p.total_mass, 0])
    assert a.disturbance_gains == b.disturbance_gains


# ------------------------------------------------------------------- bad designs and input
def test_unstable_design_raises_with_the_time():
    d = Design(VTOLParams.controlbook())
    K_bad = -d.K_lat  # every sign wrong: the pitch loop runs away (a pole at +19 1/s)
    ctl = ObserverFeedback(d.p, d.K_lon, K_bad, d.L_lon, d.L_lat, (0.0, 0.0))
    # rotors without a practical limit: the state passes the divergence limit in about a
    # second (with the design's 10 N the vehicle tumbles for three minutes first)
    with pytest.raises(SimulationDiverged) as info:
        simulate(d.p.replace(f_max=1e9), ctl, 10.0, x0=[0, 0, 0.01, 0, 0, 0])
    assert 0 < info.value.t < 10.0
    L_bad = -d.L_lat  # an unstable observer
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, L_bad, (0.0, 0.0))
    with pytest.raises(SimulationDiverged, match=r"diverged at t = .* s.*poles") as info:
        simulate(d.p, ctl, 10.0, x0=[0, 0, 0.01, 0, 0, 0])
    assert 0 < info.value.t < 10.0


@pytest.mark.parametrize("make, match", [
    (lambda d: StateFeedback(d.p, d.K_lon, np.ones((1, 5)), (0, 0)),
     r"K_lat must have shape \(1, 4\), got \(1, 5\).*augmented"),
    (lambda d: StateFeedback(d.p, [1.0], d.K_lat, (0, 0)), r"K_lon must have shape \(1, 2\)"),
    (lambda d: StateFeedback(d.p, d.K_lon, d.K_lat, (0, 0), kr_lon=1.0, ki_lon=-1.0),
     "not both"),
    (lambda d: ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat[:3], (0, 0)),
     r"L_lat must have shape \(4, 2\)"),
    (lambda d: DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0, 0)),
     r"L_lon must have shape \(3, 1\) for the longitudinal \(h, hdot\) disturbance observer"),
    (lambda d: DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, *d.disturbance_observer(),
                                           (0, 0), E_lat="gale"), "E_lat must be 'input'"),
    (lambda d: DisturbanceObserverFeedback(d.p, d.K_lon, d.K_lat, *d.disturbance_observer(),
                                           (0, 0), E_lat=[1, 2]), "E_lat must be 4 finite"),
    (lambda d: ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0, 0), xhat0=[0, 0]),
     "xhat0 must be 6"),
    (lambda d: ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (0, 0),
                                xhat0=[None, 0, 0, 0, 0, 0]), r"^xhat0 must be 6 finite numbers"),
    (lambda d: StateFeedback(d.p, d.K_lon, d.K_lat, "up"), "reference must be"),
    (lambda d: StateFeedback(d.p.replace(ml=0.2), d.K_lon, d.K_lat, (0, 0)),
     "equal rotor masses"),
])
def test_bad_input(make, match):
    with pytest.raises(ValueError, match=match):
        make(Design(VTOLParams.controlbook()))


P = VTOLParams.controlbook()
#: Gains of the right shapes (no design: the checks below fail before they would matter).
ROW_LON, ROW_LAT, L_DIST_LON = [[1.0, 1.0]], [[1.0, 1.0, 1.0, 1.0]], [[1.0], [1.0], [1.0]]


@pytest.mark.parametrize("K_lon, message", [
    (["a", "b"], "K_lon must be a real row of 2 gains, got ['a', 'b']"),
    ([[1.0], [2.0]], "K_lon must have shape (1, 2), got (2, 1)"),
    ([[[1.0, 2.0]]], "K_lon must have shape (1, 2), got (1, 1, 2)"),
    ([1.0, 2.0, 3.0], "K_lon must have shape (1, 2), got (3,) (it looks like an augmented "
                      "[K, k_I]: pass K and k_I separately)"),
    ([1.0, 2.0, 3.0, 4.0], "K_lon must have shape (1, 2), got (4,)"),
    ([1.0, np.nan], f"K_lon has non-finite entries: {np.array([1.0, np.nan])}"),
])
def test_a_bad_gain_row_is_named_with_its_shape(K_lon, message):
    with pytest.raises(ValueError) as info:
        StateFeedback(P, K_lon, ROW_LAT, (0, 0))
    assert str(info.value) == message


@pytest.mark.parametrize("E, message", [
    (dict(E_lon="wind"), "E_lon must be 'input' or a column of 2 numbers, got 'wind'"),
    (dict(E_lat="gale"), "E_lat must be 'input', 'wind' or a column of 4 numbers, got 'gale'"),
    (dict(E_lon=["a", "b"]), "E_lon must be 2 finite numbers, got ['a', 'b']"),
    (dict(E_lon=[1.0, 2.0, 3.0]), "E_lon must be 2 finite numbers, got [1.0, 2.0, 3.0]"),
    (dict(E_lat=[0.0, 0.0, np.inf, 0.0]),
     "E_lat must be 4 finite numbers, got [0.0, 0.0, inf, 0.0]"),
])
def test_a_bad_disturbance_input_is_named(E, message):
    with pytest.raises(ValueError) as info:
        DisturbanceObserverFeedback(P, ROW_LON, ROW_LAT, L_DIST_LON, None, (0, 0), **E)
    assert str(info.value) == message


@pytest.mark.parametrize("kind", [StateFeedback, ObserverFeedback, DisturbanceObserverFeedback])
def test_a_bad_sample_period_is_named(kind):
    gains = (ROW_LON, ROW_LAT) if kind is StateFeedback else (ROW_LON, ROW_LAT, None, None)
    with pytest.raises(ValueError) as info:
        kind(P, *gains, (0, 0), dt=0.0)
    assert str(info.value) == "dt must be a positive number of s, got 0.0"


def test_reset_restarts_the_estimate():
    d = Design(VTOLParams.controlbook())
    ctl = ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat, (1.0, 1.0),
                           xhat0=[0.5, 0, 0, 0, 0, 0], ki_lon=None)
    a = simulate(d.p, ctl, 3.0)
    b = simulate(d.p, ctl, 3.0)  # simulate resets: the same flight again
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.log["xhat"], b.log["xhat"])
    assert a.log["xhat"][0, 0] == 0.5


def test_observer_with_integrators_flies_an_asymmetric_vehicle():
    from vehicles import ASYMMETRIC

    design_vehicle = ASYMMETRIC.replace(ml=0.3, mr=0.3)  # the nominal, symmetric airframe
    d = Design(design_vehicle)
    ctl = ObserverFeedback(d.p, d.KI_lon, d.KI_lat, d.L_lon, d.L_lat, (0.5, 1.0),
                           ki_lon=d.ki_lon, ki_lat=d.ki_lat)
    res = simulate(ASYMMETRIC, ctl, 25.0, noise=(0.001, 0.001, 0.0005))  # 0.003 m by 20 s
    assert np.all(np.abs(res.x[-100:, :2] - [0.5, 1.0]) < 0.02)
    # without integral action the unmodelled hover torque leaves a z offset
    plain = simulate(ASYMMETRIC, ObserverFeedback(d.p, d.K_lon, d.K_lat, d.L_lon, d.L_lat,
                                                  (0.5, 1.0)), 25.0)
    assert abs(plain.state("z")[-1] - 0.5) > 0.05


@pytest.mark.parametrize("scale, tol", [(0.0, 1e-15), (1e-3, 1e-15), (0.3, 1e-14), (2.0, 1e-13),
                                        (30.0, 1e-11)])
def test_small_matrix_exponential_matches_scipy(scale, tol):
    from scipy.linalg import expm

    from vtolbook.controllers import _expm_small

    X = np.random.default_rng(3).normal(size=(7, 7)) * scale
    expected = expm(X)
    # relative to the largest entry: e^X of a norm-200 matrix has entries near 1e32
    np.testing.assert_allclose(_expm_small(X), expected, rtol=0,
                               atol=tol * max(1.0, np.abs(expected).max()))
