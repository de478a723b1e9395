"""Numeric linear models of the VTOL about hover, as python-control objects.

All models are built from a :class:`~vtolbook.params.VTOLParams` by the formulas of
the linearization (chapter 4), never from typed-in numbers; the test suite holds
them against the sympy Jacobians of :mod:`vtolbook.mechanics`.

Signals are deviations from hover (the book writes them with a tilde):

========================  ===========================  ====================  ============
model                     state                        input                 output
========================  ===========================  ====================  ============
:func:`longitudinal`      ``(h, hdot)``                ``F_tilde`` (N)       ``h``
:func:`lateral`           ``(z, theta, zdot, thetadot)``  ``tau`` (N m)      ``(z, theta)``
:func:`hover_model`       ``(z, h, theta, zdot, hdot, thetadot)``  ``(f_l, f_r)`` (N)  all states
========================  ===========================  ====================  ============

The longitudinal/lateral split is exact only for equal rotor masses: with
``m_l != m_r`` the mass matrix couples pitch and altitude, and those two functions
refuse the vehicle (use :func:`hover_model`).
"""

from __future__ import annotations

import control
import numpy as np

from vtolbook.params import VTOLParams

__all__ = [
    "longitudinal",
    "lateral",
    "hover_model",
    "altitude_tf",
    "pitch_tf",
    "lateral_tf",
    "position_tf",
]


def _require_symmetric(params: VTOLParams, what: str) -> None:
    if not params.is_symmetric:
        raise ValueError(
            f"{what} assumes equal rotor masses, but m_l = {params.ml} kg and "
            f"m_r = {params.mr} kg: the pitch and altitude dynamics are then coupled. "
            "Use vtolbook.models.hover_model(params) for the coupled 6-state model."
        )


def longitudinal(params: VTOLParams) -> control.StateSpace:
    """Return the longitudinal (altitude) model ``hddot = F_tilde / M``.

    Parameters
    ----------
    params : VTOLParams
        The vehicle; needs ``m_l == m_r``.

    Returns
    -------
    control.StateSpace
        State ``(h, hdot)`` (m, m/s), input ``F_tilde`` (N, thrust above the hover
        thrust), output ``h`` (m).
    """
    _require_symmetric(params, "longitudinal()")
    M = params.total_mass
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0 / M]])
    C = np.array([[1.0, 0.0]])
    return control.ss(A, B, C, 0.0, states=["h", "hdot"], inputs=["F_tilde"],
                      outputs=["h"], name="longitudinal")


def lateral(params: VTOLParams) -> control.StateSpace:
    """Return the lateral model ``zddot = -g theta - (mu/M) zdot``, ``thetaddot = tau / J``.

    ``J = J_c + (m_l + m_r) d^2`` is the whole vehicle's pitch inertia.

    Parameters
    ----------
    params : VTOLParams
        The vehicle; needs ``m_l == m_r``.

    Returns
    -------
    control.StateSpace
        State ``(z, theta, zdot, thetadot)`` (m, rad, m/s, rad/s), input ``tau`` (N m),
        outputs ``(z, theta)``.
    """
    _require_symmetric(params, "lateral()")
    M, J, g = params.total_mass, params.inertia, params.g
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -g, -params.mu / M, 0.0],
        [0.0, 0.0, 0.0, 0.0],
    ])
    B = np.array([[0.0], [0.0], [0.0], [1.0 / J]])
    C = np.eye(2, 4)
    return control.ss(A, B, C, np.zeros((2, 1)), states=["z", "theta", "zdot", "thetadot"],
                      inputs=["tau"], outputs=["z", "theta"], name="lateral")


def hover_model(params: VTOLParams) -> control.StateSpace:
    """Return the full 6-state linearization about hover, exact also for ``m_l != m_r``.

    Built from :func:`vtolbook.mechanics.linearize` (the sympy Jacobians).

    Returns
    -------
    control.StateSpace
        State ``(z, h, theta, zdot, hdot, thetadot)``, inputs ``(f_l, f_r)`` (deviations
        from the hover rotor forces, N), outputs the full state.
    """
    from vtolbook.mechanics import linearize  # sympy is only needed here

    A, B = linearize(params)
    names = ["z", "h", "theta", "zdot", "hdot", "thetadot"]
    return control.ss(A, B, np.eye(6), np.zeros((6, 2)), states=names,
                      inputs=["f_l", "f_r"], outputs=names, name="hover")


def altitude_tf(params: VTOLParams) -> control.TransferFunction:
    """Return ``H(s)/F_tilde(s) = 1 / (M s^2)`` (m/N)."""
    _require_symmetric(params, "altitude_tf()")
    return control.tf([1.0 / params.total_mass], [1.0, 0.0, 0.0],
                      inputs="F_tilde", outputs="h", name="altitude")


def pitch_tf(params: VTOLParams) -> control.TransferFunction:
    """Return ``Theta(s)/tau(s) = 1 / (J s^2)`` with ``J = J_c + (m_l + m_r) d^2`` (rad/(N m))."""
    _require_symmetric(params, "pitch_tf()")
    return control.tf([1.0 / params.inertia], [1.0, 0.0, 0.0],
                      inputs="tau", outputs="theta", name="pitch")


def lateral_tf(params: VTOLParams) -> control.TransferFunction:
    """Return ``Z(s)/Theta(s) = -g / (s (s + mu/M))`` (m/rad).

    The vehicle moves sideways by tilting its thrust: a positive pitch (right rotor
    up) pushes it towards negative ``z``, hence the minus sign.
    """
    _require_symmetric(params, "lateral_tf()")
    return control.tf([-params.g], [1.0, params.mu / params.total_mass, 0.0],
                      inputs="theta", outputs="z", name="lateral_position")


def position_tf(params: VTOLParams) -> control.TransferFunction:
    """Return the open-loop cascade ``Z(s)/tau(s) = -g / (J s^3 (s + mu/M))`` (m/(N m)).

    The series connection of :func:`pitch_tf` and :func:`lateral_tf`, with its signals
    named ``tau`` and ``z`` (a plain product of the two would lose the names).
    """
    cascade = lateral_tf(params) * pitch_tf(params)
    return control.tf(cascade.num, cascade.den, inputs="tau", outputs="z",
                      name="lateral_cascade")
