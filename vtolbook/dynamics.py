r"""The nonlinear planar-VTOL plant and a closed-loop simulator with a digital controller.

State ``x = (z, h, theta, zdot, hdot, thetadot)`` (m, m, rad, m/s, m/s, rad/s) and
input ``u = (f_l, f_r)`` (N), as fixed in DESIGN.md (repository root).

The equations are those of :mod:`vtolbook.mechanics` (tests hold the two
against each other), solved for the accelerations in closed form. With
``a = (m_l - m_r) d`` the mass matrix couples pitch to translation; eliminating
the translational accelerations gives

.. math::

    \ddot\theta = \frac{Q_\theta - (a/M)(\sin\theta\,Q_z - \cos\theta\,Q_h)}
                         {J - a^2/M},

with generalized forces ``Q_z = -F sin(theta) - mu zdot``, ``Q_h = F cos(theta)``,
``Q_theta = tau``; the translational accelerations follow from it. For
``m_l = m_r`` this is the report's equation (5). A disturbance ``(F_z, F_h, tau_d)``
(N, N, N m) adds to ``(Q_z, Q_h, Q_theta)``.

The controller contract of :func:`simulate`
-------------------------------------------
A controller is any callable ``control(t, y) -> (f_l, f_r)``, called once per sample.

- ``y`` is the true state ``x`` (6,) when ``simulate`` is called without ``noise``, and
  the measured outputs ``(z, h, theta)`` plus Gaussian noise, shape (3,), with
  ``noise=(sigma_z, sigma_h, sigma_theta)``. Output-feedback controllers read only
  ``y[:3]`` and accept either shape; full-state controllers refuse a 3-vector.
- Optional attributes, used when present:

  ``dt``
      the sample period the controller was designed for; ``simulate`` refuses to run it
      with another one (a dirty derivative or an observer tuned for another period is
      silently wrong).
  ``reset()``
      called once before the first sample, so a controller object can be flown again.
  ``applied(t, u)``
      called after each sample with the rotor forces ``u = (f_l, f_r)`` (a tuple of
      floats, N) actually applied after clipping to ``[0, f_max]``: anti-windup and
      observers need the real input, not the command.
  ``log()``
      called after ``applied`` at each sample; returns a dict of numbers or small arrays
      (estimates, integrator states, internal references), recorded in
      :attr:`SimResult.log` as arrays with one row per sample.

The controllers of :mod:`vtolbook.controllers` also have a private fast path,
``_flight`` (the same arithmetic on floats in closures, the reference evaluated for all
samples before the flight; see :class:`_ContractFlight`), which :func:`simulate` flies
instead of the calls above: the results are the same to the bit
(``tests/test_fast_paths.py`` flies every controller kind both ways), about twice as fast.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vtolbook.forces import force_torque
from vtolbook.params import VTOLParams
from vtolbook.signals import Signal, Stack

__all__ = [
    "STATE_NAMES",
    "INPUT_NAMES",
    "SimResult",
    "SimulationDiverged",
    "derivatives",
    "simulate",
    "simulate_fleet",
    "hover_state",
]

#: Names of the state components, in order.
STATE_NAMES = ("z", "h", "theta", "zdot", "hdot", "thetadot")
#: Names of the input components, in order (left rotor first).
INPUT_NAMES = ("f_l", "f_r")

#: A state component beyond this magnitude (m, rad, m/s, rad/s) counts as diverged.
DIVERGENCE_LIMIT = 1e6

#: :func:`simulate_fleet` flies fewer vehicles than this one at a time with :func:`simulate`
#: when the controller has a fast path: a batch step costs about as much as 20 single ones
#: whatever the number of vehicles (a 20 s fleet of one: 350 ms against 18 ms alone, load 10;
#: as fast as one flight per vehicle at 11 vehicles for the observers, 20 for the others).
FLEET_BATCH_MIN = 16


class SimulationDiverged(RuntimeError):
    """Raised when a simulated trajectory becomes NaN or leaves any plausible range.

    Attributes
    ----------
    t : float
        Time of the last sample before the divergence, s.
    x : ndarray
        State at that sample.
    """

    def __init__(self, message: str, t: float, x: np.ndarray):
        super().__init__(message)
        self.t = t
        self.x = x


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    x : ndarray, shape (n, 6)
        State at each sample, ``(z, h, theta, zdot, hdot, thetadot)``.
    u : ndarray, shape (n, 2)
        Rotor forces ``(f_l, f_r)`` applied from each sample to the next, after
        clipping to ``[0, f_max]``, N.
    r : ndarray, shape (n, k) or None
        Reference recorded at each sample, if a reference was given.
    params : VTOLParams
        The vehicle that was simulated.
    u_cmd : ndarray, shape (n, 2) or None
        Rotor forces the controller asked for, before clipping, N; where it differs
        from ``u`` the rotors saturated.
    y : ndarray, shape (n, 6) or (n, 3), or None
        What the controller received at each sample: the state (without noise; then the
        same array as ``x``) or the noisy measured outputs ``(z, h, theta)``.
    log : dict of str to ndarray
        What ``control.log()`` returned at each sample, one array per key with the
        samples along the first axis; empty if the controller has no ``log``.
    disturbance : ndarray, shape (n, 3), or None
        The disturbance ``(F_z, F_h, tau_d)`` (N, N, N m) acting from each sample to the
        next, if one was given.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    r: np.ndarray | None
    params: VTOLParams
    u_cmd: np.ndarray | None = None
    y: np.ndarray | None = None
    log: dict[str, np.ndarray] = field(default_factory=dict)
    disturbance: np.ndarray | None = None

    @property
    def saturated(self) -> np.ndarray | None:
        """Boolean array (n, 2): where each rotor's command was clipped (None if unknown)."""
        return None if self.u_cmd is None else self.u_cmd != self.u

    def state(self, name: str) -> np.ndarray:
        """Return one state component by name (e.g. ``"theta"``)."""
        try:
            return self.x[:, STATE_NAMES.index(name)]
        except ValueError:
            raise ValueError(f"unknown state {name!r}; states are {STATE_NAMES}") from None

    @property
    def force_torque(self) -> tuple[np.ndarray, np.ndarray]:
        """Total thrust ``F`` (N) and torque ``tau`` (N m) applied at each sample."""
        return force_torque(self.u[:, 0], self.u[:, 1], self.params)


