import dataclasses

import numpy as np
import pytest
import sympy as sp
from vehicles import ASYMMETRIC, SYMMETRIC, VEHICLES, fd_jacobians

from vtolbook import mechanics
from vtolbook.dynamics import derivatives
from vtolbook.params import VTOLParams


# Function-scoped (the results are cached anyway): a module-scoped fixture would call
# derivation() in the first test only, and mutmut would give its mutants that test alone.
@pytest.fixture
def s():
    return mechanics.symbols()


@pytest.fixture
def der():
    return mechanics.derivation()


def test_hover_operating_point_is_level_and_at_rest(s):
    op = mechanics.hover_operating_point()
    assert [op[x] for x in s.state] == [0] * 6
    assert op[s.f_l] == (s.mc / 2 + s.ml) * s.g and op[s.f_r] == (s.mc / 2 + s.mr) * s.g


def test_substitute_replaces_velocities_then_coordinates(s):
    thetadot = s.theta.diff(s.t)
    expr = s.z + 3 * thetadot + s.theta
    assert mechanics.substitute(expr, {s.theta: 0.5, thetadot: 2.0, s.z: 1}) == 7.5


def test_symbols_are_named_as_their_fields(s):
    """Each symbol prints as its field's name with the subscript marked (m_c for mc ...)."""
    for field in dataclasses.fields(s):
        symbol = getattr(s, field.name)
        name = symbol.name if isinstance(symbol, sp.Symbol) else symbol.func.__name__
        assert name.replace("_", "") == field.name.replace("_", ""), field.name


def test_symbols_carry_the_physical_signs(s):
    """Masses, inertia, arm and gravity positive, drag nonnegative, forces real."""
    for p in (s.mc, s.Jc, s.ml, s.mr, s.d, s.g):
        assert p.is_positive
    assert s.mu.is_nonnegative and s.mu.is_positive is None  # no drag is allowed
    for f in (s.f_l, s.f_r, s.F, s.tau):
        assert f.is_real and f.is_positive is None
    assert sp.sqrt(s.d**2) == s.d and abs(s.mu) == s.mu  # what sympy does with them


def test_positions_follow_the_convention(s, der):
    assert list(der.positions) == ["pod", "left", "right"]
    assert der.positions["pod"] == sp.Matrix([s.z, s.h])
    c, sn = sp.cos(s.theta), sp.sin(s.theta)
    assert sp.simplify(der.positions["left"] - sp.Matrix([s.z - s.d * c, s.h - s.d * sn])) == \
        sp.zeros(2, 1)
    assert sp.simplify(der.positions["right"] - sp.Matrix([s.z + s.d * c, s.h + s.d * sn])) == \
        sp.zeros(2, 1)


def test_kinetic_energy_by_hand_including_cross_term(s, der):
    zd, hd, td = s.qd
    by_hand = (sp.Rational(1, 2) * (s.mc + s.ml + s.mr) * (zd**2 + hd**2)
               + sp.Rational(1, 2) * (s.Jc + (s.ml + s.mr) * s.d**2) * td**2
               + (s.ml - s.mr) * s.d * (zd * sp.sin(s.theta) - hd * sp.cos(s.theta)) * td)
    assert sp.simplify(der.kinetic_energy - by_hand) == 0


def test_kinetic_energy_is_that_of_the_points_velocities(s, der):
    """K = sum of m |v|^2 / 2 over the pod and rotors, plus J_c thetadot^2 / 2."""
    assert set(der.velocities) == set(der.positions)
    for name, v in der.velocities.items():
        assert v == der.positions[name].diff(s.t)
    v = der.velocities
    K = (s.mc * v["pod"].dot(v["pod"]) + s.ml * v["left"].dot(v["left"])
         + s.mr * v["right"].dot(v["right"]) + s.Jc * s.qd[2] ** 2) / 2
    assert sp.trigsimp(sp.expand(der.kinetic_energy - K)) == 0


