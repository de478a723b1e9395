"""The simulator's fast paths give the numbers of the plain paths, to the bit.

``simulate`` flies the controllers of :mod:`vtolbook.controllers` through their
``_flight`` fast paths (closures on floats, references evaluated before the flight) and
every other controller through its contract (``__call__``, ``applied``, ``log``). Here
each controller kind is flown both ways -- the second time wrapped in :class:`Contract`,
which hides the fast path -- on a balanced and an unbalanced vehicle, saturated and not,
with noise, disturbances, every reference form and every PID option, and the two
:class:`SimResult` must hold the same bytes (no tolerance: the same operations in the same
order), the controllers must end in the same state, and a divergence must stop both at the
same time with the same error. The plant's RK4 steps are held against a step written from
``dynamics._accelerations``, the sampled signals against the signals' scalar calls, and the
float mixer against :mod:`vtolbook.forces`.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from vtolbook import SimulationDiverged, VTOLParams, design, dynamics, models, signals, simulate
from vtolbook.controllers import (
    PID,
    DisturbanceObserverFeedback,
    ObserverFeedback,
    StateFeedback,
    SuccessiveLoopClosure,
    _ConstantPair,
    _StateSpaceVTOL,
)
from vtolbook.forces import float_mixer, force_torque, rotor_forces

P = VTOLParams.controlbook()
#: Flies the designs made for P, with unequal rotor masses (the plant's general RK4 step).
UNBALANCED = P.replace(ml=0.3, mr=0.2)
VEHICLES = {"balanced": P, "unbalanced": UNBALANCED}
T = 6.0
#: A reference that saturates the rotors: a 3 m climb and a 2 m side step at once, then
#: down again (the altitude PID hits both of its limits).
HARD = signals.stack(signals.step(2.0, start=0.5) - signals.step(4.0, start=3.0),
                     signals.step(3.0, start=0.2) - signals.step(6.0, start=3.5))
SOFT = signals.stack(signals.square(0.3, period=4.0, offset=0.2),
                     signals.sine(0.2, period=3.0) + signals.ramp(0.1, start=1.0))


class Contract:
    """A controller flown through its contract only: the same object without ``_flight``."""

    def __init__(self, control):
        self.control, self.dt = control, control.dt

    def __call__(self, t, y):
        return self.control(t, y)

    def reset(self):
        self.control.reset()

    def applied(self, t, u):
        self.control.applied(t, u)

    def log(self):
        return self.control.log()


def assert_same_bytes(a: np.ndarray | None, b: np.ndarray | None, what: str) -> None:
    assert (a is None) == (b is None), what
    if a is not None:
        assert a.shape == b.shape and a.dtype == b.dtype, what
        assert a.tobytes() == b.tobytes(), f"{what} differs: max |diff| {np.max(np.abs(a - b))}"


def assert_same_results(fast, plain) -> None:
    for name in ("t", "x", "u", "u_cmd", "r", "y", "disturbance"):
        assert_same_bytes(getattr(fast, name), getattr(plain, name), name)
    assert fast.log.keys() == plain.log.keys()
    for key in fast.log:
        assert_same_bytes(fast.log[key], plain.log[key], f"log[{key!r}]")


def fly_both(make, vehicle=P, t_final=T, **kwargs):
    """Fly a fresh controller fast and another plainly; return both results and both."""
    fast_ctl, plain_ctl = make(), make()
    assert hasattr(fast_ctl, "_flight")
    fast = simulate(vehicle, fast_ctl, t_final, **kwargs)
    plain = simulate(vehicle, Contract(plain_ctl), t_final, **kwargs)
    assert_same_results(fast, plain)
    return fast, plain, fast_ctl, plain_ctl


PID_STATE = ("_first", "_y_prev", "_e_prev", "_ydot", "_I", "_dI", "_u_unsat")


def assert_same_pid_state(a: PID, b: PID) -> None:
    for name in PID_STATE:
        assert getattr(a, name) == getattr(b, name), name


# ------------------------------------------------------------ successive loop closure
GAINS = design.successive_loop_closure(P, tr_h=1.0, tr_theta=0.3, separation=7.0)

SLC_OPTIONS = {
    "PD": {},
    "integrators, clamp": {"ki_h": 1.0, "ki_z": -0.02},
    "integrators, back-calculation": {"ki_h": 1.0, "ki_z": -0.02,
                                      "anti_windup": "back-calculation"},
    "integrators, no anti-windup": {"ki_h": 1.0, "ki_z": -0.02, "anti_windup": False},
    "theta_max, error derivative": {"ki_h": 0.5, "theta_max": 0.15, "derivative_of": "error"},
}


@pytest.mark.parametrize("vehicle", VEHICLES.values(), ids=VEHICLES.keys())
@pytest.mark.parametrize("options", SLC_OPTIONS.values(), ids=SLC_OPTIONS.keys())
def test_successive_loop_closure_saturated_flies_the_same_both_ways(options, vehicle):
    fast, _, a, b = fly_both(lambda: SuccessiveLoopClosure(P, GAINS, HARD, **options), vehicle)
    # the flight tests what it should: the rotors saturate and the altitude PID reaches
    # both of its limits, F = 0 and F = 2 f_max
    assert fast.saturated.any()
    F = fast.log["F"]
    assert np.isclose(F, 0.0).any() and np.isclose(F, 2.0 * P.f_max).any()
    for name in ("altitude", "position", "pitch"):
        assert_same_pid_state(getattr(a, name), getattr(b, name))
    assert a._last == b._last and a.log() == b.log()


@pytest.mark.parametrize("kwargs", [
    {"noise": (0.01, 0.01, 0.002), "rng": 3},
    {"disturbance": (0.3, -0.5, 0.02)},
    {"disturbance": lambda t: (0.2 * math.sin(t), 0.1, -0.01 * t)},
    {"log": False},
    {"x0": [0.5, -0.2, 0.1, 0.3, -0.1, 0.2], "reference": lambda t: (t, 2 * t)},
], ids=["noise", "constant disturbance", "disturbance(t)", "log=False", "x0, reference"])
def test_successive_loop_closure_unsaturated_flies_the_same_both_ways(kwargs):
    fast, *_ = fly_both(lambda: SuccessiveLoopClosure(P, GAINS, SOFT, ki_h=0.5, ki_z=-0.01),
                        UNBALANCED, **kwargs)
    assert not fast.saturated.any()
    assert fast.log == {} if kwargs.get("log") is False else "x_I_h" in fast.log


@pytest.mark.parametrize("reference", [
    (0.5, 1.0),
    signals.stack(signals.sine(0.4, period=2.5), 1.0),
    lambda t: (np.float64(0.1 * t), 1 if t > 1.0 else 0),  # numpy floats and ints
], ids=["constant pair", "stack with a sine", "callable"])
def test_every_reference_form_flies_the_same_both_ways(reference):
    fast, *_ = fly_both(lambda: SuccessiveLoopClosure(P, GAINS, reference, ki_h=0.5))
    d = design.second_order_poles(1.0, 0.7)
    lon, lat = models.longitudinal(P), models.lateral(P)
    K_lon = design.bass_gura(lon.A, lon.B, d)
    K_lat = design.bass_gura(lat.A, lat.B, np.r_[d, 8.0 * d])
    fly_both(lambda: StateFeedback(P, K_lon, K_lat, reference))
    # the reference the controller saw is the one given, at every sample
    z_r = np.array([reference(t)[0] for t in fast.t]) if callable(reference) else None
    if z_r is not None:
        np.testing.assert_array_equal(fast.log["z_r"], z_r)


def test_a_reference_of_three_signals_fails_both_ways_alike():
    ref = signals.stack(1.0, 2.0, 3.0)
    errors = []
    fast, plain = SuccessiveLoopClosure(P, GAINS, ref), SuccessiveLoopClosure(P, GAINS, ref)
    for ctl in (fast, Contract(plain)):
        with pytest.raises(ValueError) as info:
            simulate(P, ctl, 1.0)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    # the fast path failed in its first command and still wrote its state back
    assert fast.log() == plain.log()


# ------------------------------------------------------------ state-space controllers
class Designs:
    def __init__(self, p=P, w_h=1.5, w_z=1.2, w_th=10.0, zeta=0.7, obs=5.0):
        lon, lat = models.longitudinal(p), models.lateral(p)
        self.lon_poles = design.second_order_poles(w_h, zeta)
        self.lat_poles = np.r_[design.second_order_poles(w_z, zeta),
                               design.second_order_poles(w_th, zeta)]
        self.K_lon = design.bass_gura(lon.A, lon.B, self.lon_poles)
        self.K_lat = design.bass_gura(lat.A, lat.B, self.lat_poles)
        self.L_lon = design.observer_gain(lon.A, lon.C, obs * self.lon_poles)
        self.L_lat = design.observer_gain(lat.A, lat.C, obs * self.lat_poles)
        A, B = design.augment_integrator(lon.A, lon.B, lon.C)
        KI = design.bass_gura(A, B, np.r_[self.lon_poles, -0.7 * w_h])
        self.KI_lon, self.ki_lon = KI[:, :2], KI[0, 2]
        A, B = design.augment_integrator(lat.A, lat.B, lat.C[:1])
        KI = design.bass_gura(A, B, np.r_[self.lat_poles, -0.7 * w_z])
        self.KI_lat, self.ki_lat = KI[:, :4], KI[0, 4]

        def augmented(sys, E, poles):
            n, q = sys.A.shape[0], sys.C.shape[0]
            A = np.block([[sys.A, E], [np.zeros((1, n + 1))]])
            return design.observer_gain(A, np.hstack([sys.C, np.zeros((q, 1))]),
                                        np.r_[obs * poles, -4.0])

        self.Ld_lon = augmented(lon, lon.B, self.lon_poles)
        self.Ld_lat = augmented(lat, lat.B, self.lat_poles)
        wind = np.zeros((4, 1))
        wind[2, 0] = 1.0 / p.total_mass
        self.Lw_lat = augmented(lat, wind, self.lat_poles)


D = Designs()
XHAT0 = [0.3, -0.2, 0.05, 0.0, 0.1, 0.0]
SS_KINDS = {
    "StateFeedback": lambda ref, **kw: StateFeedback(P, D.K_lon, D.K_lat, ref, **kw),
    "StateFeedback, integrators": lambda ref, **kw: StateFeedback(
        P, D.KI_lon, D.KI_lat, ref, ki_lon=D.ki_lon, ki_lat=D.ki_lat, **kw),
    "StateFeedback, one integrator": lambda ref, **kw: StateFeedback(
        P, D.K_lon, D.KI_lat, ref, ki_lat=D.ki_lat, **kw),
    "ObserverFeedback": lambda ref, **kw: ObserverFeedback(
        P, D.K_lon, D.K_lat, D.L_lon, D.L_lat, ref, xhat0=XHAT0, **kw),
    "ObserverFeedback, integrators": lambda ref, **kw: ObserverFeedback(
        P, D.KI_lon, D.KI_lat, D.L_lon, D.L_lat, ref, ki_lon=D.ki_lon, ki_lat=D.ki_lat, **kw),
    "DisturbanceObserverFeedback": lambda ref, **kw: DisturbanceObserverFeedback(
        P, D.K_lon, D.K_lat, D.Ld_lon, D.Ld_lat, ref, **kw),
    "DisturbanceObserverFeedback, wind, integrator": lambda ref, **kw:
        DisturbanceObserverFeedback(P, D.KI_lon, D.K_lat, D.Ld_lon, D.Lw_lat, ref,
                                    E_lat="wind", ki_lon=D.ki_lon, **kw),
}
OBSERVERS = [name for name in SS_KINDS if "Observer" in name]
#: A gust pushing down harder than the rotors can lift for two seconds, and some wind.
GUST = lambda t: (0.5, -8.0 if 1.0 < t < 3.0 else 0.0, 0.02)  # noqa: E731
#: A vehicle whose rotors do not limit anything, so an unstable loop diverges at once.
UNLIMITED = P.replace(f_max=1e9)


def assert_same_state_space_state(a, b) -> None:
    assert a._last == b._last and a._u == b._u
    for loop_a, loop_b in ((a.lon, b.lon), (a.lat, b.lat)):
        assert (loop_a._u_cmd, loop_a._u_I) == (loop_b._u_cmd, loop_b._u_I)
        if loop_a.integ is not None:
            assert_same_pid_state(loop_a.integ, loop_b.integ)
    if a._observer:
        assert (a._xi, a._first, a._fb) == (b._xi, b._first, b._fb)
        np.testing.assert_array_equal(a.xhat, b.xhat)


@pytest.mark.parametrize("vehicle", VEHICLES.values(), ids=VEHICLES.keys())
@pytest.mark.parametrize("anti_windup", ["clamp", "back-calculation", False])
@pytest.mark.parametrize("kind", SS_KINDS)
def test_state_space_saturated_flies_the_same_both_ways(kind, anti_windup, vehicle):
    make = SS_KINDS[kind]
    fast, _, a, b = fly_both(lambda: make(HARD, anti_windup=anti_windup), vehicle,
                             disturbance=GUST)
    assert fast.saturated.any()  # the integrators' anti-windup acts
    assert_same_state_space_state(a, b)


@pytest.mark.parametrize("kind", OBSERVERS)
def test_observers_with_noise_fly_the_same_both_ways(kind):
    fast, _, a, b = fly_both(lambda: SS_KINDS[kind](SOFT), UNBALANCED,
                             noise=(0.01, 0.01, 0.002), rng=5,
                             disturbance=lambda t: (0.1, 0.2 * (t > 2.0), 0.0))
    assert fast.y.shape == (len(fast.t), 3)
    assert_same_state_space_state(a, b)


@pytest.mark.parametrize("kind", SS_KINDS)
def test_state_space_unsaturated_without_log_flies_the_same_both_ways(kind):
    fast, *_ = fly_both(lambda: SS_KINDS[kind]((0.2, 0.3)), log=False)
    assert not fast.saturated.any() and fast.log == {}


#: GUST and a wobbling torque as signals of vtolbook.signals: simulate samples them once
#: before the flight (dynamics._disturbance_samples) instead of calling them at each sample.
GUST_SIGNALS = signals.stack(signals.sine(0.3, period=1.7, offset=0.5),
                             signals.step(-8.0, start=1.0) - signals.step(-8.0, start=3.0),
                             signals.ramp(0.01, start=0.5))


def called(disturbance):
    """The same disturbance as a plain callable, which simulate calls at every sample."""
    return lambda t: disturbance(t)


@pytest.mark.parametrize("vehicle", VEHICLES.values(), ids=VEHICLES.keys())
@pytest.mark.parametrize("kind", ["StateFeedback, integrators", "ObserverFeedback"])
def test_a_sampled_disturbance_flies_as_the_called_one(kind, vehicle):
    runs, ctls = [], []
    for disturbance in (GUST_SIGNALS, called(GUST_SIGNALS)):
        ctls.append(SS_KINDS[kind](HARD))
        runs.append(simulate(vehicle, ctls[-1], T, disturbance=disturbance))
    assert runs[0].saturated.any()  # the gust pushes the rotors to their limits
    assert_same_results(*runs)
    assert_same_state_space_state(*ctls)
    # the disturbance recorded is the signals' values at each sample
    np.testing.assert_array_equal(runs[0].disturbance,
                                  [GUST_SIGNALS(t) for t in runs[0].t.tolist()])


def test_a_sampled_disturbance_flies_the_contract_path_too():
    fast = simulate(UNBALANCED, Contract(SuccessiveLoopClosure(P, GAINS, SOFT)), 2.0,
                    disturbance=GUST_SIGNALS, log=False)
    plain = simulate(UNBALANCED, Contract(SuccessiveLoopClosure(P, GAINS, SOFT)), 2.0,
                     disturbance=called(GUST_SIGNALS), log=False)
    assert_same_results(fast, plain)


def test_a_stack_disturbance_is_not_called_at_each_sample(monkeypatch):
    def called_at(fn, t):
        raise AssertionError(f"the stack was called at t = {t}")
    monkeypatch.setattr(dynamics, "_disturbance_at", called_at)
    run = simulate(P, SS_KINDS["StateFeedback"]((0.0, 0.0)), 0.1, disturbance=GUST_SIGNALS)
    assert run.disturbance.tolist() == [list(GUST_SIGNALS(t)) for t in run.t.tolist()]


def test_disturbance_samples_are_taken_only_from_a_finite_stack_of_three():
    t = np.arange(5) * 0.5
    samples = dynamics._disturbance_samples(GUST_SIGNALS, t)
    assert samples.shape == (5, 3)
    assert samples.tolist() == [list(GUST_SIGNALS(v)) for v in t.tolist()]
    assert dynamics._disturbance_samples(called(GUST_SIGNALS), t) is None
    assert dynamics._disturbance_samples(signals.stack(1.0, 2.0), t) is None
    assert dynamics._disturbance_samples(signals.stack(1.0, 2.0, 3.0, 4.0), t) is None
    # a stack that overflows to infinity is called at each sample, which names the time
    overflowing = signals.stack(0.0, 2 * signals.ramp(1e308, start=0.4), 0.0)
    assert np.isfinite(dynamics._disturbance_samples(overflowing, t[:3])).all()
    assert dynamics._disturbance_samples(overflowing, t) is None  # 2.2e308 at 1.5 s: inf
    # quietly: an overflow (inf) or inf - inf (NaN) is no warning, the flight reports it
    nan = signals.stack(0.0, 2 * signals.ramp(1e308, start=0.4) - 2 * signals.ramp(1e308), 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert dynamics._disturbance_samples(overflowing, t) is None
        assert dynamics._disturbance_samples(nan, t) is None


@pytest.mark.parametrize("disturbance, message", [
    (signals.stack(1.0, 2.0), "must return three numbers"),
    # 2e308 at t = 0: infinite before the vehicle could diverge
    (signals.stack(0.0, 0.0, 2 * signals.ramp(1e308, start=-1.0)), "non-finite values"),
], ids=["two signals", "overflow"])
def test_a_bad_disturbance_stack_fails_as_its_calls_do(disturbance, message):
    errors = []
    for d in (disturbance, called(disturbance)):
        with pytest.raises(ValueError, match=message) as info:
            simulate(P, SS_KINDS["StateFeedback"]((0.0, 0.0)), 1.0, disturbance=d)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def test_state_feedback_with_noise_still_says_it_needs_the_state():
    ctl = SS_KINDS["StateFeedback"]((0.0, 0.0))
    assert ctl._flight([0.0, 0.01], False, True) is None  # flown by its __call__
    with pytest.raises(ValueError, match="needs the full state"):
        simulate(P, ctl, 1.0, noise=(0.01, 0.01, 0.01))


# ------------------------------------------------------------------------ divergence
def diverging(make, vehicle=P, **kwargs):
    """Return the two SimulationDiverged errors of the fast and the plain flight."""
    errors = []
    for ctl in (make(), Contract(make())):
        with pytest.raises(SimulationDiverged) as info:
            simulate(vehicle, ctl, 20.0, **kwargs)
        errors.append(info.value)
    fast, plain = errors
    assert str(fast) == str(plain)
    assert fast.t == plain.t
    assert_same_bytes(fast.x, plain.x, "x")
    return fast


@pytest.mark.parametrize("vehicle", [UNLIMITED, UNLIMITED.replace(ml=0.3)],
                         ids=["balanced", "unbalanced"])
def test_an_unstable_loop_closure_diverges_at_the_same_time_both_ways(vehicle):
    bad = dataclasses.replace(GAINS, kp_theta=-GAINS.kp_theta)
    error = diverging(lambda: SuccessiveLoopClosure(P, bad, (1.0, 1.0)), vehicle)
    assert "simulation diverged" in str(error)


@pytest.mark.parametrize("noise", [None, (0.01, 0.01, 0.001)], ids=["state", "noise"])
def test_an_unstable_observer_diverges_at_the_same_time_both_ways(noise):
    # the vehicle stays near hover while the estimate runs away: the command is refused
    error = diverging(lambda: ObserverFeedback(P, D.K_lon, D.K_lat, D.L_lon, -D.L_lat, (1, 1),
                                               xhat0=XHAT0), noise=noise)
    assert "ObserverFeedback diverged" in str(error)
    assert error.x.shape == ((3,) if noise else (6,))  # what the controller was given


@pytest.mark.parametrize("scale, message", [(-1e3, "simulation diverged"),
                                            (-1e4, "StateFeedback diverged")])
def test_unstable_state_feedback_diverges_at_the_same_time_both_ways(scale, message):
    # the plant first, or the command (> 1e9 N) first
    error = diverging(lambda: StateFeedback(P, D.K_lon, scale * D.K_lat, (1.0, 1.0)), UNLIMITED)
    assert message in str(error)


@pytest.mark.parametrize("F, tau", [(1e9, 0.0), (-1e9, 0.0), (0.0, 1e9), (0.0, -1e9)])
@pytest.mark.parametrize("kind", ["StateFeedback", "ObserverFeedback"])
def test_a_command_of_exactly_the_limit_is_a_divergence_both_ways(kind, F, tau):
    # zero gains and unit reference gains: the reference is the command, F = F_e + h_r
    h_r = F - P.hover_force
    assert P.hover_force + h_r == F and P.hover_torque + tau == tau
    zeros = dict(K_lon=np.zeros((1, 2)), K_lat=np.zeros((1, 4)), reference=(tau, h_r),
                 kr_lon=1.0, kr_lat=1.0)
    if kind == "StateFeedback":
        def make():
            return StateFeedback(P, **zeros)
    else:
        def make():
            return ObserverFeedback(P, L_lon=D.L_lon, L_lat=D.L_lat, **zeros)
    errors = []
    for ctl in (make(), Contract(make())):
        with pytest.raises(SimulationDiverged, match=f"^{kind} diverged at t = 0.000 s") as info:
            simulate(P, ctl, 0.05)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def test_a_non_finite_command_is_refused_the_same_both_ways():
    huge = dataclasses.replace(GAINS, kp_theta=1e308)  # the pitch PID has no limits
    errors = []
    for ctl in (SuccessiveLoopClosure(P, huge, (100.0, 0.0)),
                Contract(SuccessiveLoopClosure(P, huge, (100.0, 0.0)))):
        with pytest.raises(ValueError, match="non-finite rotor forces") as info:
            simulate(P, ctl, 1.0)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


# ---------------------------------------------------------------------- the plant step
def reference_rk4_step(k, x, f_l, f_r, dist, dt):
    """The classical RK4 step on lists from dynamics._accelerations, in the stepper's order."""

    def f(s):
        acc = dynamics._accelerations(math.sin(s[2]), math.cos(s[2]), s[3], s[5], f_l, f_r, k,
                                      *dist)
        return [s[3], s[4], s[5], *acc]

    k1 = f(x)
    k2 = f([xi + 0.5 * dt * ki for xi, ki in zip(x, k1, strict=True)])
    k3 = f([xi + 0.5 * dt * ki for xi, ki in zip(x, k2, strict=True)])
    k4 = f([xi + dt * ki for xi, ki in zip(x, k3, strict=True)])
    return tuple(xi + dt / 6.0 * (a + 2.0 * (b + c) + d)
                 for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True))