class _Constants:
    """Numbers the equations of motion need, computed once per vehicle."""

    __slots__ = ("inv_M", "a", "a_over_M", "inv_Jeff", "mu", "d", "g")

    def __init__(self, p: VTOLParams):
        M = p.total_mass
        self.a = (p.ml - p.mr) * p.d  # kinetic-energy cross-term coefficient, kg m
        self.inv_M = 1.0 / M
        self.a_over_M = self.a / M
        self.inv_Jeff = 1.0 / p.inertia_about_cm  # J - a^2/M
        self.mu = p.mu
        self.d = p.d
        self.g = p.g


def _accelerations(s, c, zdot, thetadot, f_l, f_r, k: _Constants, dz, dh, dth):
    """Return ``(zddot, hddot, thetaddot)``; arithmetic only, so floats and arrays both work.

    ``s, c`` are ``sin(theta), cos(theta)``; ``dz, dh, dth`` the disturbance forces and
    torque added to the generalized forces (no defaults: every caller passes them, and a
    default no caller uses is one no test can check).
    """
    F = f_l + f_r
    Qz = -F * s - k.mu * zdot + dz
    Qh = F * c + dh
    Qtheta = k.d * (f_r - f_l) + dth
    thetaddot = (Qtheta - k.a_over_M * (s * Qz - c * Qh)) * k.inv_Jeff
    w2 = thetadot * thetadot
    zddot = (Qz - k.a * (c * w2 + s * thetaddot)) * k.inv_M
    hddot = (Qh - k.a * (s * w2 - c * thetaddot)) * k.inv_M - k.g
    return zddot, hddot, thetaddot


def _rk4_stepper(k: _Constants, dt: float):
    """Return ``step(z, h, th, zd, hd, thd, F, Q_theta, dz, dh)``: one RK4 step on floats.

    :func:`_rk4_stepper_balanced` for equal rotor masses, else :func:`_rk4_stepper_general`.
    """
    if k.a == 0.0:
        return _rk4_stepper_balanced(k, dt)
    return _rk4_stepper_general(k, dt)


def _rk4_stepper_general(k: _Constants, dt: float):
    """Return ``step(z, h, th, zd, hd, thd, F, Q_theta, dz, dh)``: one RK4 step on floats.

    One classical fourth-order Runge-Kutta step of length ``dt`` with the forces held
    (zero-order hold), written out for one vehicle with its constants bound as locals: the
    four stages are the arithmetic of :func:`_accelerations` in the same order (so the
    results are identical to the last bit), with the step-constant ``F = f_l + f_r`` and
    ``Q_theta = d (f_r - f_l) + tau_d`` computed once per step by the caller. The positions
    do not enter the right-hand side. Returns the new state as a tuple of six floats.
    """
    mu, a, a_over_M, inv_Jeff, inv_M, g = k.mu, k.a, k.a_over_M, k.inv_Jeff, k.inv_M, k.g
    half, sixth = 0.5 * dt, dt / 6.0
    sin, cos = math.sin, math.cos

    def step(z, h, th, zd, hd, thd, F, Qth, dz, dh):
        nF = -F  # (-F) s is what -F * s computes
        # stage 1, at the state
        s, c = sin(th), cos(th)
        Qz = nF * s - mu * zd + dz
        Qh = F * c + dh
        t1 = (Qth - a_over_M * (s * Qz - c * Qh)) * inv_Jeff
        w2 = thd * thd
        z1 = (Qz - a * (c * w2 + s * t1)) * inv_M
        h1 = (Qh - a * (s * w2 - c * t1)) * inv_M - g
        # stage 2, half a step along stage 1
        th2, zd2, hd2, thd2 = th + half * thd, zd + half * z1, hd + half * h1, thd + half * t1
        s, c = sin(th2), cos(th2)
        Qz = nF * s - mu * zd2 + dz
        Qh = F * c + dh
        t2 = (Qth - a_over_M * (s * Qz - c * Qh)) * inv_Jeff
        w2 = thd2 * thd2
        z2 = (Qz - a * (c * w2 + s * t2)) * inv_M
        h2 = (Qh - a * (s * w2 - c * t2)) * inv_M - g
        # stage 3, half a step along stage 2
        th3, zd3, hd3, thd3 = th + half * thd2, zd + half * z2, hd + half * h2, thd + half * t2
        s, c = sin(th3), cos(th3)
        Qz = nF * s - mu * zd3 + dz
        Qh = F * c + dh
        t3 = (Qth - a_over_M * (s * Qz - c * Qh)) * inv_Jeff
        w2 = thd3 * thd3
        z3 = (Qz - a * (c * w2 + s * t3)) * inv_M
        h3 = (Qh - a * (s * w2 - c * t3)) * inv_M - g
        # stage 4, a whole step along stage 3
        th4, zd4, hd4, thd4 = th + dt * thd3, zd + dt * z3, hd + dt * h3, thd + dt * t3
        s, c = sin(th4), cos(th4)
        Qz = nF * s - mu * zd4 + dz
        Qh = F * c + dh
        t4 = (Qth - a_over_M * (s * Qz - c * Qh)) * inv_Jeff
        w2 = thd4 * thd4
        z4 = (Qz - a * (c * w2 + s * t4)) * inv_M
        h4 = (Qh - a * (s * w2 - c * t4)) * inv_M - g
        return (z + sixth * (zd + 2.0 * (zd2 + zd3) + zd4),
                h + sixth * (hd + 2.0 * (hd2 + hd3) + hd4),
                th + sixth * (thd + 2.0 * (thd2 + thd3) + thd4),
                zd + sixth * (z1 + 2.0 * (z2 + z3) + z4),
                hd + sixth * (h1 + 2.0 * (h2 + h3) + h4),
                thd + sixth * (t1 + 2.0 * (t2 + t3) + t4))

    return step


