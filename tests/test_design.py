"""Tests of vtolbook.design against values worked out independently.

Independent sources: the sympy characteristic polynomial of the closed loop, the analytic
step response of a second-order system, python-control's ``place``/``acker``, and
eigenvalues of the designed loops.
"""

import math
import re
import types

import control
import numpy as np
import pytest
import sympy as sp
from vehicles import ASYMMETRIC, SYMMETRIC

from vtolbook import VTOLParams, models
from vtolbook.design import (
    RISE_TIME_FACTOR,
    PDGains,
    SLCGains,
    augment_integrator,
    bass_gura,
    controllability_matrix,
    natural_frequency,
    observability_matrix,
    observer_gain,
    pd_gains,
    reference_gain,
    second_order_poles,
    successive_loop_closure,
)


def sorted_eig(M):
    return np.sort_complex(np.linalg.eigvals(M))


def lateral_matrices(p):
    sys = models.lateral(p)
    return sys.A, sys.B, sys.C


# ---------------------------------------------------------------- natural_frequency
def exact_rise_time(zeta, wn=1.0):
    """10-90 % rise time of wn^2/(s^2 + 2 zeta wn s + wn^2), from the analytic step response."""
    wd = wn * math.sqrt(1 - zeta**2)

    def y(t):
        return 1 - math.exp(-zeta * wn * t) * (math.cos(wd * t)
                                                + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))

    def crossing(level):
        lo, hi = 0.0, math.pi / wd  # y rises monotonically up to the first peak
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if y(mid) < level else (lo, mid)
        return 0.5 * (lo + hi)

    return crossing(0.9) - crossing(0.1)


def test_natural_frequency_rule():
    assert natural_frequency(0.8) == pytest.approx(2.75)
    assert natural_frequency(8) == pytest.approx(0.275)


def test_rise_time_rule_is_within_three_percent_at_zeta_0707():
    wn = natural_frequency(1.0)
    tr = exact_rise_time(0.707, wn)
    # the exact product wn * tr is about 2.15 at zeta = 0.707; the rule says 2.2
    assert wn * tr == pytest.approx(2.2, rel=0.03)
    assert wn * tr < 2.2
    # and the rule gets worse away from 0.7
    assert abs(exact_rise_time(0.3) - 2.2) > abs(exact_rise_time(0.707) - 2.2)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "1", None, True])
def test_natural_frequency_rejects_bad_rise_time(bad):
    with pytest.raises(ValueError, match="rise_time"):
        natural_frequency(bad)


def test_second_order_poles_at_and_above_critical_damping():
    """Closed forms, no sympy (a fast check): -zeta wn +- wn sqrt(zeta^2 - 1), real."""
    assert repr(second_order_poles(2.0, 1.0)) == "array([-2.+0.j, -2.+0.j])"  # the docstring's
    np.testing.assert_array_equal(second_order_poles(2.0, 1.25), [-1.0, -4.0])  # wn r = 1.5
    below = second_order_poles(2.0, 0.6)  # a conjugate pair, wd = wn sqrt(1 - zeta^2) = 1.6
    np.testing.assert_allclose(below, [-1.2 + 1.6j, -1.2 - 1.6j], rtol=1e-15)


def test_second_order_poles_are_the_roots():
    s = sp.symbols("s")
    for wn, zeta in [(2.0, 0.5), (3.0, 1.0), (1.5, 2.0)]:
        p = second_order_poles(wn, zeta)
        roots = [complex(r) for r in sp.Poly(s**2 + 2 * zeta * wn * s + wn**2, s).nroots()]
        np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(roots), atol=1e-12)
    with pytest.raises(ValueError, match="zeta"):
        second_order_poles(1.0, 0.0)
    with pytest.raises(ValueError, match="omega_n"):
        second_order_poles(-1.0, 0.7)


# ------------------------------------------------------------------------ pd_gains
def sympy_pd_gains(b0, a1, a0, p1, p2):
    """Match the closed-loop polynomial of PD control in sympy and solve for the gains."""
    s, kp, kd = sp.symbols("s k_P k_D")
    P = b0 / (s**2 + a1 * s + a0)
    C = kp + kd * s
    char = sp.Poly(sp.numer(sp.together(1 + P * C)), s)
    char = sp.Poly(char.as_expr() / char.LC(), s)
    desired = sp.Poly(sp.expand((s - p1) * (s - p2)), s)
    sol = sp.solve([sp.Eq(c, d) for c, d in zip(char.all_coeffs(), desired.all_coeffs(),
                                                strict=True)], [kp, kd], dict=True)[0]
    return complex(sol[kp]).real, complex(sol[kd]).real


