import doctest
import math
from fractions import Fraction

import numpy as np
import pytest
import scipy.signal

from vtolbook import signals
from vtolbook.signals import ramp, sawtooth, sine, square, stack, step

T = np.linspace(-3.0, 40.0, 4300)


def test_doctests():
    assert doctest.testmod(signals).failed == 0


@pytest.mark.parametrize("make", [square, sawtooth, sine])
def test_frequency_and_period_are_the_same_signal(make):
    a = make(2.0, 0.25, offset=1.0)
    b = make(2.0, period=4.0, offset=1.0)
    np.testing.assert_array_equal(a(T), b(T))
    assert a.frequency == pytest.approx(0.25)


def test_square_against_scipy():
    s = square(2.5, frequency=0.08, offset=3.0)
    # scipy.signal.square is +1 for the first half of each period of 2 pi
    expected = 3.0 + 2.5 * scipy.signal.square(2 * np.pi * 0.08 * T)
    np.testing.assert_allclose(s(T), expected)


def test_sawtooth_against_scipy():
    s = sawtooth(1.5, period=5.0, offset=-1.0)
    expected = -1.0 + 1.5 * scipy.signal.sawtooth(2 * np.pi * T / 5.0)
    np.testing.assert_allclose(s(T), expected, atol=1e-12)


def test_sine():
    s = sine(0.5, frequency=2.0, offset=0.1)
    np.testing.assert_allclose(s(T), 0.1 + 0.5 * np.sin(4 * np.pi * T))


def test_step_and_ramp():
    s = step(2.0, start=1.0, offset=-0.5)
    np.testing.assert_array_equal(s(T), np.where(T >= 1.0, 1.5, -0.5))
    r = ramp(0.3, start=2.0, offset=1.0)
    np.testing.assert_allclose(r(T), 1.0 + 0.3 * np.clip(T - 2.0, 0, None))
    assert step()(0.0) == 1.0 and step()(-1e-9) == 0.0
    np.testing.assert_allclose(ramp()(T), np.clip(T, 0, None))      # unit slope from t = 0


@pytest.mark.parametrize("sig", [
    square(1.0, 0.1), sawtooth(2.0, period=3.0), sine(1.0, 0.3), step(1.0, start=0.5),
    ramp(2.0, start=1.0),
    square(1.0, 0.1) + step(0.5, start=2.0) - 3.0 * ramp(0.1) + 1.0,
    2.0 - sine(1.0, 0.3),
])
def test_scalar_calls_agree_with_vectorized_and_return_floats(sig):
    vec = sig(T)
    assert vec.shape == T.shape
    scalars = [sig(float(t)) for t in T]
    assert all(type(v) is float for v in scalars)
    np.testing.assert_allclose(scalars, vec, rtol=0, atol=1e-12)
    assert type(sig(np.float64(2.0))) is float and type(sig(3)) is float
    assert sig(np.array(2.0)) == sig(2.0) and type(sig(np.array(2.0))) is float   # 0-d array
    np.testing.assert_allclose(sig(T.reshape(43, 100)), vec.reshape(43, 100))


def test_sums_and_scaling():
    a, b = square(1.0, period=2.0), ramp(1.0)
    np.testing.assert_allclose((a + b)(T), a(T) + b(T))
    np.testing.assert_allclose((a - b)(T), a(T) - b(T))
    np.testing.assert_allclose((3 * a + 1.5)(T), 3 * a(T) + 1.5)
    np.testing.assert_allclose((-a)(T), -a(T))
    assert len((a + b + a).terms) == 3  # sums stay flat


def test_stack():
    r = stack(square(2.0, period=10.0, offset=3.0), 5.0)
    assert r(0.0) == (5.0, 5.0) and r(6.0) == (1.0, 5.0)
    assert r(6) == r(np.float64(6.0)) == r(np.array(6.0)) == (1.0, 5.0)  # any number
    arr = r(T)
    assert arr.shape == (T.size, 2)
    np.testing.assert_allclose(arr[:, 1], 5.0)
    assert len(r) == 2
    # times of any shape: the signals along a last axis, each as it is called alone
    grid = np.array([[0.0, 6.0, 12.0], [1.0, 7.0, 13.0]])
    both = r(grid)
    assert both.shape == (2, 3, 2)
    np.testing.assert_array_equal(both[..., 0], r.signals[0](grid))
    np.testing.assert_array_equal(both[..., 1], 5.0)