def _rk4_stepper_balanced(k: _Constants, dt: float):
    """:func:`_rk4_stepper_general` for a vehicle with equal rotor masses (``a = 0``).

    Without the cross term the pitch does not couple to translation: ``thetaddot =
    Q_theta / J`` is the same at all four stages, and ``zddot = Q_z / M``, ``hddot = Q_h /
    M - g``. The operations left are those of the general step in the same order, so the
    numbers equal its numbers (its terms ``a * (...)`` are exact zeros, which can change
    only the sign of an exact zero); only the plant's divergence may show as infinite here
    where it shows as NaN there, and both count as diverged at the same step.
    """
    mu, inv_Jeff, inv_M, g = k.mu, k.inv_Jeff, k.inv_M, k.g
    half, sixth = 0.5 * dt, dt / 6.0
    sin, cos = math.sin, math.cos

    def step(z, h, th, zd, hd, thd, F, Qth, dz, dh):
        nF = -F  # (-F) s is what -F * s computes
        thdd = Qth * inv_Jeff  # every stage's pitch acceleration
        thd2 = thd + half * thdd  # (stage 3's pitch rate is the same)
        thd4 = thd + dt * thdd
        s, c = sin(th), cos(th)
        z1 = (nF * s - mu * zd + dz) * inv_M
        h1 = (F * c + dh) * inv_M - g
        zd2, hd2 = zd + half * z1, hd + half * h1
        th2 = th + half * thd
        s, c = sin(th2), cos(th2)
        z2 = (nF * s - mu * zd2 + dz) * inv_M
        h2 = (F * c + dh) * inv_M - g
        zd3, hd3 = zd + half * z2, hd + half * h2
        th3 = th + half * thd2
        s, c = sin(th3), cos(th3)
        z3 = (nF * s - mu * zd3 + dz) * inv_M
        h3 = (F * c + dh) * inv_M - g
        zd4, hd4 = zd + dt * z3, hd + dt * h3
        th4 = th + dt * thd2
        s, c = sin(th4), cos(th4)
        z4 = (nF * s - mu * zd4 + dz) * inv_M
        h4 = (F * c + dh) * inv_M - g
        return (z + sixth * (zd + 2.0 * (zd2 + zd3) + zd4),
                h + sixth * (hd + 2.0 * (hd2 + hd3) + hd4),
                th + sixth * (thd + 2.0 * (thd2 + thd2) + thd4),
                zd + sixth * (z1 + 2.0 * (z2 + z3) + z4),
                hd + sixth * (h1 + 2.0 * (h2 + h3) + h4),
                thd + sixth * (thdd + 2.0 * (thdd + thdd) + thdd))

    return step