@pytest.mark.parametrize("b0, a1, a0, poles", [
    (1 / 1.5, 0.0, 0.0, (-0.2, -0.3)),               # the report's altitude poles
    (2.0, 0.4, 1.0, (-1 + 2j, -1 - 2j)),
    (-9.81, 0.1 / 1.5, 0.0, (-0.5 + 0.5j, -0.5 - 0.5j)),  # negative b0, like the position loop
    (3.0, -1.0, -2.0, (-4.0, -4.0)),                  # unstable plant, repeated pole
])
def test_pd_gains_match_sympy(b0, a1, a0, poles):
    plant = control.tf([b0], [1.0, a1, a0])
    g = pd_gains(plant, poles)
    assert isinstance(g, PDGains)
    kp, kd = sympy_pd_gains(sp.nsimplify(b0), sp.nsimplify(a1), sp.nsimplify(a0),
                            sp.nsimplify(poles[0]), sp.nsimplify(poles[1]))
    assert g.kp == pytest.approx(kp, rel=1e-12)
    assert g.kd == pytest.approx(kd, rel=1e-12)
    # closing the loop in python-control puts the poles where asked
    cl = control.feedback(plant * control.tf([g.kd, g.kp], [1.0]))
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(poles), atol=1e-9)


def test_pd_gains_unnormalized_denominator():
    # 2 / (3 s^2) is 1/(1.5 s^2): same gains whichever way it is written
    g1 = pd_gains(control.tf([2.0], [3.0, 0.0, 0.0]), (-1.0, -2.0))
    g2 = pd_gains(control.tf([1.0 / 1.5], [1.0, 0.0, 0.0]), (-1.0, -2.0))
    assert (g1.kp, g1.kd) == pytest.approx((g2.kp, g2.kd))
    # with damping and stiffness too: 4 / (2 s^2 + 6 s + 10) is 2 / (s^2 + 3 s + 5)
    g3 = pd_gains(control.tf([4.0], [2.0, 6.0, 10.0]), (-4.0, -5.0))
    g4 = pd_gains(control.tf([2.0], [1.0, 3.0, 5.0]), (-4.0, -5.0))
    assert (g3.kp, g3.kd) == pytest.approx((g4.kp, g4.kd), rel=1e-12)
    assert (g4.kp, g4.kd) == pytest.approx(((20.0 - 5.0) / 2.0, (9.0 - 3.0) / 2.0))


def test_pd_gains_is_frozen():
    g = pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), (-1.0, -1.0))
    with pytest.raises(AttributeError):
        g.kp = 3.0


@pytest.mark.parametrize("plant, match", [
    (control.tf([1.0, 1.0], [1.0, 0.0, 0.0]), "no zeros"),
    (control.tf([1.0], [1.0, 0.0, 0.0, 0.0]), "denominator degree 3"),
    (control.tf([1.0], [1.0, 1.0]), "denominator degree 1"),
    (control.tf([1.0], [1.0, 0.0, 0.0], 0.1), "continuous-time"),
    (np.array([1.0, 2.0]), "TransferFunction"),
])
def test_pd_gains_rejects_other_plants(plant, match):
    with pytest.raises(ValueError, match=match):
        pd_gains(plant, (-1.0, -2.0))


@pytest.mark.parametrize("poles, match", [
    ((-1 + 1j, -1 - 2j), r"^pd_gains: pole \[-1-2j\] has no complex-conjugate partner "
                         r"\[-1\+2j\] in \[-1\+1j, -1-2j\]; real gains need conjugate pairs$"),
    ((-1 + 1j, -2.0), r"^pd_gains: pole \[-1\+1j\] has no complex-conjugate partner "
                      r"\[-1-1j\] in \[-1\+1j, -2\];"),
    ((0.5, -1.0), r"^pd_gains: pole\(s\) \[0.5\] not in the open left half-plane;"),
    ((1j, -1j), r"^pd_gains: pole\(s\) \[0\+1j, -0-1j\] not in the open left half-plane;"),
    ((-1.0,), "1 poles given"),
    ((-1.0, -2.0, -3.0), "3 poles given"),
])
def test_pd_gains_rejects_bad_poles(poles, match):
    with pytest.raises(ValueError, match=match):
        pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), poles)


# ---------------------------------------------------------- successive_loop_closure
@pytest.mark.parametrize("name", SYMMETRIC)
def test_successive_loop_closure_places_each_loop(name):
    p = SYMMETRIC[name]
    g = successive_loop_closure(p, tr_h=2.0, tr_theta=0.5, separation=7.0,
                                zeta_h=0.8, zeta_theta=0.6, zeta_z=0.9)
    assert isinstance(g, SLCGains)
    M, J = p.total_mass, p.Jc + (p.ml + p.mr) * p.d**2  # J written out, not params.inertia
    s = sp.symbols("s")

    def closed_loop_poly(kp, kd, b0, a1):
        return np.array([1.0, a1 + b0 * kd, b0 * kp])

    def desired(tr, zeta):
        wn = 2.2 / tr
        return np.array([1.0, 2 * zeta * wn, wn**2])

    np.testing.assert_allclose(closed_loop_poly(g.kp_h, g.kd_h, 1 / M, 0.0), desired(2.0, 0.8))
    np.testing.assert_allclose(closed_loop_poly(g.kp_theta, g.kd_theta, 1 / J, 0.0),
                               desired(0.5, 0.6))
    assert g.dc_theta == pytest.approx(1.0)
    np.testing.assert_allclose(
        closed_loop_poly(g.kp_z, g.kd_z, -p.g * g.dc_theta, p.mu / M), desired(3.5, 0.9))
    assert g.kp_z < 0 and g.kd_z < 0
    # the inner loop's DC gain from sympy's final-value theorem
    th = (g.kp_theta / J) / (s**2 + g.kd_theta / J * s + g.kp_theta / J)
    assert float(th.subs(s, 0)) == pytest.approx(g.dc_theta)


