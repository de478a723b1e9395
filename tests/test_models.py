import control
import numpy as np
import pytest
from vehicles import ASYMMETRIC, SYMMETRIC

from vtolbook import mechanics, models
from vtolbook.forces import rotor_forces


# columns: rotor forces produced by a unit F~ and a unit tau (inverse of the mixing)
def _input_map(p):
    return np.array(rotor_forces([1.0, 0.0], [0.0, 1.0], p))


@pytest.mark.parametrize("name", SYMMETRIC)
def test_longitudinal_and_lateral_are_blocks_of_the_jacobians(name):
    p = SYMMETRIC[name]
    A, B = mechanics.linearize(p)
    Bft = B @ _input_map(p)                    # inputs (F~, tau)
    lon, lat = models.longitudinal(p), models.lateral(p)
    ilon, ilat = [1, 4], [0, 2, 3, 5]          # (h, hdot), (z, theta, zdot, thetadot)
    np.testing.assert_allclose(lon.A, A[np.ix_(ilon, ilon)], atol=1e-12)
    np.testing.assert_allclose(lon.B, Bft[ilon, :1], atol=1e-12)
    np.testing.assert_allclose(lat.A, A[np.ix_(ilat, ilat)], atol=1e-12)
    np.testing.assert_allclose(lat.B, Bft[ilat, 1:], atol=1e-12)
    # and the blocks do not talk to each other
    np.testing.assert_allclose(A[np.ix_(ilon, ilat)], 0.0, atol=1e-12)
    np.testing.assert_allclose(A[np.ix_(ilat, ilon)], 0.0, atol=1e-12)
    np.testing.assert_allclose(Bft[ilon, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(Bft[ilat, :1], 0.0, atol=1e-12)


@pytest.mark.parametrize("name", SYMMETRIC)
def test_signal_names(name):
    p = SYMMETRIC[name]
    lon, lat = models.longitudinal(p), models.lateral(p)
    assert lon.input_labels == ["F_tilde"] and lon.output_labels == ["h"]
    assert lon.state_labels == ["h", "hdot"]
    assert lat.input_labels == ["tau"] and lat.output_labels == ["z", "theta"]
    assert lat.state_labels == ["z", "theta", "zdot", "thetadot"]


@pytest.mark.parametrize("name", SYMMETRIC)
def test_transfer_functions_match_state_space(name):
    p = SYMMETRIC[name]
    lon, lat = models.longitudinal(p), models.lateral(p)
    w = np.array([0.1, 0.7, 3.0, 20.0])
    s = 1j * w
    np.testing.assert_allclose(models.altitude_tf(p)(s), lon(s), rtol=1e-10)
    np.testing.assert_allclose(models.pitch_tf(p)(s), lat(s)[1, 0], rtol=1e-10)
    cascade = models.position_tf(p)
    assert cascade.input_labels == ["tau"] and cascade.output_labels == ["z"]
    np.testing.assert_allclose(cascade(s), lat(s)[0, 0], rtol=1e-10)
    J, k = p.inertia, p.mu / p.total_mass
    np.testing.assert_allclose(cascade(s), -p.g / (J * s**3 * (s + k)), rtol=1e-10)


def test_pitch_gain_uses_full_inertia():
    p = SYMMETRIC["seed"]
    num = models.pitch_tf(p).num[0][0]
    assert num[-1] == pytest.approx(1 / p.inertia)
    assert num[-1] == pytest.approx(1 / 0.05604)


def test_lateral_drag_pole():
    p = SYMMETRIC["controlbook"]
    poles = np.sort(control.poles(models.lateral_tf(p)).real)
    np.testing.assert_allclose(poles, [-p.mu / p.total_mass, 0.0], atol=1e-12)


def test_hover_model_is_the_jacobian():
    sys = models.hover_model(ASYMMETRIC)
    A, B = mechanics.linearize(ASYMMETRIC)
    np.testing.assert_allclose(sys.A, A)
    np.testing.assert_allclose(sys.B, B)
    assert sys.input_labels == ["f_l", "f_r"]


@pytest.mark.parametrize("fn", [models.longitudinal, models.lateral, models.altitude_tf,
                                models.pitch_tf, models.lateral_tf, models.position_tf])
def test_split_models_refuse_asymmetric_vehicles(fn):
    with pytest.raises(ValueError, match="m_l"):
        fn(ASYMMETRIC)