def random_cases(seed: int, n: int = 200):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = rng.normal(0.0, [3, 3, 1.5, 2, 2, 3]).tolist()
        f_l, f_r = rng.uniform(0.0, 12.0, 2).tolist()
        dist = rng.normal(0.0, [0.5, 0.5, 0.05]).tolist() if rng.random() < 0.5 else [0.0] * 3
        yield x, f_l, f_r, dist


@pytest.mark.parametrize("vehicle", [UNBALANCED, P], ids=["unbalanced", "balanced"])
def test_the_general_rk4_step_is_the_classical_step_of_the_plant(vehicle):
    k = dynamics._Constants(vehicle)
    step = dynamics._rk4_stepper_general(k, 0.01)
    for x, f_l, f_r, dist in random_cases(1):
        F, Qth = f_l + f_r, k.d * (f_r - f_l) + dist[2]
        got = step(*x, F, Qth, dist[0], dist[1])
        assert got == reference_rk4_step(k, x, f_l, f_r, dist, 0.01)


def test_the_balanced_rk4_step_equals_the_general_one_for_equal_rotor_masses():
    k = dynamics._Constants(P)
    assert k.a == 0.0
    general = dynamics._rk4_stepper_general(k, 0.02)
    balanced = dynamics._rk4_stepper_balanced(k, 0.02)
    for x, f_l, f_r, dist in random_cases(2):
        args = (*x, f_l + f_r, k.d * (f_r - f_l) + dist[2], dist[0], dist[1])
        assert balanced(*args) == general(*args)  # == : an exact zero may differ in sign