def test_successive_loop_closure_report_numbers():
    """The report's section 8 design rules, with the inertia J instead of J_c."""
    p = VTOLParams.seed()
    g = successive_loop_closure(p)
    # report: omega_theta = 2.2 / 0.8 = 2.75, omega_z = 2.2 / 8 = 0.275
    assert math.sqrt(g.kp_theta / p.inertia) == pytest.approx(2.75)
    assert math.sqrt(-g.kp_z * p.g) == pytest.approx(0.275)
    # the report's J_c-based pitch gain is smaller by J_c / J
    assert g.kp_theta * p.Jc / p.inertia == pytest.approx(2.75**2 * p.Jc)


@pytest.mark.parametrize("kwargs, message", [
    (dict(tr_h=-1.0), "tr_h must be a positive finite number s, got -1.0"),
    (dict(tr_theta=0.0), "tr_theta must be a positive finite number s, got 0.0"),
    (dict(separation=0.5), "separation must be >= 1 (the outer position loop slower than the "
                           "inner pitch loop), got 0.5; "),
    (dict(separation=-2.0), "separation must be a positive finite number, got -2.0"),
    (dict(zeta_z=0.0), "zeta_z must be a positive finite number, got 0.0"),
    (dict(zeta_h=-0.7), "zeta_h must be a positive finite number, got -0.7"),
    (dict(zeta_theta=0.0), "zeta_theta must be a positive finite number, got 0.0"),
])
def test_successive_loop_closure_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        successive_loop_closure(VTOLParams.controlbook(), **kwargs)


def test_successive_loop_closure_refuses_asymmetric_vehicle():
    with pytest.raises(ValueError, match="equal rotor masses"):
        successive_loop_closure(ASYMMETRIC)


# ------------------------------------------------------------------------- bass_gura
@pytest.mark.parametrize("name", SYMMETRIC)
def test_bass_gura_matches_place_and_acker_lateral(name):
    A, B, _ = lateral_matrices(SYMMETRIC[name])
    poles = [-1 + 1j, -1 - 1j, -3 + 2j, -3 - 2j]
    K = bass_gura(A, B, poles)
    assert K.shape == (1, 4)
    np.testing.assert_allclose(K, control.place(A, B, poles), rtol=1e-8)
    np.testing.assert_allclose(K, np.reshape(control.acker(A, B, poles), (1, -1)), rtol=1e-8)
    np.testing.assert_allclose(sorted_eig(A - B @ K), np.sort_complex(poles), atol=1e-8)


def test_bass_gura_places_the_poles_of_a_plant_with_no_pole_at_zero():
    """The VTOL's loops have open-loop poles at 0 (a_n = 0); here every a_k is nonzero."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])  # poles -1, -2, -3
    B = np.array([[0.0], [1.0], [1.0]])
    assert np.all(np.poly(A)[1:] != 0.0)
    poles = [-4.0, -5.0 + 1.0j, -5.0 - 1.0j]
    K = bass_gura(A, B, poles)
    np.testing.assert_allclose(sorted_eig(A - B @ K), np.sort_complex(poles), atol=1e-9)


def test_bass_gura_symbolic_double_integrator():
    """K for 1/(M s^2) from sympy: K = M (w^2, 2 zeta w)."""
    M, w, z = sp.symbols("M omega zeta", positive=True)
    k1, k2, s = sp.symbols("k1 k2 s")
    A = sp.Matrix([[0, 1], [0, 0]])
    B = sp.Matrix([0, 1 / M])
    char = (s * sp.eye(2) - (A - B * sp.Matrix([[k1, k2]]))).det()
    sol = sp.solve(sp.Poly(sp.expand(char - (s**2 + 2 * z * w * s + w**2)), s).all_coeffs(),
                   [k1, k2])
    vals = {M: 1.5, w: 2.0, z: 0.6}
    expected = [float(sol[k1].subs(vals)), float(sol[k2].subs(vals))]
    K = bass_gura(np.array([[0, 1], [0, 0]]), np.array([[0], [1 / 1.5]]),
                  second_order_poles(2.0, 0.6))
    np.testing.assert_allclose(K[0], expected, rtol=1e-12)


def test_bass_gura_repeated_poles_where_place_refuses():
    A, B, _ = lateral_matrices(VTOLParams.controlbook())
    poles = [-2.0] * 4
    K = bass_gura(A, B, poles)
    np.testing.assert_allclose(K, np.reshape(control.acker(A, B, poles), (1, -1)), rtol=1e-8)
    # repeated eigenvalues are ill-conditioned: compare the polynomial, not the roots
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly(poles), rtol=1e-8, atol=1e-8)


def test_bass_gura_errors():
    A, B, _ = lateral_matrices(VTOLParams.controlbook())
    with pytest.raises(ValueError, match="single input: B has 2 columns"):
        bass_gura(A, np.hstack([B, B]), [-1, -2, -3, -4])
    with pytest.raises(ValueError, match="3 poles given for a system with 4 states"):
        bass_gura(A, B, [-1, -2, -3])
    with pytest.raises(ValueError, match="no complex-conjugate partner"):
        bass_gura(A, B, [-1 + 1j, -1 + 1j, -2, -3])
    with pytest.raises(ValueError, match="left half-plane"):
        bass_gura(A, B, [1, -2, -3, -4])
    with pytest.raises(ValueError, match="shape"):
        bass_gura(A, B[:3], [-1, -2, -3, -4])
    # z is not reachable when only the pitch channel is kept without its coupling
    A_unc = A.copy()
    A_unc[2, 1] = 0.0
    with pytest.raises(ValueError, match="not controllable.*rank 2, not 4"):
        bass_gura(A_unc, B, [-1, -2, -3, -4])


def test_controllability_and_observability_matrices():
    A, B, C = lateral_matrices(VTOLParams.controlbook())
    np.testing.assert_allclose(controllability_matrix(A, B), control.ctrb(A, B))
    np.testing.assert_allclose(observability_matrix(A, C), control.obsv(A, C))


# -------------------------------------------------------------------- reference_gain
def test_reference_gain_double_integrator_equals_first_gain():
    """For 1/(M s^2), k_r = k_1: the closed loop has DC gain k_1 / k_1 (the report's §11 slip)."""
    p = VTOLParams.seed()
    sys = models.longitudinal(p)
    K = bass_gura(sys.A, sys.B, second_order_poles(1.0, 0.707))
    kr = reference_gain(sys.A, sys.B, sys.C, K)
    assert kr == pytest.approx(K[0, 0], rel=1e-12)


@pytest.mark.parametrize("name", SYMMETRIC)
def test_reference_gain_unit_dc_gain(name):
    A, B, C = lateral_matrices(SYMMETRIC[name])
    K = bass_gura(A, B, [-1, -1.5, -2, -2.5])
    C_r = C[:1]
    kr = reference_gain(A, B, C_r, K)
    cl = control.ss(A - B @ K, B * kr, C_r, 0)
    assert control.dcgain(cl) == pytest.approx(1.0, rel=1e-10)


def test_reference_gain_errors():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ValueError, match="singular"):
        reference_gain(A, B, [[1, 0]], [[0, 1]])  # leaves a pole at 0
    with pytest.raises(ValueError, match="shape"):
        reference_gain(A, B, [[1, 0, 0]], [[1, 1]])
    # C_r = (0, 1) reads the velocity, which is 0 in steady state whatever the reference
    with pytest.raises(ValueError, match="cannot move the output"):
        reference_gain(A, B, [[0, 1]], [[1, 1]])


