"""The planar VTOL derived with ``sympy.physics.mechanics``.

The vehicle is a rigid centre pod (mass ``m_c``, inertia ``J_c``) with two point-mass
rotors (``m_l``, ``m_r``) on a rigid arm at distance ``d`` either side. Generalized
coordinates ``q = (z, h, theta)``; rotor thrusts ``f_l, f_r`` act at the rotors along
the body's up axis; momentum drag ``-mu zdot`` acts on the pod horizontally.

Everything here is exact for ``m_l != m_r``: the kinetic energy then has the cross term
``(m_l - m_r) d (zdot sin(theta) - hdot cos(theta)) thetadot`` and the rotors' potential
energy depends on ``theta``. With ``m_l = m_r`` the equations reduce to the report's
equation (5).

The symbolic derivation is done once per process and cached (:func:`derivation`);
:func:`linearize` substitutes a :class:`~vtolbook.params.VTOLParams` into the cached
Jacobians.

Examples
--------
>>> from vtolbook import mechanics
>>> from vtolbook.params import VTOLParams
>>> A, B = mechanics.linearize(VTOLParams.controlbook())
>>> A.shape, B.shape
((6, 6), (6, 2))
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

from vtolbook.params import VTOLParams

__all__ = [
    "Symbols",
    "Derivation",
    "symbols",
    "derivation",
    "param_values",
    "substitute",
    "hover_operating_point",
    "equilibria",
    "hover_jacobians",
    "linearize",
]


@dataclass(frozen=True)
class Symbols:
    """The sympy symbols of the derivation.

    Attributes
    ----------
    t : Symbol
        Time.
    z, h, theta : Function
        Generalized coordinates (``dynamicsymbols``), m, m, rad.
    mc, Jc, ml, mr, d, mu, g : Symbol
        Physical parameters (positive; ``mu`` nonnegative).
    f_l, f_r : Symbol
        Rotor forces, N (held constant over a sample, so plain symbols).
    F, tau : Symbol
        Total thrust and torque, for rewriting ``f_l, f_r``.
    """

    t: sp.Symbol
    z: sp.Function
    h: sp.Function
    theta: sp.Function
    mc: sp.Symbol
    Jc: sp.Symbol
    ml: sp.Symbol
    mr: sp.Symbol
    d: sp.Symbol
    mu: sp.Symbol
    g: sp.Symbol
    f_l: sp.Symbol
    f_r: sp.Symbol
    F: sp.Symbol
    tau: sp.Symbol

    @property
    def q(self) -> sp.Matrix:
        """Generalized coordinates ``(z, h, theta)``."""
        return sp.Matrix([self.z, self.h, self.theta])

    @property
    def qd(self) -> sp.Matrix:
        """Generalized speeds ``(zdot, hdot, thetadot)``."""
        return self.q.diff(self.t)

    @property
    def state(self) -> sp.Matrix:
        """State ``(z, h, theta, zdot, hdot, thetadot)``."""
        return sp.Matrix([*self.q, *self.qd])

    @property
    def inputs(self) -> sp.Matrix:
        """Input ``(f_l, f_r)``."""
        return sp.Matrix([self.f_l, self.f_r])

    @property
    def params(self) -> tuple[sp.Symbol, ...]:
        """Parameter symbols ``(m_c, J_c, m_l, m_r, d, mu, g)``, left rotor first.

        The book's order, which is also :class:`VTOLParams`' field order (without ``f_max``).
        """
        return (self.mc, self.Jc, self.ml, self.mr, self.d, self.mu, self.g)


@functools.cache
def symbols() -> Symbols:
    """Return the symbols used throughout the derivation (the same objects every call)."""
    z, h, theta = me.dynamicsymbols("z h theta")
    mc, Jc, ml, mr, d, g = sp.symbols("m_c J_c m_l m_r d g", positive=True)
    mu = sp.Symbol("mu", nonnegative=True)
    f_l, f_r = sp.symbols("f_l f_r", real=True)
    F, tau = sp.symbols("F tau", real=True)
    return Symbols(me.dynamicsymbols._t, z, h, theta, mc, Jc, ml, mr, d, mu, g,
                   f_l, f_r, F, tau)


@dataclass(frozen=True, eq=False)  # identity hash: results are cached per derivation
class Derivation:
    """Results of the Lagrangian derivation (all symbolic).

    Attributes
    ----------
    positions : dict[str, Matrix]
        Planar positions ``(horizontal, vertical)`` of ``"pod"``, ``"left"``, ``"right"``.
    velocities : dict[str, Matrix]
        Their time derivatives.
    kinetic_energy, potential_energy, lagrangian : Expr
        ``K``, ``P`` and ``L = K - P``.
    generalized_forces : Matrix
        Generalized forces of thrust and drag, ``Q`` (3x1), from virtual work.
    mass_matrix : Matrix
        ``M(q)`` in ``M(q) qddot = forcing``.
    forcing : Matrix
        Right-hand side ``forcing(q, qdot, u)``.
    method : LagrangesMethod
        The ``sympy.physics.mechanics`` object that formed the equations.
    """

    positions: dict
    velocities: dict
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    lagrangian: sp.Expr
    generalized_forces: sp.Matrix
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    method: me.LagrangesMethod

    @property
    def equations_of_motion(self) -> sp.Matrix:
        """``M(q) qddot - forcing``: the Euler-Lagrange equations, each equal to zero."""
        return self.method.eom

    def accelerations(self, simplify: bool = True) -> sp.Matrix:
        """Return ``qddot = M(q)^-1 forcing``, simplified unless `simplify` is False.

        The simplification takes tens of seconds (the result is cached); without it the
        entries are the raw LU solution, equal in value, for numerical use (``lambdify``).
        """
        if not simplify:
            return self.mass_matrix.LUsolve(self.forcing)
        return _simplified_accelerations(self)

    def state_derivative(self, simplify: bool = True) -> sp.Matrix:
        """Return ``xdot = (qdot, M^-1 forcing)`` as a 6x1 matrix in the state symbols.

        `simplify` as in :meth:`accelerations`.
        """
        s = symbols()
        return sp.Matrix([*s.qd, *self.accelerations(simplify=simplify)])


@functools.cache
def _simplified_accelerations(der: Derivation) -> sp.Matrix:
    return sp.simplify(der.mass_matrix.LUsolve(der.forcing))


@functools.cache
def derivation() -> Derivation:
    """Derive the equations of motion with :class:`sympy.physics.mechanics.LagrangesMethod`.

    Returns
    -------
    Derivation
        Cached: the same object on every call.
    """
    s = symbols()
    N = me.ReferenceFrame("N")                 # inertial: N.x horizontal (z), N.y up (h)
    B = me.ReferenceFrame("B")                 # body: B.x along the arm, B.y body-up
    B.orient_axis(N, N.z, s.theta)
    origin = me.Point("O")  # pragma: no mutate (a label: Point(None) changes no result)
    origin.set_vel(N, 0)
    pod = origin.locatenew("P_c", s.z * N.x + s.h * N.y)
    left = pod.locatenew("P_l", -s.d * B.x)
    right = pod.locatenew("P_r", s.d * B.x)
    for point in (pod, left, right):
        point.set_vel(N, point.pos_from(origin).dt(N))
    B.set_ang_vel(N, s.theta.diff(s.t) * N.z)

    # planar motion turns the pod about B.z only: J_c is the one inertia that matters
    body = me.RigidBody("pod", pod, B, s.mc, (s.Jc * me.outer(B.z, B.z), pod))
    rotor_l = me.Particle("rotor_l", left, s.ml)
    rotor_r = me.Particle("rotor_r", right, s.mr)
    height = {name: pt.pos_from(origin).dot(N.y) for name, pt in
              (("pod", pod), ("left", left), ("right", right))}
    body.potential_energy = s.mc * s.g * height["pod"]
    rotor_l.potential_energy = s.ml * s.g * height["left"]
    rotor_r.potential_energy = s.mr * s.g * height["right"]

    lagrangian = me.Lagrangian(N, body, rotor_l, rotor_r)
    zdot = s.z.diff(s.t)
    forces = [
        (left, s.f_l * B.y),                     # thrust along body-up at each rotor
        (right, s.f_r * B.y),
        (pod, -s.mu * zdot * N.x),               # momentum drag, horizontal only
    ]
    method = me.LagrangesMethod(lagrangian, list(s.q), forcelist=forces, frame=N)
    method.form_lagranges_equations()

    points = {"pod": pod, "left": left, "right": right}
    positions = {k: sp.Matrix([p.pos_from(origin).dot(N.x), p.pos_from(origin).dot(N.y)])
                 for k, p in points.items()}
    velocities = {k: v.diff(s.t) for k, v in positions.items()}
    kinetic = sum(b.kinetic_energy(N) for b in (body, rotor_l, rotor_r))
    potential = body.potential_energy + rotor_l.potential_energy + rotor_r.potential_energy
    # generalized forces by virtual work: Q_j = sum_i F_i . d p_i / d q_j
    Q = sp.Matrix([
        sum(vec.dot(pt.pos_from(origin).diff(qj, N)) for pt, vec in forces)
        for qj in s.q
    ])
    return Derivation(
        positions=positions,
        velocities=velocities,
        kinetic_energy=sp.expand(kinetic),
        potential_energy=sp.expand(potential),
        lagrangian=sp.expand(kinetic - potential),
        generalized_forces=sp.simplify(Q),
        mass_matrix=sp.simplify(method.mass_matrix),
        forcing=sp.simplify(method.forcing),
        method=method,
    )


def param_values(params: VTOLParams) -> dict[sp.Symbol, float]:
    """Return ``{symbol: value}`` for substituting a vehicle into symbolic results."""
    s = symbols()
    return {s.mc: params.mc, s.Jc: params.Jc, s.ml: params.ml, s.mr: params.mr,
            s.d: params.d, s.mu: params.mu, s.g: params.g}


def hover_operating_point() -> dict:
    """Return the hover operating point ``{symbol: expression}`` (symbolic in the parameters).

    Level (``theta = 0``), at rest, at ``z = h = 0`` (any position is an equilibrium);
    rotor forces ``f_l = (m_c/2 + m_l) g`` and ``f_r = (m_c/2 + m_r) g``, so that
    ``F = (m_c + m_l + m_r) g`` and ``tau = (m_r - m_l) g d``.
    """
    s = symbols()
    op = {x: 0 for x in s.state}
    op[s.f_l] = (s.mc / 2 + s.ml) * s.g
    op[s.f_r] = (s.mc / 2 + s.mr) * s.g
    return op


def substitute(expr, values: dict):
    """Substitute values for states (and anything else) into a derived expression.

    Velocities are replaced before coordinates: ``theta(t) -> 0`` first would turn
    ``Derivative(theta(t), t)`` into ``Derivative(0, t)``.
    """
    s = symbols()
    first = {k: v for k, v in values.items() if k in set(s.qd)}
    rest = {k: v for k, v in values.items() if k not in first}
    return expr.subs(first).subs(rest)


def _forcing_at_rest() -> sp.Matrix:
    """Return the forcing with every velocity zero and the rotor forces through ``F``, ``tau``.

    (Its own function so that a fast test checks it: a wrong one sends :func:`equilibria`'s
    ``sympy.solve`` into trigonometric systems it takes minutes over.)
    """
    s = symbols()
    rest = {v: 0 for v in s.qd}
    u_of = {s.f_l: (s.F - s.tau / s.d) / 2, s.f_r: (s.F + s.tau / s.d) / 2}
    return substitute(derivation().forcing, rest).subs(u_of)


def equilibria() -> list[dict]:
    """Solve for the equilibria: every state at rest where the forcing vanishes.

    Returns
    -------
    list of dict
        Each a solution ``{theta: ..., F: ..., tau: ...}``, with the rotor forces
        written through ``F`` and ``tau``. ``z`` and ``h`` are free.
    """
    s = symbols()
    residual = _forcing_at_rest()
    # The horizontal equation reads -F sin(theta) = 0. Solve it for theta first (sympy's
    # joint solve gives up on the trigonometric system), then the rest for (F, tau).
    solutions = []
    for theta_e in sp.solve(residual[0], s.theta):
        rest_eqs = [r.subs(s.theta, theta_e) for r in residual[1:]]
        for sol in sp.solve(rest_eqs, [s.F, s.tau], dict=True):
            if all(sp.simplify(r.subs(s.theta, theta_e).subs(sol)) == 0 for r in residual):
                solutions.append({s.theta: theta_e, s.F: sp.simplify(sol[s.F]),
                                  s.tau: sp.simplify(sol[s.tau])})
    return solutions


@functools.cache
def hover_jacobians() -> tuple[sp.Matrix, sp.Matrix]:
    """Return the symbolic Jacobians ``(A, B)`` of ``xdot = f(x, u)`` at hover.

    Since the forcing vanishes at hover, the derivative of ``M(q)^-1 forcing`` there
    is ``M^-1`` times the derivative of the forcing alone; the result is exact.
    """
    s = symbols()
    d = derivation()
    op = hover_operating_point()
    Minv = sp.simplify(substitute(d.mass_matrix, op).inv())
    dfdx = substitute(d.forcing.jacobian(s.state), op)
    dfdu = substitute(d.forcing.jacobian(s.inputs), op)
    top = sp.zeros(3).row_join(sp.eye(3))
    A = top.col_join(sp.simplify(Minv * dfdx))
    B = sp.zeros(3, 2).col_join(sp.simplify(Minv * dfdu))
    return A, B


@functools.cache
def _numeric_jacobians():
    s = symbols()
    A, B = hover_jacobians()
    # lambdify's default modules: numpy (with scipy first, which these rational entries
    # do not need)
    return sp.lambdify(s.params, A), sp.lambdify(s.params, B)


def linearize(params: VTOLParams) -> tuple[np.ndarray, np.ndarray]:
    """Return the numeric linearization ``(A, B)`` about hover.

    Parameters
    ----------
    params : VTOLParams
        The vehicle.

    Returns
    -------
    A : ndarray, shape (6, 6)
        For the state ``(z, h, theta, zdot, hdot, thetadot)``.
    B : ndarray, shape (6, 2)
        For the input ``(f_l, f_r)`` (deviations from the hover forces).
    """
    fA, fB = _numeric_jacobians()
    values = (params.mc, params.Jc, params.ml, params.mr, params.d, params.mu, params.g)
    # VTOLParams holds floats, so lambdify's arrays are new float arrays
    return fA(*values), fB(*values)