def test_equations_of_motion_are_euler_lagrange_of_the_lagrangian(s, der):
    """d/dt dL/dqdot - dL/dq - Q = M qddot - forcing, with L = K - P."""
    L, Q = der.lagrangian, der.generalized_forces
    assert sp.expand(L - (der.kinetic_energy - der.potential_energy)) == 0
    euler_lagrange = sp.Matrix([sp.diff(L, qd).diff(s.t) - sp.diff(L, q) - Q[j]
                                for j, (q, qd) in enumerate(zip(s.q, s.qd, strict=True))])
    eom = der.equations_of_motion
    assert sp.expand(euler_lagrange - eom) == sp.zeros(3, 1)
    assert sp.expand(der.mass_matrix * s.qd.diff(s.t) - der.forcing - eom) == sp.zeros(3, 1)


def test_potential_energy_includes_rotor_heights(s, der):
    expected = (s.mc + s.ml + s.mr) * s.g * s.h + (s.mr - s.ml) * s.g * s.d * sp.sin(s.theta)
    assert sp.simplify(der.potential_energy - expected) == 0


def test_generalized_forces_match_report(s, der):
    F = s.f_l + s.f_r
    zd = s.qd[0]
    phi = sp.Matrix([-F * sp.sin(s.theta) - s.mu * zd, F * sp.cos(s.theta),
                     s.d * (s.f_r - s.f_l)])
    assert sp.simplify(der.generalized_forces - phi) == sp.zeros(3, 1)


def test_symmetric_equations_are_report_equation_5(s, der):
    sym = {s.mr: s.ml}
    M = s.mc + 2 * s.ml
    J = s.Jc + 2 * s.ml * s.d**2
    F = s.f_l + s.f_r
    report = sp.Matrix([(-s.mu * s.qd[0] - F * sp.sin(s.theta)) / M,
                        -s.g + F * sp.cos(s.theta) / M,
                        s.d * (s.f_r - s.f_l) / J])
    residual = der.mass_matrix.subs(sym) * report - der.forcing.subs(sym)
    assert sp.simplify(residual) == sp.zeros(3, 1)


def test_the_forcing_at_rest_is_thrust_weight_and_the_rotor_masses_torque(s):
    """At rest no velocity term is left (equilibria solves these three for theta, F, tau)."""
    M = s.mc + s.ml + s.mr
    expected = [-s.F * sp.sin(s.theta), s.F * sp.cos(s.theta) - M * s.g,
                s.tau + (s.ml - s.mr) * s.g * s.d * sp.cos(s.theta)]
    residual = mechanics._forcing_at_rest()
    assert [sp.expand(r - e) for r, e in zip(residual, expected, strict=True)] == [0, 0, 0]


def test_equilibria(s):
    sols = mechanics.equilibria()
    thetas = sorted(float(sol[s.theta]) for sol in sols)
    assert thetas == pytest.approx([0.0, np.pi])
    hover = next(sol for sol in sols if sol[s.theta] == 0)
    assert sp.simplify(hover[s.F] - (s.mc + s.ml + s.mr) * s.g) == 0
    assert sp.simplify(hover[s.tau] - (s.mr - s.ml) * s.g * s.d) == 0


@pytest.mark.parametrize("name", VEHICLES)
def test_hover_is_an_equilibrium_of_the_simulator(name):
    p = VEHICLES[name]
    xdot = derivatives(np.zeros(6), p.hover_rotor_forces, p)
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", VEHICLES)
def test_symbolic_equations_match_simulator(name, s, der):
    """M(q) qddot = forcing, with qddot from the simulator, at random states."""
    p = VEHICLES[name]
    M = der.mass_matrix.subs(mechanics.param_values(p))
    f = der.forcing.subs(mechanics.param_values(p))
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.uniform(-2, 2, 6)
        u = rng.uniform(0, 10, 2)
        values = dict(zip(s.state, x, strict=True)) | {s.f_l: u[0], s.f_r: u[1]}
        M_num = np.array(mechanics.substitute(M, values), dtype=float)
        f_num = np.array(mechanics.substitute(f, values), dtype=float).ravel()
        np.testing.assert_allclose(M_num @ derivatives(x, u, p)[3:], f_num, atol=1e-10)


