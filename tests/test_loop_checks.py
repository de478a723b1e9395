"""Fast checks of the state-space controllers' loops and of their matrix exponential.

What a loop refuses (and how it names what is wrong), the forms of observer gain it
accepts, and the scaling of :func:`vtolbook.controllers._expm_small`, each without a flight:
the gains here are any numbers of the right shape, as the checks come before any design
matters. Independent references: the infinity norm of :func:`numpy.linalg.norm` and the
eigenvalues of ``A - L C`` from the model's own matrices.
"""

import math

import numpy as np
import pytest

from vtolbook import VTOLParams, models
from vtolbook.controllers import (
    DisturbanceObserverFeedback,
    ObserverFeedback,
    StateFeedback,
    _expm_small,
    _squarings,
)

P = VTOLParams.controlbook()
K_LON, K_LAT = [1.0, 2.0], [1.0, 2.0, 3.0, 4.0]
GAINS = dict(kr_lon=1.0, kr_lat=1.0)  # no reference gain to compute
L_LON, L_LAT = np.array([[3.0], [2.0]]), np.arange(1.0, 9.0).reshape(4, 2)
LON = r"longitudinal \(h, hdot\)"
LAT = r"lateral \(z, theta, zdot, thetadot\)"


@pytest.mark.parametrize("make, match", [
    (lambda: ObserverFeedback(P, K_LON, K_LAT, L_LON.T, L_LAT, (0, 0), **GAINS),
     rf"^L_lon must have shape \(2, 1\) for the {LON} observer \(2 states, 1 output\), "
     r"got \(1, 2\)$"),
    (lambda: ObserverFeedback(P, K_LON, K_LAT, L_LON, L_LAT[:, 0], (0, 0), **GAINS),
     rf"^L_lat must have shape \(4, 2\) for the {LAT} observer \(4 states, 2 outputs\), "
     r"got \(4,\)$"),
    (lambda: DisturbanceObserverFeedback(P, K_LON, K_LAT, L_LON, L_LAT, (0, 0), **GAINS),
     rf"^L_lon must have shape \(3, 1\) for the {LON} disturbance observer \(3 states, "
     r"1 output\), got \(2, 1\)$"),
    (lambda: ObserverFeedback(P, K_LON, K_LAT, [["a"], ["b"]], L_LAT, (0, 0), **GAINS),
     r"^L_lon must be a real \(2, 1\) matrix, got \[\['a'\], \['b'\]\]$"),
    (lambda: ObserverFeedback(P, K_LON, K_LAT, L_LON, L_LAT * math.nan, (0, 0), **GAINS),
     "^L_lat has non-finite entries$"),
    (lambda: StateFeedback(P, K_LON, K_LAT, (0, 0), kr_lon=math.nan),
     "^kr_lon must be a finite number"),
    (lambda: StateFeedback(P, K_LON, K_LAT, (0, 0), ki_lat=math.inf),
     "^ki_lat must be a finite number"),
    (lambda: StateFeedback(P, K_LON, K_LAT, (0, 0), kr_lat=1.0, ki_lat=1.0),
     "^give kr_lat or ki_lat for the lateral .* loop, not both: with an integrator the "
     "reference enters through the integrated error$"),
])
def test_a_loop_names_what_is_wrong(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("kind, n", [(ObserverFeedback, 2), (DisturbanceObserverFeedback, 3)])
def test_a_single_output_observer_gain_may_be_a_flat_sequence(kind, n):
    L = np.arange(3.0, 3.0 + n)
    lat = L_LAT if n == 2 else np.arange(1.0, 11.0).reshape(5, 2)
    column = kind(P, K_LON, K_LAT, L.reshape(n, 1), lat, (0, 0), **GAINS)
    flat = kind(P, K_LON, K_LAT, L.tolist(), lat, (0, 0), **GAINS)
    np.testing.assert_array_equal(flat._M, column._M)
    sys = models.longitudinal(P)
    if n == 2:  # eig(A - L C) of the model itself
        expected = np.linalg.eigvals(np.asarray(sys.A) - L.reshape(2, 1) @ np.asarray(sys.C))
        np.testing.assert_allclose(flat.poles()["lon_observer"], np.sort_complex(expected))


def test_with_an_integrator_the_reference_gain_is_zero():
    ctl = StateFeedback(P, K_LON, K_LAT, (0, 0), ki_lon=1.0, ki_lat=2.0)
    assert (ctl.lon.kr, ctl.lat.kr) == (0.0, 0.0)  # r enters through x_I' = r - y only
    assert (ctl.lon.integ.ki, ctl.lat.integ.ki) == (-1.0, -2.0)


@pytest.mark.parametrize("X", [
    np.zeros((3, 3)),
    np.array([[0.3, 0.3], [0.0, 0.0]]),     # row sums 0.6 and 0, column sums 0.3 and 0.3
    np.array([[0.2, 0.0], [0.0, 0.2]]),     # every entry sums to 0.4 but each row to 0.2
    np.array([[0.25, -0.25], [0.1, 0.0]]),  # a row sum of exactly 1/2: no squaring
    np.array([[0.5 + 2.0**-53 * 8, 0.0], [0.0, 0.0]]),  # just over 1/2: one
    np.array([[0.0, 1.0], [-1.0, 0.0]]),    # exactly 1: one
    np.array([[0.0, 1.0 + 1e-12], [0.0, 0.0]]),  # just over 1: two
    np.array([[0.8]]),
    np.array([[-3.0, 1.0], [0.5, 0.0]]),
    np.full((7, 7), 1e3),
])
def test_the_exponential_squares_the_fewest_times_for_a_norm_of_one_half(X):
    s = _squarings(X)
    norm = np.linalg.norm(X, np.inf)
    assert isinstance(s, int) and s >= 0
    assert norm / 2.0**s <= 0.5
    assert s == 0 or norm / 2.0 ** (s - 1) > 0.5


def test_the_exponential_sums_the_documented_18_terms():
    """On the shift matrix J (ones above the diagonal, J^20 = 0) e^(J/2) has (1/2)^k / k!
    on its k-th superdiagonal: the terms up to k = 18 are there, the 19th is not."""
    Y = np.eye(21, k=1) / 2.0  # ||Y||_inf = 1/2: no squaring
    E = _expm_small(Y)
    for k in range(19):
        np.testing.assert_allclose(np.diagonal(E, k), 0.5**k / math.factorial(k), rtol=1e-15)
    assert not np.diagonal(E, 19).any() and not np.diagonal(E, 20).any()
    assert not np.tril(E, -1).any()