# --------------------------------------------------------------- augment_integrator
def test_augment_integrator_byu_convention_and_design():
    p = VTOLParams.controlbook()
    sys = models.longitudinal(p)
    A_I, B_I = augment_integrator(sys.A, sys.B, sys.C)
    expected_A = np.array([[0, 1, 0], [0, 0, 0], [-1, 0, 0]])
    np.testing.assert_array_equal(A_I, expected_A)
    np.testing.assert_array_equal(B_I, np.vstack([sys.B, [[0.0]]]))
    poles = [-1 + 1j, -1 - 1j, -0.5]
    KI = bass_gura(A_I, B_I, poles)
    np.testing.assert_allclose(KI, control.place(A_I, B_I, poles), rtol=1e-8)
    K, kI = KI[:, :2], KI[0, 2]
    # closed loop with u = -K x - k_I x_I and x_I' = r - C x: from r to h, DC gain 1
    Acl = np.block([[sys.A - sys.B @ K, -sys.B * kI], [-sys.C, np.zeros((1, 1))]])
    Bcl = np.array([[0.0], [0.0], [1.0]])
    Ccl = np.hstack([sys.C, [[0.0]]])
    assert control.dcgain(control.ss(Acl, Bcl, Ccl, 0)) == pytest.approx(1.0)
    assert kI < 0  # with x_I' = r - y, positive error needs more force: -k_I > 0


def test_augment_integrator_shapes():
    A, B, C = lateral_matrices(VTOLParams.controlbook())
    A_I, B_I = augment_integrator(A, B, C[:1])
    assert A_I.shape == (5, 5) and B_I.shape == (5, 1)
    np.testing.assert_array_equal(A_I[4, :4], -C[0])
    with pytest.raises(ValueError, match="C_r has shape"):
        augment_integrator(A, B, [[1, 0]])


# --------------------------------------------------------------------- observer_gain
@pytest.mark.parametrize("name", SYMMETRIC)
def test_observer_gain_lateral_two_outputs(name):
    A, B, C = lateral_matrices(SYMMETRIC[name])
    poles = [-5 + 2j, -5 - 2j, -8, -9]
    L = observer_gain(A, C, poles)
    assert L.shape == (4, 2)
    np.testing.assert_allclose(sorted_eig(A - L @ C), np.sort_complex(poles), atol=1e-7)


def test_observer_gain_single_output_matches_place_by_duality():
    sys = models.longitudinal(VTOLParams.seed())
    L = observer_gain(sys.A, sys.C, [-10, -12])
    np.testing.assert_allclose(L, control.place(sys.A.T, sys.C.T, [-10, -12]).T, rtol=1e-9)
    # repeated observer poles with one output: Bass-Gura on the dual, as acker
    L2 = observer_gain(sys.A, sys.C, [-10, -10])
    expected = np.reshape(control.acker(sys.A.T, sys.C.T, [-10, -10]), (-1, 1))
    np.testing.assert_allclose(L2, expected, rtol=1e-9)