@pytest.mark.parametrize("name", VEHICLES)
def test_linearize_matches_finite_differences_of_plant(name):
    p = VEHICLES[name]
    A, B = mechanics.linearize(p)
    assert A.dtype == B.dtype == np.float64
    A_fd, B_fd = fd_jacobians(p)
    np.testing.assert_allclose(A, A_fd, atol=1e-6)
    np.testing.assert_allclose(B, B_fd, atol=1e-6)


def test_asymmetric_vehicle_couples_pitch_and_altitude():
    _, B = mechanics.linearize(ASYMMETRIC)
    # with a heavier right rotor, a left-rotor push also changes the pitch rate differently
    F_col = B @ np.array([1.0, 1.0])          # equal push on both rotors: pure F~
    assert abs(F_col[5]) > 1e-3               # ...still pitches the asymmetric vehicle
    for p in SYMMETRIC.values():
        _, Bs = mechanics.linearize(p)
        assert abs((Bs @ np.array([1.0, 1.0]))[5]) < 1e-12


def test_linearize_uses_full_inertia():
    p = VTOLParams.seed()
    _, B = mechanics.linearize(p)
    # tau = d (f_r - f_l): one newton of differential thrust on the right
    assert B[5, 1] == pytest.approx(p.d / p.inertia)
    assert B[5, 1] != pytest.approx(p.d / p.Jc)


def test_state_derivative_is_the_simulators_right_hand_side(s, der):
    """The symbolic accelerations (M^-1 forcing) equal the closed form in dynamics.

    The unsimplified solution, equal in value (sympy's simplify of the asymmetric vehicle's
    accelerations takes tens of seconds and changes only their form).
    """
    xdot = der.state_derivative(simplify=False)
    assert xdot.shape == (6, 1)
    p = ASYMMETRIC
    f = sp.lambdify([*s.state, s.f_l, s.f_r],
                    mechanics.substitute(xdot, mechanics.param_values(p)), "numpy")
    rng = np.random.default_rng(7)
    for x, u in zip(rng.uniform(-2, 2, (4, 6)), rng.uniform(0, 10, (4, 2)), strict=True):
        np.testing.assert_allclose(np.ravel(f(*x, *u)), derivatives(x, u, p), atol=1e-10)


def test_simplified_accelerations_solve_the_same_system_once_per_derivation(s, der, monkeypatch):
    """``accelerations()`` simplifies by default, caches per derivation, and solves M qddot = f.

    sympy's ``simplify`` of the asymmetric vehicle's accelerations takes tens of seconds, so
    it is replaced here by a stand-in that only marks each entry (``1 * entry``, left
    unevaluated: the same value, another expression): what is checked is the path around it
    (the default, the system it is given, the cache), on a copy of the derivation so that
    the shared one never caches the stand-in's result.
    """
    import dataclasses

    fresh = dataclasses.replace(der)
    simplified = []

    def mark(matrix):
        simplified.append(matrix)
        return matrix.applyfunc(lambda entry: sp.Mul(1, entry, evaluate=False))

    monkeypatch.setattr(mechanics.sp, "simplify", mark)
    qdd = fresh.accelerations()
    assert len(simplified) == 1 and fresh.accelerations() is qdd  # simplified once, cached
    raw = fresh.accelerations(simplify=False)
    assert len(simplified) == 1 and list(raw) != list(qdd)
    xdot = fresh.state_derivative()  # the simplified (cached) accelerations by default
    assert len(simplified) == 1 and list(xdot[3:]) == list(qdd) and list(xdot[:3]) == list(s.qd)
    assert list(fresh.state_derivative(simplify=False)[3:]) == list(raw)
    assert qdd.shape == (3, 1)
    # the solution of M(q) qddot = forcing: M qdd - forcing vanishes
    values = mechanics.param_values(ASYMMETRIC) | {s.f_l: 3.0, s.f_r: 7.0}
    rng = np.random.default_rng(3)
    x = rng.uniform(-2, 2, 6)
    values |= dict(zip(s.state, x, strict=True))
    residual = mechanics.substitute(fresh.mass_matrix * qdd - fresh.forcing, values)
    np.testing.assert_allclose(np.array(residual, dtype=float), 0.0, atol=1e-10)