def derivatives(x, u, params: VTOLParams, disturbance=None) -> np.ndarray:
    """Return the state derivative of the nonlinear plant.

    Parameters
    ----------
    x : array_like, shape (6,) or (n, 6)
        State ``(z, h, theta, zdot, hdot, thetadot)``.
    u : array_like, shape (2,) or (n, 2)
        Rotor forces ``(f_l, f_r)``, N. Not clipped here: the plant obeys any
        force; the limits belong to the rotors, see :func:`simulate`.
    params : VTOLParams
        The vehicle.
    disturbance : array_like, shape (3,) or (n, 3), optional
        Forces and torque ``(F_z, F_h, tau_d)`` (N, N, N m) added to the generalized
        forces: wind on z, a gust on h, a torque.

    Returns
    -------
    ndarray, same shape as ``x``
        ``dx/dt``.

    Raises
    ------
    ValueError
        If ``x``, ``u`` or ``disturbance`` has the wrong trailing dimension.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape[-1:] != (6,):
        raise ValueError(f"state x must have 6 components (z, h, theta, zdot, hdot, thetadot), "
                         f"got shape {x.shape}")
    if u.shape[-1:] != (2,):
        raise ValueError(f"input u must have 2 components (f_l, f_r), got shape {u.shape}")
    if disturbance is None:
        dz = dh = dth = 0.0
    else:
        d = np.asarray(disturbance, dtype=float)
        if d.shape[-1:] != (3,):
            raise ValueError(f"disturbance must have 3 components (F_z, F_h, tau_d), got "
                             f"shape {d.shape}")
        dz, dh, dth = d[..., 0], d[..., 1], d[..., 2]
    k = _Constants(params)
    theta = x[..., 2]
    acc = _accelerations(np.sin(theta), np.cos(theta), x[..., 3], x[..., 5],
                         u[..., 0], u[..., 1], k, dz, dh, dth)
    return np.stack(np.broadcast_arrays(x[..., 3], x[..., 4], x[..., 5], *acc), axis=-1)


def hover_state(z: float = 0.0, h: float = 0.0) -> np.ndarray:
    """Return the hover state at position ``(z, h)`` (level, at rest)."""
    return np.array([z, h, 0.0, 0.0, 0.0, 0.0])


def _check_time(t_final, dt):
    for name, value in (("t_final", t_final), ("dt", dt)):
        number = isinstance(value, int | float | np.floating)
        if not (number and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    if dt > t_final:
        raise ValueError(f"dt = {dt} s is longer than t_final = {t_final} s")


def simulate(
    params: VTOLParams,
    control: Callable[[float, np.ndarray], object],
    t_final: float,
    *,
    x0=None,
    dt: float = 0.01,
    reference: Callable[[float], object] | None = None,
    disturbance=None,
    noise=None,
    rng: np.random.Generator | int | None = None,
    log: bool = True,
) -> SimResult:
    """Simulate the nonlinear VTOL with a digital controller in the loop.

    At each sample ``t_k = k dt`` the controller is called once with the state (or,
    with ``noise``, the measured outputs); its rotor forces are clipped to
    ``[0, f_max]`` and held until the next sample, while the plant is integrated with one
    fixed fourth-order Runge-Kutta step. The controller contract (``dt``, ``reset``,
    ``applied``, ``log``) is described in the module docstring.

    Parameters
    ----------
    params : VTOLParams
        The vehicle that flies (it may differ from the one the controller was designed
        for, e.g. ``design_params.perturbed(0.2)``).
    control : callable
        ``control(t, y) -> (f_l, f_r)``: time in s, the state (6,) or the measured
        outputs (3,); returns the two rotor forces in N.
    t_final : float
        Length of the simulation, s.
    x0 : array_like, shape (6,), optional
        Initial state; hover at the origin by default.
    dt : float, optional
        Sample period of the controller and step of the integrator, s.
    reference : callable, optional
        ``reference(t)`` -> scalar or vector; recorded in :attr:`SimResult.r`
        for plotting (the controller is responsible for using it).
    disturbance : array_like of 3 floats, or callable, optional
        ``(F_z, F_h, tau_d)`` (N, N, N m) added to the plant's generalized forces (a wind
        force on z, a gust on h, a torque), constant or ``disturbance(t) -> (F_z, F_h,
        tau_d)``; a callable is evaluated at each sample and held over the step, like the
        input. A :func:`vtolbook.signals.stack` of three signals is sampled once for the
        whole flight instead: the same values, in less time (chapter 12's 20 s flight: 17.1
        ms against 19.8 ms).
    noise : array_like of 3 floats, optional
        Standard deviations ``(sigma_z, sigma_h, sigma_theta)`` (m, m, rad) of white
        Gaussian sensor noise. When given, the controller receives
        ``y = (z, h, theta) + noise`` (3,) instead of the state.
    rng : numpy.random.Generator or int, optional
        Source of the noise, or a seed for :func:`numpy.random.default_rng`. The default
        is seed 0, so a run with noise gives the same figure every time; pass different
        seeds for different noise.
    log : bool, optional
        Record ``control.log()`` at each sample (the default); ``False`` skips it, which
        makes a flight of a logging controller about 15 % faster (a slider panel that
        plots only states and rotor forces does not need it).

    Returns
    -------
    SimResult

    Raises
    ------
    ValueError
        For a bad time span, initial state, disturbance or noise level, a controller whose
        ``dt`` differs from ``dt``, or a controller output that is not two finite numbers.
    SimulationDiverged
        If a component of the state becomes NaN or infinite or reaches
        ``DIVERGENCE_LIMIT`` (1e6) in magnitude; the message says at what time.
    """
    _check_time(t_final, dt)
    x = _initial_state(x0)
    _check_controller_dt(control, dt)

    n = int(round(t_final / dt)) + 1
    t = np.arange(n) * dt
    times = t.tolist()
    X: list[tuple] = []  # rows collected as tuples, converted once at the end
    U: list[tuple] = []
    U_cmd: list[tuple] = []
    sigma = _check_triple("noise", noise, nonnegative=True) if noise is not None else None
    noise_rows = None
    if sigma is not None:
        # default_rng returns a Generator as it is
        gen = np.random.default_rng(0 if rng is None else rng)
        noise_values = gen.standard_normal((n, 3)) * np.asarray(sigma)
        noise_rows = noise_values.tolist()
    dist_fn = None
    D: list[tuple] | np.ndarray | None = None
    dist_rows = None  # a disturbance sampled before the flight
    dz = dh = dth = 0.0
    if callable(disturbance):
        D = _disturbance_samples(disturbance, t)
        if D is None:
            dist_fn, D = disturbance, []
        else:
            dist_rows = D.tolist()
    elif disturbance is not None:
        dz, dh, dth = _check_triple("disturbance", disturbance)
    # a reference signal of vtolbook.signals is evaluated on all samples at once afterwards
    ref_each_sample = reference is not None and not isinstance(reference, Signal | Stack)
    R_rows: list = []

    reset = getattr(control, "reset", None)
    if callable(reset):
        reset()
    # vtolbook's controllers fly a float fast path of themselves; any other controller is
    # called as the contract says (the two give the same numbers: tests/test_fast_paths.py)
    fast = getattr(control, "_flight", None)
    flight = fast(times, noise_rows is None, log) if fast is not None else None
    if flight is None:
        flight = _ContractFlight(control, times)
    command, applied = flight.command, flight.applied
    log_row = flight.log_row if log else None  # None: nothing to log
    outputs_only = noise_rows is not None or flight.reads_outputs_only
    rows: list = []
    X_append, U_append, U_cmd_append = X.append, U.append, U_cmd.append

    k = _Constants(params)
    d_arm = k.d
    step = _rk4_stepper(k, dt)
    f_max = params.f_max
    lim, inf = DIVERGENCE_LIMIT, math.inf

    z, h, th, zd, hd, thd = (float(v) for v in x)
    try:
        for i in range(n):
            X_append((z, h, th, zd, hd, thd))
            if noise_rows is not None:
                nz, nh, nth = noise_rows[i]
                cmd = command(i, z + nz, h + nh, th + nth)
            elif outputs_only:
                cmd = command(i, z, h, th)
            else:
                cmd = command(i, z, h, th, zd, hd, thd)
            f_l, f_r = cmd
            if not (-inf < f_l < inf and -inf < f_r < inf):  # also catches NaN
                raise ValueError(f"the controller returned non-finite rotor forces ({f_l}, "
                                 f"{f_r}) at t = {times[i]:.3f} s")
            U_cmd_append(cmd)
            # the rotors saturate: each force in [0, f_max]
            f_l = 0.0 if f_l < 0.0 else (f_max if f_l > f_max else f_l)
            f_r = 0.0 if f_r < 0.0 else (f_max if f_r > f_max else f_r)
            u = (f_l, f_r)
            U_append(u)
            if applied is not None:
                applied(i, u)
            if log_row is not None:
                rows.append(log_row())
            if ref_each_sample:
                R_rows.append(reference(times[i]))
            if dist_rows is not None:
                dz, dh, dth = dist_rows[i]
            elif dist_fn is not None:
                dz, dh, dth = _disturbance_at(dist_fn, times[i])
                D.append((dz, dh, dth))
            if i == n - 1:
                break
            # one RK4 step with the input held (zero-order hold)
            try:
                z, h, th, zd, hd, thd = step(z, h, th, zd, hd, thd, f_l + f_r,
                                             d_arm * (f_r - f_l) + dth, dz, dh)
            except (ValueError, OverflowError):
                # math.sin/cos of an infinite pitch inside a stage: the state has diverged
                z = math.nan
            # a NaN fails every comparison, so this also catches NaN
            if not (-lim < z < lim and -lim < h < lim and -lim < th < lim
                    and -lim < zd < lim and -lim < hd < lim and -lim < thd < lim):
                ti = times[i]
                last_state = np.array(X[-1])
                error = SimulationDiverged(
                    f"simulation diverged between t = {ti:.3f} s and t = {ti + dt:.3f} s: the "
                    f"state became NaN or exceeded {lim:g} (m, rad, m/s or rad/s); last finite "
                    f"state {np.array2string(last_state, precision=3)}. Check the "
                    "controller's gains and signs.",
                    t=ti, x=last_state,
                )
                error._in_plant = True  # for simulate_fleet's report (not the controller's)
                raise error
    finally:
        flight.close()
    X_arr = _rows_array(X, 6)
    Y = X_arr if noise_rows is None else X_arr[:, :3] + noise_values
    if reference is None:
        R = None
    else:
        R = np.asarray(reference(t) if not ref_each_sample else R_rows, dtype=float)
        R = R.reshape(n, R.size // n)  # a row per sample (a scalar reference: one column)
    if dist_fn is not None:
        D = np.array(D)
    elif disturbance is not None and D is None:
        D = np.tile((dz, dh, dth), (n, 1))
    return SimResult(t=t, x=X_arr, u=_rows_array(U, 2), r=R, params=params,
                     u_cmd=_rows_array(U_cmd, 2), y=Y,
                     log=flight.log_arrays(rows) if log else {}, disturbance=D)


def _rows_array(rows: list[tuple], width: int) -> np.ndarray:
    """Return ``numpy.array(rows)`` for rows of ``width`` floats, in half the time.

    (A ``count`` for :func:`numpy.fromiter` saves nothing measurable: 447 against 451 us
    of CPU for a 20 s flight's 2001 states.)
    """
    flat = np.fromiter(itertools.chain.from_iterable(rows), dtype=float)
    return flat.reshape(len(rows), width)


#: What :meth:`_ContractFlight.log_row` compares the first sample's log with: no object
#: ``control.log()`` can return (None is the first entry of a broken ``log``).
_NOTHING_LOGGED = object()


class _ContractFlight:
    """Any controller flown by :func:`simulate` as its contract says (module docstring).

    The interface of the controllers' fast paths (``control._flight(times, state_measured,
    log)``, which returns an object like this one, or None to be flown by this one):

    ``command(i, z, h, theta[, zdot, hdot, thetadot])``
        the rotor command at sample ``i`` (time ``times[i]``) from the measured values,
        a tuple of two floats; called with the outputs only when ``reads_outputs_only``
        or with noise;
    ``applied(i, u)``
        the clipped rotor forces ``u = (f_l, f_r)`` of sample ``i`` (or ``applied`` is None);
    ``log_row()``
        this sample's log, after ``applied``; ``log_arrays(rows)`` turns the rows into
        :attr:`SimResult.log`;
    ``close()``
        called once after the flight, also when it fails (a fast path hands its state back
        to the controller object here).
    """

    reads_outputs_only = False

    def __init__(self, control, times: list[float]):
        # (simulate calls log_row and log_arrays only when it logs)
        self.control, self.times = control, times
        hook = getattr(control, "applied", None)
        self.applied = None if hook is None else self._applied
        self._hook = hook
        self._log = getattr(control, "log", None)
        self._entry = _NOTHING_LOGGED
        if self._log is None:
            self.log_row = None

    def command(self, i: int, *y: float) -> tuple[float, float]:
        return _rotor_command(self.control, self.times[i], np.array(y))

    def _applied(self, i: int, u: tuple[float, float]) -> None:
        self._hook(self.times[i], u)

    def log_row(self) -> dict:
        last, entry = self._entry, self._log()
        if entry is last:
            raise ValueError("control.log() returned the same dict object twice; it must "
                             "return a new dict at every sample")
        self._entry = entry
        return entry

    def log_arrays(self, rows: list) -> dict[str, np.ndarray]:
        return _log_arrays(rows, self.times)  # no rows without a log: {}

    def close(self) -> None:
        pass


def _log_arrays(entries: list[dict], times: list[float]) -> dict[str, np.ndarray]:
    """Turn the per-sample dicts of ``control.log()`` into one array per key."""
    if not entries:
        return {}
    first = entries[0]
    if not isinstance(first, dict):
        raise ValueError(f"control.log() must return a dict, got {first!r}")
    keys = first.keys()
    try:
        return {key: np.array([entry[key] for entry in entries], dtype=float) for key in keys}
    except (KeyError, TypeError, ValueError):
        pass
    for i, entry in enumerate(entries):  # find the offending sample (entry i at times[i])
        if not isinstance(entry, dict) or entry.keys() != keys:
            raise ValueError(
                f"control.log() must return a dict with the same keys at every sample; at "
                f"t = {times[i]:.3f} s it returned {entry!r}, expected keys {tuple(keys)}"
            )
    raise ValueError("control.log() returned values that do not stack into arrays (each key "
                     "needs numbers of the same shape at every sample)")


def _initial_state(x0) -> np.ndarray:
    """Return ``x0`` as 6 finite floats (hover at the origin for None), or raise naming it."""
    if x0 is None:
        return hover_state()
    try:
        x = np.array(x0, dtype=float).ravel()  # a (6, 1) column too
    except (TypeError, ValueError):  # not numbers (complex ones included)
        x = None
    if x is None or x.shape != (6,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be 6 finite numbers (z, h, theta, zdot, hdot, thetadot), "
                         f"got {x0!r}")
    return x


def _check_controller_dt(control, dt: float) -> None:
    """Refuse a controller built for another sample period."""
    ctl_dt = getattr(control, "dt", None)
    # math.isclose's defaults: equal to a relative 1e-9 (rounding), no absolute tolerance
    if ctl_dt is not None and not math.isclose(ctl_dt, dt):
        raise ValueError(
            f"the controller was built for a sample period dt = {ctl_dt} s, but simulate runs "
            f"with dt = {dt} s; build it with dt={dt} or call simulate(..., dt={ctl_dt})"
        )


def _check_triple(name: str, value, nonnegative: bool = False) -> tuple[float, float, float]:
    """Return three finite floats (non-negative if asked), or raise naming ``name``."""
    what = {"noise": "(sigma_z, sigma_h, sigma_theta) in (m, m, rad)",
            "disturbance": "(F_z, F_h, tau_d) in (N, N, N m)"}[name]
    try:
        a, b, c = (float(v) for v in np.asarray(value, dtype=float).ravel())
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers {what}, got {value!r}") from None
    values = (a, b, c)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if nonnegative and min(values) < 0:
        raise ValueError(f"{name} standard deviations must be >= 0, got {value!r}")
    return values


def _disturbance_samples(disturbance, t: np.ndarray) -> np.ndarray | None:
    """Return ``disturbance`` at the times ``t`` as an ``(n, 3)`` array, or None.

    A :func:`vtolbook.signals.stack` of three signals is sampled once for the whole flight,
    each value to the bit what its call gives at that time (``Stack._samples``), so the flight
    reads a row per sample instead of calling it. Anything else, and a stack whose samples
    are not all finite (the per-sample path reports the first such sample), gives None:
    the caller then calls the disturbance at each sample (:func:`_disturbance_at`).
    """
    if not (isinstance(disturbance, Stack) and len(disturbance) == 3):
        return None
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is found below
        samples = disturbance._samples(t)
    return samples if np.isfinite(samples).all() else None


def _disturbance_at(fn, t: float) -> tuple[float, float, float]:
    out = fn(t)
    try:
        dz, dh, dth = out
        dz, dh, dth = float(dz), float(dh), float(dth)
    except (TypeError, ValueError):
        raise ValueError(
            f"disturbance(t) must return three numbers (F_z, F_h, tau_d) in (N, N, N m); at "
            f"t = {t:.3f} s it returned {out!r}"
        ) from None
    if not (math.isfinite(dz) and math.isfinite(dh) and math.isfinite(dth)):
        raise ValueError(f"disturbance(t) returned non-finite values {out!r} at t = {t:.3f} s")
    return dz, dh, dth


def _rotor_command(control, t, x):
    """Call the controller and return its output as a pair of floats.

    (:func:`simulate` refuses non-finite ones, from any controller.)
    """
    out = control(t, x)
    try:
        f_l, f_r = out
        return (float(f_l), float(f_r))
    except (TypeError, ValueError):
        raise ValueError(
            f"the controller must return two rotor forces (f_l, f_r) in N; at t = {t:.3f} s it "
            f"returned {out!r}"
        ) from None


def simulate_fleet(
    vehicles,
    control,
    t_final: float,
    *,
    x0=None,
    dt: float = 0.01,
    reference: Callable[[float], object] | None = None,
    disturbance=None,
    noise=None,
    rng: np.random.Generator | int | None = None,
    log: bool = True,
) -> list[SimResult]:
    """Fly one controller design on many vehicles; return one :class:`SimResult` each.

    Each vehicle gets its own copy of the controller's state, as if :func:`simulate` were
    called once per vehicle. A controller with a ``batch(n)`` method (every controller of
    :mod:`vtolbook.controllers`) is flown on all vehicles at once, its arithmetic and the
    plant's RK4 step vectorized over the vehicles; the results equal those of
    :func:`simulate` to rounding. A batch step costs about as much as 20 single ones,
    however many vehicles fly, so a fleet of fewer than ``FLEET_BATCH_MIN`` (16) vehicles
    with a controller of :mod:`vtolbook.controllers` is flown by :func:`simulate` one
    vehicle at a time, which gives its runs exactly; so is any controller without
    ``batch``.

    Parameters
    ----------
    vehicles : sequence of VTOLParams
        The vehicles, e.g. ``[params.perturbed(0.2, rng=k) for k in range(50)]``.
    control : callable
        The controller, as for :func:`simulate` (its design vehicle is its own business).
    t_final, dt, reference, disturbance : optional
        As for :func:`simulate`; the same for every vehicle.
    x0 : array_like, shape (6,) or (n, 6), optional
        Initial state of every vehicle, or one row per vehicle.
    noise : array_like of 3 floats, optional
        Sensor noise as for :func:`simulate`; each vehicle gets its own noise.
    log : bool, optional
        As for :func:`simulate`.
    rng : numpy.random.Generator or int, optional
        Source of the noise; seed 0 by default. Vehicle ``k`` gets the noise
        ``simulate(..., rng=numpy.random.default_rng(seed).spawn(n)[k])`` would get on the
        per-vehicle path, so both paths give the same runs for the same seed.

    Returns
    -------
    list of SimResult
        One per vehicle, in order.

    Raises
    ------
    ValueError
        As :func:`simulate`, and for an empty fleet or ``x0`` of the wrong shape.
    SimulationDiverged
        If any vehicle diverges; the message names the vehicle's index and the time (the
        first vehicle to diverge, the lowest index among those diverging at one sample).
    """
    vehicles = list(vehicles)
    if not vehicles or not all(isinstance(v, VTOLParams) for v in vehicles):
        raise ValueError("vehicles must be a non-empty sequence of VTOLParams")
    n_v = len(vehicles)
    X0 = np.zeros((n_v, 6)) if x0 is None else np.array(x0, dtype=float)
    if X0.shape == (6,):
        X0 = np.tile(X0, (n_v, 1))
    if X0.shape != (n_v, 6) or not np.all(np.isfinite(X0)):
        raise ValueError(f"x0 must be 6 finite numbers or one row of 6 per vehicle, shape "
                         f"({n_v}, 6); got shape {np.shape(x0)}")
    sigma = _check_triple("noise", noise, nonnegative=True) if noise is not None else None
    gens = None
    if sigma is not None:
        base = np.random.default_rng(0 if rng is None else rng)  # a Generator is kept as is
        gens = base.spawn(n_v)
    batch = getattr(control, "batch", None)
    fast = getattr(control, "_flight", None) is not None
    if batch is None or (fast and n_v < FLEET_BATCH_MIN):
        return _fly_each(vehicles, control, t_final, X0, gens, dt=dt, reference=reference,
                         disturbance=disturbance, noise=noise, log=log)

    _check_time(t_final, dt)
    _check_controller_dt(control, dt)
    ctl = batch(n_v)
    n = int(round(t_final / dt)) + 1
    t = np.arange(n) * dt
    times = t.tolist()
    noise_values = None
    if gens is not None:
        noise_values = np.stack([g.standard_normal((n, 3)) for g in gens], axis=1) * sigma
    dist_fn = disturbance if callable(disturbance) else None
    D = np.empty((n, 3)) if dist_fn is not None else None
    dz = dh = dth = 0.0
    if disturbance is not None and dist_fn is None:
        dz, dh, dth = _check_triple("disturbance", disturbance)

    ctl.reset()
    applied = getattr(ctl, "applied", None)
    log_fn = getattr(ctl, "log", None) if log else None
    entries: list[dict] = []

    constants = [_Constants(v) for v in vehicles]
    k = _Constants.__new__(_Constants)  # the same constants, one array entry per vehicle
    for name in _Constants.__slots__:
        setattr(k, name, np.array([getattr(c, name) for c in constants]))
    step = _FleetRK4(k, n_v, dt)
    d_arm = k.d
    f_max = np.array([v.f_max for v in vehicles])
    lim = DIVERGENCE_LIMIT

    # everything recorded is preallocated: one (n_v, 6) or (n_v, 2) block per sample
    X = np.empty((n, n_v, 6))
    U = np.empty((n, n_v, 2))
    U_cmd = np.empty((n, n_v, 2))
    Y = None if noise_values is None else np.empty((n, n_v, 3))
    S = X0.T.copy()  # the state, one row per component: (6, n_v)
    Ft, Qth = np.empty(n_v), np.empty(n_v)
    for i in range(n):
        Xi = X[i]
        Xi[...] = S.T
        ti = times[i]
        # a NaN fails the comparison, so this also catches NaN
        if i > 0 and not np.abs(S).max() < lim:
            k = int(np.argmax(~(np.abs(Xi) < lim).all(axis=1)))
            raise _vehicle_diverged(k, times[i - 1], ti, X[i - 1][k].copy())
        if Y is None:
            y = Xi  # the batch controllers of vtolbook.controllers only read it
        else:
            y = Y[i]
            np.add(Xi[:, :3], noise_values[i], out=y)
        f_l, f_r = ctl(ti, y)
        Ucmd_i, U_i = U_cmd[i], U[i]
        Ucmd_i[:, 0] = f_l
        Ucmd_i[:, 1] = f_r
        if not np.isfinite(Ucmd_i).all():
            raise ValueError(f"the controller returned non-finite rotor forces at "
                             f"t = {ti:.3f} s")
        # the rotors saturate: each force in [0, f_max]
        np.maximum(Ucmd_i, 0.0, out=U_i)
        np.minimum(U_i, f_max[:, None], out=U_i)
        if applied is not None:
            applied(ti, U_i)
        if log_fn is not None:
            entries.append(log_fn())
        if dist_fn is not None:
            dz, dh, dth = _disturbance_at(dist_fn, ti)
            D[i] = (dz, dh, dth)
        if i == n - 1:
            break
        f_l, f_r = U_i[:, 0], U_i[:, 1]
        np.add(f_l, f_r, out=Ft)
        np.subtract(f_r, f_l, out=Qth)
        Qth *= d_arm
        Qth += dth  # as simulate: d (f_r - f_l) + tau_d
        step(S, Ft, Qth, dz, dh)
    if reference is None:
        R = None
    else:
        R = np.asarray(reference(t) if isinstance(reference, Signal | Stack)
                       else [reference(ti) for ti in times], dtype=float).reshape(n, -1)
    if D is None and disturbance is not None:
        D = np.tile((dz, dh, dth), (n, 1))
    logs = _log_arrays(entries, times)
    out = []
    for k, v in enumerate(vehicles):
        Xk = X[:, k]
        Yk = Xk if noise_values is None else Y[:, k]
        out.append(SimResult(t=t, x=Xk, u=U[:, k], r=R, params=v, u_cmd=U_cmd[:, k], y=Yk,
                             log={key: arr[:, k] for key, arr in logs.items()},
                             disturbance=D))
    return out


def _vehicle_diverged(k: int, t0: float, t1: float, x: np.ndarray) -> SimulationDiverged:
    """Return the error of a fleet whose vehicle ``k`` left the plausible range after ``t0``."""
    return SimulationDiverged(
        f"vehicle {k} diverged between t = {t0:.3f} s and t = {t1:.3f} s: its state became "
        f"NaN or exceeded {DIVERGENCE_LIMIT:g} (m, rad, m/s or rad/s); last finite state "
        f"{np.array2string(x, precision=3)}. Check the controller's gains and signs.",
        t=t0, x=x)


def _fly_each(vehicles, control, t_final, X0, gens, *, dt, **kwargs) -> list[SimResult]:
    """Fly :func:`simulate` once per vehicle; report a divergence as the batch path does.

    The batch path stops at the first sample at which a vehicle diverges (the plant checked
    before the controller is called) and names the lowest such vehicle; so every vehicle is
    flown here, and the earliest divergence in that order is raised, naming its vehicle
    (with the batch path's message when it was the plant's).
    """
    runs, first = [], None
    for k, v in enumerate(vehicles):
        try:
            runs.append(simulate(v, control, t_final, x0=X0[k], dt=dt,
                                 rng=None if gens is None else gens[k], **kwargs))
        except SimulationDiverged as error:
            plant = getattr(error, "_in_plant", False)
            # the batch path sees a plant divergence at the next sample, before any command
            sample = round(error.t / dt) + plant
            if first is None or (sample, not plant) < first[0]:
                first = ((sample, not plant), k, error)
    if first is not None:
        (sample, in_controller), k, error = first
        if in_controller:
            raise SimulationDiverged(f"vehicle {k}: {error}", t=error.t, x=error.x) from error
        raise _vehicle_diverged(k, error.t, sample * dt, error.x) from error
    return runs


class _FleetRK4:
    """One classical RK4 step of :func:`_rk4_stepper` on a fleet, in place, in few numpy calls.

    The state is held as ``S`` of shape (6, n_v), one row per component, so the stage
    updates and the final combination act on all components at once; every temporary is
    preallocated. Each element sees exactly the operations of :func:`_rk4_stepper` in the
    same order, so the results are the same to the bit
    (up to the sign of an exact zero).
    """

    def __init__(self, k: _Constants, n_v: int, dt: float):
        self.dt, self.half, self.sixth = dt, 0.5 * dt, dt / 6.0
        self.mu, self.a, self.a_over_M = k.mu, k.a, k.a_over_M
        self.inv_Jeff, self.inv_M, self.g = k.inv_Jeff, k.inv_M, k.g
        self.K = [np.empty((6, n_v)) for _ in range(4)]  # stage derivatives
        self.T = np.empty((6, n_v))                        # stage state (rows 2..5 used)
        self.FF = np.empty((2, n_v))                       # (-F, F)
        self.SC = np.empty((2, n_v))                       # (sin, cos) of the stage pitch
        self.Q = np.empty((2, n_v))                        # (Q_z, Q_h)
        self.P = np.empty((2, n_v))
        self.R = np.empty((2, n_v))
        self.N = np.empty((2, n_v))
        self.t1 = np.empty(n_v)
        self.w2 = np.empty(n_v)
        self.W = np.empty((6, n_v))
        self.dq = np.zeros((2, 1))

    def _acc(self, X, K, Qth, disturbed):
        """Fill ``K`` with the derivative at stage state ``X`` (rows 2..5 read)."""
        SC, Q, P, R, N, t1 = self.SC, self.Q, self.P, self.R, self.N, self.t1
        mul, sub = np.multiply, np.subtract
        K[0:3] = X[3:]
        np.sin(X[2], out=SC[0])
        np.cos(X[2], out=SC[1])
        # Q_z = -F s - mu zdot + dz, Q_h = F c + dh
        mul(self.FF, SC, out=Q)
        mul(self.mu, X[3], out=t1)
        sub(Q[0], t1, out=Q[0])
        if disturbed:
            Q += self.dq
        # thetaddot = (Q_theta - a/M (s Q_z - c Q_h)) / J_eff
        mul(SC, Q, out=P)
        sub(P[0], P[1], out=t1)
        t1 *= self.a_over_M
        thdd = K[5]
        sub(Qth, t1, out=thdd)
        thdd *= self.inv_Jeff
        # zddot = (Q_z - a (c w2 + s thdd)) / M, hddot = (Q_h - a (s w2 - c thdd)) / M - g
        w2 = self.w2
        mul(X[5], X[5], out=w2)
        mul(SC, w2, out=P)
        mul(SC, thdd, out=R)
        np.add(P[1], R[0], out=N[0])
        sub(P[0], R[1], out=N[1])
        N *= self.a
        acc = K[3:5]
        sub(Q, N, out=acc)
        acc *= self.inv_M
        K[4] -= self.g

    def __call__(self, S, F, Qth, dz, dh):
        """Advance ``S`` (6, n_v) by one step, the thrust ``F`` and torque held."""
        FF, T, W = self.FF, self.T, self.W
        K1, K2, K3, K4 = self.K
        np.negative(F, out=FF[0])
        FF[1] = F
        disturbed = bool(dz or dh)
        if disturbed:
            self.dq[0, 0], self.dq[1, 0] = dz, dh
        mul, add = np.multiply, np.add
        S_v, T_v = S[2:], T[2:]
        self._acc(S, K1, Qth, disturbed)
        mul(K1[2:], self.half, out=T_v)
        add(S_v, T_v, out=T_v)
        self._acc(T, K2, Qth, disturbed)
        mul(K2[2:], self.half, out=T_v)
        add(S_v, T_v, out=T_v)
        self._acc(T, K3, Qth, disturbed)
        mul(K3[2:], self.dt, out=T_v)
        add(S_v, T_v, out=T_v)
        self._acc(T, K4, Qth, disturbed)
        # S + dt/6 (K1 + 2 (K2 + K3) + K4)
        add(K2, K3, out=W)
        W *= 2.0
        add(K1, W, out=W)
        W += K4
        W *= self.sixth
        S += W
