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
