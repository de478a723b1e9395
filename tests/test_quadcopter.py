"""vtolbook.quadcopter: the multi-rotor report's model, its analysis and its design."""

import math
import re

import control
import numpy as np
import pytest
import sympy as sp

from vtolbook import quadcopter as q

# The multi-rotor report's printed numbers (quoted, not computed here).
REPORT_COEFFICIENTS = dict(delta_per_mass=0.04167, gamma_per_mass=0.4,
                           drag_lat_per_mass=0.0104, drag_vert_per_mass=0.0208)   # eqs (7), (8)
REPORT_POLES = [-3, -3, -3, -5, -5, -5]                                          # its table 2
REPORT_K = np.array([                                                            # its eq. (16)
    [-179.9856, -95.8675, 0, 0, 9.3750, 4.9870],
    [0, 0, -179.9856, -95.8675, 9.3750, 4.9870],
    [179.9856, 95.8675, 0, 0, 9.3750, 4.9870],
    [0, 0, 179.9856, 95.8675, 9.3750, 4.9870],
])
REPORT_OBSERVER_POLES = [-50, -50, -50, -30, -30, -30]                           # its code


@pytest.fixture(scope="module")
def sys():
    return q.model()


def observer_gain(sys, poles):
    # the transpose trick of the report's eq. (22); the book uses design.observer_gain
    return control.place(sys.A.T, sys.C.T, poles).T


# ----------------------------------------------------------------------------- parameters
def test_defaults_are_the_reports_coefficients():
    p = q.QuadParams()
    assert p == q.QuadParams.report()
    for name, value in REPORT_COEFFICIENTS.items():
        assert getattr(p, name) == value


def test_hover_thrust_and_the_books_rotor_limit():
    p = q.QuadParams()
    assert p.hover_thrust == pytest.approx(9.81 / 1.6)           # "g/(4 * 0.4) = 6.13"
    assert 4 * p.gamma_per_mass * p.hover_thrust == pytest.approx(p.g)
    assert p.t_max == pytest.approx(2 * p.hover_thrust)
    assert p.thrust_band == pytest.approx((-p.hover_thrust, p.hover_thrust))
    assert p.max_climb_accel == pytest.approx(p.g)
    # one rotor of an opposite pair at T_max, the other at 0
    assert p.max_lateral_accel == pytest.approx(p.delta_per_mass * p.t_max)
    weak = p.replace(thrust_to_weight=1.5)                     # the up margin limits now
    assert weak.max_lateral_accel == pytest.approx(2 * p.delta_per_mass * 0.5 * p.hover_thrust)
    assert not p.replace(thrust_to_weight=0.9).can_hover and p.can_hover



@pytest.mark.parametrize("ratio", [0.5, 1.0, 1.5, 2.0, 3.0])
def test_hover_and_climb_limits_follow_from_the_thrust_band(ratio):
    """``can_hover`` and ``max_climb_accel`` agree with the model flown at full thrust."""
    p = q.QuadParams(thrust_to_weight=ratio)
    full = np.full(4, p.thrust_band[1])                      # every rotor at T_max
    climb = q.specific_forces(full, p)[2]                     # F_Z/m above the weight
    assert p.max_climb_accel == pytest.approx(climb)
    assert p.can_hover == (climb >= 0)                        # T/W = 1 hovers, just