def test_simulate_picks_the_balanced_step_only_for_equal_rotor_masses():
    # compared with the steppers' own steps, not with a name (`make mutation` renames them)
    def made_by(stepper, params):
        return stepper(dynamics._Constants(params), 0.01).__qualname__

    balanced, general = dynamics._rk4_stepper_balanced, dynamics._rk4_stepper_general
    assert made_by(dynamics._rk4_stepper, P) == made_by(balanced, P)
    assert made_by(dynamics._rk4_stepper, UNBALANCED) == made_by(general, UNBALANCED)
    assert made_by(balanced, P) != made_by(general, P)


# ------------------------------------------------------------- signals, mixer, records
EDGES = np.r_[np.arange(801) * 0.0125, [-3.7, -0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 7.5, 12.5]]


@pytest.mark.parametrize("signal", [
    signals.constant(-1.5),
    signals.step(1.5, start=2.0, offset=-0.3),
    signals.ramp(-0.7, start=4.0, offset=0.25),
    signals.ramp(0.5, start=1.0, offset=-0.0),
    signals.square(2.5, period=2.5, offset=3.0),
    signals.sawtooth(1.3, period=1.5, offset=0.2),
    signals.sine(0.7, period=3.3, offset=0.1),
    -signals.sine(1.0, frequency=0.3) + 2 * signals.step(1.0, start=5.0) - 0.5,
], ids=repr)
def test_sampled_signals_are_the_scalar_calls_to_the_bit(signal):
    samples = signal._samples(EDGES)
    assert samples.shape == EDGES.shape
    assert samples.tobytes() == np.array([signal(t) for t in EDGES.tolist()]).tobytes()


