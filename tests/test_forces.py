import numpy as np
import pytest

from vtolbook import VTOLParams
from vtolbook.forces import force_torque, rotor_forces


def test_round_trip_scalars_and_arrays():
    p = VTOLParams.controlbook()
    F, tau = force_torque(3.0, 5.0, p)
    assert F == 8.0 and tau == pytest.approx(0.3 * 2.0)
    assert rotor_forces(F, tau, p) == pytest.approx((3.0, 5.0))
    fl, fr = np.array([1.0, 2.0, 7.0]), np.array([4.0, 0.5, 7.0])
    np.testing.assert_allclose(rotor_forces(*force_torque(fl, fr, p), p), (fl, fr))


def test_torque_sign_right_rotor_positive():
    p = VTOLParams()
    assert force_torque(0.0, 1.0, p)[1] > 0
    assert force_torque(1.0, 0.0, p)[1] < 0


def test_scalar_inputs_give_floats_and_arrays_give_arrays():
    p = VTOLParams.controlbook()
    for fl, fr in [(3.0, 5.0), (3, 5), (np.float64(3.0), np.float64(5.0)),
                   (np.array(3.0), np.array(5.0))]:
        F, tau = force_torque(fl, fr, p)
        assert isinstance(F, float) and isinstance(tau, float)  # np.float64 is a float
        assert (F, tau) == pytest.approx((8.0, 2.0 * p.d))
        back = rotor_forces(F, tau, p)
        assert all(isinstance(f, float) for f in back)
        g_l, g_r = rotor_forces(np.array(F), np.array(tau), p)
        assert isinstance(g_l, float) and isinstance(g_r, float)
        assert (g_l, g_r) == pytest.approx((3.0, 5.0))
    F, tau = force_torque([1.0, 2.0], [3.0, 4.0], p)
    assert isinstance(F, np.ndarray) and F.shape == (2,)


def test_a_scalar_broadcasts_against_an_array():
    """One rotor fixed, the other swept: the sweep's shape comes back."""
    p = VTOLParams.controlbook()
    sweep = np.linspace(0.0, p.f_max, 5)
    F, tau = force_torque(2.0, sweep, p)
    np.testing.assert_allclose(F, 2.0 + sweep)
    np.testing.assert_allclose(tau, p.d * (sweep - 2.0))
    F, tau = force_torque(sweep, 2.0, p)
    np.testing.assert_allclose(tau, p.d * (2.0 - sweep))
    f_l, f_r = rotor_forces(p.hover_force, p.d * (sweep - 5.0), p)
    np.testing.assert_allclose(f_r - f_l, sweep - 5.0)
    np.testing.assert_allclose(f_l + f_r, p.hover_force)
    f_l, f_r = rotor_forces(sweep, 0.0, p)
    np.testing.assert_allclose(f_l, sweep / 2)
    np.testing.assert_allclose(f_r, sweep / 2)


def test_integer_inputs_give_float_forces():
    p = VTOLParams.controlbook()
    F, tau = force_torque(np.array([1, 2]), np.array([3, 4]), p)
    assert F.dtype == np.float64 and tau.dtype == np.float64
    f_l, f_r = rotor_forces(np.array([8, 6]), np.array([0, 0]), p)
    assert f_l.dtype == np.float64 and f_r.dtype == np.float64


def test_sympy_numbers_give_floats():
    """Numbers from the sympy derivation (chapter 3's equilibria) come back as plain floats.

    A sympy number is neither a float nor an int, so it takes the array path: without
    ``dtype=float`` there it would stay a sympy object through the arithmetic.
    """
    import sympy as sp

    p = VTOLParams.controlbook()
    for fl, fr in [(sp.Float(3.0), 5.0), (3.0, sp.Float(5.0)), (sp.Integer(3), sp.Integer(5))]:
        F, tau = force_torque(fl, fr, p)
        assert type(F) is float and type(tau) is float
        assert (F, tau) == pytest.approx((8.0, 2.0 * p.d))
    for F, tau in [(sp.Float(8.0), 2.0 * p.d), (8.0, sp.Float(2.0 * p.d)),
                   (sp.Integer(8), sp.Integer(0))]:
        f_l, f_r = rotor_forces(F, tau, p)
        assert type(f_l) is float and type(f_r) is float
        expected = ((float(F) - float(tau) / p.d) / 2, (float(F) + float(tau) / p.d) / 2)
        assert (f_l, f_r) == pytest.approx(expected)


def test_a_scalar_with_a_list_is_an_array_input():
    """array_like means lists too: one float and one list go through numpy, not the float path."""
    p = VTOLParams.controlbook()
    taus = [0.0, 0.1, -0.2]
    f_l, f_r = rotor_forces(p.hover_force, taus, p)
    np.testing.assert_allclose(f_r - f_l, np.array(taus) / p.d)
    np.testing.assert_allclose(f_l + f_r, p.hover_force)
    f_l, f_r = rotor_forces([8.0, 9.0], 0.3, p)
    np.testing.assert_allclose(f_r - f_l, 1.0)
    F, tau = force_torque(2.0, [1.0, 3.0], p)
    np.testing.assert_allclose(F, [3.0, 5.0])
    np.testing.assert_allclose(tau, p.d * np.array([-1.0, 1.0]))
    F, tau = force_torque([1.0, 3.0], 2.0, p)
    np.testing.assert_allclose(tau, p.d * np.array([1.0, -1.0]))