@pytest.mark.parametrize("field", ["delta_per_mass", "gamma_per_mass", "g", "thrust_to_weight"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_bad_coefficients_are_rejected_by_name(field, bad):
    with pytest.raises(ValueError, match=field):
        q.QuadParams().replace(**{field: bad})


def test_drag_may_be_zero_but_not_negative():
    assert q.QuadParams(drag_lat_per_mass=0.0).drag_lat_per_mass == 0.0
    with pytest.raises(ValueError, match="drag_vert_per_mass"):
        q.QuadParams(drag_vert_per_mass=-0.1)


def test_unknown_and_non_numeric_parameters():
    with pytest.raises(ValueError, match="'mass'.*delta_per_mass"):
        q.QuadParams().replace(mass=2.0)
    with pytest.raises(ValueError, match="^QuadParams has no parameter 'arm', 'mass'; "):
        q.QuadParams().replace(mass=2.0, arm=0.1)
    with pytest.raises(TypeError, match="gamma_per_mass"):
        q.QuadParams(gamma_per_mass="0.4")
    with pytest.raises(TypeError, match="^expected QuadParams, got str$"):
        q.model("report")


# --------------------------------------------------------------------------------- model
def test_model_is_the_jacobian_of_the_reports_equations(sys):
    # eqs (2)-(4) and the drag, derived independently with sympy
    x, xd, y, yd, z, zd = sp.symbols("x xd y yd z zd")
    T = sp.symbols("T1:5")
    dm, gm, kl, kv = sp.symbols("dm gm kl kv")
    FX, FY, FZ = dm * (T[2] - T[0]), dm * (T[3] - T[1]), gm * sum(T)
    f = sp.Matrix([xd, -kl * xd + FX, yd, -kl * yd + FY, zd, -kv * zd + FZ])
    state = sp.Matrix([x, xd, y, yd, z, zd])
    values = {dm: 0.04167, gm: 0.4, kl: 0.0104, kv: 0.0208}
    A = np.array(f.jacobian(state).subs(values), dtype=float)
    B = np.array(f.jacobian(sp.Matrix(T)).subs(values), dtype=float)
    np.testing.assert_array_equal(sys.A, A)
    np.testing.assert_array_equal(sys.B, B)
    np.testing.assert_array_equal(sys.C, np.eye(6)[[0, 2, 4]])
    np.testing.assert_array_equal(sys.D, np.zeros((3, 4)))
    assert sys.state_labels == list(q.STATE_NAMES)
    assert sys.input_labels == ["T1", "T2", "T3", "T4"]
    assert sys.output_labels == ["x", "y", "z"]


def test_the_reports_eq_8_B_and_its_appendix_matrices(sys):
    B8 = np.array([[0, 0, 0, 0], [-0.04167, 0, 0.04167, 0], [0, 0, 0, 0],
                   [0, -0.04167, 0, 0.04167], [0, 0, 0, 0], [0.4, 0.4, 0.4, 0.4]])
    np.testing.assert_array_equal(sys.B, B8)
    # appendix A.1 rows 4-9 (CA and CA^2) and A.2 row 5 (A b_1), as printed
    obs = control.obsv(sys.A, sys.C)
    np.testing.assert_array_equal(obs[3:6].round(4), np.eye(6)[[1, 3, 5]])
    np.testing.assert_array_equal(np.diag(obs[6:9][:, [1, 3, 5]]).round(4),
                                  [-0.0104, -0.0104, -0.0208])
    Ctrb = control.ctrb(sys.A, sys.B)
    np.testing.assert_array_equal(Ctrb[:, 4].round(4), [-0.0417, 0.0004, 0, 0, 0.4, -0.0083])


def test_force_channels_factor_B(sys):
    B_v, M = q.force_channels(sys)
    np.testing.assert_array_equal(B_v @ M, sys.B)
    np.testing.assert_array_equal(M, q.force_map())
    assert np.linalg.matrix_rank(sys.B) == 3 and np.linalg.matrix_rank(B_v) == 3


def test_force_channels_refuse_other_input_matrices(sys):
    B = np.array(sys.B)
    B[0, 0] = 1.0                                              # a rotor pushing a position
    with pytest.raises(ValueError, match="^B does not factor through the force channels: the "
                       r"rotors act on a position directly \(rows \('x', 'y', 'z'\) of B are "):
        q.force_channels(control.ss(sys.A, B, sys.C, 0))
    B = np.array(sys.B)
    B[1] = B[3]                                                # x and y channels identical
    with pytest.raises(ValueError, match="rank M = 2"):
        q.force_channels(control.ss(sys.A, B, sys.C, 0))
    with pytest.raises(ValueError, match="^force_channels expects the quadcopter model with 6 "
                       "states and 4 rotor inputs, got 6 states and 3 inputs$"):
        q.force_channels(control.ss(sys.A, sys.B[:, :3], sys.C, 0))
    with pytest.raises(TypeError, match="^force_channels expects a control.StateSpace "
                       r"\(the quadcopter model\), got TransferFunction$"):
        q.force_channels(control.tf([1.0], [1.0, 1.0]))


def test_rotor_map_and_the_yaw_pattern():
    M = q.force_map()
    rng = np.random.default_rng(1)
    f = rng.normal(size=(5, 3))
    T = q.rotor_thrusts(f)
    np.testing.assert_allclose(q.specific_forces(T), f, atol=1e-12)
    p = q.QuadParams()
    fx, fy, fz = f[0]
    two_d = 2 * p.delta_per_mass
    expected = [fz / 1.6 - fx / two_d, fz / 1.6 - fy / two_d, fz / 1.6 + fx / two_d,
                fz / 1.6 + fy / two_d]                          # 1.6 = 4 gamma/m
    np.testing.assert_allclose(T[0], expected)
    w = q.yaw_pattern()
    np.testing.assert_allclose(M @ w, 0, atol=1e-15)
    assert np.linalg.norm(w) == pytest.approx(1.0)
    np.testing.assert_allclose(T @ w, 0, atol=1e-12)           # least norm: no yaw component
    with pytest.raises(ValueError, match="4 entries"):
        q.specific_forces([1, 2, 3])
    with pytest.raises(ValueError, match="3 entries"):
        q.rotor_thrusts([1, 2, 3, 4])


def test_rotor_map_uses_the_given_vehicle_and_one_sample_shapes():
    p = q.QuadParams(delta_per_mass=0.1, gamma_per_mass=0.25)
    T = np.array([1.0, -2.0, 0.5, 3.0])
    f = q.specific_forces(T, p)                               # one sample: shape (4,) -> (3,)
    assert f.shape == (3,)
    np.testing.assert_allclose(f, q.force_map(p) @ T)
    assert not np.allclose(f, q.specific_forces(T))           # not the report's vehicle
    back = q.rotor_thrusts(f, p)                              # shape (3,) -> (4,)
    assert back.shape == (4,)
    # the least-norm thrusts: T without its yaw component
    w = q.yaw_pattern()
    np.testing.assert_allclose(back, T - (T @ w) * w, atol=1e-12)


# ------------------------------------------------------------------------------ analysis
def test_table_1_eigenvalues_with_multiplicities(sys):
    eig = q.eigen_multiplicities(sys.A)
    assert [(e.value, e.algebraic, e.geometric) for e in eig] == [
        (0, 3, 3), (-0.0104, 2, 2), (-0.0208, 1, 1)]
    assert all(e.semisimple for e in eig)


def test_eigen_multiplicities_see_jordan_blocks_and_complex_pairs():
    triple_integrator = np.diag([1.0, 1.0], 1)
    (e,) = q.eigen_multiplicities(triple_integrator)
    assert (e.algebraic, e.geometric, e.semisimple) == (3, 1, False)
    rot = np.array([[0.0, 2.0], [-2.0, 0.0]])
    values = sorted(e.value.imag for e in q.eigen_multiplicities(rot))
    assert values == pytest.approx([-2.0, 2.0])
    for bad in (np.ones((2, 3)), np.ones(3), np.ones((2, 2, 2)), np.ones((0, 0))):
        shape = re.escape(str(bad.shape))
        with pytest.raises(ValueError, match=rf"^A must be a square matrix, got shape {shape}$"):
            q.eigen_multiplicities(bad)
    with pytest.raises(ValueError, match="^A contains NaN"):
        q.eigen_multiplicities([[np.nan]])


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.complex128, np.complex64])
def test_eigen_multiplicities_compute_in_double_precision(dtype):
    """A single-precision matrix is computed in double precision: the eigenvalues of
    ``[[0, 1], [-2, 0]]`` (exact in any dtype) are ``+-i sqrt(2)`` to 1e-15, not to 1e-7."""
    factor = 1j if np.issubdtype(dtype, np.complexfloating) else 1.0
    A = (factor * np.array([[0.0, 1.0], [-2.0, 0.0]])).astype(dtype)
    values = [e.value for e in q.eigen_multiplicities(A)]
    expected = [factor * 1j * math.sqrt(2.0) * sign for sign in (1, -1)]
    assert sorted(values, key=lambda v: (v.real, v.imag)) == \
        pytest.approx(sorted(expected, key=lambda v: (v.real, v.imag)), rel=1e-15)


