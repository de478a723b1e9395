r"""The mixer: rotor forces ``(f_l, f_r)`` <-> total thrust and torque ``(F, tau)``.

The book's input convention (DESIGN.md, at the repository root): ``u = (f_l, f_r)`` in
newtons, left rotor first. The mixer is the linear map

.. math::

    \begin{pmatrix} F \\ \tau \end{pmatrix} = \Gamma \begin{pmatrix} f_l \\ f_r \end{pmatrix},
    \qquad \Gamma = \begin{pmatrix} 1 & 1 \\ -d & d \end{pmatrix},
    \qquad \Gamma^{-1} = \frac12 \begin{pmatrix} 1 & -1/d \\ 1 & 1/d \end{pmatrix},

i.e. ``F = f_l + f_r`` and ``tau = d (f_r - f_l)``. :func:`force_torque` is Γ and
:func:`rotor_forces` is Γ⁻¹; these two functions (and :func:`float_mixer`, their float
branches for one vehicle, which the simulator's per-sample loops call) are the only place
the map is written down.
"""

from __future__ import annotations

import numpy as np

from vtolbook.params import VTOLParams

__all__ = ["force_torque", "rotor_forces", "float_mixer"]


def force_torque(f_l, f_r, params: VTOLParams):
    """Return total thrust and pitch torque from the two rotor forces (the mixer Γ).

    Parameters
    ----------
    f_l, f_r : float or array_like
        Left and right rotor forces, N.
    params : VTOLParams
        The vehicle (only the arm ``d`` is used).

    Returns
    -------
    F : float or ndarray
        Total thrust ``f_l + f_r``, N.
    tau : float or ndarray
        Torque ``d (f_r - f_l)``, N m (positive pitches the vehicle counter-clockwise,
        right rotor up).
    """
    if isinstance(f_l, float | int) and isinstance(f_r, float | int):  # fast path: sliders
        return float(f_l + f_r), params.d * (f_r - f_l)
    f_l = np.asarray(f_l, dtype=float)
    f_r = np.asarray(f_r, dtype=float)
    F = f_l + f_r
    tau = params.d * (f_r - f_l)
    return (F.item(), tau.item()) if F.ndim == 0 else (F, tau)


def rotor_forces(F, tau, params: VTOLParams):
    """Return the rotor forces that produce a total thrust and a torque (the inverse mixer Γ⁻¹).

    Inverse of :func:`force_torque`: ``f_l = (F - tau/d)/2``, ``f_r = (F + tau/d)/2``.

    Parameters
    ----------
    F : float or array_like
        Total thrust, N.
    tau : float or array_like
        Pitch torque, N m.
    params : VTOLParams
        The vehicle (only the arm ``d`` is used).

    Returns
    -------
    f_l, f_r : float or ndarray
        Left and right rotor forces, N (not clipped to ``[0, f_max]``).
    """
    if isinstance(F, float | int) and isinstance(tau, float | int):  # fast path: controllers
        return 0.5 * (F - tau / params.d), 0.5 * (F + tau / params.d)
    F = np.asarray(F, dtype=float)
    tau = np.asarray(tau, dtype=float)
    f_l = 0.5 * (F - tau / params.d)
    f_r = 0.5 * (F + tau / params.d)
    return (f_l.item(), f_r.item()) if f_l.ndim == 0 else (f_l, f_r)


def float_mixer(params: VTOLParams):
    """Return ``(force_torque, rotor_forces)`` on floats, for one vehicle (fast paths).

    ``force_torque(f_l, f_r) -> (F, tau)`` and ``rotor_forces(F, tau) -> (f_l, f_r)`` are
    the float branches of :func:`force_torque` and :func:`rotor_forces` with the arm bound,
    the same arithmetic (so the same numbers to the bit), for the per-sample loops of the
    controllers' fast paths, which call them 2000 times a flight.

    Parameters
    ----------
    params : VTOLParams
        The vehicle (only the arm ``d`` is used).
    """
    d = params.d

    def to_force_torque(f_l: float, f_r: float) -> tuple[float, float]:
        return f_l + f_r, d * (f_r - f_l)

    def to_rotor_forces(F: float, tau: float) -> tuple[float, float]:
        q = tau / d
        return 0.5 * (F - q), 0.5 * (F + q)

    return to_force_torque, to_rotor_forces