def test_stack_rows_are_the_calls_at_each_time():
    ref = signals.stack(signals.square(1.0, period=2.0), signals.ramp(0.3, start=1.0), 2.0)
    rows = ref._rows(EDGES)
    assert rows == [list(ref(t)) for t in EDGES.tolist()]


def test_the_float_mixer_is_the_mixer_to_the_bit():
    to_force_torque, to_rotor_forces = float_mixer(UNBALANCED)
    rng = np.random.default_rng(4)
    for a, b in rng.normal(0.0, 5.0, (200, 2)).tolist():
        assert to_force_torque(a, b) == force_torque(a, b, UNBALANCED)
        assert to_rotor_forces(a, b) == rotor_forces(a, b, UNBALANCED)


def test_rows_array_is_numpy_array_of_the_rows():
    rows = [(0.1 * i, -i, 2.5) for i in range(7)]
    out = dynamics._rows_array(rows, 3)
    assert_same_bytes(out, np.array(rows, dtype=float), "rows")


def test_a_plain_controller_without_applied_or_log_flies_the_contract_path():
    f = P.hover_rotor_forces
    calls = []

    def hover(t, y):
        calls.append(type(y))
        return f

    res = simulate(P, hover, 0.05)
    assert calls == [np.ndarray] * 6 and res.log == {}
    np.testing.assert_array_equal(res.u, np.tile(f, (6, 1)))