def test_eigen_multiplicities_tolerance_from_both_sides():
    tol = 1e-6
    def counts(A):
        return [(e.algebraic, e.geometric) for e in q.eigen_multiplicities(A, tol=tol)]
    # norm(A) < 1: eigenvalues count as one up to tol apart (inclusive), not beyond
    assert counts(np.diag([0.0, tol])) == [(2, 2)]
    assert counts(np.diag([0.1, 0.1 + 1.5 * tol])) == [(1, 1), (1, 1)]
    # the tolerance grows with the spectral norm of A (10 here; its Frobenius norm is 14)
    big = 10.0
    assert counts(np.diag([big, big + 0.5 * big * tol])) == [(2, 2)]
    assert counts(np.diag([big, big + 1.2 * big * tol])) == [(1, 1), (1, 1)]
    # an imaginary part within the tolerance is rounding: the eigenvalue is real
    (e,) = q.eigen_multiplicities(np.array([[1j * tol]]), tol=tol)
    assert e.value.imag == 0.0
    (e,) = q.eigen_multiplicities(np.array([[2j * tol]]), tol=tol)
    assert e.value.imag == 2 * tol
    # the same tolerance for the rank: a coupling of tol (inclusive) is no Jordan block
    assert counts(np.array([[0.0, tol], [0.0, 0.0]])) == [(2, 2)]
    assert counts(np.array([[0.0, 1.5 * tol], [0.0, 0.0]])) == [(2, 1)]


def test_controllable_and_observable_and_which_rotors_matter(sys):
    assert q.controllability_rank(sys) == 6 and q.observability_rank(sys) == 6
    assert control.ctrb(sys.A, sys.B).shape == (6, 24)
    assert control.obsv(sys.A, sys.C).shape == (18, 6)
    assert q.controllability_rank(control.ss(sys.A, sys.B[:, :3], sys.C, 0)) == 6   # T4 failed
    assert q.controllability_rank(control.ss(sys.A, sys.B[:, [1, 3]], sys.C, 0)) == 4  # T1, T3
    gps_xy = control.ss(sys.A, sys.B, sys.C[:2], 0)                  # no altitude sensor
    assert q.observability_rank(gps_xy) == 4


def test_pbh_tests_and_the_weaker_properties(sys):
    assert all(r.passes for r in q.pbh_ranks(sys))
    assert all(r.passes for r in q.pbh_ranks(sys, "observability"))
    assert q.is_stabilizable(sys) and q.is_detectable(sys)
    # an unstable mode that the input cannot reach / the output cannot see
    unstable_hidden = control.ss(np.diag([-1.0, 1.0]), [[1.0], [0.0]], [[1.0, 0.0]], 0)
    stable_hidden = control.ss(np.diag([1.0, -1.0]), [[1.0], [0.0]], [[1.0, 0.0]], 0)
    assert not q.is_stabilizable(unstable_hidden) and not q.is_detectable(unstable_hidden)
    assert q.is_stabilizable(stable_hidden) and q.is_detectable(stable_hidden)
    assert q.controllability_rank(stable_hidden) == 1
    failed = [r.eigenvalue for r in q.pbh_ranks(stable_hidden) if not r.passes]
    assert failed == [-1.0]
    with pytest.raises(ValueError, match="kind"):
        q.pbh_ranks(sys, "stability")


def test_stabilizable_and_detectable_judge_the_modes_with_re_at_least_zero():
    """A mode at 0 or at +0.5 that the input (output) misses makes the system not
    stabilizable (detectable); the other property still holds."""
    for pole in (0.0, 0.5):
        blind = control.ss([[pole]], [[1.0]], [[0.0]], 0)    # reachable, unseen
        deaf = control.ss([[pole]], [[0.0]], [[1.0]], 0)     # seen, unreachable
        assert q.is_stabilizable(blind) and not q.is_detectable(blind)
        assert q.is_detectable(deaf) and not q.is_stabilizable(deaf)
    stable = control.ss([[-0.5]], [[0.0]], [[0.0]], 0)
    assert q.is_stabilizable(stable) and q.is_detectable(stable)


@pytest.mark.parametrize("check", [q.controllability_rank, q.observability_rank, q.pbh_ranks,
                                   q.is_detectable, q.rise_time])
def test_analysis_names_a_wrong_system(check):
    with pytest.raises(TypeError, match="^expected a control.StateSpace, got ndarray$"):
        check(np.eye(2))


# -------------------------------------------------------------------------------- design
def test_place_refuses_this_B_for_any_poles(sys):
    rng = np.random.default_rng(0)
    for poles in [REPORT_POLES, -rng.uniform(1, 10, size=6)]:
        with pytest.raises(ValueError, match="can't be placed") as info:
            control.place(sys.A, sys.B, poles)
        # the cause: Z in B = U0 Z is 3x4, not square (Kautsky-Nichols-Van Dooren assume rank B = m)
        assert isinstance(info.value.__cause__, np.linalg.LinAlgError)
        assert "square" in str(info.value.__cause__)


def test_state_feedback_reproduces_the_reports_K(sys):
    K = q.state_feedback(sys, REPORT_POLES)
    assert K.shape == (4, 6)
    assert np.max(np.abs(K - REPORT_K)) < 5e-5
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(sys.A - sys.B @ K).real),
                               np.sort(REPORT_POLES), atol=1e-8)
    np.testing.assert_allclose(q.yaw_pattern() @ K, 0, atol=1e-9)   # least norm
    # with delta/m = 1/24 exactly the gain would be 180
    K24 = q.state_feedback(q.model(q.QuadParams(delta_per_mass=1 / 24)), REPORT_POLES)
    assert K24[0, 0] == pytest.approx(-180.0, abs=1e-9)