def test_observer_gain_quadcopter_like_six_states_three_outputs():
    """Three double integrators measured in position, poles repeated three times (the
    multi-rotor report's observer: -50 x 3, -30 x 3)."""
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 6))]])
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    poles = [-50, -50, -50, -30, -30, -30]
    L = observer_gain(A, C, poles)
    assert L.shape == (6, 3)
    np.testing.assert_allclose(sorted_eig(A - L @ C), np.sort_complex(poles), atol=1e-6)


def test_observer_gain_errors():
    A, B, C = lateral_matrices(VTOLParams.controlbook())
    with pytest.raises(ValueError, match="not observable.*rank 3, not 4"):
        observer_gain(A, [[0, 0, 1, 0]], [-1, -2, -3, -4])  # zdot alone: z is never seen
    with pytest.raises(ValueError, match="3 poles given"):
        observer_gain(A, C, [-1, -2, -3])
    with pytest.raises(ValueError, match="left half-plane"):
        observer_gain(A, C, [-1, -2, -3, 0.1])
    with pytest.raises(ValueError, match="no complex-conjugate partner"):
        observer_gain(A, C, [-1 + 1j, -2, -3, -4])
    with pytest.raises(ValueError, match="repeated 3 times.*only 2 independent outputs"):
        observer_gain(A, C, [-5, -5, -5, -6])
    with pytest.raises(ValueError, match="C has shape"):
        observer_gain(A, [[1, 0, 0]], [-1, -2, -3, -4])


def test_doctests():
    import doctest

    from vtolbook import design

    assert doctest.testmod(design).failed == 0


@pytest.mark.parametrize("scale", [0.5, 50.0])
def test_multiplicities_tolerance_from_both_sides(scale):
    """observer_gain counts a pole as repeated when copies lie within 1e-9 max(1, max|p|):
    copies exactly that far apart are one pole, copies 1.5 times that far are two."""
    from vtolbook.design import _multiplicities

    tol = 1e-9 * max(1.0, scale)
    near = np.array([-scale, -scale + 1j * tol, -scale - 1j * tol])  # |p| == scale in floats
    assert np.abs(near).max() == scale
    values, counts = _multiplicities(near)
    assert (values, counts) == ([complex(-scale)], [3])
    assert all(type(v) is complex for v in values)
    apart = np.array([-scale, -scale - 1.5 * tol, -scale / 2, -scale])
    values, counts = _multiplicities(apart)
    assert values == [complex(p) for p in apart[:3]] and counts == [2, 1, 1]


def test_one_dimensional_rows_and_columns_read_as_documented():
    """A 1-D ``B`` is a column, a 1-D ``C``, ``C_r`` or ``K`` a row: the same designs as the
    2-D inputs they stand for."""
    A = [[0.0, 1.0], [0.0, 0.0]]
    B, C = [[0.0], [1.0]], [[1.0, 0.0]]
    K = bass_gura(A, B, [-1, -2])
    np.testing.assert_array_equal(bass_gura(A, [0.0, 1.0], [-1, -2]), K)
    np.testing.assert_array_equal(controllability_matrix(A, [0.0, 1.0]),
                                  controllability_matrix(A, B))
    np.testing.assert_array_equal(observability_matrix(A, [1.0, 0.0]),
                                  observability_matrix(A, C))
    assert reference_gain(A, [0.0, 1.0], [1.0, 0.0], K.ravel()) == reference_gain(A, B, C, K)
    np.testing.assert_array_equal(observer_gain(A, [1.0, 0.0], [-3, -4]),
                                  observer_gain(A, C, [-3, -4]))
    for got, want in zip(augment_integrator(A, [0.0, 1.0], [1.0, 0.0]),
                         augment_integrator(A, B, C), strict=True):
        np.testing.assert_array_equal(got, want)


A2, B2 = [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]


