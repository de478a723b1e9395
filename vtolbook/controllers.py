r"""Discrete controllers that fly the nonlinear VTOL in :func:`vtolbook.simulate`.

Every controller here follows the controller contract of :mod:`vtolbook.dynamics`: it is
called as ``control(t, y) -> (f_l, f_r)`` once per sample, has a sample period ``dt``
(``simulate`` refuses another), ``reset()``, ``applied(t, u)`` (the rotor forces after
clipping, used for anti-windup and by observers) and ``log()`` (what it estimates and
commands, recorded in :attr:`vtolbook.dynamics.SimResult.log`). Each is designed on a
*design vehicle* (the ``params`` it is given: hover thrust, arm length, linear models)
and may fly any other vehicle (``params.perturbed(0.2)``, an asymmetric one): the
controller never sees the vehicle that flies, only its outputs.

=======================================  =================  ===================================
class                                    reads              control law
=======================================  =================  ===================================
:class:`PID`                             one measurement    building block (not flown alone)
:class:`SuccessiveLoopClosure`           ``(z, h, theta)``  PID loops: altitude; position ->
                                                            pitch reference -> torque
:class:`StateFeedback`                   the state (6,)     ``u = -K x + k_r r``, or integral
                                                            action with anti-windup (``ki_*``)
:class:`ObserverFeedback`                ``(z, h, theta)``  the same on an observer's estimate
:class:`DisturbanceObserverFeedback`     ``(z, h, theta)``  the same, also estimating and
                                                            countering a constant disturbance
=======================================  =================  ===================================

The state-space controllers work on the two linear loops of the design vehicle (chapter
6): longitudinal, state ``(h, hdot)``, input ``F_tilde = F - F_e``, output ``h``; lateral,
state ``(z, theta, zdot, thetadot)``, input ``tau_tilde = tau - tau_e``, outputs
``(z, theta)``. Gains come from :mod:`vtolbook.design` (``bass_gura``, ``reference_gain``,
``augment_integrator``, ``observer_gain``), one loop at a time.

The PID (Beard et al., *Introduction to Feedback Control using Design Studies*, ch. 10)
-----------------------------------------------------------------------------------------
``u = k_P e + k_I x_I - k_D ydot_hat`` with ``e = r - y``:

- **derivative of the measurement**, not of the error (a step in the reference gives no
  derivative kick; ``derivative_of="error"`` gives the other form), by the *dirty
  derivative* ``s / (sigma s + 1)`` discretized with Tustin's rule
  ``s -> (2/T_s)(z - 1)/(z + 1)``:

  .. math:: \hat{\dot y}_k = \frac{2\sigma - T_s}{2\sigma + T_s}\,\hat{\dot y}_{k-1}
            + \frac{2}{2\sigma + T_s}\,(y_k - y_{k-1});

- **trapezoidal integrator** ``x_I,k = x_I,k-1 + (T_s/2)(e_k + e_k-1)``, starting at 0;
- **output limits** ``[low, high]``, which may be asymmetric (the VTOL's thrust deviation
  ``F_tilde`` lies in ``[-F_e, 2 f_max - F_e]``);
- **anti-windup** by conditional integration (*clamping*): when the output that was
  applied differs from the unsaturated one and this sample's integration pushed the
  output further into that limit, the integration step is undone, so the integrator
  holds while the actuator is saturated. The applied value comes from the PID's own
  limits and, through :meth:`PID.applied`, from what the rotors really delivered: the
  VTOL's limits act per rotor after the mixer, so the PID's own band is not the whole
  story. Clamping is the default because it needs no tuning and never drives the
  integrator the other way; ``anti_windup="back-calculation"`` instead resets the
  integrator so the output would have been exactly the applied value (fast, but when
  the proportional term alone saturates it winds the integrator the opposite way),
  and ``anti_windup=False`` lets it wind up (fly a saturated climb with each to compare).
"""

from __future__ import annotations

import functools
import math
import operator

import numpy as np

from vtolbook.design import SLCGains, slc_gain_values
from vtolbook.dynamics import _rows_array
from vtolbook.forces import float_mixer, force_torque, rotor_forces
from vtolbook.params import VTOLParams
from vtolbook.signals import Stack

__all__ = [
    "PID",
    "SuccessiveLoopClosure",
    "StateFeedback",
    "ObserverFeedback",
    "DisturbanceObserverFeedback",
]

_ANTI_WINDUP = {True: "clamp", "clamp": "clamp", "back-calculation": "back-calculation",
                False: None, None: None}