@pytest.mark.parametrize("poles", [
    [-1, -2, -3, -4, -5, -6],
    [-2 + 1j, -2 - 1j, -3, -3, -4 + 2j, -4 - 2j],
    [-7, -7, -7, -0.5, -0.5, -0.5],
    [1, -1, -2, -3, -4, -5],                                    # unstable poles are placeable too
])
def test_state_feedback_places_any_valid_pole_set(sys, poles):
    K = q.state_feedback(sys, poles)
    got = np.linalg.eigvals(sys.A - sys.B @ K)
    assert np.allclose(np.sort_complex(got), np.sort_complex(np.array(poles, complex)), atol=1e-6)
    assert np.isrealobj(K)


@pytest.mark.parametrize("poles, message", [
    ([-1, -2, -3, -4, -5], "^state_feedback needs 6 poles"),
    ([-1, -2, -3, -4, -5, -6, -7], "^state_feedback needs 6 poles"),
    ([-3, -3, -3, -3, -5, -5], r"^state_feedback: pole -3.0 is repeated 4 times, but rank B = 3: "
                               r".* Spread the poles \(e.g. -3 and -3.03\)$"),
    ([-1 + 1j, -1 + 1j, -3, -4, -5, -6],
     r"^state_feedback: pole \(-1\+1j\) has no complex conjugate \(-1-1j\) in the list; a "
     r"real system's gain needs conjugate pairs$"),
    ([-1, -2, -3, -4, -5, np.nan], "finite"),
    ([[-1, -2, -3], [-4, -5, -6]], "1-D"),
    (["a", -2, -3, -4, -5, -6], "numbers"),
])
def test_state_feedback_names_what_is_wrong_with_the_poles(sys, poles, message):
    with pytest.raises(ValueError, match=message):
        q.state_feedback(sys, poles)


def test_state_feedback_names_a_wrong_system(sys):
    with pytest.raises(ValueError, match="^state_feedback expects the quadcopter model with 6 "
                       "states and 4 rotor inputs, got 2 states"):
        q.state_feedback(control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0), [-1, -2])
    # positions that do not integrate the velocities: the rotors reach 3 of the 6 modes
    stuck = control.ss(np.zeros((6, 6)), sys.B, sys.C, 0)
    with pytest.raises(ValueError, match=r"^state_feedback: \(A, B\) is not controllable "
                       r"\(rank 3 of 6\); the modes \[0j\] cannot be moved$"):
        q.state_feedback(stuck, REPORT_POLES)
    # a model without a stated timebase (dt=None) counts as continuous
    unstated = control.ss(sys.A, sys.B, sys.C, sys.D, dt=None)
    np.testing.assert_array_equal(q.state_feedback(unstated, REPORT_POLES),
                                  q.state_feedback(sys, REPORT_POLES))
    with pytest.raises(TypeError, match="StateSpace"):
        q.state_feedback(sys.A, REPORT_POLES)
    with pytest.raises(ValueError, match="continuous-time"):
        q.state_feedback(control.c2d(sys, 0.1), REPORT_POLES)
    no_x_drive = np.array(sys.B)
    no_x_drive[1] = 0.0
    with pytest.raises(ValueError, match="rank M = 2"):
        q.state_feedback(control.ss(sys.A, no_x_drive, sys.C, 0), REPORT_POLES)


def test_gains_are_not_unique(sys):
    K = q.state_feedback(sys, REPORT_POLES)
    K_yaw = K + np.outer(q.yaw_pattern(), np.arange(1.0, 7.0))
    np.testing.assert_allclose(sys.B @ K_yaw, sys.B @ K, atol=1e-12)
    assert np.max(np.abs(K_yaw - K)) > 1


