r"""The multi-rotor report's quadcopter: model, analysis and state-space design.

The second source report (*Multi-Rotor Aircraft Analysis*) models a quadcopter whose four
rotors are tilted slightly towards its centre, so that they push it sideways without
pitching it, and whose attitude is held level by an inner loop that the model leaves out.
What remains is three decoupled translations with drag:

.. math::

    \ddot x = -\frac{k_{d,lat}}{m}\dot x + \frac{F_X}{m}, \quad
    \ddot y = -\frac{k_{d,lat}}{m}\dot y + \frac{F_Y}{m}, \quad
    \ddot z = -\frac{k_{d,vert}}{m}\dot z + \frac{F_Z}{m},

with the report's equations (2)-(4) for the forces,
``F_X = delta (T3 - T1)``, ``F_Y = delta (T4 - T2)``, ``F_Z = gamma (T1 + T2 + T3 + T4)``.
State ``x = (x, xdot, y, ydot, z, zdot)`` (m, m/s), inputs the rotor thrusts
``T = (T1, T2, T3, T4)``, outputs the GPS positions ``(x, y, z)``.

The report gives only per-mass coefficients and no mass, gravity or thrust limit, so
:class:`QuadParams` holds those coefficients. The thrusts are deviations from hover (the
model has no gravity); the book adds gravity and a rotor limit only to fly the design with
each rotor's total thrust clipped to ``[0, T_max]`` (:func:`fly`).

The input matrix has rank 3 with four rotors: it factors as ``B = B_v M`` through the three
force channels ``(F_X/m, F_Y/m, F_Z/m)`` (:func:`force_channels`), which is how
:func:`state_feedback` places poles where :func:`control.place` refuses to.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import control
import numpy as np
import scipy.linalg
from scipy.optimize import brentq

__all__ = [
    "STATE_NAMES",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "CHANNEL_NAMES",
    "POSITION_INDEX",
    "VELOCITY_INDEX",
    "QuadParams",
    "model",
    "force_map",
    "force_channels",
    "specific_forces",
    "rotor_thrusts",
    "yaw_pattern",
    "Eigenvalue",
    "eigen_multiplicities",
    "controllability_rank",
    "observability_rank",
    "PBHRank",
    "pbh_ranks",
    "is_stabilizable",
    "is_detectable",
    "state_feedback",
    "prefilter",
    "closed_loop",
    "meta_system",
    "rise_time",
    "QuadFlight",
    "fly",
]

#: Names of the state components, in order (the report's equation (1)).
STATE_NAMES = ("x", "xdot", "y", "ydot", "z", "zdot")
#: Names of the inputs: the four rotor thrusts (deviations from hover).
INPUT_NAMES = ("T1", "T2", "T3", "T4")
#: Names of the outputs: the GPS positions.
OUTPUT_NAMES = ("x", "y", "z")
#: Names of the three force channels (specific forces, force per unit mass).
CHANNEL_NAMES = ("F_X/m", "F_Y/m", "F_Z/m")
#: Indices of the positions and of the velocities in the state.
POSITION_INDEX = (0, 2, 4)
VELOCITY_INDEX = (1, 3, 5)

_N_STATES, _N_INPUTS, _N_OUTPUTS = 6, 4, 3


@dataclass(frozen=True)
class QuadParams:
    """Coefficients of the multi-rotor report's model, and the book's rotor limit.

    The report gives its coefficients per unit mass only (its matrices (7)-(8)); the thrust
    unit is not stated: ``(gamma/m) T`` is an acceleration in m/s^2, so if ``T`` is in
    newtons, ``gamma/m`` is in 1/kg. The book's additions, needed only to fly the design
    with rotor limits, are ``g`` and ``thrust_to_weight``.

    Parameters
    ----------
    delta_per_mass : float
        ``delta/m``: sideways acceleration per unit thrust of one tilted rotor, m/s^2 per
        thrust unit (report: 0.04167).
    gamma_per_mass : float
        ``gamma/m``: vertical acceleration per unit thrust of one rotor (report: 0.4).
    drag_lat_per_mass : float
        ``k_d,lat/m``: horizontal drag per unit mass, 1/s (report: 0.0104).
    drag_vert_per_mass : float
        ``k_d,vert/m``: vertical drag per unit mass, 1/s (report: 0.0208).
    g : float
        Gravitational acceleration, m/s^2 (not in the report's model; sets the hover thrust).
    thrust_to_weight : float
        Total maximum thrust of the four rotors over the weight (the book's assumption,
        2: each rotor hovers at half its range, as for the VTOL in chapter 1).

    Raises
    ------
    ValueError
        If a coefficient is not a finite number in its range (the force coefficients,
        ``g`` and ``thrust_to_weight`` positive, the drag coefficients non-negative); the
        message names the field.
    """

    delta_per_mass: float = 0.04167
    gamma_per_mass: float = 0.4
    drag_lat_per_mass: float = 0.0104
    drag_vert_per_mass: float = 0.0208
    g: float = 9.81
    thrust_to_weight: float = 2.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise TypeError(f"QuadParams.{field.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"QuadParams.{field.name} must be finite, got {value!r}")
            if field.name.startswith("drag"):
                if value < 0:
                    raise ValueError(f"QuadParams.{field.name} (drag) must be >= 0 1/s, "
                                     f"got {value!r}")
            elif value <= 0:
                raise ValueError(f"QuadParams.{field.name} must be > 0, got {value!r}")
            object.__setattr__(self, field.name, float(value))

    @classmethod
    def report(cls) -> QuadParams:
        """Return the report's coefficients (its matrices (7) and (8)) with the book's limit."""
        return cls()

    def replace(self, **changes: float) -> QuadParams:
        """Return a copy with some fields changed (validated like the constructor).

        Raises
        ------
        ValueError
            If a name is not a field of :class:`QuadParams`.
        """
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"QuadParams has no parameter {', '.join(map(repr, unknown))}; "
                             f"its parameters are {sorted(names)}")
        return dataclasses.replace(self, **changes)

    @property
    def hover_thrust(self) -> float:
        """Thrust of each rotor at hover, ``g / (4 gamma/m)``, thrust units.

        The model's ``T_i`` are deviations from this value.
        """
        return self.g / (4.0 * self.gamma_per_mass)

    @property
    def t_max(self) -> float:
        """Largest total thrust of one rotor, ``thrust_to_weight * hover_thrust``."""
        return self.thrust_to_weight * self.hover_thrust

    @property
    def thrust_band(self) -> tuple[float, float]:
        """Range ``(T_min, T_max)`` of the model's thrust deviation ``T_i`` per rotor."""
        return -self.hover_thrust, self.t_max - self.hover_thrust

    @property
    def can_hover(self) -> bool:
        """Whether the four rotors can carry the weight (``thrust_to_weight >= 1``)."""
        return self.thrust_to_weight >= 1.0

    @property
    def max_lateral_accel(self) -> float:
        """Largest sideways acceleration at hover thrust, m/s^2 (drag neglected).

        One of an opposite pair of rotors up, the other down by the same amount, so that
        ``F_Z`` stays at the weight: ``2 (delta/m) min(T_hover, T_max - T_hover)``.
        """
        return 2.0 * self.delta_per_mass * min(self.hover_thrust, self.t_max - self.hover_thrust)

    @property
    def max_climb_accel(self) -> float:
        """Upward acceleration with all rotors at ``T_max``, ``g (T/W - 1)``, m/s^2."""
        return self.g * (self.thrust_to_weight - 1.0)


# ------------------------------------------------------------------------------ the model
def _params(params: QuadParams | None) -> QuadParams:
    if params is None:
        return QuadParams()
    if not isinstance(params, QuadParams):
        raise TypeError(f"expected QuadParams, got {type(params).__name__}")
    return params


def _real(value, name: str) -> np.ndarray:
    """Return ``value`` as an array of real numbers, integers kept.

    Every use of such an array is a product with a float64 array, which makes it float64.

    Raises
    ------
    TypeError
        If the entries are not real numbers (complex, strings, objects); names ``name``.
    """
    a = np.asarray(value)
    if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise TypeError(f"{name} must be real numbers, got dtype {a.dtype}")
    return a


def force_map(params: QuadParams | None = None) -> np.ndarray:
    """Return ``M`` (3, 4): specific forces ``(F_X/m, F_Y/m, F_Z/m) = M T`` (m/s^2).

    The report's equations (2)-(4) divided by the mass.
    """
    p = _params(params)
    d, c = p.delta_per_mass, p.gamma_per_mass
    return np.array([[-d, 0.0, d, 0.0],
                     [0.0, -d, 0.0, d],
                     [c, c, c, c]])


def model(params: QuadParams | None = None) -> control.StateSpace:
    """Return the report's linear quadcopter model as a python-control system.

    Parameters
    ----------
    params : QuadParams, optional
        The coefficients; the report's by default.

    Returns
    -------
    control.StateSpace
        A (6, 6), B (6, 4), C (3, 6), D = 0; states :data:`STATE_NAMES`, inputs
        :data:`INPUT_NAMES` (thrust deviations from hover), outputs :data:`OUTPUT_NAMES`.
    """
    p = _params(params)
    A = np.zeros((_N_STATES, _N_STATES))
    pos, vel = list(POSITION_INDEX), list(VELOCITY_INDEX)
    A[pos, vel] = 1.0                                          # d(position)/dt = velocity
    A[vel, vel] = [-p.drag_lat_per_mass, -p.drag_lat_per_mass, -p.drag_vert_per_mass]  # drag
    B = np.zeros((_N_STATES, _N_INPUTS))
    B[list(VELOCITY_INDEX), :] = force_map(p)
    C = np.zeros((_N_OUTPUTS, _N_STATES))
    C[range(_N_OUTPUTS), list(POSITION_INDEX)] = 1.0
    return control.ss(A, B, C, np.zeros((_N_OUTPUTS, _N_INPUTS)), states=list(STATE_NAMES),
                      inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES), name="quadcopter")