# ------------------------------------------------------- who may fly the fast path
class CommandFedObserver(ObserverFeedback):
    """Chapter 13's wrong observer: fed the command, not the applied forces."""

    def __call__(self, t, y):
        self._commanded = super().__call__(t, y)
        return self._commanded

    def applied(self, t, u):
        super().applied(t, self._commanded)


class LoggingLess(SuccessiveLoopClosure):
    def log(self):
        return {"F": self._last[3]}


class Renamed(SuccessiveLoopClosure):
    """A subclass that overrides nothing flies the fast path."""


def test_a_subclass_that_overrides_the_contract_flies_its_own_methods():
    make = SS_KINDS["ObserverFeedback"]
    wrong = CommandFedObserver(P, D.K_lon, D.K_lat, D.L_lon, D.L_lat, HARD)
    assert wrong._flight([0.0, 0.01], True, True) is None
    ran = simulate(P, wrong, T, disturbance=GUST)
    plain = simulate(P, Contract(CommandFedObserver(P, D.K_lon, D.K_lat, D.L_lon, D.L_lat,
                                                    HARD)), T, disturbance=GUST)
    assert_same_results(ran, plain)
    right = simulate(P, make(HARD), T, disturbance=GUST)
    assert not np.array_equal(ran.log["xhat"], right.log["xhat"])  # the override mattered
    only_F = simulate(P, LoggingLess(P, GAINS, HARD), 1.0)
    assert list(only_F.log) == ["F"]