def test_prefilter_gives_unit_dc_gain_and_equals_the_position_gains(sys):
    K = q.state_feedback(sys, REPORT_POLES)
    N = q.prefilter(sys, K)
    assert N.shape == (4, 3)
    cl = q.closed_loop(sys, K, N)
    np.testing.assert_allclose(control.dcgain(cl), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(N, K[:, list(q.POSITION_INDEX)], atol=1e-9)   # N_x = C^T, N_u = 0
    # the report's code: F = pinv(inv(-A_CL) B), 4x6, acting on a state reference
    F = np.linalg.pinv(np.linalg.solve(-(sys.A - sys.B @ K), sys.B))
    np.testing.assert_allclose(F[:, list(q.POSITION_INDEX)], N, atol=1e-9)
    np.testing.assert_allclose(F[:, list(q.VELOCITY_INDEX)], 0, atol=1e-9)


def test_prefilter_and_closed_loop_errors(sys):
    K = q.state_feedback(sys, [0, -1, -2, -3, -4, -5])
    with pytest.raises(ValueError, match=r"^prefilter: A - B K is singular \(a closed-loop pole "
                       r"at 0\), so the DC gain is infinite; place every pole off the origin$"):
        q.prefilter(sys, K)
    with pytest.raises(ValueError, match=r"^K must have shape \(4, 6\), got \(6, 4\)$"):
        q.prefilter(sys, np.zeros((6, 4)))
    with pytest.raises(ValueError, match=r"^N must have shape \(4, 3\), got \(3, 4\)$"):
        q.closed_loop(sys, np.zeros((4, 6)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"^K must have shape \(4, 6\), got \(6, 4\)$"):
        q.closed_loop(sys, np.zeros((6, 4)), np.zeros((4, 3)))
    other = control.ss([[-1.0]], [[1.0]], [[1.0]], 0)
    for function in (q.prefilter, q.closed_loop):
        with pytest.raises(ValueError, match=rf"^{function.__name__} expects the quadcopter "
                           r"model with 6 states and 4 rotor inputs, got 1 states and 1 inputs$"):
            function(other, *([np.zeros((4, 6))] + [np.zeros((4, 3))] *
                              (function is q.closed_loop)))


def test_model_and_closed_loop_name_their_signals(sys):
    # q.model() here, not the module's fixture: mutmut gives a test the functions it calls
    # itself, and only the first test that uses a fixture builds it
    assert q.model().name == "quadcopter"
    K = q.state_feedback(sys, REPORT_POLES)
    cl = q.closed_loop(sys, K, q.prefilter(sys, K))
    assert cl.name == "closed loop"
    assert cl.state_labels == list(q.STATE_NAMES)
    assert cl.input_labels == ["r_x", "r_y", "r_z"] and cl.output_labels == ["x", "y", "z"]


def test_meta_system_is_the_plant_with_an_observer(sys):
    K = q.state_feedback(sys, REPORT_POLES)
    N = q.prefilter(sys, K)
    L = observer_gain(sys, REPORT_OBSERVER_POLES)
    meta = q.meta_system(sys, K, L, N)
    assert (meta.nstates, meta.ninputs, meta.noutputs) == (12, 3, 3)
    assert meta.state_labels[6] == "e_x" and meta.input_labels == ["r_x", "r_y", "r_z"]
    got = np.sort(np.linalg.eigvals(meta.A).real)
    np.testing.assert_allclose(got, np.sort(REPORT_POLES + REPORT_OBSERVER_POLES), atol=1e-6)
    # no initial estimation error: the meta system is the state-feedback closed loop
    t = np.linspace(0, 3, 301)
    y_meta = control.step_response(meta, t).outputs
    y_cl = control.step_response(q.closed_loop(sys, K, N), t).outputs
    np.testing.assert_allclose(y_meta, y_cl, atol=1e-9)
    # the report's F (4x6) form
    F = np.linalg.pinv(np.linalg.solve(-(sys.A - sys.B @ K), sys.B))
    assert q.meta_system(sys, K, L, F).input_labels[1] == "r_xdot"
    assert meta.output_labels == list(q.OUTPUT_NAMES) and meta.name == "meta system"
    with pytest.raises(ValueError, match=r"L must have shape \(6, 3\)"):
        q.meta_system(sys, K, L.T, N)
    for bad_N in (np.zeros((4, 2)), np.zeros(4), np.zeros((3, 3))):
        shape = re.escape(str(bad_N.shape))
        with pytest.raises(ValueError, match=r"^N must have shape \(4, 3\).*\(4, 6\).*got "
                           + shape):
            q.meta_system(sys, K, L, bad_N)
    with pytest.raises(ValueError, match=r"^K must have shape \(4, 6\), got \(6, 4\)$"):
        q.meta_system(sys, K.T, L, N)
    with pytest.raises(ValueError, match="^meta_system expects the quadcopter model"):
        q.meta_system(control.ss([[-1.0]], [[1.0]], [[1.0]], 0), K, L, N)


def test_rise_time_is_exact():
    a = 2.5
    assert q.rise_time(control.ss([[-a]], [[a]], [[1.0]], 0)) == pytest.approx(math.log(9) / a,
                                                                                rel=1e-10)
    sys = q.model()
    cl = q.closed_loop(sys, q.state_feedback(sys, REPORT_POLES),
                       q.prefilter(sys, q.state_feedback(sys, REPORT_POLES)))

    def y(t):                                                   # poles -3 and -5
        return 1 - 2.5 * np.exp(-3 * t) + 1.5 * np.exp(-5 * t)

    tr = q.rise_time(cl, input=2, output=2)
    # z channel: drag is cancelled by the gain, so it is exactly (s+3)(s+5)
    t10 = q.rise_time(cl, input=2, output=2, low=0.0, high=0.1)
    assert y(t10) == pytest.approx(0.1, abs=1e-10) and y(t10 + tr) == pytest.approx(0.9, abs=1e-10)
    with pytest.raises(ValueError, match="stable"):
        q.rise_time(sys)
    with pytest.raises(ValueError, match="out of range"):
        q.rise_time(cl, input=3)
    with pytest.raises(ValueError, match="low < high"):
        q.rise_time(cl, low=0.9, high=0.1)


def test_rise_time_scales_out_the_final_value_and_counts_the_feedthrough():
    """A gain k (of either sign) leaves the rise time of a/(s+a) at ln(9)/a; with a
    feedthrough d, y(t) = d + (c/a)(1 - exp(-a t)) starts above 10 %, so the 10 % crossing
    is t = 0 and the rise time is the 90 % crossing."""
    a = 0.1                                                 # slow: 90 % after 23 s
    for k in (1.0, 3.0, -2.0):
        first_order = control.ss([[-a]], [[a]], [[k]], 0)
        assert q.rise_time(first_order) == pytest.approx(math.log(9) / a, rel=1e-10)
    c, d, a = 2.0, 0.5, 2.0
    final = d + c / a
    with_d = control.ss([[-a]], [[1.0]], [[c]], [[d]])
    t90 = -math.log(1 - (0.9 * final - d) / (c / a)) / a
    assert q.rise_time(with_d) == pytest.approx(t90, rel=1e-10)
    # starting exactly at the low level: its crossing is t = 0, not a failure
    at_low = control.ss([[-a]], [[a]], [[0.9]], [[0.1]])     # final value 1, y(0) = 0.1
    assert q.rise_time(at_low) == pytest.approx(-math.log(1 - 0.8 / 0.9) / a, rel=1e-10)
    # a fast lag (2.2 ms): each crossing is found to 1e-14 s, so the rise time to 9e-12 of
    # itself (brentq's default xtol, 2e-12 s, would allow 2e-9, and misses by 5e-11)
    a = 1000.0
    fast = q.rise_time(control.ss([[-a]], [[a]], [[1.0]], 0))
    assert fast == pytest.approx(math.log(9) / a, rel=2e-11, abs=0)


def test_rise_time_to_the_first_crossing_of_the_final_value():
    """0-100 % rise time of a lightly damped second-order system: (pi - acos zeta) / omega_d,
    the first of many crossings of the final value (one every 0.1 s here)."""
    zeta, wn = 0.05, 30.0
    wd = wn * math.sqrt(1 - zeta**2)
    second_order = control.ss([[0.0, 1.0], [-wn**2, -2 * zeta * wn]], [[0.0], [wn**2]],
                              [[1.0, 0.0]], 0)
    expected = (math.pi - math.acos(zeta)) / wd
    assert q.rise_time(second_order, low=0.0, high=1.0) == pytest.approx(expected, rel=1e-13)
    first_order = control.ss([[-2.0]], [[2.0]], [[1.0]], 0)  # never reaches its final value
    with pytest.raises(ValueError, match="^the response does not reach 100% of its final value$"):
        q.rise_time(first_order, low=0.0, high=1.0)
    # the search spans 20 time constants of the slowest pole: 1 - exp(-t) reaches
    # 1 - exp(-19.5) at 19.5 s, and 1 - exp(-20.5) counts as never (that close to the final
    # value the response rises by 3e-9 per s: a rounding of y of 1e-16 moves the root 3e-8 s)
    lag = control.ss([[-1.0]], [[1.0]], [[1.0]], 0)
    assert q.rise_time(lag, low=0.0, high=1 - math.exp(-19.5)) == pytest.approx(19.5, abs=1e-6)
    with pytest.raises(ValueError, match="does not reach"):
        q.rise_time(lag, low=0.0, high=1 - math.exp(-20.5))


@pytest.mark.parametrize("kwargs, message", [
    (dict(input=1), "^input 1 / output 0 out of range for a system with 1 inputs and 1 outputs$"),
    (dict(output=1), "^input 0 / output 1 out of range"),
    (dict(input=-1), "^input -1 / output 0 out of range"),
    (dict(low=0.5, high=0.5), "^need 0 <= low < high <= 1, got low=0.5, high=0.5$"),
    (dict(high=1.5), "^need 0 <= low < high <= 1, got low=0.1, high=1.5$"),
    (dict(low=-0.1), "^need 0 <= low < high <= 1"),
])
def test_rise_time_names_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        q.rise_time(control.ss([[-1.0]], [[1.0]], [[1.0]], 0), **kwargs)


def test_rise_time_of_a_response_that_returns_to_zero():
    washout = control.ss([[-1.0]], [[1.0]], [[-1.0]], [[1.0]])   # s / (s + 1)
    with pytest.raises(ValueError, match="^the step response has final value 0: no rise time$"):
        q.rise_time(washout)


# ------------------------------------------------------------------------------- flying
@pytest.fixture(scope="module")
def design(sys):
    K = q.state_feedback(sys, REPORT_POLES)
    return K, q.prefilter(sys, K), observer_gain(sys, REPORT_OBSERVER_POLES)


def test_fly_without_limits_is_the_linear_closed_loop(sys, design):
    K, N, _ = design
    p = q.QuadParams()
    flight = q.fly(p, K, N, [1.0, -0.5, 2.0], 3.0, dt=1e-3, saturate=False)
    lin = control.forced_response(q.closed_loop(sys, K, N), flight.t,
                                  np.tile([[1.0], [-0.5], [2.0]], flight.t.size))
    # the controller holds its command for dt: first-order agreement in dt
    np.testing.assert_allclose(flight.x[:, list(q.POSITION_INDEX)], lin.outputs.T, atol=2e-2)
    assert not np.all(flight.saturated == False)  # noqa: E712 - the command does leave the band
    small = q.fly(p, K, N, [0.01, 0, 0], 3.0)                     # 1 cm: inside the band
    np.testing.assert_array_equal(small.saturated, False)
    np.testing.assert_allclose(small.x, q.fly(p, K, N, [0.01, 0, 0], 3.0, saturate=False).x,
                               rtol=0, atol=1e-12)


def test_fly_clips_every_rotor_and_the_report_design_overshoots(design):
    K, N, _ = design
    p = q.QuadParams()
    flight = q.fly(p, K, N, [1.0, 0.0, 0.0], 10.0, dt=2e-3)
    assert flight.thrust.min() >= 0 and flight.thrust.max() <= p.t_max
    assert flight.saturated.any()
    x = flight.state("x")
    assert x.max() > 1.1                                          # the saturated loop overshoots
    assert abs(x[-1] - 1.0) < 1e-3                               # ... and settles
    slow_K = q.state_feedback(q.model(p), 0.3 * np.array(REPORT_POLES))
    slow = q.fly(p, slow_K, q.prefilter(q.model(p), slow_K), [1.0, 0, 0], 10.0, dt=2e-3)
    assert slow.state("x").max() < 1.001                          # a slower design does not


def test_fly_with_observer(sys, design):
    K, N, L = design
    p = q.QuadParams()
    exact = q.fly(p, K, N, [0.01, 0, 0], 2.0)
    same = q.fly(p, K, N, [0.01, 0, 0], 2.0, L=L)                 # no initial estimation error
    np.testing.assert_allclose(same.x, exact.x, atol=1e-9)
    np.testing.assert_allclose(same.error, 0, atol=1e-9)
    # the report's figure 6, scaled to stay inside the rotor band: e_x(0) = +1 mm
    off = q.fly(p, K, N, [0.001, 0, 0], 1.0, L=L, xhat0=[-0.001, 0, 0, 0, 0, 0])
    assert not off.saturated.any()
    assert abs(off.error[-1]).max() < 1e-9 < abs(off.error[0]).max()
    assert off.state("x").min() < -1e-4                          # the estimate pulls x away first


@pytest.mark.parametrize("kwargs, message", [
    (dict(reference=[1.0, 0.0]), r"reference must have shape \(3,\)"),
    (dict(t_final=-1.0), r"^t_final must be a positive duration in s, got -1.0$"),
    (dict(t_final=0.0), r"^t_final must be a positive duration in s, got 0.0$"),
    (dict(t_final=math.inf), r"^t_final must be a positive duration in s, got inf$"),
    (dict(dt=0.0), r"^dt must lie in \(0, t_final\], got 0.0$"),
    (dict(dt=1.5), r"^dt must lie in \(0, t_final\], got 1.5$"),
    (dict(K=np.zeros((6, 4))), r"^K must have shape \(4, 6\), got \(6, 4\)$"),
    (dict(N=np.zeros((3, 4))), r"^N must have shape \(4, 3\), got \(3, 4\)$"),
    (dict(K=np.full((4, 6), np.nan)), r"^K contains NaN or infinity$"),
    (dict(x0=[0, 0, 0]), r"x0 must have shape \(6,\)"),
    (dict(xhat0=np.zeros(5)), r"xhat0 must have shape \(6,\)"),
    (dict(L=np.zeros((3, 6))), r"L must have shape \(6, 3\)"),
])
def test_fly_names_bad_input(design, kwargs, message):
    K, N, _ = design
    args = dict(reference=[1.0, 0, 0], t_final=1.0, K=K, N=N)
    args.update(kwargs)
    reference, t_final = args.pop("reference"), args.pop("t_final")
    K, N = args.pop("K"), args.pop("N")
    with pytest.raises(ValueError, match=message):
        q.fly(q.QuadParams(), K, N, reference, t_final, **args)


def test_fly_without_limits_applies_the_command_unclipped(design):
    K, N, _ = design
    p = q.QuadParams()
    flight = q.fly(p, K, N, [1.0, -0.5, 2.0], 1.0, saturate=False)
    assert flight.saturated.any()                                 # the command leaves the band
    np.testing.assert_array_equal(flight.thrust, p.hover_thrust + flight.thrust_cmd)


def test_fly_is_the_zero_order_hold_discretization(design):
    """Without limits, from x0 with no reference, x[k+1] = (Phi - Gamma K) x[k] for the
    model's ZOH discretization (python-control's c2d), on a vehicle that is not the report's."""
    K, N, _ = design
    p = q.QuadParams(gamma_per_mass=0.5, delta_per_mass=0.05, drag_lat_per_mass=0.1)
    dt, x0 = 0.01, [1, -1, 0, 2, 1, 0]                         # integers: converted to float
    flight = q.fly(p, K, N, [0, 0, 0], 0.5, x0=x0, dt=dt, saturate=False)
    zoh = control.c2d(q.model(p), dt, "zoh")
    Phi_cl = zoh.A - zoh.B @ K
    expected = [np.asarray(x0, float)]
    for _ in range(flight.t.size - 1):
        expected.append(Phi_cl @ expected[-1])
    np.testing.assert_allclose(flight.x, expected, rtol=1e-9, atol=1e-12)
    assert flight.reference.dtype == np.float64 and flight.x.dtype == np.float64
    np.testing.assert_array_equal(flight.reference, 0.0)


def _fly_by_hand(p, K, N, reference, t_final, dt, x0, saturate=True):
    """The loop fly's docstring describes, one sample at a time: x[k+1] = Phi x[k] + Gamma
    clip(N r[k] - K x[k]), Phi and Gamma the model's ZOH discretization (python-control)."""
    zoh = control.c2d(q.model(p), dt, "zoh")
    lo, hi = p.thrust_band if saturate else (-np.inf, np.inf)
    t = np.arange(int(round(t_final / dt)) + 1) * dt
    x, xs, cmds = np.asarray(x0, float), [], []
    with np.errstate(all="ignore"):
        for tk in t:
            cmd = N @ np.asarray(reference(tk), float) - K @ x
            xs.append(x)
            cmds.append(cmd)
            x = zoh.A @ x + zoh.B @ np.clip(cmd, lo, hi)
    return t, np.array(xs), np.array(cmds)


def test_fly_with_rotor_limits_is_the_clipped_zoh_loop(design):
    """Far from the reference (states of 8 m, beyond the thrust band's numbers) and with a
    reference that jumps after t = 0, every rotor saturates; state, command and thrust
    follow the loop written out by hand."""
    K, N, _ = design
    p = q.QuadParams(thrust_to_weight=3.0)
    x0 = [8.0, 0.0, -8.0, 1.0, 8.0, -1.0]
    reference = lambda t: [0.5 * (t > 0), 0.0, 1.0]            # noqa: E731
    flight = q.fly(p, K, N, reference, 3.0, dt=0.01, x0=x0)
    t, xs, cmds = _fly_by_hand(p, K, N, reference, 3.0, 0.01, x0)
    assert flight.saturated[:, 0].any() and flight.saturated[:, 1].any()
    np.testing.assert_allclose(flight.x, xs, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(flight.thrust_cmd, cmds, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(flight.thrust, p.hover_thrust + np.clip(cmds, *p.thrust_band),
                               rtol=1e-12, atol=1e-9)


def test_fly_names_the_time_the_state_became_non_finite(design):
    K, N, _ = design
    p = q.QuadParams()
    t, xs, _ = _fly_by_hand(p, 100 * K, N, lambda t: [1, 0, 0], 20.0, 0.1, np.zeros(6),
                            saturate=False)                  # |eig(Phi - Gamma K)| = 86
    first = t[np.argmax(~np.all(np.isfinite(xs), axis=1))]
    assert 1 < first < 20
    with np.errstate(all="ignore"), pytest.raises(FloatingPointError) as error:
        q.fly(p, 100 * K, N, [1, 0, 0], 20.0, dt=0.1, saturate=False)
    said = re.fullmatch(r"fly: the state became non-finite at t = (\S+) s", str(error.value))
    # the sample it overflows at depends on the order of the products: one dt either way
    assert said and abs(float(said.group(1)) - first) <= 0.1 + 1e-9


def test_fly_one_step_when_dt_is_t_final(design):
    K, N, _ = design
    flight = q.fly(q.QuadParams(), K, N, [0.01, 0, 0], 0.1, dt=0.1)
    np.testing.assert_array_equal(flight.t, [0.0, 0.1])
    assert flight.x.shape == (2, 6) and flight.state("x")[1] > 0


def test_saturated_marks_the_commands_outside_the_rotor_band(design):
    """``saturated`` is where the applied thrust differs from the command; the band's ends
    themselves, ``T_i = -T_hover`` (rotor off) and ``T_max - T_hover``, are not saturated."""
    K, N, _ = design
    p = q.QuadParams(thrust_to_weight=3.0)                        # an asymmetric band
    flight = q.fly(p, K, N, [1.0, 0.5, -1.0], 2.0)
    assert flight.saturated.any() and not flight.saturated.all()
    np.testing.assert_array_equal(flight.saturated,
                                  flight.thrust != p.hover_thrust + flight.thrust_cmd)
    lo, hi = p.thrust_band
    cmd = np.array([[lo, hi, 0.5 - p.hover_thrust, 1.5 * p.hover_thrust],
                    [lo - 1e-9, hi + 1e-9, 0.0, 0.0]])
    zeros = np.zeros((2, 6))
    edge = q.QuadFlight(t=np.arange(2.0), x=zeros, xhat=zeros, thrust_cmd=cmd,
                        thrust=p.hover_thrust + np.clip(cmd, lo, hi), reference=zeros[:, :3],
                        params=p)
    np.testing.assert_array_equal(edge.saturated, [[False] * 4, [True, True, False, False]])


def test_fly_follows_a_reference_function(design):
    K, N, _ = design
    flight = q.fly(q.QuadParams(), K, N, lambda t: [0.0, 0.0, 0.01 * (t > 0.5)], 2.0)
    assert flight.reference[0, 2] == 0 and flight.reference[-1, 2] == 0.01
    assert flight.state("z")[flight.t < 0.5].max() == 0 and flight.state("z")[-1] > 0.009
    with pytest.raises(ValueError, match="unknown state"):
        flight.state("theta")
    integers = q.fly(q.QuadParams(), K, N, lambda t: (0, 0, 1), 0.01)
    assert integers.reference.dtype == np.float64


def test_a_reference_function_flies_the_loop_with_and_without_the_limit(design):
    """A reference that moves after t = 0 and again later, small enough that no rotor
    clips: the flight with the limit, the one without, and the loop by hand are the same
    (each sample's command uses that sample's reference, the first one r(0))."""
    K, N, _ = design
    p = q.QuadParams()
    reference = lambda t: [0.01 + 0.01 * (t > 0), 0.0, 0.01 - 0.02 * (t > 0.2)]  # noqa: E731
    clipped = q.fly(p, K, N, reference, 0.5, dt=0.01)
    linear = q.fly(p, K, N, reference, 0.5, dt=0.01, saturate=False)
    t, xs, cmds = _fly_by_hand(p, K, N, reference, 0.5, 0.01, np.zeros(6), saturate=False)
    assert not clipped.saturated.any() and np.abs(xs[1]).max() > 0
    for flight in (clipped, linear):
        np.testing.assert_allclose(flight.x, xs, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(flight.thrust_cmd, cmds, rtol=1e-9, atol=1e-15)


def test_inputs_that_are_not_real_numbers_are_refused_by_name(sys, design):
    """Complex or text entries are an error naming the argument (not a ComplexWarning and
    a cut imaginary part, nor text read as numbers); integers are real numbers."""
    K, N, L = design
    p = q.QuadParams()
    calls = {
        "thrusts": lambda bad: q.specific_forces(bad(4)),
        "forces": lambda bad: q.rotor_thrusts(bad(3)),
        "K": lambda bad: q.closed_loop(sys, bad(K), N),
        "N": lambda bad: q.meta_system(sys, K, L, bad(N)),
        "x0": lambda bad: q.fly(p, K, N, [0, 0, 0], 0.01, x0=bad(6)),
        "xhat0": lambda bad: q.fly(p, K, N, [0, 0, 0], 0.01, L=L, xhat0=bad(6)),
    }
    for name, call in calls.items():
        for bad, dtype in ((lambda a: np.ones(np.shape(a)) + 1j, "complex128"),
                           (lambda a: np.full(np.shape(a), "1"), "<U1")):
            message = rf"^{name} must be real numbers, got dtype {dtype}$"
            with pytest.raises(TypeError, match=message):
                call(bad)
    np.testing.assert_array_equal(q.rotor_thrusts([0, 0, 4]), q.rotor_thrusts([0.0, 0.0, 4.0]))


def test_a_repeated_complex_pole_is_named_as_complex():
    """``_check_poles`` for a larger system than the quadcopter's (8 poles, rank B = 3): a
    complex pair repeated 4 times is refused, and the message names the complex pole."""
    poles = [-1 + 1j] * 4 + [-1 - 1j] * 4
    with pytest.raises(ValueError, match=r"^eight: pole \(-1-1j\) is repeated 4 times, but "
                       "rank B = 3: "):
        q._check_poles(poles, 8, 3, "eight")


def test_affine_fill_of_no_samples_writes_nothing():
    """``_affine_fill(..., H=0)`` fills nothing, not even the next row (here there is none:
    a one-row trajectory, as a flight of no steps has)."""
    A, e = np.eye(3), np.ones(3)
    V = np.full((1, 3), 2.0)
    assert q._affine_fill(A, e, V, 0, 0) == 0
    np.testing.assert_array_equal(V, 2.0)
    W = np.zeros((2, 3))
    assert q._affine_fill(A, e, W, 0, 0) == 0
    np.testing.assert_array_equal(W, 0.0)


def test_an_overflowing_power_in_the_fast_path_is_handled_without_warnings():
    """A mode of |eigenvalue| 10 that the flight never excites overflows the doubling's
    powers of a long piece; fly falls back to the loop there, and numpy must not warn about
    an overflow the code expects (the user would see a RuntimeWarning for a sound flight)."""
    import warnings

    big = np.diag([10.0] + [0.5] * 5)
    v0, u = np.r_[0.0, np.ones(5)], np.r_[0.0, 0.1 * np.ones(5)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        V = q._clipped_pieces(big, v0, u, -np.inf, np.inf, 2000)
        A = big[1:, 1:]
        filled = q._affine_fill(big, u, np.zeros((2001, 6)), 0, 2000)
    assert filled < 2000                       # the powers overflowed before the end
    assert np.all(np.isfinite(V)) and np.all(V[:, 0] == 0.0)
    np.testing.assert_allclose(V[-1, 1:], np.linalg.solve(np.eye(5) - A, u[1:]), rtol=1e-12)