def _finite(name: str, value) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _positive(name: str, value, unit: str = "s") -> float:
    v = _finite(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be a positive number of {unit}, got {value!r}")
    return v


def _limits(limit) -> tuple[float, float]:
    """Return ``(low, high)`` from ``None``, a positive number, or a pair."""
    if limit is None:
        return -math.inf, math.inf
    if isinstance(limit, int | float | np.integer | np.floating):
        lim = _positive("limit", limit, "units of the output")
        return -lim, lim
    try:
        low, high = (float(v) for v in limit)
    except (TypeError, ValueError):
        raise ValueError(f"limit must be None, a positive number (for +-limit) or a pair "
                         f"(low, high), got {limit!r}") from None
    if not low < high:  # also catches NaN
        raise ValueError(f"limit (low, high) needs low < high, got {limit!r}")
    return low, high


class PID:
    """Discrete PID with a dirty derivative of the measurement, as in Beard et al.

    See the module docstring for the equations and the anti-windup scheme.

    Parameters
    ----------
    kp, ki, kd : float
        Proportional, integral and derivative gains (any sign; the VTOL's position loop
        has negative gains).
    dt : float
        Sample period ``T_s``, s.
    sigma : float, optional
        Time constant of the dirty derivative ``s / (sigma s + 1)``, s (0.05 s by default);
        about a tenth of the loop's rise time. With ``sigma < dt / 2`` the discrete filter's pole is
        negative and the estimate alternates in sign from sample to sample.
    limit : float or (float, float), optional
        Output limits: ``L`` for ``[-L, L]`` or ``(low, high)``; none by default.
    anti_windup : bool or str, optional
        ``True`` or ``"clamp"`` (default): conditional integration; ``"back-calculation"``;
        ``False``: none.
    derivative_of : {"measurement", "error"}, optional
        What the dirty derivative differentiates: the measurement (default, as in the
        BYU book and the report's block diagram: ``u = ... - k_D ydot``) or the error
        (``u = ... + k_D edot``, the textbook PD whose reference steps kick the output).
        The two give the same closed-loop poles but different zeros, hence different
        tracking errors (chapter 9).

    Examples
    --------
    >>> pid = PID(2.0, 0.5, 0.1, dt=0.01, limit=(-1.0, 3.0))
    >>> pid.update(1.0, 0.0)   # first sample: no derivative, integrator 0
    2.0
    >>> pid.update(1.0, 0.0) > 2.0   # the integrator starts to act
    True
    """

    __slots__ = ("kp", "ki", "kd", "dt", "sigma", "low", "high", "anti_windup",
                 "derivative_of", "_on_error", "_a1", "_a2", "_half_dt", "_first", "_y_prev",
                 "_e_prev", "_ydot", "_I", "_dI", "_u_unsat")

    def __init__(self, kp: float, ki: float, kd: float, *, dt: float, sigma: float = 0.05,
                 limit=None, anti_windup: bool | str = True,
                 derivative_of: str = "measurement"):
        if derivative_of not in ("measurement", "error"):
            raise ValueError(f"derivative_of must be 'measurement' or 'error', got "
                             f"{derivative_of!r}")
        self.derivative_of = derivative_of
        self._on_error = derivative_of == "error"
        self.kp = _finite("kp", kp)
        self.ki = _finite("ki", ki)
        self.kd = _finite("kd", kd)
        self.dt = _positive("dt", dt)
        self.sigma = _positive("sigma", sigma)
        self.low, self.high = _limits(limit)
        try:
            self.anti_windup = _ANTI_WINDUP[anti_windup]
        except (KeyError, TypeError):
            raise ValueError(f"anti_windup must be True, False, 'clamp' or 'back-calculation', "
                             f"got {anti_windup!r}") from None
        self._a1 = (2.0 * self.sigma - self.dt) / (2.0 * self.sigma + self.dt)
        self._a2 = 2.0 / (2.0 * self.sigma + self.dt)
        self._half_dt = 0.5 * self.dt
        self.reset()

    def reset(self) -> None:
        """Forget the past: integrator 0, derivative 0, next sample is the first."""
        self._first = True
        self._y_prev = self._e_prev = self._ydot = 0.0
        self._I = self._dI = self._u_unsat = 0.0

    @property
    def integrator(self) -> float:
        """The integral of the error ``x_I`` (error units times s)."""
        return self._I

    @property
    def derivative(self) -> float:
        """The dirty-derivative estimate of the measurement's (or the error's) rate, per s."""
        return -self._ydot if self._on_error else self._ydot

    @property
    def limit(self) -> tuple[float, float]:
        """The output limits ``(low, high)``."""
        return self.low, self.high

    def update(self, reference: float, measurement: float) -> float:
        """Advance one sample and return the (limited) output ``u``.

        Parameters
        ----------
        reference, measurement : float
            ``r_k`` and ``y_k``; the error is ``r_k - y_k``.
        """
        y = float(measurement)
        e = float(reference) - y
        if self._on_error:
            y = -e  # differentiate -e: the term -k_D d(-e)/dt is +k_D de/dt
        if self._first:
            self._first = False
            ydot = self._ydot = 0.0
            self._dI = 0.0
            integ = self._I
        else:
            ydot = self._ydot = self._a1 * self._ydot + self._a2 * (y - self._y_prev)
            dI = self._dI = self._half_dt * (e + self._e_prev)
            integ = self._I = self._I + dI
        self._y_prev = y
        self._e_prev = e
        u = self._u_unsat = self.kp * e + self.ki * integ - self.kd * ydot
        if u > self.high:
            u = self.high
            self._unwind(u)
        elif u < self.low:
            u = self.low
            self._unwind(u)
        return u

    def applied(self, u: float) -> None:
        """Tell the PID the value actually applied this sample (after the actuators).

        Call it after :meth:`update` of the same sample; anti-windup then acts on the real
        limits (for the VTOL, per rotor after the mixer). A value equal to the unsaturated
        output up to rounding changes nothing, and calling it twice changes nothing more.
        """
        self._unwind(float(u))

    def _unwind(self, u_applied: float) -> None:
        excess = self._u_unsat - u_applied
        if abs(excess) <= 1e-9 * (1.0 + abs(u_applied)) or self.ki == 0.0:
            return
        if self.anti_windup == "clamp":
            # undo this sample's integration if it pushed the output into the limit
            if self.ki * self._dI * excess > 0.0:
                self._I -= self._dI
                self._dI = 0.0  # undone once; a second call finds nothing to undo
        elif self.anti_windup == "back-calculation":
            # the integrator that would have made this sample's output equal u_applied
            self._I = (u_applied - self.kp * self._e_prev + self.kd * self._ydot) / self.ki

    def _stepper(self):
        """Return ``(update, applied, integrator, save)``: this PID on floats, in closures.

        ``update(r, y)`` and ``applied(u)`` are :meth:`update` and :meth:`applied` for
        floats, the same operations in the same order (so the same numbers to the bit),
        starting from the PID's present state (``applied`` is None where :meth:`applied`
        does nothing: no integral gain or no anti-windup); ``integrator()`` is :attr:`integrator`;
        ``save()`` writes their state back to the PID. The controllers' fast paths
        (``_flight``) fly with them: a closure reads and writes its state faster than an
        object does.
        """
        kp, ki, kd, on_error = self.kp, self.ki, self.kd, self._on_error
        a1, a2, half_dt, low, high = self._a1, self._a2, self._half_dt, self.low, self.high
        clamp = self.anti_windup == "clamp"
        # _unwind does nothing without an integral gain or without an anti-windup scheme
        unwinds = ki != 0.0 and self.anti_windup is not None
        first, y_prev, e_prev, ydot = self._first, self._y_prev, self._e_prev, self._ydot
        integ, dI, u_unsat = self._I, self._dI, self._u_unsat

        def unwind(u_applied):
            nonlocal integ, dI
            excess = u_unsat - u_applied
            if abs(excess) <= 1e-9 * (1.0 + abs(u_applied)):
                return
            if clamp:
                if ki * dI * excess > 0.0:
                    integ -= dI
                    dI = 0.0
            else:  # back-calculation
                integ = (u_applied - kp * e_prev + kd * ydot) / ki

        def update(r, y):
            nonlocal first, y_prev, e_prev, ydot, integ, dI, u_unsat
            e = r - y
            if on_error:
                y = -e
            if first:
                first = False
                ydot = dI = 0.0
            else:
                ydot = a1 * ydot + a2 * (y - y_prev)
                dI = half_dt * (e + e_prev)
                integ = integ + dI
            y_prev = y
            e_prev = e
            u = u_unsat = kp * e + ki * integ - kd * ydot
            if u > high:
                u = high
                if unwinds:
                    unwind(u)
            elif u < low:
                u = low
                if unwinds:
                    unwind(u)
            return u

        applied = unwind if unwinds else None  # else :meth:`applied` does nothing

        def integrator():
            return integ

        def save():
            self._first, self._y_prev, self._e_prev, self._ydot = first, y_prev, e_prev, ydot
            self._I, self._dI, self._u_unsat = integ, dI, u_unsat

        return update, applied, integrator, save

    def __repr__(self) -> str:
        lim = "" if self.low == -math.inf and self.high == math.inf else \
            f", limit=({self.low:g}, {self.high:g})"
        on = "" if self.derivative_of == "measurement" else \
            f", derivative_of={self.derivative_of!r}"
        return (f"PID(kp={self.kp:g}, ki={self.ki:g}, kd={self.kd:g}, dt={self.dt:g}, "
                f"sigma={self.sigma:g}{lim}, anti_windup={self.anti_windup!r}{on})")


def _reference_pair(reference):
    """Return a callable ``t -> (z_r, h_r)`` from a callable or a constant pair."""
    if callable(reference):
        return reference
    try:
        z_r, h_r = (float(v) for v in reference)
    except (TypeError, ValueError):
        raise ValueError(f"reference must be a callable t -> (z_r, h_r) or a pair of numbers "
                         f"(m), got {reference!r}") from None
    return _ConstantPair((z_r, h_r))


class _ConstantPair:
    """A constant reference: ``t -> (z_r, h_r)``, the same tuple at every time."""

    __slots__ = ("pair",)

    def __init__(self, pair: tuple[float, float]):
        self.pair = pair

    def __call__(self, t) -> tuple[float, float]:
        return self.pair


def _reference_samples(reference, times: list[float]) -> list | None:
    """Return ``reference(t)`` at every time in ``times``, or None if it must be called.

    A constant pair and a :func:`vtolbook.signals.stack` of two signals are evaluated once
    for the whole flight, to the bit what the call would give at each time; any other
    callable is called at each sample, as the controller's ``__call__`` does.
    """
    if isinstance(reference, _ConstantPair):
        return [reference.pair] * len(times)
    if isinstance(reference, Stack) and len(reference) == 2:
        return reference._rows(np.array(times))
    return None


def _flies_as(obj, cls, names=("__call__", "applied", "log", "reset")) -> bool:
    """Whether ``obj`` runs ``cls``'s own methods ``names``, so that a fast path may fly it.

    A fast path reproduces those methods' arithmetic; a subclass that overrides one (chapter
    13 feeds an observer the command instead of the applied forces) or an instance given
    its own must be flown through its methods.
    """
    own = getattr(obj, "__dict__", {})
    return all(getattr(type(obj), name) is getattr(cls, name) and name not in own
               for name in names)


class _Flight:
    """A controller's fast path for :func:`vtolbook.simulate`, from its ``_flight`` method.

    Closures over the controller's state, as ``vtolbook.dynamics._ContractFlight``
    describes: ``command(i, ...)``, ``applied(i, u)`` (or None), ``log_row()``, which
    returns the values of the controller's ``log()`` as one flat tuple of floats, and
    ``close()``, which writes the state back to the controller object. ``keys`` holds
    ``(key, width)`` pairs: a log entry of width 1 is a number, one of width w a tuple of
    w numbers.
    """

    __slots__ = ("command", "applied", "log_row", "keys", "close", "reads_outputs_only")

    def __init__(self, command, applied, log_row, keys, close, reads_outputs_only=False):
        self.command, self.applied, self.log_row = command, applied, log_row
        self.keys, self.close, self.reads_outputs_only = keys, close, reads_outputs_only

    def log_arrays(self, rows: list[tuple]) -> dict[str, np.ndarray]:
        """Return :attr:`SimResult.log`: one array per key, the samples along axis 0."""
        table = _rows_array(rows, sum(w for _, w in self.keys))
        out, j = {}, 0
        for key, w in self.keys:
            out[key] = table[:, j].copy() if w == 1 else table[:, j:j + w].copy()
            j += w
        return out


def _check_params(params) -> VTOLParams:
    if not isinstance(params, VTOLParams):
        raise ValueError(f"params must be a VTOLParams (the design vehicle), got "
                         f"{type(params).__name__}")
    return params


class SuccessiveLoopClosure:
    """The VTOL's successive-loop-closure controller (report §8 and §10, BYU F.8 and F.10).

    Three :class:`PID` loops on the measured outputs ``(z, h, theta)`` only (the first
    three entries of what it is given; velocities come from dirty derivatives):

    - altitude: ``F = F_e + PID_h(h_r, h)``, ``F_e`` the design vehicle's hover thrust,
      limited to ``[0, 2 f_max]`` in total;
    - outer position loop: ``theta_r = PID_z(z_r, z)`` (negative gains: tilting right
      rotor up moves the vehicle towards negative z), limited to ``±theta_max`` if given;
    - inner pitch loop: ``tau = tau_e + PID_theta(theta_r, theta)``, ``tau_e`` the hover
      torque (zero for equal rotor masses).

    ``(F, tau)`` become rotor forces through the mixer (:func:`vtolbook.forces.rotor_forces`).
    :meth:`applied` maps the clipped rotor forces back to ``(F, tau)`` and hands them to
    the PIDs, so the altitude integrator's anti-windup sees the per-rotor limits.

    Parameters
    ----------
    params : VTOLParams
        The design vehicle (hover thrust and torque, arm length, rotor limit).
    gains : SLCGains
        From :func:`vtolbook.design.successive_loop_closure`.
    reference : callable or (float, float)
        ``reference(t) -> (z_r, h_r)`` in m (e.g. ``signals.stack(z_r, h_r)``), or a
        constant pair.
    dt : float, optional
        Sample period, s.
    sigma : float, optional
        Dirty-derivative time constant of the three PIDs, s.
    ki_h, ki_z : float, optional
        Integral gains of the altitude (N/(m s)) and position (rad/(m s)) loops; with
        ``kp_z < 0`` the position integrator needs ``ki_z < 0`` too.
    theta_max : float, optional
        Limit of the pitch reference, rad; none by default.
    anti_windup : bool or str, optional
        Anti-windup scheme of the integrators (see :class:`PID`).
    derivative_of : {"measurement", "error"}, optional
        What the three PIDs differentiate (see :class:`PID`).

    Examples
    --------
    >>> from vtolbook import VTOLParams, simulate, design
    >>> p = VTOLParams.controlbook()
    >>> ctl = SuccessiveLoopClosure(p, design.successive_loop_closure(p), (1.0, 2.0))
    >>> res = simulate(p, ctl, 30.0)
    >>> res.x[-1, :2].round(2).tolist()
    [1.0, 2.0]
    """

    def __init__(self, params: VTOLParams, gains: SLCGains, reference, *, dt: float = 0.01,
                 sigma: float = 0.05, ki_h: float = 0.0, ki_z: float = 0.0,
                 theta_max: float | None = None, anti_windup: bool | str = True,
                 derivative_of: str = "measurement"):
        self.params = _check_params(params)
        g = slc_gain_values(gains)
        self.reference = _reference_pair(reference)
        self.dt = _positive("dt", dt)
        self.F_e = params.hover_force
        self.tau_e = params.hover_torque
        F_max = 2.0 * params.f_max
        common = dict(dt=dt, sigma=sigma, anti_windup=anti_windup, derivative_of=derivative_of)
        self.altitude = PID(g["kp_h"], ki_h, g["kd_h"], limit=(-self.F_e, F_max - self.F_e),
                            **common)
        self.position = PID(g["kp_z"], ki_z, g["kd_z"], limit=theta_max, **common)
        # the pitch loop is a PD (no integral gain): it has nothing to unwind, ever
        self.pitch = PID(g["kp_theta"], 0.0, g["kd_theta"], **common)
        self._unwind_altitude = self.altitude.ki != 0.0 and self.altitude.anti_windup is not None
        self.reset()

    def reset(self) -> None:
        """Reset the three PIDs (simulate calls this before the first sample)."""
        self.altitude.reset()
        self.position.reset()
        self.pitch.reset()
        self._last = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __call__(self, t: float, y) -> tuple[float, float]:
        """Return the rotor forces ``(f_l, f_r)`` (N) for time ``t`` and outputs ``y[:3]``."""
        z, h, theta = y.tolist()[:3] if type(y) is np.ndarray else map(float, y[:3])
        z_r, h_r = self.reference(t)
        theta_r = self.position.update(z_r, z)
        F = self.F_e + self.altitude.update(h_r, h)
        tau = self.tau_e + self.pitch.update(theta_r, theta)
        self._last = (z_r, h_r, theta_r, F, tau)
        return rotor_forces(F, tau, self.params)

    def applied(self, t: float, u) -> None:
        """Hand the thrust and torque of the applied rotor forces ``u`` back to the PIDs."""
        # only a PID with an integrator has anything to unwind: the altitude PID's, if any
        # (the position PID's output is a pitch reference, which nothing limits further)
        if self._unwind_altitude:
            F, _ = force_torque(u[0], u[1], self.params)
            self.altitude.applied(F - self.F_e)

    def log(self) -> dict[str, float]:
        """Return the references, the pitch reference, commanded ``F, tau`` and integrators."""
        z_r, h_r, theta_r, F, tau = self._last
        return {"z_r": z_r, "h_r": h_r, "theta_r": theta_r, "F": F, "tau": tau,
                "x_I_h": self.altitude._I, "x_I_z": self.position._I}

    def _flight(self, times: list[float], state_measured: bool, log: bool) -> _Flight | None:
        """Return this controller's fast path for :func:`vtolbook.simulate`, or None.

        The arithmetic of :meth:`__call__`, :meth:`applied` and :meth:`log` on floats, the
        PIDs' state in closures (:meth:`PID._stepper`) and the reference evaluated for
        every sample before the flight; the state is written back when the flight ends.
        None (fly the methods) if a subclass or the instance overrides one of them.
        """
        pids = (self.altitude, self.position, self.pitch)
        if not (_flies_as(self, SuccessiveLoopClosure)
                and all(_flies_as(pid, PID, ("update", "applied")) for pid in pids)):
            return None
        alt_update, alt_applied, alt_integrator, alt_save = self.altitude._stepper()
        pos_update, _, pos_integrator, pos_save = self.position._stepper()
        pitch_update, _, _, pitch_save = self.pitch._stepper()
        F_e, tau_e = self.F_e, self.tau_e
        force_torque, rotor_forces = float_mixer(self.params)
        reference = self.reference
        samples = _reference_samples(reference, times)
        unwind_altitude = self._unwind_altitude
        last = self._last

        def command(i, z, h, theta):
            nonlocal last
            if samples is None:
                z_r, h_r = reference(times[i])
                theta_r = pos_update(float(z_r), z)
                F = F_e + alt_update(float(h_r), h)
            else:
                z_r, h_r = samples[i]
                theta_r = pos_update(z_r, z)
                F = F_e + alt_update(h_r, h)
            tau = tau_e + pitch_update(theta_r, theta)
            last = (z_r, h_r, theta_r, F, tau)
            return rotor_forces(F, tau)

        def applied(i, u):
            F, _ = force_torque(*u)
            alt_applied(F - F_e)

        def log_row():
            return (*last, alt_integrator(), pos_integrator())

        def close():
            alt_save()
            pos_save()
            pitch_save()
            self._last = last

        return _Flight(command, applied if unwind_altitude else None, log_row,
                       tuple((key, 1) for key in ("z_r", "h_r", "theta_r", "F", "tau",
                                                  "x_I_h", "x_I_z")), close,
                       reads_outputs_only=True)

    def batch(self, n: int):
        """Return a twin that flies ``n`` vehicles at once (for :func:`vtolbook.simulate_fleet`).

        The twin does this controller's arithmetic on arrays, one independent controller
        state per vehicle, from this controller's design.
        """
        return _SLCBatch(self, n)

    def __repr__(self) -> str:
        return (f"SuccessiveLoopClosure(altitude={self.altitude!r}, position={self.position!r}, "
                f"pitch={self.pitch!r})")


# ------------------------------------------------------------ state-space controllers
#: Magnitude of a commanded force (N) or torque (N m) beyond which a controller's internal
#: state counts as diverged (an unstable observer or gain set).
_COMMAND_LIMIT = 1e9

_LOOPS = {
    # key: (model function, description, states of the loop in the full state x)
    "lon": ("longitudinal", "longitudinal (h, hdot)", (1, 4)),
    "lat": ("lateral", "lateral (z, theta, zdot, thetadot)", (0, 2, 3, 5)),
}


@functools.lru_cache(maxsize=32)
def _loop_matrices(params: VTOLParams, model_name: str) -> tuple[np.ndarray, ...]:
    """Return ``(A, B, C)`` of :func:`vtolbook.models.longitudinal` or ``lateral``, read-only.

    Cached per vehicle (``VTOLParams`` is frozen): a slider panel builds a controller on
    every move, and making the python-control model costs more than the rest of the
    controller's set-up.
    """
    from vtolbook import models

    sys = getattr(models, model_name)(params)
    out = tuple(np.array(m, dtype=float) for m in (sys.A, sys.B, sys.C))
    for m in out:
        m.flags.writeable = False
    return out


def _gain_row(name: str, K, n: int) -> tuple[float, ...]:
    """Return a (1, n) gain as a tuple of n floats, or raise naming the gain and shape."""
    try:
        arr = np.asarray(K, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real row of {n} gains, got {K!r}") from None
    if arr.size != n or arr.ndim > 2 or (arr.ndim == 2 and arr.shape[0] != 1):
        hint = (" (it looks like an augmented [K, k_I]: pass K and k_I separately)"
                if arr.size == n + 1 else "")
        raise ValueError(f"{name} must have shape (1, {n}), got {arr.shape}{hint}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries: {arr}")
    return tuple(arr.ravel().tolist())


def _neg_dot(K: tuple[float, ...], x) -> float:
    """Return ``-K x`` for a gain row and a state, summed from 0.0 in order.

    The fast paths write the same sums out, ``-(0.0 + K[0] x[0] + K[1] x[1] + ...)``, so
    both give the same numbers to the bit (``sum()`` would not promise that: Python 3.12
    sums floats with compensation).
    """
    total = 0.0
    for kv in map(operator.mul, K, x):  # the callers pass states of len(K) entries
        total += kv
    return -total


def _hold_discretization(A: np.ndarray, G: np.ndarray, dt: float) -> np.ndarray:
    """Return ``[Phi, Gamma]`` of ``x' = A x + G w`` with ``w`` held over ``dt`` (exact).

    ``Phi = e^{A dt}``, ``Gamma = int_0^dt e^{A s} ds G``, from one matrix exponential of
    the block matrix ``[[A, G], [0, 0]] dt`` (Van Loan).
    """
    n, m = G.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = G
    return _expm_small(block * dt)[:n, :]


def _squarings(X: np.ndarray) -> int:
    """Return the fewest ``s >= 0`` with ``||X / 2^s||_inf <= 1/2`` (for :func:`_expm_small`)."""
    norm = float(np.abs(X).sum(axis=1).max())  # the largest row sum
    return max(0, math.ceil(math.log2(2.0 * norm))) if norm > 0.0 else 0


def _expm_small(X: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: Taylor series with scaling and squaring.

    ``e^X = (e^{X / 2^s})^(2^s)`` with ``||X / 2^s||_inf <= 1/2`` and 18 terms, which leaves
    a truncation error below 1e-20 relative; tests hold it against
    :func:`scipy.linalg.expm`. Written out because SciPy's Pade routine goes through
    multithreaded LAPACK, which on a busy machine can stall a 7x7 exponential for tens
    of milliseconds (measured: median 33 ms against 50 us here), and a slider panel builds
    a controller on every move.
    """
    squarings = _squarings(X)
    Y = X / 2.0**squarings
    term = np.eye(len(X))
    E = term.copy()
    for k in range(1, 19):
        term = term @ Y / k
        E += term
    for _ in range(squarings):
        E = E @ E
    return E


class _Loop:
    """One channel of a state-space controller: model, gains, integrator, observer design.

    ``lon``: state ``(h, hdot)``, input ``F_tilde``, output ``h``; ``lat``: state ``(z, theta,
    zdot, thetadot)``, input ``tau_tilde``, outputs ``(z, theta)``. The tracked output is the
    first state (``h`` or ``z``).
    """

    def __init__(self, params: VTOLParams, key: str, K, *, kr, ki, dt, anti_windup, L, E,
                 disturbance: bool):
        from vtolbook.design import reference_gain

        model_name, self.description, self.state_index = _LOOPS[key]
        A, B, C = _loop_matrices(params, model_name)
        p, n = C.shape
        self.key, self.n, self.p, self.A, self.B, self.C = key, n, p, A, B, C
        self.K = _gain_row(f"K_{key}", K, n)
        self.C_r = np.eye(1, n)
        if ki is not None and kr is not None:
            raise ValueError(f"give kr_{key} or ki_{key} for the {self.description} loop, not "
                             "both: with an integrator the reference enters through the "
                             "integrated error")
        self.integ = None
        self.kr = 0.0
        if ki is not None:
            # x_I' = r - y (trapezoidal), u_I = -k_I x_I, anti-windup as in PID
            self.integ = PID(0.0, -_finite(f"ki_{key}", ki), 0.0, dt=dt,
                             anti_windup=anti_windup)
        elif kr is not None:
            self.kr = _finite(f"kr_{key}", kr)
        else:
            self.kr = reference_gain(A, B, self.C_r, np.array([self.K]))
        self.L = self.Md = None  # set by _observer, with n_obs, A_obs, C_obs (and kd)
        if L is not None:
            self._observer(L, E, disturbance, dt)

    def _observer(self, L, E, disturbance: bool, dt: float) -> None:
        A, B, C, n, p = self.A, self.B, self.C, self.n, self.p
        if disturbance:
            E = B if E is None else E
            A_o = np.block([[A, E], [np.zeros((1, n + 1))]])
            B_o = np.vstack([B, [[0.0]]])
            C_o = np.hstack([C, np.zeros((p, 1))])
            # steady state for a unit disturbance, r = 0: A x + B u + E = 0, C_r x = 0
            ss = np.linalg.solve(np.block([[A, B], [self.C_r, np.zeros((1, 1))]]),
                                 np.vstack([-E, [[0.0]]]))
            self.kd = float(ss[n, 0]) + float(np.dot(self.K, ss[:n, 0]))
        else:
            A_o, B_o, C_o = A, B, C
        no = len(A_o)
        what = f"the {self.description} {'disturbance ' if disturbance else ''}observer"
        try:
            Larr = np.asarray(L, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"L_{self.key} must be a real ({no}, {p}) matrix, got {L!r}") from None
        if Larr.ndim == 1 and p == 1:
            Larr = Larr[:, np.newaxis]
        if Larr.shape != (no, p):
            raise ValueError(f"L_{self.key} must have shape ({no}, {p}) for {what} ({no} "
                             f"states, {p} output{'s' if p > 1 else ''}), got {Larr.shape}")
        if not np.all(np.isfinite(Larr)):
            raise ValueError(f"L_{self.key} has non-finite entries")
        self.n_obs, self.L, self.A_obs, self.C_obs = no, Larr, A_o, C_o
        # [Phi, Gamma_u, Gamma_y]: the observer over one sample with u and y held
        self.Md = _hold_discretization(A_o - Larr @ C_o, np.hstack([B_o, Larr]), dt)

    def command(self, x, r: float, y_tracked: float) -> float:
        """Return ``-K x + k_r r`` (or ``-K x - k_I x_I``) for this loop."""
        return self.command_from(_neg_dot(self.K, x), r, y_tracked)

    def command_from(self, feedback: float, r: float, y_tracked: float) -> float:
        """Return ``feedback + k_r r``, or ``feedback - k_I x_I`` with an integrator.

        ``feedback`` is ``-K x``, plus ``k_d dhat`` with a disturbance estimate.
        """
        if self.integ is None:
            u = feedback + self.kr * r
        else:
            self._u_I = self.integ.update(r, y_tracked)
            u = feedback + self._u_I
        self._u_cmd = u
        return u

    def applied(self, u: float) -> None:
        """Anti-windup: the integrator's share of what the rotors delivered."""
        if self.integ is not None:
            self.integ.applied(self._u_I - (self._u_cmd - u))

    def _stepper(self):
        """Return ``(command_from, applied, integrator, save)``: this loop on floats.

        :meth:`command_from` and :meth:`applied` with the state in closures, the same
        operations in the same order (see :meth:`PID._stepper`); ``integrator()`` is the
        integrator's state (0.0 without one), ``applied`` is None without an integrator
        that unwinds (it would do nothing), and ``save()`` writes the state back.
        """
        kr, integ = self.kr, self.integ
        u_cmd, u_I = self._u_cmd, self._u_I
        if integ is None:
            def command_from(feedback, r, y_tracked):
                nonlocal u_cmd
                u_cmd = feedback + kr * r
                return u_cmd

            def integrator():
                return 0.0

            applied = int_save = None
        else:
            update, int_applied, integrator, int_save = integ._stepper()

            def command_from(feedback, r, y_tracked):
                nonlocal u_cmd, u_I
                u_I = update(r, y_tracked)
                u_cmd = feedback + u_I
                return u_cmd

            def applied(u):
                int_applied(u_I - (u_cmd - u))

            if int_applied is None:  # the integrator does not unwind
                applied = None

        def save():
            self._u_cmd, self._u_I = u_cmd, u_I
            if int_save is not None:
                int_save()

        return command_from, applied, integrator, save

    def reset(self) -> None:
        self._u_cmd = self._u_I = 0.0
        if self.integ is not None:
            self.integ.reset()

    def poles(self) -> dict[str, np.ndarray]:
        K = np.array([self.K])
        if self.integ is None:
            out = {"control": np.linalg.eigvals(self.A - self.B @ K)}
        else:
            from vtolbook.design import augment_integrator

            A_I, B_I = augment_integrator(self.A, self.B, self.C_r)
            out = {"control": np.linalg.eigvals(A_I - B_I @ np.hstack([K, [[-self.integ.ki]]]))}
        if self.L is not None:
            out["observer"] = np.linalg.eigvals(self.A_obs - self.L @ self.C_obs)
        return out


class _StateSpaceVTOL:
    """Shared parts of the VTOL's state-space controllers (see the subclasses)."""

    _observer = False
    _disturbance = False

    def __init__(self, params, K_lon, K_lat, reference, *, L_lon=None, L_lat=None,
                 kr_lon=None, kr_lat=None, ki_lon=None, ki_lat=None, E_lon=None, E_lat=None,
                 xhat0=None, dt, anti_windup):
        self.params = _check_params(params)
        self.reference = _reference_pair(reference)
        self.dt = _positive("dt", dt)
        self.F_e = params.hover_force
        self.tau_e = params.hover_torque
        common = dict(dt=self.dt, anti_windup=anti_windup, disturbance=self._disturbance)
        self.lon = _Loop(params, "lon", K_lon, kr=kr_lon, ki=ki_lon, L=L_lon,
                         E=self._disturbance_input("lon", E_lon), **common)
        self.lat = _Loop(params, "lat", K_lat, kr=kr_lat, ki=ki_lat, L=L_lat,
                         E=self._disturbance_input("lat", E_lat), **common)
        if self._observer:
            self._build_observer(xhat0)
        self.reset()

    def _disturbance_input(self, key: str, E):
        """Return the column ``E`` of a loop's disturbance (None: the input, ``E = B``).

        Only :class:`DisturbanceObserverFeedback` takes ``E_lon`` and ``E_lat``; the other
        controllers pass None.
        """
        if E is None or (isinstance(E, str) and E == "input"):
            return None
        n = 2 if key == "lon" else 4
        if isinstance(E, str):
            if key == "lat" and E == "wind":
                col = np.zeros((4, 1))
                col[2, 0] = 1.0 / self.params.total_mass  # a force on z in N: zddot += F_z / M
                return col
            kinds = "'input', 'wind'" if key == "lat" else "'input'"
            raise ValueError(f"E_{key} must be {kinds} or a column of {n} numbers, got {E!r}")
        try:
            arr = np.asarray(E, dtype=float).reshape(n, 1)
        except (TypeError, ValueError):
            raise ValueError(f"E_{key} must be {n} finite numbers, got {E!r}") from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"E_{key} must be {n} finite numbers, got {E!r}")
        return arr

    def _build_observer(self, xhat0) -> None:
        """Assemble both loops' sampled observers into one matrix for one product a sample.

        The estimate ``xi = (h, hdot[, d_lon], z, theta, zdot, thetadot[, d_lat])`` is
        advanced as ``xi_k = M (xi_(k-1), F_tilde, tau_tilde, h, z, theta)``; two more rows
        give each loop's feedback ``-K xhat_k [+ k_d dhat_k]`` from the same product.
        """
        lon, lat = self.lon, self.lat
        nl, nt = lon.n_obs, lat.n_obs
        N = nl + nt
        M = np.zeros((N, N + 5))
        M[:nl, :nl] = lon.Md[:, :nl]
        M[:nl, N] = lon.Md[:, nl]          # F_tilde
        M[:nl, N + 2] = lon.Md[:, nl + 1]  # h
        M[nl:, nl:N] = lat.Md[:, :nt]
        M[nl:, N + 1] = lat.Md[:, nt]      # tau_tilde
        M[nl:, N + 3:N + 5] = lat.Md[:, nt + 1:]  # z, theta
        feedback = np.zeros((2, N))
        feedback[0, :lon.n] = -np.array(lon.K)
        feedback[1, nl:nl + lat.n] = -np.array(lat.K)
        if self._disturbance:
            feedback[0, lon.n] = lon.kd
            feedback[1, nl + lat.n] = lat.kd
        self._M, self._nl, self._N = M, nl, N
        self._G = np.vstack([M, feedback @ M])  # (xi_k, feedback_k) in one product
        x0 = np.zeros(6) if xhat0 is None else np.asarray(xhat0, dtype=float).reshape(-1)
        if x0.shape != (6,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"xhat0 must be 6 finite numbers (z, h, theta, zdot, hdot, "
                             f"thetadot), got {xhat0!r}")
        xi0 = [0.0] * N
        for j, i in enumerate(lon.state_index):
            xi0[j] = float(x0[i])
        for j, i in enumerate(lat.state_index):
            xi0[nl + j] = float(x0[i])
        self._xi0 = xi0
        self._fb0 = tuple((feedback @ np.array(xi0)).tolist())

    def reset(self) -> None:
        """Return to the initial estimate, zero integrators (simulate calls this first)."""
        self.lon.reset()
        self.lat.reset()
        self._last = (0.0, 0.0, self.F_e, self.tau_e)
        self._u = (0.0, 0.0)  # (F_tilde, tau_tilde) applied in the last sample
        if self._observer:
            self._xi = list(self._xi0)
            self._first = True
            self._fb = self._fb0

    def poles(self) -> dict[str, np.ndarray]:
        """Eigenvalues of the design's linear loops: ``{"lon_control": ..., ...}``.

        ``*_control`` is ``eig(A - B K)`` (with an integrator, of the augmented system);
        ``*_observer`` is ``eig(A - L C)`` of the (augmented) observer. By the separation
        principle the closed loop on the design model has exactly these eigenvalues.
        """
        out = {}
        for loop in (self.lon, self.lat):
            for part, values in loop.poles().items():
                out[f"{loop.key}_{part}"] = np.sort_complex(values)
        return out

    def _finish(self, t, y, F_tilde, tau_tilde, z_r, h_r):
        F = self.F_e + F_tilde
        tau = self.tau_e + tau_tilde
        lim = _COMMAND_LIMIT
        if not (-lim < F < lim and -lim < tau < lim):  # also catches NaN
            self._diverged(t, y, F, tau)
        self._last = (z_r, h_r, F, tau)
        self._u = (F_tilde, tau_tilde)
        return rotor_forces(F, tau, self.params)

    def _diverged(self, t: float, y, F: float, tau: float) -> None:
        """Raise SimulationDiverged for a command ``(F, tau)`` beyond any plausible one."""
        from vtolbook.dynamics import SimulationDiverged

        poles = {k: np.round(v, 3).tolist() for k, v in self.poles().items()}
        raise SimulationDiverged(
            f"{type(self).__name__} diverged at t = {t:.3f} s: it commands F = {F:.3g} N, "
            f"tau = {tau:.3g} N m; check the design, whose poles are {poles}",
            t=t, x=np.asarray(y, dtype=float))

    def _observe(self, h: float, z: float, theta: float) -> tuple[float, float]:
        """Advance the estimate to this sample with this measurement; return the feedback.

        The feedback is ``(-K_lon xhat_lon [+ k_d dhat_lon], -K_lat xhat_lat [+ ...])``.
        """
        if self._first:
            self._first = False
        else:
            out = self._G.dot(np.array((*self._xi, *self._u, h, z, theta))).tolist()
            N = self._N
            self._xi = out[:N]
            self._fb = (out[N], out[N + 1])
        return self._fb

    def applied(self, t: float, u) -> None:
        """Hand the applied thrust and torque deviations to the loops (anti-windup, observer)."""
        F, tau = force_torque(u[0], u[1], self.params)
        F_tilde, tau_tilde = F - self.F_e, tau - self.tau_e
        self._u = (F_tilde, tau_tilde)
        self.lon.applied(F_tilde)
        self.lat.applied(tau_tilde)

    def log(self) -> dict:
        """Return the references, commanded ``F``, ``tau``, integrators and estimates."""
        z_r, h_r, F, tau = self._last
        lon, lat = self.lon.integ, self.lat.integ
        out = {"z_r": z_r, "h_r": h_r, "F": F, "tau": tau,
               "x_I": (0.0 if lon is None else lon._I, 0.0 if lat is None else lat._I)}
        if self._observer:
            xi, nl = self._xi, self._nl
            out["xhat"] = (xi[nl], xi[0], xi[nl + 1], xi[nl + 2], xi[1], xi[nl + 3])
            if self._disturbance:
                out["dhat"] = (xi[2], xi[nl + 4])
        return out

    def _flight(self, times: list[float], state_measured: bool, log: bool) -> _Flight | None:
        """Return this controller's fast path for :func:`vtolbook.simulate`, or None.

        As :meth:`SuccessiveLoopClosure._flight`; None for full-state feedback given only
        the outputs (flown by its ``__call__``, which says what is wrong) and when a subclass
        or the instance overrides a method the fast path reproduces.
        """
        observer = self._observer
        if not (observer or state_measured):
            return None
        kind = ObserverFeedback if observer else StateFeedback
        integrators = [loop.integ for loop in (self.lon, self.lat) if loop.integ is not None]
        if not (_flies_as(self, kind, ("__call__", "applied", "log", "reset", "_finish",
                                       "_observe"))
                and all(_flies_as(pid, PID, ("update", "applied")) for pid in integrators)):
            return None
        lon_command, lon_applied, lon_integrator, lon_save = self.lon._stepper()
        lat_command, lat_applied, lat_integrator, lat_save = self.lat._stepper()
        F_e, tau_e = self.F_e, self.tau_e
        force_torque, rotor_forces = float_mixer(self.params)
        reference = self.reference
        samples = _reference_samples(reference, times)
        kh, khd = self.lon.K
        kz, kth, kzd, kthd = self.lat.K
        lim = _COMMAND_LIMIT
        last, u_prev = self._last, self._u
        if observer:
            G, N, array = self._G, self._N, np.array
            xi, first, fb = self._xi, self._first, self._fb

        def state_feedback(i, z, h, th, zd, hd, thd):
            # StateFeedback.__call__ and _finish (but for _finish's _u, which the applied()
            # simulate calls after every command sets first)
            nonlocal last
            if samples is None:
                z_r, h_r = map(float, reference(times[i]))
            else:
                z_r, h_r = samples[i]
            F_tilde = lon_command(-(0.0 + kh * h + khd * hd), h_r, h)  # _neg_dot
            tau_tilde = lat_command(-(0.0 + kz * z + kth * th + kzd * zd + kthd * thd), z_r, z)
            F = F_e + F_tilde
            tau = tau_e + tau_tilde
            if not (-lim < F < lim and -lim < tau < lim):  # also catches NaN
                self._diverged(times[i], (z, h, th, zd, hd, thd), F, tau)
            last = (z_r, h_r, F, tau)
            return rotor_forces(F, tau)

        def observer_feedback(i, z, h, th, *velocities):
            # ObserverFeedback.__call__, _observe and _finish (the velocities, if measured,
            # only for the error message, as the call reports what it was given; _finish's
            # _u is left to the applied() simulate calls after every command)
            nonlocal xi, first, fb, last
            if samples is None:
                z_r, h_r = map(float, reference(times[i]))
            else:
                z_r, h_r = samples[i]
            if first:
                first = False
            else:
                out = G.dot(array((*xi, *u_prev, h, z, th))).tolist()
                xi = out[:N]
                fb = (out[N], out[N + 1])
            F_tilde = lon_command(fb[0], h_r, h)
            tau_tilde = lat_command(fb[1], z_r, z)
            F = F_e + F_tilde
            tau = tau_e + tau_tilde
            if not (-lim < F < lim and -lim < tau < lim):  # also catches NaN
                self._diverged(times[i], (z, h, th, *velocities), F, tau)
            last = (z_r, h_r, F, tau)
            return rotor_forces(F, tau)

        # tau - tau_e is tau to the bit: a state-space controller refuses unequal rotor
        # masses, so its tau_e = (m_r - m_l) g d is 0.0 (applied() subtracts it all the same)
        def applied(i, u):
            nonlocal u_prev
            F, tau_tilde = force_torque(*u)
            F_tilde = F - F_e
            u_prev = (F_tilde, tau_tilde)
            if lon_applied is not None:
                lon_applied(F_tilde)
            if lat_applied is not None:
                lat_applied(tau_tilde)

        last_applied = None
        if not observer and lon_applied is None and lat_applied is None:
            # nothing reads the applied forces during the flight: remember the last ones,
            # for the state the controller is left in (_u, as applied() leaves it)
            def applied(i, u):  # noqa: F811
                nonlocal last_applied
                last_applied = u

        keys = (("z_r", 1), ("h_r", 1), ("F", 1), ("tau", 1), ("x_I", 2))
        if not observer:
            def log_row():
                return (*last, lon_integrator(), lat_integrator())
        elif not self._disturbance:
            keys += (("xhat", 6),)

            def log_row():
                h, hd, z, th, zd, thd = xi
                return (*last, lon_integrator(), lat_integrator(), z, h, th, zd, hd, thd)
        else:
            keys += (("xhat", 6), ("dhat", 2))

            def log_row():
                h, hd, d_lon, z, th, zd, thd, d_lat = xi
                return (*last, lon_integrator(), lat_integrator(), z, h, th, zd, hd, thd,
                        d_lon, d_lat)

        def close():
            lon_save()
            lat_save()
            if last_applied is not None:
                F, tau = force_torque(*last_applied)
                self._last, self._u = last, (F - F_e, tau)  # tau_e is 0.0, as in applied
            else:
                self._last, self._u = last, u_prev
            if observer:
                self._xi, self._first, self._fb = xi, first, fb

        return _Flight(observer_feedback if observer else state_feedback, applied, log_row,
                       keys, close)

    def batch(self, n: int):
        """Return a twin that flies ``n`` vehicles at once (for :func:`vtolbook.simulate_fleet`).

        The twin does this controller's arithmetic on arrays, one independent controller
        state per vehicle, from this controller's design.
        """
        return _StateSpaceBatch(self, n)

    @property
    def xhat(self) -> np.ndarray | None:
        """The current state estimate ``(z, h, theta, zdot, hdot, thetadot)``, or None."""
        return np.array(self.log()["xhat"]) if self._observer else None


class StateFeedback(_StateSpaceVTOL):
    r"""Full-state feedback on the VTOL's two linear loops (report §11-12, BYU F.11-F.12).

    The state is measured (``simulate`` without ``noise``). About hover,

    - altitude: ``F = F_e + F_tilde`` with ``F_tilde = -K_lon (h, hdot) + k_r,lon h_r``;
    - lateral: ``tau = tau_e + tau_tilde`` with
      ``tau_tilde = -K_lat (z, theta, zdot, thetadot) + k_r,lat z_r``;

    ``k_r`` from :func:`vtolbook.design.reference_gain` unless given. With ``ki_lon``
    (``ki_lat``) that loop has integral action instead of ``k_r``: ``x_I' = r - y``
    (trapezoidal rule), ``u = -K x - k_I x_I``, with ``[K, k_I]`` placed for
    :func:`vtolbook.design.augment_integrator`; its anti-windup is that of :class:`PID`
    (clamping by default), acting on the thrust and torque the rotors really delivered.

    Parameters
    ----------
    params : VTOLParams
        The design vehicle (equal rotor masses): linear models, hover thrust, mixer.
    K_lon : array_like, shape (1, 2)
        Gain on ``(h, hdot)``, N/m and N s/m.
    K_lat : array_like, shape (1, 4)
        Gain on ``(z, theta, zdot, thetadot)``.
    reference : callable or (float, float)
        ``reference(t) -> (z_r, h_r)`` in m, or a constant pair.
    kr_lon, kr_lat : float, optional
        Reference gains; computed from the design model when omitted.
    ki_lon, ki_lat : float, optional
        Integral gains ``k_I`` (the last entry of the gain placed for the augmented system).
    dt : float, optional
        Sample period, s.
    anti_windup : bool or str, optional
        Anti-windup of the integrators (see :class:`PID`).

    Raises
    ------
    ValueError
        For gains of the wrong shape, both ``kr`` and ``ki`` for one loop, a vehicle with
        unequal rotor masses, and, at run time, when given only the outputs
        ``(z, h, theta)``.

    Notes
    -----
    ``log()`` records ``z_r, h_r``, the commanded ``F`` (N) and ``tau`` (N m), and the
    integrators ``x_I = (lon, lat)`` (m s; zero for a loop without one).
    """

    def __init__(self, params: VTOLParams, K_lon, K_lat, reference, *, kr_lon=None,
                 kr_lat=None, ki_lon=None, ki_lat=None, dt: float = 0.01,
                 anti_windup: bool | str = True):
        super().__init__(params, K_lon, K_lat, reference, kr_lon=kr_lon, kr_lat=kr_lat,
                         ki_lon=ki_lon, ki_lat=ki_lat, dt=dt, anti_windup=anti_windup)

    def __call__(self, t: float, y) -> tuple[float, float]:
        """Return ``(f_l, f_r)`` (N) from the full state ``y`` (6,)."""
        if len(y) != 6:
            raise ValueError(
                f"StateFeedback needs the full state (z, h, theta, zdot, hdot, thetadot), but "
                f"was given {len(y)} values at t = {t:.3f} s: with simulate(..., noise=...) a "
                "controller sees only the outputs (z, h, theta); use ObserverFeedback"
            )
        z, h, th, zd, hd, thd = y.tolist() if type(y) is np.ndarray else map(float, y)
        z_r, h_r = self.reference(t)
        F_tilde = self.lon.command((h, hd), h_r, h)
        tau_tilde = self.lat.command((z, th, zd, thd), z_r, z)
        return self._finish(t, y, F_tilde, tau_tilde, z_r, h_r)


class ObserverFeedback(_StateSpaceVTOL):
    r"""Observer-based state feedback: measures only ``(z, h, theta)`` (report §13, BYU F.13).

    Each loop estimates its state with the continuous-time observer

    .. math:: \dot{\hat x} = A \hat x + B u + L (y - C \hat x)

    of :func:`vtolbook.design.observer_gain`, integrated exactly over each sample (one
    matrix exponential of ``A - L C``, computed once) with ``u`` the thrust or torque
    deviation the rotors really applied in the previous sample (``applied``) and ``y`` the
    newest measurement; it then feeds the estimate back as :class:`StateFeedback` feeds
    back the state. The integrators (``ki_*``) integrate the measured error ``r - y``. It
    reads only the first three entries of what it is given, so it flies with and without
    ``noise``.

    Parameters
    ----------
    params, K_lon, K_lat, reference, kr_lon, kr_lat, ki_lon, ki_lat, dt, anti_windup
        As for :class:`StateFeedback`.
    L_lon : array_like, shape (2, 1)
        Observer gain of the altitude loop (output ``h``).
    L_lat : array_like, shape (4, 2)
        Observer gain of the lateral loop (outputs ``z, theta``).
    xhat0 : array_like, shape (6,), optional
        Initial estimate ``(z, h, theta, zdot, hdot, thetadot)``; zero (hover at the origin)
        by default.

    Notes
    -----
    ``log()`` records ``xhat``, the estimate in the order of the full state, besides what
    :class:`StateFeedback` records.
    """

    _observer = True

    def __init__(self, params: VTOLParams, K_lon, K_lat, L_lon, L_lat, reference, *,
                 kr_lon=None, kr_lat=None, ki_lon=None, ki_lat=None, xhat0=None,
                 dt: float = 0.01, anti_windup: bool | str = True):
        super().__init__(params, K_lon, K_lat, reference, L_lon=L_lon, L_lat=L_lat,
                         kr_lon=kr_lon, kr_lat=kr_lat, ki_lon=ki_lon, ki_lat=ki_lat,
                         xhat0=xhat0, dt=dt, anti_windup=anti_windup)

    def __call__(self, t: float, y) -> tuple[float, float]:
        """Return ``(f_l, f_r)`` (N) from the measured outputs ``y[:3] = (z, h, theta)``."""
        z, h, th = y.tolist()[:3] if type(y) is np.ndarray else map(float, y[:3])
        z_r, h_r = self.reference(t)
        fb_lon, fb_lat = self._observe(h, z, th)
        F_tilde = self.lon.command_from(fb_lon, h_r, h)
        tau_tilde = self.lat.command_from(fb_lat, z_r, z)
        return self._finish(t, y, F_tilde, tau_tilde, z_r, h_r)


class DisturbanceObserverFeedback(ObserverFeedback):
    r"""Observer-based feedback that estimates and counters constant disturbances (§14, F.14).

    Each loop's observer carries one more state, a constant disturbance ``d`` entering as
    ``x' = A x + B u + E d`` (``d' = 0``), so ``L_lon`` is (3, 1) and ``L_lat`` (5, 2),
    placed by :func:`vtolbook.design.observer_gain` for the augmented pair
    ``([[A, E], [0, 0]], [C, 0])``. The control adds ``k_d dhat``, with ``k_d`` chosen so
    that the design model settles on the reference despite ``d`` (from the steady state
    ``A x + B u + E d = 0``, ``C_r x = r``):

    - an **input disturbance** (``E = B``, the default: a force added to ``F_tilde``, a
      torque added to ``tau``) gives ``k_d = -1``: the estimate is subtracted from the input
      and cancels ``d`` exactly;
    - a disturbance that does not enter through the input (``E_lat="wind"``: a force
      ``F_z`` on z, ``E = (0, 0, 1/M, 0)``, in N) cannot be subtracted at the input;
      ``k_d`` then shifts the state the loop holds (the vehicle tilts into the wind by
      ``theta = F_z / (M g)``), which removes the steady z error when the estimate is right.

    Parameters
    ----------
    params, K_lon, K_lat, reference, kr_lon, kr_lat, ki_lon, ki_lat, xhat0, dt, anti_windup
        As for :class:`ObserverFeedback`.
    L_lon : array_like, shape (3, 1)
        Gain of the augmented altitude observer (states ``h, hdot, d_lon``).
    L_lat : array_like, shape (5, 2)
        Gain of the augmented lateral observer (states ``z, theta, zdot, thetadot, d_lat``).
    E_lon : "input" or array_like of 2, optional
        Where the altitude disturbance enters; ``"input"`` (a force on ``F_tilde``, N) by
        default (a gust on h is the same).
    E_lat : "input", "wind" or array_like of 4, optional
        Where the lateral disturbance enters: ``"input"`` (a torque, N m; the default),
        ``"wind"`` (a force on z, N) or a column of 4 numbers.

    Notes
    -----
    ``log()`` adds ``dhat = (d_lon, d_lat)`` to what :class:`ObserverFeedback` records;
    :attr:`disturbance_gains` is ``(k_d,lon, k_d,lat)``.
    """

    _observer = True
    _disturbance = True

    def __init__(self, params: VTOLParams, K_lon, K_lat, L_lon, L_lat, reference, *,
                 E_lon=None, E_lat=None, kr_lon=None, kr_lat=None, ki_lon=None, ki_lat=None,
                 xhat0=None, dt: float = 0.01, anti_windup: bool | str = True):
        _StateSpaceVTOL.__init__(self, params, K_lon, K_lat, reference, L_lon=L_lon,
                                 L_lat=L_lat, kr_lon=kr_lon, kr_lat=kr_lat, ki_lon=ki_lon,
                                 ki_lat=ki_lat, E_lon=E_lon, E_lat=E_lat, xhat0=xhat0, dt=dt,
                                 anti_windup=anti_windup)

    @property
    def disturbance_gains(self) -> tuple[float, float]:
        """``(k_d,lon, k_d,lat)``: the input added per unit of estimated disturbance."""
        return self.lon.kd, self.lat.kd

    @property
    def dhat(self) -> np.ndarray:
        """The current disturbance estimates ``(d_lon, d_lat)``."""
        return np.array(self.log()["dhat"])


# ------------------------------------------------- fleets: the same controllers on arrays
# ``batch(n)`` returns a twin of a controller that flies n vehicles at once for
# :func:`vtolbook.dynamics.simulate_fleet`: the same arithmetic on arrays of shape (n,),
# one independent controller state per vehicle.
class _PIDBatch:
    """:class:`PID` on arrays: n independent PIDs with the same gains.

    The same operations as :meth:`PID.update` in the same order, element by element, with
    as few numpy calls as that allows (a slider panel flies a fleet on every move). Each
    sample makes new arrays for the values a log may keep (integrator, output); only
    fresh temporaries are changed in place.
    """

    def __init__(self, pid: PID, n: int, integrator: bool = True):
        self.kp, self.ki, self.kd = pid.kp, pid.ki, pid.kd
        # the integral of the error is needed for the output (ki != 0) or for a log
        self._integrates = integrator or self.ki != 0.0
        self.low, self.high, self.anti_windup = pid.low, pid.high, pid.anti_windup
        self._a1, self._a2, self._half_dt = pid._a1, pid._a2, pid._half_dt
        self._on_error = pid._on_error
        self._limited = self.low > -math.inf or self.high < math.inf
        self._unwinds = self.ki != 0.0 and self.anti_windup is not None
        self.n = n
        self.reset()

    def reset(self) -> None:
        zeros = self._zeros = np.zeros(self.n)
        self._first = True
        self._y_prev = self._e_prev = self._ydot = self._I = self._dI = self._u_unsat = zeros

    @property
    def integrator(self) -> np.ndarray:
        """The integral of the error (kept at 0 with ``ki == 0`` and ``integrator=False``)."""
        return self._I

    def update(self, reference, measurement) -> np.ndarray:
        y = measurement  # a float array: the twins hand columns of the fleet's outputs
        e = reference - y
        if self._on_error:
            y = -e
        if self._first:
            self._first = False
            self._ydot = self._dI = self._zeros
        else:
            # a zero gain's state is not needed (its term adds an exact zero): a PID
            # without kd keeps ydot = 0, one without ki and integrator=False keeps x_I = 0
            if self.kd != 0.0:
                # a1 ydot + a2 (y - y_prev)
                ydot = y - self._y_prev
                ydot *= self._a2
                ydot += self._a1 * self._ydot
                self._ydot = ydot
            if self._integrates:
                # (T_s / 2) (e + e_prev)
                dI = e + self._e_prev
                dI *= self._half_dt
                self._dI = dI
                self._I = self._I + dI
        self._y_prev, self._e_prev = y, e
        # kp e + ki x_I - kd ydot, the terms of zero gains left out
        if self.kp != 0.0:
            u = self.kp * e
            if self.ki != 0.0:
                u += self.ki * self._I
        else:
            u = self.ki * self._I
        if self.kd != 0.0:
            u -= self.kd * self._ydot
        self._u_unsat = u
        if self._limited:
            # both clips even where one limit is infinite (a no-op there, no shortcut);
            # maximum makes the new array that _u_unsat does not share
            u = np.maximum(u, self.low)
            np.minimum(u, self.high, out=u)
            self._unwind(u)
        return u

    def applied(self, u: np.ndarray) -> None:
        self._unwind(u)  # a float array: the twins hand back what the rotors applied

    def _unwind(self, u_applied: np.ndarray) -> None:
        if not self._unwinds:
            return
        excess = self._u_unsat - u_applied
        # no vehicle is beyond the tolerance 1e-9 (1 + |u|) >= 1e-9 (NaN goes on)
        if np.abs(excess).max() <= 1e-9:
            return
        active = np.abs(excess) > 1e-9 * (1.0 + np.abs(u_applied))
        if not active.any():
            return
        if self.anti_windup == "clamp":
            undo = active & (self.ki * self._dI * excess > 0.0)
            self._I = np.where(undo, self._I - self._dI, self._I)
            self._dI = np.where(undo, 0.0, self._dI)
        else:
            back = (u_applied - self.kp * self._e_prev + self.kd * self._ydot) / self.ki
            self._I = np.where(active, back, self._I)


def _reference_arrays(reference, t: float):
    z_r, h_r = reference(t)
    return float(z_r), float(h_r)


class _SLCBatch:
    """:class:`SuccessiveLoopClosure` on n vehicles at once."""

    def __init__(self, slc: SuccessiveLoopClosure, n: int):
        self.params, self.reference, self.dt = slc.params, slc.reference, slc.dt
        self.F_e, self.tau_e = slc.F_e, slc.tau_e
        self.altitude = _PIDBatch(slc.altitude, n)
        self.position = _PIDBatch(slc.position, n)
        self.pitch = _PIDBatch(slc.pitch, n, integrator=False)  # its x_I is not logged
        self.n = n
        self.reset()

    def reset(self) -> None:
        for pid in (self.altitude, self.position, self.pitch):
            pid.reset()
        zeros = np.zeros(self.n)
        self._last = (0.0, 0.0, zeros, zeros, zeros)

    def __call__(self, t, Y):
        z_r, h_r = _reference_arrays(self.reference, t)
        theta_r = self.position.update(z_r, Y[:, 0])
        F = self.F_e + self.altitude.update(h_r, Y[:, 1])
        tau = self.tau_e + self.pitch.update(theta_r, Y[:, 2])
        self._last = (z_r, h_r, theta_r, F, tau)
        return rotor_forces(F, tau, self.params)

    def applied(self, t, U) -> None:
        # only the altitude PID has anything to unwind (as SuccessiveLoopClosure)
        if self.altitude._unwinds:
            F, _ = force_torque(U[:, 0], U[:, 1], self.params)
            self.altitude.applied(F - self.F_e)

    def log(self) -> dict:
        z_r, h_r, theta_r, F, tau = self._last
        n = self.n
        return {"z_r": np.full(n, z_r), "h_r": np.full(n, h_r), "theta_r": theta_r, "F": F,
                "tau": tau, "x_I_h": self.altitude.integrator,
                "x_I_z": self.position.integrator}


class _StateSpaceBatch:
    """A state-space controller of this module on n vehicles at once."""

    def __init__(self, ctl: _StateSpaceVTOL, n: int):
        self.ctl, self.n = ctl, n
        self.params, self.reference, self.dt = ctl.params, ctl.reference, ctl.dt
        self.F_e, self.tau_e = ctl.F_e, ctl.tau_e
        self.K = {loop.key: np.array(loop.K) for loop in (ctl.lon, ctl.lat)}
        self.integ = {loop.key: None if loop.integ is None else _PIDBatch(loop.integ, n)
                      for loop in (ctl.lon, ctl.lat)}
        if ctl._observer:
            self._MT = ctl._M.T.copy()
            self._nl, self._N = ctl._nl, ctl._N
            # (xi_(k-1), F_tilde, tau_tilde, h, z, theta), one row per vehicle
            self._v = np.empty((n, ctl._N + 5))
        self.reset()

    def reset(self) -> None:
        n = self.n
        zeros = np.zeros(n)
        for integ in self.integ.values():
            if integ is not None:
                integ.reset()
        # every call writes its loops' commands (and integrator outputs) before applied
        # reads them, and applied sets the forces _u that the observer's next call reads
        self._u_cmd, self._u_I = {}, {}
        self._last = (0.0, 0.0, zeros + self.F_e, zeros + self.tau_e)
        if self.ctl._observer:
            self._xi = np.tile(self.ctl._xi0, (n, 1))
            self._first = True

    def _command(self, key, loop, x, r, y_tracked, dhat=None):
        u = x @ self.K[key]
        np.negative(u, out=u)
        integ = self.integ[key]
        if integ is None:
            u += loop.kr * r
        else:
            self._u_I[key] = integ.update(r, y_tracked)
            u += self._u_I[key]
        if dhat is not None and loop.kd:
            u += loop.kd * dhat
        self._u_cmd[key] = u
        return u

    def __call__(self, t, Y):
        ctl = self.ctl
        z_r, h_r = _reference_arrays(self.reference, t)
        z, h = Y[:, 0], Y[:, 1]
        if not ctl._observer:
            if Y.shape[1] != 6:
                raise ValueError("StateFeedback needs the full state (z, h, theta, zdot, hdot, "
                                 "thetadot) of each vehicle; use ObserverFeedback with noise")
            x_lon, x_lat, d_lon, d_lat = Y[:, [1, 4]], Y[:, [0, 2, 3, 5]], None, None
        else:
            if self._first:
                self._first = False
            else:
                v, N = self._v, self._N
                v[:, :N] = self._xi
                v[:, N] = self._u[0]
                v[:, N + 1] = self._u[1]
                v[:, N + 2] = h
                v[:, N + 3] = z
                v[:, N + 4] = Y[:, 2]
                self._xi = v @ self._MT
            xi, nl = self._xi, self._nl
            x_lon, x_lat = xi[:, :2], xi[:, nl:nl + 4]
            d_lon = xi[:, 2] if ctl._disturbance else None
            d_lat = xi[:, nl + 4] if ctl._disturbance else None
        F_t = self._command("lon", ctl.lon, x_lon, h_r, h, d_lon)
        tau_t = self._command("lat", ctl.lat, x_lat, z_r, z, d_lat)
        F, tau = self.F_e + F_t, self.tau_e + tau_t
        # a NaN fails the comparison, so this also catches NaN
        if not (np.abs(F).max() < _COMMAND_LIMIT and np.abs(tau).max() < _COMMAND_LIMIT):
            from vtolbook.dynamics import SimulationDiverged

            k = int(np.argmax(~((np.abs(F) < _COMMAND_LIMIT) & (np.abs(tau) < _COMMAND_LIMIT))))
            raise SimulationDiverged(f"{type(ctl).__name__} diverged on vehicle {k} at "
                                     f"t = {t:.3f} s (an unstable design?)", t=t, x=Y[k])
        self._last = (z_r, h_r, F, tau)
        return rotor_forces(F, tau, self.params)

    def applied(self, t, U) -> None:
        F, tau = force_torque(U[:, 0], U[:, 1], self.params)
        F_t, tau_t = F - self.F_e, tau - self.tau_e
        self._u = (F_t, tau_t)
        for key, u in (("lon", F_t), ("lat", tau_t)):
            integ = self.integ[key]
            if integ is not None:
                integ.applied(self._u_I[key] - (self._u_cmd[key] - u))

    def log(self) -> dict:
        z_r, h_r, F, tau = self._last
        n = self.n
        zeros = np.zeros(n)
        lon, lat = self.integ["lon"], self.integ["lat"]
        out = {"z_r": np.full(n, z_r), "h_r": np.full(n, h_r), "F": F, "tau": tau,
               "x_I": np.array((zeros if lon is None else lon.integrator,
                                zeros if lat is None else lat.integrator)).T}
        if self.ctl._observer:
            xi, nl = self._xi, self._nl
            out["xhat"] = xi[:, [nl, 0, nl + 1, nl + 2, 1, nl + 3]]
            if self.ctl._disturbance:
                out["dhat"] = xi[:, [2, nl + 4]]
        return out