def test_an_instance_with_its_own_hook_flies_its_methods():
    ctl = SuccessiveLoopClosure(P, GAINS, HARD, ki_h=1.0)
    seen = []
    ctl.applied = lambda t, u: seen.append(u)
    assert ctl._flight([0.0, 0.01], True, True) is None
    simulate(P, ctl, 0.05)
    assert len(seen) == 6


def test_a_pid_subclass_is_flown_through_its_update():
    class Doubled(PID):
        def update(self, reference, measurement):
            return 2.0 * super().update(reference, measurement)

    ctl = SuccessiveLoopClosure(P, GAINS, HARD)
    ctl.pitch = Doubled(GAINS.kp_theta, 0.0, GAINS.kd_theta, dt=0.01)
    assert ctl._flight([0.0, 0.01], True, True) is None
    ss = SS_KINDS["StateFeedback, integrators"](HARD)
    ss.lon.integ = Doubled(0.0, -D.ki_lon, 0.0, dt=0.01)
    assert ss._flight([0.0, 0.01], True, True) is None
    assert SS_KINDS["StateFeedback, integrators"](HARD)._flight([0.0, 0.01], True, True)


def test_a_subclass_that_overrides_nothing_flies_the_fast_path():
    assert Renamed(P, GAINS, HARD)._flight([0.0, 0.01], True, True) is not None
    fly_both(lambda: Renamed(P, GAINS, HARD))


class LimitedThrust(StateFeedback):
    """Overrides only ``_finish``, which the fast path reproduces too."""

    def _finish(self, t, y, F_tilde, tau_tilde, z_r, h_r):
        return super()._finish(t, y, min(F_tilde, 1.0), tau_tilde, z_r, h_r)


def test_a_subclass_that_overrides_a_helper_of_the_call_flies_its_methods():
    ctl = LimitedThrust(P, D.K_lon, D.K_lat, (0.0, 3.0))
    assert ctl._flight([0.0, 0.01], True, True) is None
    F = simulate(P, ctl, 0.03).log["F"]
    assert F.max() == P.hover_force + 1.0  # the climb's thrust, limited by the override