@pytest.mark.parametrize("call, message", [
    (lambda: bass_gura("x", B2, [-1, -2]), "A must be a real matrix, got 'x'"),
    (lambda: bass_gura([[0.0, 1.0], [0.0, "s"]], B2, [-1, -2]),
     "A must be a real matrix, got [[0.0, 1.0], [0.0, 's']]"),
    (lambda: bass_gura([0.0, 1.0], B2, [-1, -2]), "A must be a 2-D matrix, got shape (2,)"),
    (lambda: bass_gura(np.zeros((2, 2, 1)), B2, [-1, -2]),
     "A must be a 2-D matrix, got shape (2, 2, 1)"),
    (lambda: bass_gura([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], B2, [-1, -2]),
     "A must be square, got shape (2, 3)"),
    (lambda: bass_gura(A2, [[0.0], [np.nan]], [-1, -2]), "B has non-finite entries"),
    (lambda: bass_gura(A2, [[0.0], [1.0], [2.0]], [-1, -2]),
     "B has shape (3, 1), expected (2, m)"),
    (lambda: bass_gura(A2, np.ones((3, 2)), [-1, -2]),  # the shape first, then one input
     "B has shape (3, 2), expected (2, m)"),
    (lambda: observer_gain(A2, [[1.0, 0.0, 0.0]], [-1, -2]),
     "C has shape (1, 3), expected (n, 2)"),
    (lambda: reference_gain(A2, B2, [[1.0, 0.0]], [[1.0, 1.0, 1.0]]),
     "K has shape (1, 3), expected (1, 2)"),
    (lambda: reference_gain(A2, [[0.0, 1.0], [1.0, 0.0]], [[1.0, 0.0]], [[1.0, 1.0]]),
     "B has shape (2, 2), expected (2, 1)"),
])
def test_matrix_errors_name_the_input_and_the_shape(call, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        call()


@pytest.mark.parametrize("call, message", [
    (lambda: natural_frequency(-1.0), "rise_time must be a positive finite number s, got -1.0"),
    (lambda: natural_frequency(0), "rise_time must be a positive finite number s, got 0"),
    (lambda: natural_frequency(True), "rise_time must be a positive finite number s, got True"),
    (lambda: natural_frequency(math.inf), "rise_time must be a positive finite number s, got inf"),
    (lambda: natural_frequency("1"), "rise_time must be a positive finite number s, got '1'"),
    (lambda: second_order_poles(-2, 0.7), "omega_n must be a positive finite number rad/s, got -2"),
    (lambda: second_order_poles(1.0, 0.0), "zeta must be a positive finite number, got 0.0"),
    (lambda: successive_loop_closure(VTOLParams.controlbook(), tr_theta=math.nan),
     "tr_theta must be a positive finite number s, got nan"),
    (lambda: successive_loop_closure(VTOLParams.controlbook(), zeta_theta=-1),
     "zeta_theta must be a positive finite number, got -1"),
    (lambda: pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), ["a", -1]),
     "pd_gains: poles must be numbers, got ['a', -1]"),
    (lambda: pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), []), "pd_gains: no poles given"),
    (lambda: pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), [-1.0, math.nan]),
     "pd_gains: poles must be finite, got [-1.+0.j nan+0.j]"),
    (lambda: bass_gura(A2, B2, [-1.0]),
     "bass_gura: 1 poles given for a system with 2 states; give exactly 2"),
    (lambda: bass_gura(A2, B2, [-1.0, 0.0]),
     "bass_gura: pole(s) [0] not in the open left half-plane; every desired pole needs a "
     "negative real part (a pole at or right of the imaginary axis gives a loop that does "
     "not settle)"),
])
def test_number_and_pole_errors_in_full(call, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        call()


def test_positive_numbers_of_every_kind_are_accepted():
    assert natural_frequency(2) == natural_frequency(np.int64(2)) == RISE_TIME_FACTOR / 2
    assert natural_frequency(np.float32(0.5)) == RISE_TIME_FACTOR / 0.5  # below 1 too
    assert type(natural_frequency(np.int64(2))) is float


@pytest.mark.parametrize("scale", [0.5, 50.0])
def test_pole_tolerance_from_both_sides(scale):
    """A pole's conjugate may be off by 1e-9 max(1, max|p|) (rounding), and a pole whose
    imaginary part is that small counts as real: half the tolerance passes, 1.5 times it
    is refused."""
    tol = 1e-9 * max(1.0, scale)
    A3 = np.diag([1.0, 1.0], 1)  # triple integrator, controllable from the last state
    B3 = [[0.0], [0.0], [1.0]]
    c = complex(-scale / 4, scale / 4)
    for poles in ([-scale, c, c.conjugate() + 0.5 * tol],
                  [-scale, -scale / 2 + 0.5j * tol, -scale / 4],
                  [-scale, -scale / 2 + 1j * tol, -scale / 4]):  # exactly at it: still real
        K = bass_gura(A3, B3, poles)
        assert K.dtype == float
        want = np.poly(poles).real
        np.testing.assert_allclose(np.poly(A3 - np.array(B3) @ K), want, rtol=1e-9)
    with pytest.raises(ValueError, match="no complex-conjugate partner"):
        bass_gura(A3, B3, [-scale, c, c.conjugate() + 1.5 * tol])
    with pytest.raises(ValueError, match="no complex-conjugate partner"):
        bass_gura(A3, B3, [-scale, -scale / 2 + 1.5j * tol, -scale / 4])


def _tf_2x1(outputs, inputs):
    return control.tf([[[1.0]] * inputs] * outputs, [[[1.0, 0.0, 0.0]] * inputs] * outputs)


@pytest.mark.parametrize("plant, message", [
    (_tf_2x1(2, 1), "plant must be single-input single-output, got 2x1"),
    (_tf_2x1(1, 2), "plant must be single-input single-output, got 1x2"),
    (control.tf([1.0], [1.0, 0.0, 0.0], 0.1),
     "plant must be a continuous-time transfer function (dt = 0)"),
    (np.array([1.0, 2.0]),
     "plant must be a python-control TransferFunction b0/(s^2 + a1 s + a0), got ndarray"),
    # a look-alike without a time base is not taken for a continuous-time plant
    (types.SimpleNamespace(num=[[[1.0]]], den=[[[1.0, 0.0, 0.0]]], ninputs=1, noutputs=1),
     "plant must be a python-control TransferFunction b0/(s^2 + a1 s + a0), got "
     "SimpleNamespace"),
])
def test_pd_gains_plant_errors_in_full(plant, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        pd_gains(plant, (-1.0, -2.0))


@pytest.mark.parametrize("num, den, degrees", [
    ([1.0, 1.0], [1.0, 0.0, 0.0], (1, 2)),
    ([0.0, 2.0, 1.0, 1.0], [0.0, 1.0, 0.0, 0.0, 0.0], (2, 3)),  # leading zeros dropped
    ([2.0, 0.0], [1.0, 1.0, 0.0], (1, 2)),  # 2 s: a zero at s = 0 is a zero, not dropped
])
def test_pd_gains_names_the_degrees_on_one_line(num, den, degrees):
    plant = control.tf(num, den)
    with pytest.raises(ValueError) as info:
        pd_gains(plant, (-1.0, -2.0))
    flat = str(plant).replace("\n", " ")
    assert str(info.value) == (
        "pd_gains needs a plant b0 / (s^2 + a1 s + a0) with no zeros; this plant has "
        f"numerator degree {degrees[0]} and denominator degree {degrees[1]} ({flat}).")
    assert "\n" not in str(info.value)


def test_separation_of_one_is_allowed_below_one_refused_in_full():
    p = VTOLParams.controlbook()
    g = successive_loop_closure(p, separation=1.0)  # outer loop as fast as the inner one
    assert math.sqrt(-g.kp_z * p.g) == pytest.approx(natural_frequency(0.8))
    message = ("separation must be >= 1 (the outer position loop slower than the inner pitch "
               "loop), got 0.99; successive loop closure assumes the inner loop has settled, "
               "which needs a separation of 5-10")
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        successive_loop_closure(p, separation=0.99)


def _scaled_min_singular_value(M):
    """The smallest singular value of M with each column scaled to unit length."""
    return np.linalg.svd(M / np.linalg.norm(M, axis=0), compute_uv=False).min()


def test_controllability_rank_tolerance_from_both_sides():
    """Two first-order lags a relative delta apart, driven by one input, are controllable in
    exact arithmetic for every delta > 0; numerically the pair counts as uncontrollable when
    the column-scaled controllability matrix has a singular value below 1e-9 n. Half that
    is refused, twice that is accepted."""
    tol = 1e-9 * 2
    B = [[1.0], [1.0]]
    for delta, controllable in ((3e-9, False), (1.2e-8, True)):
        A = np.diag([-1.0, -1.0 - delta])
        sigma = _scaled_min_singular_value(controllability_matrix(A, B))
        assert (sigma > 2 * tol) if controllable else (tol / 2 < sigma < tol)
        if controllable:
            assert np.all(np.isfinite(bass_gura(A, B, [-2.0, -3.0])))
        else:
            with pytest.raises(ValueError, match=r"not controllable.*rank 1, not 2"):
                bass_gura(A, B, [-2.0, -3.0])


def test_a_zero_column_of_the_controllability_matrix_is_rank_deficient():
    # B moves only the position of a double integrator: A B = 0
    with pytest.raises(ValueError, match=r"^\(A, B\) is not controllable: its controllability "
                                         r"matrix has rank 1, not 2, so not every pole can be "
                                         r"placed$"):
        bass_gura(A2, [[1.0], [0.0]], [-1.0, -2.0])


@pytest.mark.parametrize("call, message", [
    (lambda: bass_gura(A2, [[0.0, 1.0], [1.0, 0.0]], [-1.0, -2.0]),
     "bass_gura is for a single input: B has 2 columns (shape (2, 2)); for several inputs use "
     "control.place, or design through one input at a time"),
    (lambda: reference_gain(A2, B2, [[1.0, 0.0]], [[0.0, 1.0]]),
     "A - B K is singular (a closed-loop pole at s = 0), so the loop has no finite DC gain; "
     "eigenvalues [0, -1]"),
    (lambda: reference_gain(A2, B2, [[0.0, 1.0]], [[1.0, 1.0]]),
     "C_r (A - B K)^-1 B is zero: the input cannot move the output C_r x in steady state, so "
     "no reference gain exists"),
    (lambda: reference_gain([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], B2, [[1.0, 0.0]], [[1.0, 1.0]]),
     "A must be square, got shape (2, 3)"),
    (lambda: reference_gain(A2, B2, [[1.0, 0.0, 0.0]], [[1.0, 1.0]]),
     "C_r has shape (1, 3), expected (1, 2)"),
    (lambda: reference_gain(A2, B2, [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]]),
     "C_r has shape (2, 2), expected (1, 2)"),
])
def test_gain_errors_in_full(call, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        call()


def test_reference_gain_zero_dc_tolerance_scales_with_B():
    """A DC gain below 1e-12 max(1, max|B|) counts as zero: checked just below and above it,
    for a unit input and a large one (one lag x' = -x + b u, read through a tiny C_r)."""
    for b in (1.0, 1e3):
        tol = 1e-12 * max(1.0, b)
        for factor, zero in ((0.5, True), (1.5, False)):
            C_r = [[factor * tol / b]]  # dc = C_r (-1)^-1 b = -factor tol
            if zero:
                with pytest.raises(ValueError, match="is zero"):
                    reference_gain([[-1.0]], [[b]], C_r, [[0.0]])
            else:
                kr = reference_gain([[-1.0]], [[b]], C_r, [[0.0]])
                assert kr == pytest.approx(1.0 / (factor * tol), rel=1e-12)


def test_reference_gain_boundaries_taken_exactly():
    """A DC gain of exactly 1e-12 is not zero; a condition number of exactly 1e12 is not
    singular, one of 1e12 + 0.5 is (a diagonal loop: its condition number is exact)."""
    assert reference_gain([[-1.0]], [[1.0]], [[1e-12]], [[0.0]]) == 1e12  # dc = -1e-12
    for cond, singular in ((1e12, False), (1e12 + 0.5, True)):
        A = np.diag([-1.0, -1.0 / cond])
        assert np.linalg.cond(A) == cond
        if singular:
            with pytest.raises(ValueError, match="^A - B K is singular"):
                reference_gain(A, [[1.0], [1.0]], [[1.0, 0.0]], [[0.0, 0.0]])
        else:
            assert reference_gain(A, [[1.0], [1.0]], [[1.0, 0.0]], [[0.0, 0.0]]) == 1.0


def test_poles_as_a_column_or_row_are_read_flat():
    plant = control.tf([2.0], [1.0, 0.0, 0.0])
    flat = pd_gains(plant, [-1.0, -3.0])
    assert pd_gains(plant, [[-1.0], [-3.0]]) == flat == pd_gains(plant, [[-1.0, -3.0]])
    A4 = np.diag([1.0, 1.0, 1.0], 1)
    B4 = [[0.0], [0.0], [0.0], [1.0]]
    np.testing.assert_array_equal(bass_gura(A4, B4, [[-1.0, -2.0], [-3.0, -4.0]]),
                                  bass_gura(A4, B4, [-1.0, -2.0, -3.0, -4.0]))


def test_a_conjugate_exactly_the_tolerance_away_is_a_partner():
    tol = 1e-9  # for poles smaller than 1: 1e-9 max(1, max|p|)
    q, r = complex(-2 * tol, 2 * tol), complex(-tol, -2 * tol)  # r - conj(q) = tol exactly
    assert abs(r - q.conjugate()) == tol
    g = pd_gains(control.tf([1.0], [1.0, 0.0, 0.0]), [q, r])
    alpha1, alpha0 = np.poly([q, r]).real[1:]
    assert (g.kp, g.kd) == (alpha0, alpha1)


A_WIDE = [[0.0, 1.0, 0.0]]


@pytest.mark.parametrize("call, message", [
    (lambda: controllability_matrix(A_WIDE, B2), "A must be square, got shape (1, 3)"),
    (lambda: controllability_matrix(A2, [[1.0], [2.0], [3.0]]),
     "B has shape (3, 1), expected (2, m)"),
    (lambda: observability_matrix(A_WIDE, [[1.0, 0.0]]), "A must be square, got shape (1, 3)"),
    (lambda: observability_matrix(A2, [[1.0, 0.0, 0.0]]), "C has shape (1, 3), expected (n, 2)"),
    (lambda: observer_gain(A_WIDE, [[1.0, 0.0]], [-1.0, -2.0]),
     "A must be square, got shape (1, 3)"),
    (lambda: augment_integrator(A_WIDE, B2, [[1.0, 0.0]]), "A must be square, got shape (1, 3)"),
    (lambda: augment_integrator(A2, [[1.0], [2.0], [3.0]], [[1.0, 0.0]]),
     "B has shape (3, 1), expected (2, m)"),
    (lambda: augment_integrator(A2, B2, [[1.0, 0.0, 0.0]]),
     "C_r has shape (1, 3), expected (n, 2)"),
    (lambda: observer_gain(A2, [[0.0, 1.0]], [-1.0, -2.0]),  # the velocity alone
     "(A, C) is not observable: its observability matrix has rank 1, not 2, so the outputs "
     "do not determine every state and not every observer pole can be placed"),
    (lambda: observer_gain(np.diag([1.0, 1.0], 1), np.eye(3)[:2], [-5.0, -5.0, -5.0]),
     "observer_gain: pole [-5] is repeated 3 times, but C has only 2 independent outputs; a "
     "pole can be repeated at most that often (move the copies apart slightly)"),
    (lambda: observer_gain(np.diag([1.0, 1.0, 1.0], 1), np.eye(4)[:2], [-1.0, -5.0, -5.0, -5.0]),
     "observer_gain: pole [-5] is repeated 3 times, but C has only 2 independent outputs; a "
     "pole can be repeated at most that often (move the copies apart slightly)"),
    (lambda: observer_gain(A2, [[1.0, 0.0]], [-1.0]),
     "observer_gain: 1 poles given for a system with 2 states; give exactly 2"),
    (lambda: observer_gain(A2, [[1.0, 0.0, 0.0]], [-1.0]),  # the shape before the poles
     "C has shape (1, 3), expected (n, 2)"),
])
def test_every_entry_point_names_its_inputs_in_full(call, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        call()
