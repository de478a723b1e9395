r"""Loopshaping (chapter 18): compensators, specifications as bounds, and a shaped loop to fly.

Chapter 16 (Frequency response) draws Bode plots and chapter 17 (Loop gain and margins)
reads margins off them; this module holds what chapter 18 designs with.

Compensators (python-control transfer functions of ``s``, frequencies in rad/s):

- :func:`lead_ratio` -- the pole/zero ratio ``alpha = p/z`` of a lead stage with the
  largest phase ``phi``: ``alpha = (1 + sin phi)/(1 - sin phi)``.
- :func:`lead` -- ``C(s) = k (s/z + 1)/(s/p + 1)`` with its largest phase ``phi`` at
  ``omega_max = sqrt(z p)``, scaled so that ``|C(j omega_max)| = gain``.
- :func:`lead_phase` -- the inverse: largest phase (degrees) and where, from ``z`` and ``p``.
- :func:`lag` -- ``C(s) = (s + z)/(s + z/boost)``: gain ``boost`` at low frequency, 1 at
  high frequency, the zero at ``omega_zero``.
- :func:`low_pass` -- ``omega/(s + omega)``, for roll-off against noise.
- :func:`prefilter` -- ``(omega/(s + omega))^order`` on the reference, DC gain 1.

Specifications as bounds on the loop gain ``|L(j omega)|`` (:class:`Bound`), each a
*sufficient* condition on ``|L|`` (from ``|1 + L| >= |L| - 1`` and
``|L/(1 + L)| <= |L|/(1 - |L|)``):

- :func:`tracking_bound` -- ``|E/R| = 1/|1 + L| <= gamma`` below ``omega``:
  ``|L| >= 1/gamma + 1``.
- :func:`disturbance_bound` -- input disturbance ``|Y/D| = |P/(1 + L)| <= gamma`` below
  ``omega``: ``|L| >= |P|/gamma + 1``.
- :func:`noise_bound` -- ``|Y/N| = |L/(1 + L)| <= gamma`` above ``omega``:
  ``|L| <= gamma/(1 + gamma)``.

Flying (:class:`ShapedLoops`): the altitude loop closed by a compensator ``C(s)`` acting
on the (prefiltered) altitude error, and the lateral motion either by a shaped cascade
(pitch and position compensators) or by chapter 8's successive loop closure, all
discretized with Tustin's rule; a controller for :func:`vtolbook.simulate` (state or noisy
outputs). :func:`tustin_response` gives the linear response with the same discretization.

Every function raises :class:`ValueError` naming what is wrong: a phase lead of 90 degrees
or more from one stage (or one that is not positive), a lag boost not above 1, a ratio
``gamma`` outside ``(0, 1)``, a frequency that is not positive and finite, a compensator
that is not proper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.signal

from vtolbook.controllers import SuccessiveLoopClosure, _flies_as, _Flight, _reference_samples
from vtolbook.design import SLCGains, successive_loop_closure
from vtolbook.forces import float_mixer, force_torque, rotor_forces
from vtolbook.params import VTOLParams

__all__ = [
    "Bound",
    "ShapedLoops",
    "disturbance_bound",
    "lag",
    "lead",
    "lead_phase",
    "lead_ratio",
    "low_pass",
    "noise_bound",
    "prefilter",
    "tracking_bound",
    "tustin_response",
]


# ------------------------------------------------------------------ checks
def _positive(name: str, value, unit: str = "rad/s") -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number ({unit}), got {value!r}")
    return float(value)


def _ratio(name: str, value) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or not 0 < value < 1:
        raise ValueError(f"{name} must lie strictly between 0 and 1 (a fraction such as 0.1 "
                         f"for 10 %), got {value!r}")
    return float(value)


# ------------------------------------------------------------------ compensators
def lead_ratio(phase_deg: float) -> float:
    r"""Pole/zero ratio ``alpha = p/z`` of a lead stage whose largest phase is ``phase_deg``.

    The phase of ``(s/z + 1)/(s/p + 1)`` peaks at ``omega = sqrt(z p)`` with
    ``sin(phi_max) = (alpha - 1)/(alpha + 1)``, so ``alpha = (1 + sin phi)/(1 - sin phi)``.

    Parameters
    ----------
    phase_deg : float
        Largest phase lead, degrees, in ``(0, 90)``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the phase is not positive or is 90 degrees or more: one lead stage approaches
        90 degrees only as ``alpha -> infinity`` (split a larger lead into two stages).
    """
    phi = _positive("phase_deg", phase_deg, "degrees")
    if phi >= 90.0:
        raise ValueError(f"one lead stage gives less than 90 degrees of phase (it approaches "
                         f"90 only as p/z -> infinity); {phi:g} degrees needs two stages of "
                         f"{phi / 2:g} degrees each")
    s = math.sin(math.radians(phi))
    return (1.0 + s) / (1.0 - s)


def lead(phase_deg: float, omega_max: float, gain: float = 1.0) -> control.TransferFunction:
    r"""Lead compensator with the largest phase ``phase_deg`` at ``omega_max``.

    ``C(s) = k (s/z + 1)/(s/p + 1)`` with ``z = omega_max/sqrt(alpha)``,
    ``p = omega_max sqrt(alpha)``, ``alpha = lead_ratio(phase_deg)``, and ``k`` chosen so
    that ``|C(j omega_max)| = gain`` (then the DC gain is ``gain/sqrt(alpha)`` and the
    high-frequency gain ``gain sqrt(alpha)``). Put ``omega_max`` at the crossover and
    ``gain = 1/|P(j omega_c)|`` to make ``omega_c`` the crossover of ``L = C P``.

    Parameters
    ----------
    phase_deg : float
        Largest phase lead, degrees, in ``(0, 90)``.
    omega_max : float
        Frequency of the largest phase, rad/s.
    gain : float, optional
        Magnitude of ``C`` at ``omega_max``.

    Returns
    -------
    control.TransferFunction

    Raises
    ------
    ValueError
        As :func:`lead_ratio`, and for a frequency or gain that is not positive and finite.

    Examples
    --------
    >>> C = lead(60.0, 2.0)
    >>> round(float(np.degrees(np.angle(C(2j)))), 6), round(float(abs(C(2j))), 6)
    (60.0, 1.0)
    """
    alpha = lead_ratio(phase_deg)
    w = _positive("omega_max", omega_max)
    k = _positive("gain", gain, "magnitude") / math.sqrt(alpha)
    z, p = w / math.sqrt(alpha), w * math.sqrt(alpha)
    return control.tf([k / z, k], [1.0 / p, 1.0])


def lead_phase(zero: float, pole: float) -> tuple[float, float]:
    """Largest phase (degrees) of ``(s/zero + 1)/(s/pole + 1)`` and its frequency (rad/s).

    Parameters
    ----------
    zero, pole : float
        The corner frequencies, rad/s, with ``zero < pole`` (a lead).

    Returns
    -------
    (float, float)
        ``(phi_max, omega_max)`` with ``omega_max = sqrt(zero pole)``.

    Raises
    ------
    ValueError
        If either is not positive and finite, or ``zero >= pole`` (that stage lags).
    """
    z, p = _positive("zero", zero), _positive("pole", pole)
    if z >= p:
        raise ValueError(f"a lead stage has its zero below its pole; zero = {z:g} rad/s, "
                         f"pole = {p:g} rad/s gives a phase lag (use lag())")
    alpha = p / z
    return math.degrees(math.asin((alpha - 1) / (alpha + 1))), math.sqrt(z * p)


def lag(boost: float, omega_zero: float) -> control.TransferFunction:
    r"""Lag compensator ``(s + z)/(s + z/boost)``: gain ``boost`` below, 1 above.

    The zero sits at ``omega_zero`` and the pole ``boost`` times lower; put the zero a
    decade or so below the crossover so that its phase lag there stays small (about
    ``(boost - 1)/boost`` times ``omega_zero/omega_c`` radians).

    Parameters
    ----------
    boost : float
        Low-frequency gain, > 1.
    omega_zero : float
        The zero, rad/s.

    Returns
    -------
    control.TransferFunction

    Raises
    ------
    ValueError
        If ``boost <= 1`` (no boost: not a lag) or a value is not finite and positive.
    """
    M = _positive("boost", boost, "ratio")
    if M <= 1.0:
        raise ValueError(f"a lag stage raises the low-frequency gain: boost must exceed 1, "
                         f"got {boost!r}")
    z = _positive("omega_zero", omega_zero)
    return control.tf([1.0, z], [1.0, z / M])


def low_pass(omega: float) -> control.TransferFunction:
    """First-order low-pass ``omega/(s + omega)`` (DC gain 1), rad/s.

    Raises
    ------
    ValueError
        If ``omega`` is not positive and finite.
    """
    w = _positive("omega", omega)
    return control.tf([w], [1.0, w])


def prefilter(omega: float, order: int = 1) -> control.TransferFunction:
    """Prefilter ``(omega/(s + omega))^order`` for the reference, DC gain 1.

    Parameters
    ----------
    omega : float
        Corner, rad/s.
    order : int, optional
        Number of first-order stages, >= 1.

    Raises
    ------
    ValueError
        For a corner that is not positive and finite, or an order below 1.
    """
    if not isinstance(order, int | np.integer) or isinstance(order, bool) or order < 1:
        raise ValueError(f"order must be a whole number >= 1, got {order!r}")
    F = low_pass(omega)
    out = F
    for _ in range(int(order) - 1):
        out = out * F
    return out


# ------------------------------------------------------------------ specifications
@dataclass(frozen=True)
class Bound:
    """A specification as a bound on the loop gain ``|L(j omega)|`` over a band.

    Attributes
    ----------
    kind : {"at least", "at most"}
        ``|L|`` must be at least (low-frequency specifications) or at most (noise) the level.
    omega_lo, omega_hi : float
        The band, rad/s (``omega_lo`` may be 0, ``omega_hi`` may be ``inf``).
    label : str
        What the bound asks for, in words.
    gamma : float
        The ratio the specification asks for.
    plant : control.TransferFunction or None
        The plant, for a disturbance bound (its level follows ``|P|``).
    """

    kind: str
    omega_lo: float
    omega_hi: float
    label: str
    gamma: float
    plant: object = field(default=None, repr=False)

    def level(self, omega) -> np.ndarray:
        """Return the bound on ``|L|`` at the frequencies ``omega`` (rad/s)."""
        w = np.asarray(omega, dtype=float)
        if self.kind == "at most":
            return np.full(w.shape, self.gamma / (1.0 + self.gamma))
        if self.plant is None:
            return np.full(w.shape, 1.0 / self.gamma + 1.0)
        return np.abs(self.plant(1j * w)) / self.gamma + 1.0

    def band(self, omega_min: float, omega_max: float, n: int = 200) -> np.ndarray:
        """Frequencies (rad/s) of the band inside ``[omega_min, omega_max]``, log-spaced."""
        lo, hi = max(self.omega_lo, omega_min), min(self.omega_hi, omega_max)
        if lo >= hi:
            return np.empty(0)
        return np.logspace(np.log10(lo), np.log10(hi), n)

    def slack_db(self, L, omega_min: float = 1e-3, omega_max: float = 1e3, n: int = 400) -> float:
        """Return the smallest margin (dB) by which ``L`` meets the bound; negative if violated.

        Checked on ``n`` log-spaced frequencies of the band within ``[omega_min, omega_max]``.
        """
        w = self.band(omega_min, omega_max, n)
        if w.size == 0:
            return math.inf
        mag = np.abs(np.squeeze(L(1j * w)))
        ratio = mag / self.level(w) if self.kind == "at least" else self.level(w) / mag
        return float(20 * np.log10(ratio.min()))

    def met(self, L, **kwargs) -> bool:
        """Whether ``L`` meets the bound (see :meth:`slack_db`)."""
        return self.slack_db(L, **kwargs) >= 0.0


def tracking_bound(error_ratio: float, omega: float) -> Bound:
    """Bound for following references below ``omega`` within ``|E/R| <= error_ratio``.

    The sufficient condition is ``|L| >= 1/gamma + 1``.

    Parameters
    ----------
    error_ratio : float
        Largest error as a fraction of the reference's amplitude, in ``(0, 1)``.
    omega : float
        Highest reference frequency, rad/s.

    Raises
    ------
    ValueError
        For a ratio outside ``(0, 1)`` (1 or more asks for nothing) or a bad frequency.
    """
    g = _ratio("error_ratio", error_ratio)
    w = _positive("omega", omega)
    return Bound("at least", 0.0, w, f"track below {w:g} rad/s within {100 * g:g} %", g)


def disturbance_bound(plant, output_ratio: float, omega: float) -> Bound:
    """Bound for input disturbances below ``omega`` moving the output by ``output_ratio`` per unit.

    ``|Y/D| = |P/(1 + L)| <= gamma`` follows from ``|L| >= |P|/gamma + 1``.

    Parameters
    ----------
    plant : control.TransferFunction
        The plant ``P`` from the input (where the disturbance adds) to the output.
    output_ratio : float
        Largest output per unit disturbance (e.g. m per N), positive.
    omega : float
        Highest disturbance frequency, rad/s.

    Raises
    ------
    ValueError
        For a plant that is not SISO, a ratio that is not positive, or a bad frequency.
    """
    if not isinstance(plant, control.LTI) or plant.ninputs != 1 or plant.noutputs != 1:
        raise ValueError(f"plant must be a SISO python-control system, got {plant!r}")
    g = _positive("output_ratio", output_ratio, "output per unit of disturbance")
    w = _positive("omega", omega)
    return Bound("at least", 0.0, w, f"reject input disturbances below {w:g} rad/s to "
                                     f"{g:.3g} per unit", g, control.tf(plant))


def noise_bound(noise_ratio: float, omega: float) -> Bound:
    """Bound for sensor noise above ``omega`` reaching the output by at most ``noise_ratio``.

    ``|L/(1 + L)| <= gamma`` follows from ``|L| <= gamma/(1 + gamma)``.

    Raises
    ------
    ValueError
        For a ratio outside ``(0, 1)`` or a bad frequency.
    """
    g = _ratio("noise_ratio", noise_ratio)
    w = _positive("omega", omega)
    return Bound("at most", w, math.inf, f"attenuate noise above {w:g} rad/s to {100 * g:g} %", g)


# ------------------------------------------------------------------ flying
def _discrete(name: str, tf, dt: float) -> tuple[list[float], list[float]]:
    """Tustin's rule ``s -> (2/dt)(z - 1)/(z + 1)`` on a proper SISO transfer function.

    Returns the coefficients ``(b, a)`` of the difference equation, ``a[0] = 1``.
    """
    if not isinstance(tf, control.LTI) or tf.ninputs != 1 or tf.noutputs != 1:
        raise ValueError(f"{name} must be a SISO python-control system, got {tf!r}")
    tf = control.tf(tf)
    num, den = np.atleast_1d(np.squeeze(tf.num[0][0])), np.atleast_1d(np.squeeze(tf.den[0][0]))
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    den = np.trim_zeros(den, "f")
    if len(num) > len(den):
        raise ValueError(f"{name} is not proper (more zeros than poles); add a pole, e.g. "
                         "a low_pass, to fly it")
    b, a = scipy.signal.bilinear(num, den, fs=1.0 / dt)
    b = np.r_[np.zeros(len(a) - len(b)), b]
    return (b / a[0]).tolist(), (a / a[0]).tolist()


def tustin_response(sys, t, u=1.0) -> np.ndarray:
    """Response of a SISO system to the input ``u`` on the uniform grid ``t``, by Tustin's rule.

    The same discretization :class:`ShapedLoops` flies; a fraction of a millisecond for a
    thousand samples (python-control's exact ``forced_response`` takes tens), for panels.

    Parameters
    ----------
    sys : control.LTI
        A proper SISO system, at rest at ``t[0]``.
    t : array_like, shape (n,)
        Uniformly spaced times, s.
    u : float or array_like, shape (n,), optional
        The input (a step of 1 by default).

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    ValueError
        For a system that is not proper and SISO, of order above 8 (the difference
        equation's polynomial coefficients lose accuracy: use ``control.forced_response``),
        or times that are not uniformly spaced.
    """
    order = len(np.trim_zeros(np.atleast_1d(np.squeeze(control.tf(sys).den[0][0])), "f")) - 1 \
        if isinstance(sys, control.LTI) and sys.ninputs == sys.noutputs == 1 else 0
    if order > 8:
        raise ValueError(f"sys has order {order}; tustin_response is for low orders (up to 8), "
                         "use control.forced_response")
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    if t.ndim != 1 or t.size < 2 or steps.min() <= 0 or np.ptp(steps) > 1e-9 * steps.max():
        raise ValueError("t must be increasing and uniformly spaced")
    b, a = _discrete("sys", sys, float(steps.mean()))
    return scipy.signal.lfilter(b, a, np.broadcast_to(np.asarray(u, dtype=float), t.shape))


class ShapedLoops:
    r"""The VTOL's loops closed by loop-shaped compensators, for :func:`vtolbook.simulate`.

    Altitude: ``F = F_e + C(s) (F(s) h_r - h)``, the compensator on the altitude error with
    the reference through an optional prefilter ``F(s)``. Lateral, with ``pitch`` and
    ``position`` given: the cascade ``theta_r = C_z(s) (F_z(s) z_r - z)``,
    ``tau = tau_e + C_theta(s) (theta_r - theta)``; without them the lateral motion is held
    by :class:`vtolbook.controllers.SuccessiveLoopClosure` (chapter 8's PD cascade), whose
    torque is kept and whose thrust is replaced. Every transfer function is discretized
    with Tustin's rule at the sample period. Reads the state (6,) or the noisy outputs
    ``(z, h, theta)``.

    Parameters
    ----------
    params : VTOLParams
        The design vehicle (hover thrust, mixer).
    C : control.TransferFunction
        The altitude compensator, N per m of error, proper.
    reference : callable or (float, float)
        ``reference(t) -> (z_r, h_r)`` in m, or a constant pair.
    prefilter : control.TransferFunction, optional
        On ``h_r``; none by default.
    pitch, position : control.TransferFunction, optional
        Compensators of the inner pitch loop (N m per rad of error) and of the outer position
        loop (rad of pitch reference per m of error; negative gain, since a positive tilt
        moves the vehicle towards -z). Both or neither.
    prefilter_z : control.TransferFunction, optional
        On ``z_r`` (with ``position``).
    lateral : SLCGains, optional
        Gains of the lateral cascade when ``pitch`` and ``position`` are not given;
        ``design.successive_loop_closure(params)`` by default.
    dt : float, optional
        Sample period, s.

    Raises
    ------
    ValueError
        For a compensator or prefilter that is not a proper SISO system, or only one of
        ``pitch`` and ``position``.

    Notes
    -----
    ``log()`` records ``h_r`` after the prefilter (``h_f``), the commanded thrust deviation
    ``F_tilde`` (N) and the pitch reference ``theta_r`` (rad; NaN with the PD cascade). The
    compensators have no anti-windup: a lag has a finite DC gain, so its state stays
    bounded while a rotor saturates.
    """

    def __init__(self, params: VTOLParams, C, reference, *, prefilter=None, pitch=None,
                 position=None, prefilter_z=None, lateral: SLCGains | None = None,
                 dt: float = 0.01):
        self.params = params
        self.dt = _positive("dt", dt, "s")
        if (pitch is None) != (position is None):
            raise ValueError("give both the pitch and the position compensator, or neither "
                             "(then the lateral loops are chapter 8's PD cascade)")
        self.lateral = SuccessiveLoopClosure(params, lateral or successive_loop_closure(params),
                                             reference, dt=dt)
        self.reference = self.lateral.reference
        self._c = _discrete("C", C, self.dt)
        self._f = None if prefilter is None else _discrete("prefilter", prefilter, self.dt)
        self._shaped_lateral = pitch is not None
        if self._shaped_lateral:
            self._ct = _discrete("pitch", pitch, self.dt)
            self._cz = _discrete("position", position, self.dt)
            self._fz = None if prefilter_z is None else _discrete("prefilter_z", prefilter_z,
                                                                   self.dt)
        self.F_e = params.hover_force
        self.tau_e = params.hover_torque
        self.reset()

    def reset(self) -> None:
        """Zero the compensators' and prefilters' states and reset the lateral loops."""
        self.lateral.reset()
        def zeros(coeffs):
            return None if coeffs is None else [0.0] * (len(coeffs[1]) - 1)

        self._xc, self._xf = zeros(self._c), zeros(self._f)
        if self._shaped_lateral:
            self._xt, self._xz, self._xfz = zeros(self._ct), zeros(self._cz), zeros(self._fz)
        self._last = (0.0, 0.0, math.nan)

    @staticmethod
    def _step(coeffs, x: list, u: float) -> float:
        """One sample of the difference equation (transposed direct form II), state ``x``."""
        b, a = coeffs
        n = len(x)
        if not n:
            return b[0] * u
        y = b[0] * u + x[0]
        for i in range(n - 1):
            x[i] = b[i + 1] * u - a[i + 1] * y + x[i + 1]
        x[n - 1] = b[n] * u - a[n] * y
        return y

    def __call__(self, t: float, y) -> tuple[float, float]:
        """Return ``(f_l, f_r)`` (N) from the state or the measured outputs."""
        z_r, h_r = (float(v) for v in self.reference(t))
        z, h, theta = float(y[0]), float(y[1]), float(y[2])
        theta_r = math.nan
        if self._shaped_lateral:
            if self._fz is not None:
                z_r = self._step(self._fz, self._xfz, z_r)
            theta_r = self._step(self._cz, self._xz, z_r - z)
            tau = self.tau_e + self._step(self._ct, self._xt, theta_r - theta)
        else:
            _, tau = force_torque(*self.lateral(t, y), self.params)
        if self._f is not None:
            h_r = self._step(self._f, self._xf, h_r)
        F_tilde = self._step(self._c, self._xc, h_r - h)
        self._last = (h_r, F_tilde, theta_r)
        return rotor_forces(self.F_e + F_tilde, tau, self.params)

    def applied(self, t: float, u) -> None:
        """Hand the applied rotor forces to the lateral PD cascade (when it flies)."""
        if not self._shaped_lateral:
            self.lateral.applied(t, u)

    def log(self) -> dict[str, float]:
        """Return ``h_f`` (m), ``F_tilde`` (N) and ``theta_r`` (rad)."""
        return {"h_f": self._last[0], "F_tilde": self._last[1], "theta_r": self._last[2]}

    def _flight(self, times: list[float], state_measured: bool, log: bool) -> _Flight | None:
        """Return this controller's fast path for :func:`vtolbook.simulate`, or None.

        The arithmetic of :meth:`__call__`, :meth:`applied` and :meth:`log` on floats (the
        protocol of ``vtolbook.controllers._Flight``), the reference evaluated for every
        sample before the flight and the PD cascade flown by its own fast path: the same
        numbers to the bit (``tests/test_loopshaping_fast.py``). None (fly the methods) if a
        subclass or the instance overrides one of them, or the cascade has no fast path.
        """
        if not _flies_as(self, ShapedLoops, ("__call__", "applied", "log", "reset", "_step")):
            return None
        shaped = self._shaped_lateral
        lateral = None if shaped else self.lateral._flight(times, state_measured, False)
        if not shaped and lateral is None:
            return None
        to_force_torque, to_rotor_forces = float_mixer(self.params)
        step, nan = ShapedLoops._step, math.nan
        reference, samples = self.reference, _reference_samples(self.reference, times)
        c, xc, f, xf = self._c, self._xc, self._f, self._xf
        if shaped:
            ct, xt, cz, xz, fz, xfz = self._ct, self._xt, self._cz, self._xz, self._fz, self._xfz
        else:
            lat_command, lat_applied = lateral.command, lateral.applied
        F_e, tau_e = self.F_e, self.tau_e
        last = self._last

        def command(i, z, h, theta, *_):
            nonlocal last
            if samples is None:
                z_r, h_r = (float(v) for v in reference(times[i]))
            else:
                z_r, h_r = samples[i]
            theta_r = nan
            if shaped:
                if fz is not None:
                    z_r = step(fz, xfz, z_r)
                theta_r = step(cz, xz, z_r - z)
                tau = tau_e + step(ct, xt, theta_r - theta)
            else:
                _, tau = to_force_torque(*lat_command(i, z, h, theta))
            if f is not None:
                h_r = step(f, xf, h_r)
            F_tilde = step(c, xc, h_r - h)
            last = (h_r, F_tilde, theta_r)
            return to_rotor_forces(F_e + F_tilde, tau)

        def log_row():
            return last

        def close():
            self._last = last
            if lateral is not None:
                lateral.close()

        return _Flight(command, None if shaped or lat_applied is None else lat_applied,
                       log_row if log else None,
                       (("h_f", 1), ("F_tilde", 1), ("theta_r", 1)), close, True)