#: Every controller kind and option (as ``make(reference)``), for the tests below.
FAST_KINDS = {
    **{f"SuccessiveLoopClosure, {name}":
       (lambda ref, o=options: SuccessiveLoopClosure(P, GAINS, ref, **o))
       for name, options in SLC_OPTIONS.items()},
    **SS_KINDS,
    "StateFeedback, altitude integrator": lambda ref: StateFeedback(
        P, D.KI_lon, D.K_lat, ref, ki_lon=D.ki_lon),
}


def fail(*args, **kwargs):
    raise AssertionError("a fast path called a controller's per-sample method or its reference")


@pytest.mark.parametrize("kind", FAST_KINDS)
def test_every_controller_kind_flies_its_fast_path(kind, monkeypatch):
    """Each kind and option flies by its ``_flight``, the reference sampled before the flight.

    With the per-sample methods and the reference's calls made to fail, a fast path that
    gave up (returned None) or called the reference at each sample would fail here; the
    other tests of this file hold the fast path to the same numbers as the plain one.
    """
    make = FAST_KINDS[kind]
    times = [0.0, 0.01, 0.02, 0.03]
    expected = HARD(np.array(times))  # before its calls fail
    for cls, name in ((SuccessiveLoopClosure, "__call__"), (SuccessiveLoopClosure, "applied"),
                      (_StateSpaceVTOL, "_finish"), (_StateSpaceVTOL, "_observe"),
                      (_StateSpaceVTOL, "applied"), (signals.Stack, "__call__"),
                      (_ConstantPair, "__call__")):
        monkeypatch.setattr(cls, name, fail)
    noises = [None] if "StateFeedback" in kind else [None, (0.01, 0.01, 0.001)]
    for noise in noises:
        for reference, r in (((0.5, 1.0), [(0.5, 1.0)] * 4), (HARD, expected)):
            res = simulate(P, make(reference), times[-1], noise=noise, rng=0)
            np.testing.assert_array_equal(np.c_[res.log["z_r"], res.log["h_r"]], r)


@pytest.mark.parametrize("kind", ["StateFeedback", "ObserverFeedback"])
def test_a_called_reference_flies_the_same_both_ways(kind):
    # numpy floats and ints, converted to floats as the call converts them
    fast, *_ = fly_both(lambda: SS_KINDS[kind](
        lambda t: (np.float64(0.1 * t), 1 if t > 0.025 else 0)), t_final=0.05)
    np.testing.assert_array_equal(fast.log["h_r"], [0.0, 0.0, 0.0, 1.0, 1.0, 1.0])


def test_an_altitude_integrator_alone_unwinds_the_same_both_ways():
    fast, _, a, b = fly_both(lambda: FAST_KINDS["StateFeedback, altitude integrator"](
        (0.0, 10.0)), t_final=0.5)
    assert fast.saturated.any()  # the climb saturates the rotors: the integrator unwinds
    assert_same_state_space_state(a, b)


# ------------------------------------------------------------ small fleets, one by one
FLEET = [P, UNBALANCED, P.perturbed(0.2, rng=3)]


def test_a_small_fleet_is_one_simulate_per_vehicle_to_the_bit():
    assert len(FLEET) < dynamics.FLEET_BATCH_MIN
    ctl = SuccessiveLoopClosure(P, GAINS, SOFT, ki_h=0.5, ki_z=-0.01)
    kwargs = dict(noise=(0.01, 0.01, 0.002), disturbance=lambda t: (0.1, -0.2 * (t > 1), 0.0),
                  reference=SOFT, x0=[0.1, 0.2, 0, 0, 0, 0])
    fleet = dynamics.simulate_fleet(FLEET, ctl, 3.0, rng=9, **kwargs)
    gens = np.random.default_rng(9).spawn(len(FLEET))
    for run, v, gen in zip(fleet, FLEET, gens, strict=True):
        assert run.params is v
        assert_same_results(run, simulate(v, ctl, 3.0, rng=gen, **kwargs))
    # log=False reaches each flight too
    assert simulate(P, ctl, 0.1).log != {}
    assert all(run.log == {} for run in dynamics.simulate_fleet(FLEET, ctl, 0.1, log=False))


def test_a_fleet_of_the_threshold_flies_the_batch_path(monkeypatch):
    ctl = SuccessiveLoopClosure(P, GAINS, SOFT)
    twins = []
    real = SuccessiveLoopClosure.batch
    monkeypatch.setattr(SuccessiveLoopClosure, "batch",
                        lambda self, n: twins.append(n) or real(self, n))
    dynamics.simulate_fleet(FLEET, ctl, 0.1)
    assert twins == []
    monkeypatch.setattr(dynamics, "FLEET_BATCH_MIN", len(FLEET))
    dynamics.simulate_fleet(FLEET, ctl, 0.1)
    assert twins == [len(FLEET)]


