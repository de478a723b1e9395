"""Reference signals: step, ramp, square, sawtooth, sine, and their sums.

Every signal is a callable object of time: called with a number it returns a float (the
cheap path a controller uses once per sample), called with an array of times it returns an
array of the same shape (for plots and for ``SimResult.r``)::

    >>> from vtolbook import signals
    >>> z_r = signals.square(2.5, frequency=0.08, offset=3.0)
    >>> z_r(0.0), z_r(7.0)
    (5.5, 0.5)
    >>> r = signals.step(1.0, start=2.0) + signals.ramp(0.5, start=4.0)
    >>> r(5.0)
    1.5

Signals add (``a + b``, ``a + 2.0``), subtract, negate and scale by a number (``3 * a``).
:func:`stack` combines several into a vector reference, e.g. ``(z_r, h_r)`` for
:class:`vtolbook.controllers.SuccessiveLoopClosure`; called with a number it returns a
tuple of floats, with an array of ``n`` times an array of shape ``(n, k)``.

Periodic signals take either ``frequency`` (Hz) or ``period`` (s). The square wave starts
high (``offset + amplitude`` for the first half period), as in the BYU book's signal
generator; the sawtooth rises linearly from ``offset - amplitude`` to ``offset + amplitude``
over each period (the BYU generator's sawtooth repeats every half period instead). Units
are those of the quantity the signal stands for (m, rad, N).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "Signal",
    "Stack",
    "constant",
    "step",
    "ramp",
    "square",
    "sawtooth",
    "sine",
    "stack",
]


def _number(name: str, value, *, positive: bool = False) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or (positive and value <= 0):
        kind = "a positive finite number" if positive else "a finite number"
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    return float(value)


def _period(frequency, period) -> float:
    if (frequency is None) == (period is None):
        raise ValueError("give exactly one of frequency (Hz) or period (s)"
                         + ("" if frequency is None else f", got both ({frequency}, {period})"))
    if period is None:
        return 1.0 / _number("frequency", frequency, positive=True)
    return _number("period", period, positive=True)


class Signal:
    """A scalar signal of time; subclasses define ``_scalar`` and ``_array``.

    Call it with a float (returns a float) or an array of times (returns an array).
    """

    def __call__(self, t):
        """Return the signal at time ``t`` (s): a float for a number, an array for an array."""
        if type(t) is float:
            return self._scalar(t)
        if isinstance(t, int | np.integer | np.floating):
            return self._scalar(float(t))
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return self._scalar(float(t))
        return self._array(t)

    def _scalar(self, t: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def _array(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _samples(self, t: np.ndarray) -> np.ndarray:
        """Return the signal at the times ``t``, each value equal to ``_scalar``'s to the bit.

        ``_array`` may round differently (numpy's sine is not :func:`math.sin`); a
        controller's fast path reads these values instead of calling the signal at every
        sample, so they must be the ones the call gives. Subclasses whose ``_array`` is the
        same arithmetic override this with it.
        """
        return np.array([self._scalar(v) for v in t.tolist()])

    # arithmetic: sums and scaled copies
    def __add__(self, other) -> Signal:
        if isinstance(other, Signal):
            return _Sum(self, other)
        return _Sum(self, constant(_number("added constant", other)))

    __radd__ = __add__

    def __neg__(self) -> Signal:
        return _Scaled(self, -1.0)

    def __sub__(self, other) -> Signal:
        return self + (-other)

    def __rsub__(self, other) -> Signal:
        return (-self) + other

    def __mul__(self, factor) -> Signal:
        return _Scaled(self, _number("scale factor", factor))

    __rmul__ = __mul__


class _Constant(Signal):
    def __init__(self, value: float):
        self.value = value

    def _scalar(self, t):
        return self.value

    def _array(self, t):
        return np.full(t.shape, self.value)

    _samples = _array

    def __repr__(self):
        return f"constant({self.value!r})"


class _Step(Signal):
    def __init__(self, amplitude, start, offset):
        self.amplitude, self.start, self.offset = amplitude, start, offset

    def _scalar(self, t):
        return self.offset + (self.amplitude if t >= self.start else 0.0)

    def _array(self, t):
        return self.offset + np.where(t >= self.start, self.amplitude, 0.0)

    _samples = _array

    def __repr__(self):
        return f"step({self.amplitude!r}, start={self.start!r}, offset={self.offset!r})"


class _Ramp(Signal):
    def __init__(self, slope, start, offset):
        self.slope, self.start, self.offset = slope, start, offset

    def _scalar(self, t):
        return self.offset + (self.slope * (t - self.start) if t > self.start else 0.0)

    def _array(self, t):
        return self.offset + self.slope * np.maximum(t - self.start, 0.0)

    def _samples(self, t):
        # as _scalar: before the start the offset plus an exact 0.0 (never -0.0)
        return self.offset + np.where(t > self.start, self.slope * (t - self.start), 0.0)

    def __repr__(self):
        return f"ramp({self.slope!r}, start={self.start!r}, offset={self.offset!r})"


class _Periodic(Signal):
    name = "periodic"

    def __init__(self, amplitude, period, offset):
        self.amplitude, self.period, self.offset = amplitude, period, offset

    @property
    def frequency(self) -> float:
        """Frequency, Hz."""
        return 1.0 / self.period

    def __repr__(self):
        return (f"{self.name}({self.amplitude!r}, period={self.period!r}, "
                f"offset={self.offset!r})")


class _Square(_Periodic):
    name = "square"

    def _scalar(self, t):
        high = (t % self.period) < 0.5 * self.period
        return self.offset + (self.amplitude if high else -self.amplitude)

    def _array(self, t):
        high = np.mod(t, self.period) < 0.5 * self.period
        return self.offset + np.where(high, self.amplitude, -self.amplitude)

    _samples = _array  # numpy's mod is Python's float % (the sign of the divisor)


class _Sawtooth(_Periodic):
    name = "sawtooth"

    def _scalar(self, t):
        phase = (t % self.period) / self.period
        return self.offset + self.amplitude * (2.0 * phase - 1.0)

    def _array(self, t):
        phase = np.mod(t, self.period) / self.period
        return self.offset + self.amplitude * (2.0 * phase - 1.0)

    _samples = _array


class _Sine(_Periodic):
    name = "sine"

    def _scalar(self, t):
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * t / self.period)

    def _array(self, t):
        return self.offset + self.amplitude * np.sin(2.0 * np.pi * t / self.period)


class _Sum(Signal):
    def __init__(self, *terms: Signal):
        flat: list[Signal] = []
        for term in terms:
            flat.extend(term.terms if isinstance(term, _Sum) else [term])
        self.terms = tuple(flat)

    def _scalar(self, t):
        total = 0.0
        for term in self.terms:
            total += term._scalar(t)
        return total

    def _array(self, t):
        # at least two terms, each a float array of t's shape
        return sum(term._array(t) for term in self.terms)

    def _samples(self, t):
        return sum(term._samples(t) for term in self.terms)

    def __repr__(self):
        return " + ".join(repr(term) for term in self.terms)


class _Scaled(Signal):
    def __init__(self, signal: Signal, factor: float):
        self.signal, self.factor = signal, factor

    def _scalar(self, t):
        return self.factor * self.signal._scalar(t)

    def _array(self, t):
        return self.factor * self.signal._array(t)

    def _samples(self, t):
        return self.factor * self.signal._samples(t)

    def __repr__(self):
        return f"{self.factor!r} * ({self.signal!r})"


def constant(value: float) -> Signal:
    """Return the constant signal ``value``."""
    return _Constant(_number("value", value))


def step(amplitude: float = 1.0, *, start: float = 0.0, offset: float = 0.0) -> Signal:
    """Return ``offset`` before ``start`` and ``offset + amplitude`` from ``start`` (s) on."""
    return _Step(_number("amplitude", amplitude), _number("start", start),
                 _number("offset", offset))


def ramp(slope: float = 1.0, *, start: float = 0.0, offset: float = 0.0) -> Signal:
    """Return ``offset`` before ``start``, then ``offset + slope (t - start)``.

    ``slope`` is in units of the signal per second.
    """
    return _Ramp(_number("slope", slope), _number("start", start), _number("offset", offset))


def square(amplitude: float = 1.0, frequency: float | None = None, *,
           period: float | None = None, offset: float = 0.0) -> Signal:
    """Return a square wave between ``offset + amplitude`` and ``offset - amplitude``.

    High for the first half of each period (from ``t = 0``), low for the second.

    Parameters
    ----------
    amplitude : float
        Half the peak-to-peak swing.
    frequency : float, optional
        Hz. Give this or ``period``.
    period : float, optional
        s.
    offset : float, optional
        Mean value.
    """
    return _Square(_number("amplitude", amplitude), _period(frequency, period),
                   _number("offset", offset))


def sawtooth(amplitude: float = 1.0, frequency: float | None = None, *,
             period: float | None = None, offset: float = 0.0) -> Signal:
    """Return a sawtooth rising from ``offset - amplitude`` to ``offset + amplitude`` each period.

    Parameters as for :func:`square`.
    """
    return _Sawtooth(_number("amplitude", amplitude), _period(frequency, period),
                     _number("offset", offset))


def sine(amplitude: float = 1.0, frequency: float | None = None, *,
         period: float | None = None, offset: float = 0.0) -> Signal:
    """Return ``offset + amplitude sin(2 pi t / period)``. Parameters as for :func:`square`."""
    return _Sine(_number("amplitude", amplitude), _period(frequency, period),
                 _number("offset", offset))


class Stack:
    """Several signals as one vector reference (see :func:`stack`)."""

    def __init__(self, signals: Sequence[Signal | float]):
        self.signals = tuple(s if isinstance(s, Signal) else constant(s) for s in signals)
        if not self.signals:
            raise ValueError("stack needs at least one signal")
        self._scalars = tuple(s._scalar for s in self.signals)

    def __len__(self) -> int:
        return len(self.signals)

    def __call__(self, t):
        """Return a tuple of floats for a number ``t``, an array ``(n, k)`` for ``n`` times."""
        if type(t) is float:
            return tuple([f(t) for f in self._scalars])
        if np.ndim(t) == 0:
            t = float(t)
            return tuple([f(t) for f in self._scalars])
        t = np.asarray(t, dtype=float)
        return np.stack([s._array(t) for s in self.signals], axis=-1)

    def _samples(self, t: np.ndarray) -> np.ndarray:
        """Return the signals at the ``n`` times ``t``: an ``(n, k)`` array, to the bit.

        Each value is what the call gives at that time (see :meth:`Signal._samples`).
        """
        return np.stack([s._samples(t) for s in self.signals], axis=1)  # t is 1-D

    def _rows(self, t: np.ndarray) -> list[list[float]]:
        """Return one list of floats per time in ``t``: what the call gives there, to the bit."""
        return self._samples(t).tolist()

    def __repr__(self):
        return "stack(" + ", ".join(repr(s) for s in self.signals) + ")"


def stack(*signals: Signal | float) -> Stack:
    """Return a vector reference made of the given signals (numbers count as constants).

    Examples
    --------
    >>> r = stack(square(1.0, period=10.0), 2.0)
    >>> r(6.0)
    (-1.0, 2.0)
    >>> r(np.array([0.0, 6.0])).shape
    (2, 2)
    """
    return Stack(signals)