@pytest.mark.parametrize("call, match", [
    (lambda: square(1.0), r"^give exactly one of frequency \(Hz\) or period \(s\)$"),
    (lambda: square(1.0, 1.0, period=2.0),
     r"^give exactly one of frequency \(Hz\) or period \(s\), got both \(1.0, 2.0\)$"),
    (lambda: sine(1.0, -2.0), r"^frequency must be a positive finite number, got -2.0$"),
    (lambda: sawtooth(1.0, period=0.0), r"^period must be a positive finite number, got 0.0$"),
    (lambda: step(np.nan), r"^amplitude must be a finite number, got nan$"),
    (lambda: ramp(1.0, start=np.inf), r"^start must be a finite number, got inf$"),
    (lambda: square(1.0, 1.0) + "a", r"^added constant must be a finite number, got 'a'$"),
    (lambda: square(1.0, 1.0) * None, r"^scale factor must be a finite number, got None$"),
    (lambda: stack(), r"^stack needs at least one signal$"),
    (lambda: signals.constant(math.inf), r"^value must be a finite number, got inf$"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("make", [square, sawtooth, sine])
def test_periodic_defaults_are_unit_amplitude_about_zero(make):
    """``make(period=P)`` is ``make(1.0, period=P, offset=0.0)``: swings between -1 and 1."""
    s = make(period=4.0)
    np.testing.assert_array_equal(s(T), make(1.0, period=4.0, offset=0.0)(T))
    assert s(T).max() == pytest.approx(1.0, abs=1e-2)
    assert s(T).min() == pytest.approx(-1.0, abs=1e-2)
    assert s(T).mean() == pytest.approx(0.0, abs=0.05)


@pytest.mark.parametrize("make", [square, sawtooth, sine])
@pytest.mark.parametrize("argument", ["amplitude", "offset"])
def test_periodic_errors_name_the_argument(make, argument):
    with pytest.raises(ValueError, match=rf"^{argument} must be a finite number, got nan$"):
        make(period=1.0, **{argument: math.nan})


@pytest.mark.parametrize("make, argument", [
    (step, "amplitude"), (step, "start"), (step, "offset"),
    (ramp, "slope"), (ramp, "start"), (ramp, "offset"),
])
def test_step_and_ramp_errors_name_the_argument(make, argument):
    with pytest.raises(ValueError, match=rf"^{argument} must be a finite number, got inf$"):
        make(**{argument: math.inf})


def test_a_number_minus_a_signal():
    a = square(1.0, period=2.0, offset=0.25)
    np.testing.assert_allclose((2.0 - a)(T), 2.0 - a(T))
    assert (2.0 - a)(0.1) == 2.0 - a(0.1) == 0.75


@pytest.mark.parametrize("sig", [
    square(1.0, 0.1, offset=0.5) + step(0.5, start=2.0) - 3.0 * ramp(0.1),
    stack(sine(1.0, 0.3), 2.0, sawtooth(0.5, period=3.0) + 1.0),
])
def test_repr_is_the_code_that_builds_the_signal(sig):
    rebuilt = eval(repr(sig), vars(signals))
    assert repr(rebuilt) == repr(sig)
    np.testing.assert_allclose(rebuilt(T), sig(T), rtol=0, atol=1e-12)


def test_a_falling_ramp_sampled_at_its_start_is_its_call_to_the_bit():
    """At ``t == start`` a negative slope times 0 is -0.0; the call gives the offset plus
    +0.0, and so must the samples a controller reads instead (offset -0.0 shows the sign)."""
    r = signals.ramp(-0.7, start=4.0, offset=-0.0)
    t = np.array([3.0, 4.0, 5.0])
    assert r._samples(t).tobytes() == np.array([r(x) for x in t.tolist()]).tobytes()
    assert not np.signbit(r._samples(t)[1])


@pytest.mark.parametrize("sig", [sine(1.0, 0.3), ramp(2.0, start=0.1), stack(sine(1.0, 0.3), 2.0)])
def test_times_given_as_fractions_are_read_as_floats(sig):
    """Any real numbers will do as times, e.g. exact ones: the values are the floats' values."""
    exact = [Fraction(1, 4), Fraction(1, 2), 3]
    out = sig(exact)
    assert out.dtype == np.float64
    assert out.tobytes() == sig(np.array([0.25, 0.5, 3.0])).tobytes()