def test_a_small_fleet_flies_at_the_given_sample_period():
    def hover(t, x):  # a plain function: the fleet is flown vehicle by vehicle
        return P.hover_rotor_forces

    runs = dynamics.simulate_fleet(FLEET, hover, 0.1, dt=0.025, x0=[0, 0, 0.1, 0, 0, 0])
    for run, v in zip(runs, FLEET, strict=True):
        assert_same_results(run, simulate(v, hover, 0.1, dt=0.025, x0=[0, 0, 0.1, 0, 0, 0]))
    assert np.diff(runs[0].t) == pytest.approx(0.025)


class Scripted:
    """A controller whose k-th flight (k-th reset) raises SimulationDiverged at sample 5."""

    dt = 0.01

    def __init__(self, raising):
        self.raising, self.flights = raising, -1

    def _flight(self, times, state_measured, log):
        return None  # has a fast path in name only: small fleets fly one by one

    def batch(self, n):  # pragma: no cover - small fleets do not use it
        raise AssertionError("the batch path was used")

    def reset(self):
        self.flights += 1

    def __call__(self, t, y):
        if self.flights in self.raising and t >= 0.05 - 1e-12:
            raise SimulationDiverged(f"scripted at t = {t:.3f} s", t=t, x=np.asarray(y))
        return P.hover_rotor_forces


#: vehicle 1 starts 0.45 m inside the limit at 10 m/s: the plant diverges in the step from
#: t = 0.04 s to 0.05 s, which the batch path notices at sample 5, before any command
RUNAWAY = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
X0 = np.array([RUNAWAY, [1e6 - 0.45, 0, 0, 10.0, 0, 0], RUNAWAY])


@pytest.mark.parametrize("raising, named, message", [
    ({0, 2}, 1, "vehicle 1 diverged between t = 0.040 s and t = 0.050 s: its state became"),
    ({2}, 1, "vehicle 1 diverged between t = 0.040 s and t = 0.050 s: its state became"),
    (set(), 1, "vehicle 1 diverged between t = 0.040 s and t = 0.050 s: its state became"),
])
def test_a_small_fleet_reports_the_plant_first_at_a_sample(raising, named, message):
    """At sample 5 the plant of vehicle 1 has diverged and vehicles 0, 2 raise: 1 is named."""
    lossless = [P.replace(mu=0.0)] * 3
    with pytest.raises(SimulationDiverged) as info:
        dynamics.simulate_fleet(lossless, Scripted(raising), 1.0, x0=X0)
    assert str(info.value).startswith(message)
    assert info.value.t == pytest.approx(0.04)
    np.testing.assert_array_equal(info.value.x[3], 10.0)
    # the last finite state is shown as simulate shows it (the error it re-raises)
    last = "last finite state"
    assert str(info.value).split(last)[1] == str(info.value.__cause__).split(last)[1]


def test_a_small_fleet_names_the_first_controller_to_diverge():
    with pytest.raises(SimulationDiverged, match=r"^vehicle 0: scripted at t = 0.050 s$") as info:
        dynamics.simulate_fleet([P] * 3, Scripted({0, 2}), 1.0)
    # the time and state are those the controller reported
    assert info.value.t is info.value.__cause__.t and info.value.x is info.value.__cause__.x
    with pytest.raises(SimulationDiverged, match=r"^vehicle 2: scripted at t = 0.050 s$"):
        dynamics.simulate_fleet([P] * 3, Scripted({2}), 1.0)


def test_a_small_fleet_reports_a_divergence_as_the_batch_path(monkeypatch):
    bad = dataclasses.replace(GAINS, kp_theta=-GAINS.kp_theta)
    fleet = [UNLIMITED, UNLIMITED.replace(f_max=1e8), UNLIMITED.replace(mu=0.3)]
    errors = []
    for threshold in (dynamics.FLEET_BATCH_MIN, 1):  # one by one, then the batch path
        monkeypatch.setattr(dynamics, "FLEET_BATCH_MIN", threshold)
        with pytest.raises(SimulationDiverged) as info:
            dynamics.simulate_fleet(fleet, SuccessiveLoopClosure(P, bad, (1.0, 1.0)), 20.0,
                                    x0=[0, 0, 0.01, 0, 0, 0])
        errors.append(info.value)
    alone, batch = errors
    assert str(alone) == str(batch) and alone.t == batch.t
    np.testing.assert_allclose(alone.x, batch.x, rtol=1e-9)


def test_a_small_fleet_of_a_batch_controller_without_a_fast_path_flies_the_batch():
    """Only vtolbook's controllers are flown one by one: another's twin may differ from it."""

    class Twinned:
        dt = 0.01
        twins = []

        def batch(self, n):
            self.twins.append(n)
            return self

        def reset(self):
            pass

        def __call__(self, t, Y):
            return rotor_forces(np.full(len(Y), 9.0), np.zeros(len(Y)), P)

    ctl = Twinned()
    runs = dynamics.simulate_fleet([P, UNBALANCED], ctl, 0.05)
    assert ctl.twins == [2] and np.all(runs[1].u == 4.5)


def test_a_contract_log_must_be_a_new_dict_at_every_sample():
    entry = {"a": 1.0}

    class Lazy:
        def __call__(self, t, y):
            return P.hover_rotor_forces

        def log(self):
            return entry

    with pytest.raises(ValueError, match=r"^control\.log\(\) returned the same dict object "
                       r"twice; it must return a new dict at every sample$"):
        simulate(P, Lazy(), 0.05)
    assert simulate(P, Lazy(), 0.05, log=False).log == {}