def _check_model(sys, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"{what} expects a control.StateSpace (the quadcopter model), "
                        f"got {type(sys).__name__}")
    if sys.isdtime(strict=True):
        raise ValueError(f"{what} expects a continuous-time model, got dt = {sys.dt}")
    if (sys.nstates, sys.ninputs) != (_N_STATES, _N_INPUTS):
        raise ValueError(f"{what} expects the quadcopter model with {_N_STATES} states and "
                         f"{_N_INPUTS} rotor inputs, got {sys.nstates} states and "
                         f"{sys.ninputs} inputs")
    return sys.A, sys.B, sys.C                       # python-control's arrays are float64


def force_channels(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Factor the input matrix through the three force channels: ``B = B_v M``.

    Parameters
    ----------
    sys : control.StateSpace
        A quadcopter model (6 states in the order :data:`STATE_NAMES`, 4 rotor inputs).

    Returns
    -------
    B_v : ndarray, shape (6, 3)
        One unit entry per channel, in the velocity row it accelerates.
    M : ndarray, shape (3, 4)
        The velocity rows of ``B``: rotor thrusts to specific forces (:func:`force_map`).

    Raises
    ------
    ValueError
        If the rotors act on a position directly (a nonzero position row in ``B``), or if
        the three channels are not independent (``rank M < 3``).
    """
    _, B, _ = _check_model(sys, "force_channels")
    pos_rows = B[list(POSITION_INDEX), :]
    if np.any(pos_rows != 0):
        raise ValueError("B does not factor through the force channels: the rotors act on a "
                         f"position directly (rows {OUTPUT_NAMES} of B are {pos_rows.tolist()})")
    M = B[list(VELOCITY_INDEX), :].copy()
    if np.linalg.matrix_rank(M) < 3:
        raise ValueError(f"the rotors do not reach all three force channels: rank M = "
                         f"{np.linalg.matrix_rank(M)} < 3 (M = {M.tolist()})")
    B_v = np.zeros((_N_STATES, 3))
    B_v[list(VELOCITY_INDEX), range(3)] = 1.0
    return B_v, M


def specific_forces(thrusts, params: QuadParams | None = None) -> np.ndarray:
    """Return ``(F_X/m, F_Y/m, F_Z/m)`` (m/s^2) for rotor thrusts ``(T1, ..., T4)``.

    ``thrusts`` may have shape (4,) or (n, 4) (one row per sample).
    """
    T = _real(thrusts, "thrusts")
    if T.shape[-1:] != (_N_INPUTS,):
        raise ValueError(f"thrusts must have 4 entries (T1..T4) in their last axis, "
                         f"got shape {T.shape}")
    return T @ force_map(params).T


def rotor_thrusts(forces, params: QuadParams | None = None) -> np.ndarray:
    """Return the rotor thrusts ``(T1, ..., T4)`` that produce the specific forces ``forces``.

    The four thrusts are one more than the three forces need; this returns the solution of
    least norm, ``pinv(M) f``, which has no component along :func:`yaw_pattern`. In closed
    form ``T1,3 = f_Z/(4 gamma/m) -+ f_X/(2 delta/m)`` and
    ``T2,4 = f_Z/(4 gamma/m) -+ f_Y/(2 delta/m)``.

    Parameters
    ----------
    forces : array_like, shape (3,) or (n, 3)
        ``(F_X/m, F_Y/m, F_Z/m)``, m/s^2.
    params : QuadParams, optional
        The coefficients; the report's by default.
    """
    f = _real(forces, "forces")
    if f.shape[-1:] != (3,):
        raise ValueError(f"forces must have 3 entries (F_X/m, F_Y/m, F_Z/m) in their last "
                         f"axis, got shape {f.shape}")
    return f @ np.linalg.pinv(force_map(params)).T


def yaw_pattern() -> np.ndarray:
    """Return the unit thrust pattern ``(1, -1, 1, -1) / 2`` that changes no force channel.

    It spans the null space of ``M``: adding it to any thrusts leaves ``B T`` unchanged. On
    a real quadcopter (adjacent rotors spinning in opposite directions) this pattern is a
    yaw torque, which the report's model does not include.
    """
    return np.array([1.0, -1.0, 1.0, -1.0]) / 2.0


# --------------------------------------------------------------------------- the analysis
class Eigenvalue(NamedTuple):
    """An eigenvalue with its algebraic and geometric multiplicities."""

    value: complex
    algebraic: int
    geometric: int

    @property
    def semisimple(self) -> bool:
        """Whether the multiplicities are equal (no Jordan block)."""
        return self.algebraic == self.geometric


def _square(A, what: str) -> np.ndarray:
    A = np.asarray(A, dtype=float) if np.isrealobj(A) else np.asarray(A, dtype=complex)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.size == 0:
        raise ValueError(f"{what} must be a square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{what} contains NaN or infinity")
    return A


def eigen_multiplicities(A, *, tol: float = 1e-6) -> tuple[Eigenvalue, ...]:
    """Return the distinct eigenvalues of ``A`` with their algebraic and geometric multiplicity.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The matrix.
    tol : float, optional
        Eigenvalues closer than ``tol * max(1, norm(A))`` count as one (a Jordan block's
        eigenvalues are computed only to about the square root of the machine precision);
        the same tolerance decides the rank of ``A - lambda I``.

    Returns
    -------
    tuple of Eigenvalue
        Sorted by decreasing real part; the geometric multiplicity is
        ``n - rank(A - lambda I)``.
    """
    A = _square(A, "A")
    n = len(A)
    scale = tol * max(1.0, np.linalg.norm(A, 2))
    groups: list[list[complex]] = []
    for lam in sorted(np.linalg.eigvals(A), key=lambda v: (-v.real, v.imag)):
        for group in groups:
            if abs(lam - np.mean(group)) <= scale:
                group.append(lam)
                break
        else:
            groups.append([lam])
    result = []
    for group in groups:
        lam = complex(np.mean(group))
        if abs(lam.imag) <= scale:
            lam = complex(lam.real)
        sv = scipy.linalg.svdvals(A - lam * np.eye(n))
        geometric = int(np.sum(sv <= scale))
        result.append(Eigenvalue(lam, len(group), max(geometric, 1)))
    return tuple(result)


def controllability_rank(sys: control.StateSpace) -> int:
    """Return the rank of the controllability matrix ``[B, AB, ..., A^(n-1) B]``."""
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"expected a control.StateSpace, got {type(sys).__name__}")
    return int(np.linalg.matrix_rank(control.ctrb(sys.A, sys.B)))


def observability_rank(sys: control.StateSpace) -> int:
    """Return the rank of the observability matrix ``[C; CA; ...; C A^(n-1)]``."""
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"expected a control.StateSpace, got {type(sys).__name__}")
    return int(np.linalg.matrix_rank(control.obsv(sys.A, sys.C)))


class PBHRank(NamedTuple):
    """One eigenvalue's Popov-Belevitch-Hautus test: the rank of ``[A - lambda I, B]``.

    (or of ``[A - lambda I; C]`` for observability); the mode is controllable (observable)
    when the rank is the number of states ``n``.
    """

    eigenvalue: complex
    rank: int
    n: int

    @property
    def passes(self) -> bool:
        """Whether the mode is controllable (observable)."""
        return self.rank == self.n


def pbh_ranks(sys: control.StateSpace, kind: str = "controllability") -> tuple[PBHRank, ...]:
    """Return the PBH rank test at each distinct eigenvalue of ``A``.

    Parameters
    ----------
    sys : control.StateSpace
        The system.
    kind : {"controllability", "observability"}
        ``rank [A - lambda I, B]`` or ``rank [A - lambda I; C]``.
    """
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"expected a control.StateSpace, got {type(sys).__name__}")
    A, n = sys.A, sys.nstates                          # python-control's arrays are float64
    if kind == "controllability":
        other = sys.B
        stack = lambda M: np.hstack([M, other])        # noqa: E731
    elif kind == "observability":
        other = sys.C
        stack = lambda M: np.vstack([M, other])        # noqa: E731
    else:
        raise ValueError(f"kind must be 'controllability' or 'observability', got {kind!r}")
    return tuple(PBHRank(e.value, int(np.linalg.matrix_rank(stack(A - e.value * np.eye(n)))), n)
                 for e in eigen_multiplicities(A))


def is_stabilizable(sys: control.StateSpace) -> bool:
    """Whether every mode with ``Re(lambda) >= 0`` passes the PBH controllability test."""
    return all(r.passes for r in pbh_ranks(sys) if r.eigenvalue.real >= 0)


def is_detectable(sys: control.StateSpace) -> bool:
    """Whether every mode with ``Re(lambda) >= 0`` passes the PBH observability test."""
    return all(r.passes for r in pbh_ranks(sys, "observability") if r.eigenvalue.real >= 0)


# ----------------------------------------------------------------------------- the design
def _check_poles(poles, n: int, max_repeat: int, what: str) -> np.ndarray:
    """Validate a pole set for pole placement; return it as a complex array."""
    try:
        p = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what}: poles must be numbers, got {poles!r}") from err
    if p.ndim != 1:
        raise ValueError(f"{what}: poles must be a 1-D list, got shape {p.shape}")
    if p.size != n:
        raise ValueError(f"{what} needs {n} poles (one per state), got {p.size}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what}: the poles must be finite, got {p.tolist()}")
    for q in p[p.imag != 0]:
        if np.sum(p == q) != np.sum(p == np.conj(q)):
            raise ValueError(f"{what}: pole {q} has no complex conjugate {np.conj(q)} in the "
                             "list; a real system's gain needs conjugate pairs")
    for q in np.unique(p):
        count = int(np.sum(p == q))
        if count > max_repeat:
            raise ValueError(
                f"{what}: pole {q.real if q.imag == 0 else q} is repeated {count} times, but "
                f"rank B = {max_repeat}: whatever K is, A - B K has at most {max_repeat} "
                f"independent eigenvectors for one eigenvalue, and place() builds closed loops "
                f"with a full set of eigenvectors (no Jordan blocks). Spread the poles (e.g. "
                f"{q.real:g} and {1.01 * q.real:g})")
    return p


def state_feedback(sys: control.StateSpace, poles) -> np.ndarray:
    """Return the state-feedback gain ``K`` (4, 6) that puts ``eig(A - B K)`` at ``poles``.

    :func:`control.place` (scipy's Yang-Tits algorithm) refuses the quadcopter's ``B``
    because its four columns have rank 3. This designs through the three force channels
    instead: ``B = B_v M`` (:func:`force_channels`), the poles are placed for ``(A, B_v)``
    with :func:`control.place`, and the gain is mapped back to the rotors with
    ``K = pinv(M) K_v``. Since ``M pinv(M) = I``, ``B K = B_v K_v``: the closed loop is the
    channels' one. Of all rotor gains with this closed loop, ``pinv(M) K_v`` is the one of
    least norm (no :func:`yaw_pattern` component). For the report's poles it reproduces the
    gain of its equation (16).

    Parameters
    ----------
    sys : control.StateSpace
        The quadcopter model (:func:`model`).
    poles : array_like, shape (6,)
        Closed-loop poles, 1/s; complex ones in conjugate pairs.

    Returns
    -------
    K : ndarray, shape (4, 6)
        Rotor thrusts ``T = -K x``.

    Raises
    ------
    ValueError
        If ``sys`` is not the quadcopter's shape, the number of poles is not 6, a complex
        pole lacks its conjugate, or a pole is repeated more than ``rank B = 3`` times; the
        message says which.
    """
    A, _, _ = _check_model(sys, "state_feedback")
    B_v, M = force_channels(sys)
    p = _check_poles(poles, _N_STATES, np.linalg.matrix_rank(B_v), "state_feedback")
    rank = np.linalg.matrix_rank(control.ctrb(A, B_v))
    if rank < _N_STATES:
        lost = [r.eigenvalue for r in pbh_ranks(control.ss(A, B_v, np.eye(_N_STATES), 0))
                if not r.passes]
        raise ValueError(f"state_feedback: (A, B) is not controllable (rank {rank} of "
                         f"{_N_STATES}); the modes {lost} cannot be moved")
    # the checks above (a controllable pair, conjugate pairs, no pole repeated more than
    # rank B times) leave place() nothing to refuse
    K_v = control.place(A, B_v, p)
    return np.linalg.pinv(M) @ K_v


def _check_gain(K, rows: int, cols: int, name: str) -> np.ndarray:
    K = _real(K, name)
    if K.shape != (rows, cols):
        raise ValueError(f"{name} must have shape ({rows}, {cols}), got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name} contains NaN or infinity")
    return K


def prefilter(sys: control.StateSpace, K) -> np.ndarray:
    """Return the reference gain ``N`` (4, 3): ``T = -K x + N r`` has unit DC gain to ``r``.

    ``r = (x, y, z)`` is the position reference and ``N = pinv(C (-(A - B K))^-1 B)``. The
    matrix ``C (-(A - B K))^-1 B`` is 3x4 of rank 3: of the rotor gains that give unit DC
    gain, ``pinv`` picks the one of least norm. (The report calls this matrix ``F``; the
    book writes ``N``, since ``F`` is a force.)

    Raises
    ------
    ValueError
        If ``K`` has the wrong shape, or ``A - B K`` is singular (a closed-loop pole at 0).
    """
    A, B, C = _check_model(sys, "prefilter")
    K = _check_gain(K, _N_INPUTS, _N_STATES, "K")
    A_cl = A - B @ K
    if np.linalg.matrix_rank(A_cl) < _N_STATES:
        raise ValueError("prefilter: A - B K is singular (a closed-loop pole at 0), so the DC "
                         "gain is infinite; place every pole off the origin")
    return np.linalg.pinv(C @ np.linalg.solve(-A_cl, B))


def closed_loop(sys: control.StateSpace, K, N) -> control.StateSpace:
    """Return the closed loop ``xdot = (A - B K) x + B N r``, ``y = C x``, input ``r``."""
    A, B, C = _check_model(sys, "closed_loop")
    K = _check_gain(K, _N_INPUTS, _N_STATES, "K")
    N = _check_gain(N, _N_INPUTS, _N_OUTPUTS, "N")
    return control.ss(A - B @ K, B @ N, C, 0, states=list(STATE_NAMES),
                      inputs=[f"r_{o}" for o in OUTPUT_NAMES], outputs=list(OUTPUT_NAMES),
                      name="closed loop")


def meta_system(sys: control.StateSpace, K, L, N) -> control.StateSpace:
    r"""Return the report's "meta system": plant state and estimation error together.

    With the observer ``xhat' = A xhat + B u + L (y - C xhat)``, the control
    ``u = -K xhat + N r`` and the estimation error ``e = x - xhat`` (the report's
    equations (19)-(24)),

    .. math::

        \frac{d}{dt}\begin{pmatrix} x\\ e\end{pmatrix} =
        \begin{pmatrix} A - BK & BK\\ 0 & A - LC\end{pmatrix}
        \begin{pmatrix} x\\ e\end{pmatrix} + \begin{pmatrix} BN\\ 0\end{pmatrix} r,
        \qquad y = (C\;\; 0) \begin{pmatrix} x\\ e\end{pmatrix}.

    Parameters
    ----------
    sys : control.StateSpace
        The quadcopter model.
    K : array_like, shape (4, 6)
        State-feedback gain.
    L : array_like, shape (6, 3)
        Observer gain.
    N : array_like, shape (4, 3) or (4, 6)
        Reference gain for a position reference ``(x, y, z)`` (the book's), or for a full
        state reference ``(x, xdot, y, ydot, z, zdot)`` (the report's ``F``).

    Returns
    -------
    control.StateSpace
        12 states ``(x..., e_x...)``, the reference as input, outputs ``(x, y, z)``.
    """
    A, B, C = _check_model(sys, "meta_system")
    K = _check_gain(K, _N_INPUTS, _N_STATES, "K")
    L = _check_gain(L, _N_STATES, _N_OUTPUTS, "L")
    N = _real(N, "N")
    if N.ndim != 2 or N.shape[0] != _N_INPUTS or N.shape[1] not in (_N_OUTPUTS, _N_STATES):
        raise ValueError(f"N must have shape (4, 3) (position reference) or (4, 6) (state "
                         f"reference, the report's F), got {N.shape}")
    names = OUTPUT_NAMES if N.shape[1] == _N_OUTPUTS else STATE_NAMES
    zero = np.zeros((_N_STATES, _N_STATES))
    A_meta = np.block([[A - B @ K, B @ K], [zero, A - L @ C]])
    B_meta = np.vstack([B @ N, np.zeros((_N_STATES, N.shape[1]))])
    C_meta = np.hstack([C, np.zeros_like(C)])
    return control.ss(A_meta, B_meta, C_meta, 0,
                      states=list(STATE_NAMES) + [f"e_{s}" for s in STATE_NAMES],
                      inputs=[f"r_{s}" for s in names], outputs=list(OUTPUT_NAMES),
                      name="meta system")


def rise_time(sys: control.StateSpace, *, input: int = 0, output: int = 0,
              low: float = 0.1, high: float = 0.9) -> float:
    r"""Return the exact ``low``-to-``high`` rise time of a stable system's step response, s.

    The step response ``y(t) = C \int_0^t e^{A s} ds B + D`` is evaluated exactly (on a
    grid by powers of one matrix exponential, between grid points by one each), and its
    first crossings of ``low`` and ``high`` times its final value are found by root finding,
    not read off the grid. The grid spans 20 time constants of the slowest pole: a level
    first reached later than that counts as not reached.

    Raises
    ------
    ValueError
        If the system is unstable, an index is out of range, the levels are not
        ``0 <= low < high <= 1``, or the response has no final value to rise to.
    """
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"expected a control.StateSpace, got {type(sys).__name__}")
    if not (0 <= input < sys.ninputs and 0 <= output < sys.noutputs):
        raise ValueError(f"input {input} / output {output} out of range for a system with "
                         f"{sys.ninputs} inputs and {sys.noutputs} outputs")
    if not 0 <= low < high <= 1:
        raise ValueError(f"need 0 <= low < high <= 1, got low={low}, high={high}")
    A, B = sys.A, sys.B[:, [input]]                    # python-control's arrays are float64
    c, d = sys.C[output], float(sys.D[output, input])
    poles = np.linalg.eigvals(A)
    if np.any(poles.real >= 0):
        raise ValueError(f"rise_time needs a stable system; poles {poles.tolist()}")
    n = sys.nstates
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = A, B

    def y(t: float) -> float:
        return float(c @ scipy.linalg.expm(aug * t)[:n, n] + d)

    final = float(c @ np.linalg.solve(-A, B)[:, 0] + d)
    if final == 0:
        raise ValueError("the step response has final value 0: no rise time")
    horizon = 20.0 / np.min(-poles.real)
    grid = np.linspace(0.0, horizon, 2001)
    one_step = scipy.linalg.expm(aug * grid[1])          # exact: expm(aug k h) = one_step^k
    state, values = np.zeros(n + 1), np.empty(grid.size)
    state[n] = 1.0
    for k in range(grid.size):
        values[k] = (c @ state[:n] + d) / final
        state = one_step @ state

    def crossing(level: float) -> float:
        if level == 0:
            return 0.0
        k = int(np.argmax(values >= level))
        if values[k] < level:
            raise ValueError(f"the response does not reach {level:.0%} of its final value")
        if k == 0:
            return 0.0
        return brentq(lambda t: y(t) / final - level, grid[k - 1], grid[k], xtol=1e-14)

    return crossing(high) - crossing(low)


# ---------------------------------------------------------------- flying with rotor limits
@dataclass(frozen=True)
class QuadFlight:
    """Result of :func:`fly`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    x : ndarray, shape (n, 6)
        State :data:`STATE_NAMES` at each sample.
    xhat : ndarray, shape (n, 6)
        The observer's estimate (equal to ``x`` when flown without an observer).
    thrust_cmd : ndarray, shape (n, 4)
        Commanded thrust deviations ``T_i`` from hover, before the rotor limit.
    thrust : ndarray, shape (n, 4)
        Total rotor thrusts applied from each sample to the next, ``T_hover + T_i`` clipped
        to ``[0, T_max]`` (or not clipped, if flown with ``saturate=False``).
    reference : ndarray, shape (n, 3)
        Position reference ``(x, y, z)``, m.
    params : QuadParams
    """

    t: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    thrust_cmd: np.ndarray
    thrust: np.ndarray
    reference: np.ndarray
    params: QuadParams

    @property
    def error(self) -> np.ndarray:
        """Estimation error ``x - xhat``, shape (n, 6)."""
        return self.x - self.xhat

    @property
    def saturated(self) -> np.ndarray:
        """Boolean (n, 4): where a rotor's command lay outside ``[0, T_max]``."""
        total = self.params.hover_thrust + self.thrust_cmd
        return (total < 0.0) | (total > self.params.t_max)

    def state(self, name: str) -> np.ndarray:
        """One state component by name, e.g. ``"z"``."""
        if name not in STATE_NAMES:
            raise ValueError(f"unknown state {name!r}; the states are {STATE_NAMES}")
        return self.x[:, STATE_NAMES.index(name)]


_EXPM_CACHE: dict[bytes, np.ndarray] = {}


def _expm(M: np.ndarray) -> np.ndarray:
    """Return ``scipy.linalg.expm(M)`` (read-only), kept for the last 64 matrices.

    A panel flies the same plant, observer and ``dt`` on most moves; one expm of the 20 x 20
    matrix costs 0.03-40 ms (the most when OpenBLAS's threads wait for a loaded machine's
    cores).
    """
    key = M.tobytes()                     # float64 and square: the bytes fix the size too
    out = _EXPM_CACHE.get(key)
    if out is None:
        if len(_EXPM_CACHE) >= 64:
            _EXPM_CACHE.pop(next(iter(_EXPM_CACHE)))
        out = _EXPM_CACHE[key] = scipy.linalg.expm(M)
        out.setflags(write=False)
    return out


# The fly loop, x_{k+1} = big @ (x_k with its commands clipped) + u_k, is affine between the
# samples where the set of clipped rotors changes: for a constant reference a flight has a
# handful of such pieces (6 to 11 in chapter 15's panel over 1201 samples), and each piece
# is evaluated at once by doubling (x_{k+m+j} = A^m x_{k+j} + S_m, two products per doubling)
# instead of one product per sample. The result equals the sample-by-sample loop to rounding
# (tests/test_quadcopter_fast.py).
_PIECE = 32                            # first look-ahead of a piece, samples (doubled as it holds)


def _affine_fill(A: np.ndarray, e: np.ndarray, V: np.ndarray, k: int, H: int) -> int:
    """Fill ``V[k+1 : k+H+1]`` with ``V[j+1] = A V[j] + e`` from ``V[k]``, by doubling.

    Returns how many samples after ``k`` were filled: ``H``, or fewer if a power of ``A``
    overflowed (a diverging loop; the caller steps the rest one sample at a time).
    """
    if H <= 0:
        return 0
    V[k + 1] = A @ V[k] + e
    m, Am = 1, A
    for _ in range(H):                     # m doubles: ceil(log2 H) + 1 <= H passes
        span = min(m, H - m)
        if not span:                                       # m == H: all filled
            return H
        offset = V[k + m] - Am @ V[k]                      # S_m = x_{k+m} - A^m x_k
        block = V[k + m + 1:k + m + 1 + span]
        np.matmul(V[k + 1:k + 1 + span], Am.T, out=block)
        block += offset
        m += span
        with np.errstate(all="ignore"):                    # overflow expected: checked below
            Am = Am @ Am
        if not np.all(np.isfinite(Am)):
            return m
    return H  # (not reached)


def _clipped_loop(big, v, nxt, lo, hi, k0: int, V: np.ndarray) -> np.ndarray:
    """Fill ``V[k0:]`` sample by sample from ``v``: clip the commands, one product, ``+ nxt[k]``."""
    nz = len(big) - _N_INPUTS
    v = v.copy()
    cmd = slice(nz, None)
    for k in range(k0, V.shape[0]):                        # the hot loop: few numpy calls
        V[k] = v
        v[cmd] = np.minimum(np.maximum(v[cmd], lo), hi)
        v = big @ v + nxt[k]
    return V


def _clipped_pieces(big, v0, u, lo, hi, steps: int) -> np.ndarray:
    """Return the trajectory ``V`` (steps + 1, n) of ``v' = big @ clip(v) + u`` from ``v0``.

    The commands are ``v[nz:]`` (the last four), ``u`` is constant; evaluated piece by piece
    of constant clipping (see above).
    """
    n = len(big)
    nz = n - _N_INPUTS
    V = np.empty((steps + 1, n))
    V[0] = v0
    k, horizon = 0, _PIECE
    gam = big[:, nz:]
    for _ in range(steps):                                 # a pass moves k on by 1 or more
        H = min(horizon, steps - k)
        if not H:                                          # k == steps: all filled
            break
        c = V[k, nz:]
        low, high = c < lo, c > hi
        A_P = big.copy()
        A_P[:, nz + np.flatnonzero(low | high)] = 0.0      # a clipped rotor's command is a constant
        e = u + gam @ np.where(low, lo, np.where(high, hi, 0.0))
        filled = _affine_fill(A_P, e, V, k, H)
        C = V[k + 1:k + 1 + filled, nz:]
        changed = np.flatnonzero(np.any(((C < lo) != low) | ((C > hi) != high), axis=1))
        if changed.size:                                   # V[k + 1 + j] is right, not beyond
            k += 1 + int(changed[0])
            horizon = _PIECE
        elif filled < H:                                   # diverging: sample by sample
            nxt = np.broadcast_to(u, V.shape)
            return _clipped_loop(big, V[k + filled], nxt, lo, hi, k + filled, V)
        else:
            k += H
            horizon *= 2
    return V


def fly(params: QuadParams, K, N, reference, t_final: float, *, L=None, x0=None, xhat0=None,
        dt: float = 1e-3, saturate: bool = True) -> QuadFlight:
    """Fly the state-feedback design with each rotor's total thrust clipped to ``[0, T_max]``.

    The controller runs every ``dt`` seconds and holds its command in between (the plant
    and the observer are integrated exactly over each step, being linear):
    ``T_cmd = -K xhat + N r``; each rotor then gets ``clip(T_hover + T_cmd, 0, T_max)``.
    With ``L`` the estimate comes from the observer
    ``xhat' = A xhat + B T + L (y - C xhat)``, driven by the thrusts the rotors *applied*
    (after the clip); without it ``xhat = x`` (full-state feedback).

    Parameters
    ----------
    params : QuadParams
        The vehicle (model coefficients, hover thrust, ``T_max``).
    K : array_like, shape (4, 6)
        State-feedback gain (:func:`state_feedback`).
    N : array_like, shape (4, 3)
        Reference gain (:func:`prefilter`).
    reference : array_like, shape (3,), or callable
        Position reference ``(x, y, z)`` in m, constant or a function of ``t``.
    t_final : float
        Duration, s.
    L : array_like, shape (6, 3), optional
        Observer gain; ``None`` feeds back the true state.
    x0, xhat0 : array_like, shape (6,), optional
        Initial state and estimate (zero, and ``x0``, by default).
    dt : float, optional
        Controller period, s.
    saturate : bool, optional
        ``False`` flies the linear design without the rotor limit (for comparison).

    Notes
    -----
    With a constant reference the loop is affine between the samples where the set of
    clipped rotors changes, and each such stretch is evaluated at once (by doubling) rather
    than one sample at a time: chapter 15's 6 s flight at ``dt = 5 ms`` has 6 to 11
    stretches in its 1201 samples and flies in about 60 % of the time (a quarter without
    the limit: one stretch). The result equals the sample-by-sample loop to rounding (about
    1e-13 of the largest state). A reference that is a function of ``t`` is flown one
    sample at a time. The step's matrix exponential is kept for the last 64 (plant,
    observer, ``dt``): a panel pays for it again only when one of them changes.
    """
    p = _params(params)
    sys = model(p)
    A, B, C = sys.A, sys.B, sys.C                      # python-control's arrays are float64
    K = _check_gain(K, _N_INPUTS, _N_STATES, "K")
    N = _check_gain(N, _N_INPUTS, _N_OUTPUTS, "N")
    if not (math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive duration in s, got {t_final!r}")
    if not (math.isfinite(dt) and 0 < dt <= t_final):
        raise ValueError(f"dt must lie in (0, t_final], got {dt!r}")
    x_init = np.zeros(_N_STATES) if x0 is None else _real(x0, "x0")
    if x_init.shape != (_N_STATES,):
        raise ValueError(f"x0 must have shape (6,), got {x_init.shape}")
    xh_init = x_init.copy() if xhat0 is None else _real(xhat0, "xhat0")
    if xh_init.shape != (_N_STATES,):
        raise ValueError(f"xhat0 must have shape (6,), got {xh_init.shape}")
    steps = int(round(t_final / dt))
    t = np.arange(steps + 1) * dt
    if callable(reference):
        r = np.array([np.broadcast_to(np.asarray(reference(tk), float), (3,)) for tk in t])
        r_const = None
    else:
        r_const = np.asarray(reference, float)
        if r_const.shape != (_N_OUTPUTS,):
            raise ValueError(f"reference must have shape (3,) (x, y, z) or be a function of "
                             f"t, got shape {r_const.shape}")
        r = np.tile(r_const, (steps + 1, 1))

    # exact step of w = (x, xhat) with the thrust held: wdot = A_w w + B_w T
    if L is None:
        A_w, B_w = A, B
    else:
        L = _check_gain(L, _N_STATES, _N_OUTPUTS, "L")
        A_w = np.block([[A, np.zeros_like(A)], [L @ C, A - L @ C]])
        B_w = np.vstack([B, B])
    nz = len(A_w)
    aug = np.zeros((nz + _N_INPUTS, nz + _N_INPUTS))
    aug[:nz, :nz], aug[:nz, nz:] = A_w, B_w
    step = _expm(aug * dt)
    Phi, Gam = step[:nz, :nz], step[:nz, nz:]
    lo, hi = p.thrust_band if saturate else (-np.inf, np.inf)

    w = np.concatenate([x_init] if L is None else [x_init, xh_init])
    est = slice(nz - _N_STATES, None)                     # the estimate: the last six of w
    gain = np.zeros((_N_INPUTS, nz))
    gain[:, est] = K                                       # T_cmd = N r - gain w
    feed = r @ N.T                                         # N r at each sample
    if saturate:
        # v = (w, T_cmd): with s = clip(T_cmd), w' = Phi w + Gam s and
        # T_cmd' = N r' - gain w', so one product per step advances both
        big = np.block([[Phi, Gam], [-gain @ Phi, -gain @ Gam]])
        v0 = np.concatenate([w, feed[0] - gain @ w])
        if callable(reference):
            nxt = np.zeros((steps + 1, nz + _N_INPUTS))
            nxt[:-1, nz:] = feed[1:]
            ws = _clipped_loop(big, v0, nxt, lo, hi, 0, np.empty((steps + 1, v0.size)))[:, :nz]
        else:
            ws = _clipped_pieces(big, v0, np.concatenate([np.zeros(nz), N @ r_const]), lo, hi,
                                 steps)[:, :nz]
    else:                                                  # linear: one product per step
        Phi_cl, drive = Phi - Gam @ gain, feed @ Gam.T
        ws = np.empty((steps + 1, nz))
        ws[0] = w
        done = 0 if r_const is None else _affine_fill(Phi_cl, Gam @ (N @ r_const), ws, 0, steps)
        for k in range(done, steps):                       # a reference function, or diverging
            ws[k + 1] = Phi_cl @ ws[k] + drive[k]
    if not np.all(np.isfinite(ws)):
        k = int(np.argmax(~np.all(np.isfinite(ws), axis=1)))
        raise FloatingPointError(f"fly: the state became non-finite at t = {t[k]:.3g} s")
    cmd = feed - ws @ gain.T
    applied = np.clip(cmd, lo, hi)
    x = ws[:, :_N_STATES]
    xhat = ws[:, est]
    return QuadFlight(t=t, x=x, xhat=xhat.copy(), thrust_cmd=cmd,
                      thrust=p.hover_thrust + applied, reference=r, params=p)

