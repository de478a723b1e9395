r"""Gain design: pure functions from models and numbers to gains.

The chapters derive each step by hand (sympy, a few lines of numpy); these functions do
the same for later chapters and for slider panels. Nothing here simulates or stores state.

Classical design (Part II, chapters 7-10):

- :func:`natural_frequency` -- the rise-time rule ``omega_n = 2.2 / t_r``.
- :func:`second_order_poles` -- the two poles of ``s^2 + 2 zeta omega_n s + omega_n^2``.
- :func:`pd_gains` -- PD gains that place the closed loop of ``b0 / (s^2 + a1 s + a0)``.
- :func:`successive_loop_closure` -- the VTOL's altitude, pitch and position PD gains.

State-space design (Part III, chapters 11-14, and the quadcopter):

- :func:`bass_gura` -- state feedback ``u = -K x`` for a single input, by the Bass-Gura
  formula ``K = (alpha - a) A_a^{-1} C^{-1}``.
- :func:`reference_gain` -- ``k_r = -1 / (C_r (A - B K)^{-1} B)``.
- :func:`augment_integrator` -- the system with the integral of the error appended.
- :func:`observer_gain` -- ``L`` with ``eig(A - L C)`` at the given poles, any number of
  outputs, by duality.

Conventions (as in the BYU book, Beard et al., *Introduction to Feedback Control using
Design Studies*): state feedback ``u = -K x + k_r r``; integral action
``x_I' = r - C_r x``, ``u = -K x - k_I x_I``; observer
``xhat' = A xhat + B u + L (y - C xhat)``.

Every function checks its input and raises :class:`ValueError` with a message that names
what is wrong: a pole without its conjugate, a pole in the right half-plane, the wrong
number of poles, the rank of an uncontrollable or unobservable pair, a plant of another
form, a rise time that is not positive, a bandwidth separation below 1.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vtolbook.params import VTOLParams

__all__ = [
    "RISE_TIME_FACTOR",
    "PDGains",
    "SLCGains",
    "SLC_GAIN_NAMES",
    "slc_gain_values",
    "natural_frequency",
    "second_order_poles",
    "pd_gains",
    "successive_loop_closure",
    "controllability_matrix",
    "observability_matrix",
    "bass_gura",
    "reference_gain",
    "augment_integrator",
    "observer_gain",
]

#: The rise-time rule ``omega_n t_r = 2.2`` (10-90 % rise time, good near zeta = 0.7).
RISE_TIME_FACTOR = 2.2


# --------------------------------------------------------------------------- checks
def _positive(name: str, value, unit: str = "") -> float:
    """Return ``value`` as a float, or raise if it is not a positive finite number."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be a positive finite number{unit}, got {value!r}")
    return float(value)


def _pole_array(poles, n: int | None, what: str) -> np.ndarray:
    """Check a set of desired poles and return it as a complex array.

    The set must have ``n`` entries (if ``n`` is given), be closed under complex
    conjugation (so the gains are real), and lie in the open left half-plane.
    """
    try:
        p = np.asarray(poles, dtype=complex).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: poles must be numbers, got {poles!r}") from None
    if p.size == 0:
        raise ValueError(f"{what}: no poles given")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what}: poles must be finite, got {p}")
    if n is not None and p.size != n:
        raise ValueError(
            f"{what}: {p.size} poles given for a system with {n} states; give exactly {n}"
        )
    tol = 1e-9 * max(1.0, float(np.max(np.abs(p))))
    rhp = p[p.real >= 0.0]
    if rhp.size:
        raise ValueError(
            f"{what}: pole(s) {_fmt(rhp)} not in the open left half-plane; every desired pole "
            "needs a negative real part (a pole at or right of the imaginary axis gives a loop "
            "that does not settle)"
        )
    # each complex pole needs its conjugate, with the same multiplicity
    unmatched = list(p[np.abs(p.imag) > tol])
    while unmatched:
        q = unmatched.pop()
        j = int(np.argmin([abs(r - q.conjugate()) for r in unmatched])) if unmatched else -1
        if j < 0 or abs(unmatched[j] - q.conjugate()) > tol:
            raise ValueError(
                f"{what}: pole {_fmt([q])} has no complex-conjugate partner "
                f"{_fmt([q.conjugate()])} in {_fmt(p)}; real gains need conjugate pairs"
            )
        unmatched.pop(j)
    return p


def _fmt(values) -> str:
    """Format poles (a 1-D sequence: every caller has one) compactly for error messages."""
    out = []
    for v in np.asarray(values, dtype=complex):
        out.append(f"{v.real:.6g}" if v.imag == 0 else f"{v.real:.6g}{v.imag:+.6g}j")
    return "[" + ", ".join(out) + "]"


def _matrix(name: str, value, rows: int | None = None, cols: int | None = None,
            flat: str | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array with the given shape, or raise.

    ``flat="row"`` or ``"column"`` says how a 1-D input is read (a row of ``C`` or ``K``, a
    column ``B``).
    """
    try:
        M = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real matrix, got {value!r}") from None
    if M.ndim == 1 and flat is not None:
        M = M.reshape((1, -1) if flat == "row" else (-1, 1))
    if M.ndim != 2:
        raise ValueError(f"{name} must be a 2-D matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has non-finite entries")
    if (rows is not None and M.shape[0] != rows) or (cols is not None and M.shape[1] != cols):
        want = f"({'n' if rows is None else rows}, {'m' if cols is None else cols})"
        raise ValueError(f"{name} has shape {M.shape}, expected {want}")
    return M


def _square(name: str, value) -> np.ndarray:
    A = _matrix(name, value)
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be square, got shape {A.shape}")
    return A


def _char_coefficients(poles: np.ndarray) -> np.ndarray:
    """Return ``(a_1, ..., a_n)`` of ``prod (s - p_i) = s^n + a_1 s^(n-1) + ... + a_n`` (real)."""
    return np.real(np.poly(poles))[1:]


# ------------------------------------------------------------------ classical design
def natural_frequency(rise_time: float) -> float:
    """Return the natural frequency for a given rise time by the rule ``omega_n = 2.2 / t_r``.

    The rule (Beard et al.; the VTOL report) approximates the 10-90 % rise time of a
    second-order step response ``omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2)``; it is
    good near ``zeta = 0.7`` (the exact value there is ``omega_n t_r = 2.15``) and
    increasingly wrong away from it (chapter 7 shows by how much).

    Parameters
    ----------
    rise_time : float
        Desired rise time ``t_r``, s; positive.

    Returns
    -------
    float
        ``omega_n``, rad/s.

    Raises
    ------
    ValueError
        If ``rise_time`` is not a positive finite number.

    Examples
    --------
    >>> natural_frequency(0.8)
    2.75
    """
    return RISE_TIME_FACTOR / _positive("rise_time", rise_time, "s")


def second_order_poles(omega_n: float, zeta: float) -> np.ndarray:
    """Return the two roots of ``s^2 + 2 zeta omega_n s + omega_n^2``.

    Parameters
    ----------
    omega_n : float
        Natural frequency, rad/s; positive.
    zeta : float
        Damping ratio; positive (``zeta < 1`` gives a conjugate pair, ``zeta >= 1`` two real
        poles).

    Returns
    -------
    ndarray, shape (2,), complex
        The poles, the one with positive imaginary part (or the slower real one) first.

    Examples
    --------
    >>> second_order_poles(2.0, 1.0)
    array([-2.+0.j, -2.+0.j])
    """
    wn = _positive("omega_n", omega_n, "rad/s")
    z = _positive("zeta", zeta)
    if z < 1.0:
        wd = wn * math.sqrt(1.0 - z * z)
        return np.array([complex(-z * wn, wd), complex(-z * wn, -wd)])
    r = wn * math.sqrt(z * z - 1.0)
    return np.array([complex(-z * wn + r, 0.0), complex(-z * wn - r, 0.0)])


@dataclass(frozen=True)
class PDGains:
    """PD gains from :func:`pd_gains`.

    Attributes
    ----------
    kp : float
        Proportional gain (units of the plant input per unit of its output).
    kd : float
        Derivative gain (plant input per unit of output rate).
    """

    kp: float
    kd: float


def _second_order_plant(plant) -> tuple[float, float, float]:
    """Return ``(b0, a1, a0)`` of a plant ``b0 / (s^2 + a1 s + a0)``, or raise."""
    try:
        num, den, dt = plant.num, plant.den, plant.dt
        ninputs, noutputs = plant.ninputs, plant.noutputs
    except AttributeError:
        raise ValueError(
            f"plant must be a python-control TransferFunction b0/(s^2 + a1 s + a0), got "
            f"{type(plant).__name__}"
        ) from None
    if (ninputs, noutputs) != (1, 1):
        raise ValueError(f"plant must be single-input single-output, got {noutputs}x{ninputs}")
    if dt not in (0, None):
        raise ValueError("plant must be a continuous-time transfer function (dt = 0)")
    num = np.trim_zeros(np.atleast_1d(np.asarray(num[0][0], dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den[0][0], dtype=float)), "f")
    if den.size != 3 or num.size != 1 or num[0] == 0:
        raise ValueError(
            f"pd_gains needs a plant b0 / (s^2 + a1 s + a0) with no zeros; this plant has "
            f"numerator degree {num.size - 1} and denominator degree {den.size - 1} "
            f"({plant!s}).".replace("\n", " ")
        )
    b0, a1, a0 = num[0] / den[0], den[1] / den[0], den[2] / den[0]
    return float(b0), float(a1), float(a0)


def pd_gains(plant, poles: Sequence[complex]) -> PDGains:
    r"""Return PD gains that put the closed loop of a second-order plant at two poles.

    For the plant ``P(s) = b0 / (s^2 + a1 s + a0)`` and the control
    ``u = k_P (r - y) - k_D y'`` (or ``k_D`` on the error: the characteristic polynomial is
    the same), the closed loop has the characteristic polynomial

    .. math:: s^2 + (a_1 + b_0 k_D)\,s + (a_0 + b_0 k_P),

    so matching it with ``(s - p_1)(s - p_2) = s^2 + \alpha_1 s + \alpha_0`` gives
    ``k_P = (alpha_0 - a_0) / b_0`` and ``k_D = (alpha_1 - a_1) / b_0``.

    Parameters
    ----------
    plant : control.TransferFunction
        A continuous-time SISO plant ``b0 / (s^2 + a1 s + a0)`` (no zeros), for example
        :func:`vtolbook.models.altitude_tf`.
    poles : sequence of two complex
        The desired closed-loop poles: two real poles or a complex-conjugate pair, both with
        negative real part.

    Returns
    -------
    PDGains
        ``kp``, ``kd``.

    Raises
    ------
    ValueError
        If the plant is not of that form, or the poles are not two, not a real or
        conjugate pair, or not in the open left half-plane.

    Examples
    --------
    >>> import control
    >>> g = pd_gains(control.tf([2.0], [1.0, 0.0, 0.0]), [-1.0, -3.0])
    >>> float(g.kp), float(g.kd)
    (1.5, 2.0)
    """
    b0, a1, a0 = _second_order_plant(plant)
    p = _pole_array(poles, 2, "pd_gains")
    alpha1, alpha0 = _char_coefficients(p)
    return PDGains(kp=float((alpha0 - a0) / b0), kd=float((alpha1 - a1) / b0))


@dataclass(frozen=True)
class SLCGains:
    """Gains of the VTOL's successive-loop-closure design (:func:`successive_loop_closure`).

    Attributes
    ----------
    kp_h, kd_h : float
        Altitude loop: thrust deviation ``F_tilde = kp_h (h_r - h) - kd_h hdot`` (N/m, N s/m).
    kp_theta, kd_theta : float
        Inner pitch loop: ``tau = kp_theta (theta_r - theta) - kd_theta thetadot``
        (N m/rad, N m s/rad).
    kp_z, kd_z : float
        Outer position loop: ``theta_r = kp_z (z_r - z) - kd_z zdot`` (rad/m, rad s/m);
        both negative, since a positive pitch moves the vehicle towards negative z.
    dc_theta : float
        DC gain of the closed inner loop ``theta / theta_r`` (1 for the VTOL's PD loop),
        which the outer design multiplies into its plant.
    """

    kp_h: float
    kd_h: float
    kp_theta: float
    kd_theta: float
    kp_z: float
    kd_z: float
    dc_theta: float


#: The six loop gains of an :class:`SLCGains` (``dc_theta`` is derived, not a gain).
SLC_GAIN_NAMES = ("kp_h", "kd_h", "kp_theta", "kd_theta", "kp_z", "kd_z")


def slc_gain_values(gains) -> dict[str, float]:
    """Return the six loop gains of `gains` as floats, keyed by :data:`SLC_GAIN_NAMES`.

    Raises
    ------
    ValueError
        If `gains` is not an :class:`SLCGains` (or lacks a gain, or one is not a number).
    """
    try:
        return {name: float(getattr(gains, name)) for name in SLC_GAIN_NAMES}
    except (AttributeError, TypeError, ValueError):
        raise ValueError(f"gains must be an SLCGains from design.successive_loop_closure, "
                         f"got {gains!r}") from None


def successive_loop_closure(
    params: VTOLParams,
    *,
    tr_h: float = 8.0,
    tr_theta: float = 0.8,
    separation: float = 10.0,
    zeta_h: float = 0.707,
    zeta_theta: float = 0.707,
    zeta_z: float = 0.707,
) -> SLCGains:
    r"""Return the VTOL's PD gains by successive loop closure (report §8, BYU F.8).

    Three PD loops about hover, each placed by :func:`pd_gains` with
    ``omega_n = 2.2 / t_r`` and its damping ratio:

    1. altitude, ``H/F_tilde = 1 / (M s^2)``, rise time ``tr_h``;
    2. inner pitch loop, ``Theta/tau = 1 / (J s^2)`` with the whole vehicle's inertia
       ``J = J_c + (m_l + m_r) d^2`` (not ``J_c``), rise time ``tr_theta``;
    3. outer position loop, ``Z/Theta_r = dc_theta (-g) / (s (s + mu/M))``, with the inner
       loop replaced by its DC gain ``dc_theta``, rise time ``separation * tr_theta``.

    Parameters
    ----------
    params : VTOLParams
        The vehicle the design is made for (equal rotor masses: the split into altitude
        and lateral loops is exact only then).
    tr_h, tr_theta : float, optional
        Rise times of the altitude and pitch loops, s; positive.
    separation : float, optional
        Ratio of the outer (position) rise time to the inner (pitch) rise time; at least 1
        (the design assumes the inner loop is much faster, 5-10 typically).
    zeta_h, zeta_theta, zeta_z : float, optional
        Damping ratios of the three loops; positive.

    Returns
    -------
    SLCGains

    Raises
    ------
    ValueError
        For a rise time or damping ratio that is not positive, a separation below 1, or a
        vehicle with unequal rotor masses.

    Examples
    --------
    >>> g = successive_loop_closure(VTOLParams.controlbook())
    >>> round(g.kp_theta / VTOLParams.controlbook().inertia, 4)  # omega_theta^2 = 2.75^2
    7.5625
    """
    from vtolbook import models  # python-control is imported lazily by models

    tr_h = _positive("tr_h", tr_h, "s")
    tr_theta = _positive("tr_theta", tr_theta, "s")
    sep = _positive("separation", separation)
    if sep < 1.0:
        raise ValueError(
            f"separation must be >= 1 (the outer position loop slower than the inner pitch "
            f"loop), got {separation!r}; successive loop closure assumes the inner loop has "
            "settled, which needs a separation of 5-10"
        )
    for name, z in (("zeta_h", zeta_h), ("zeta_theta", zeta_theta), ("zeta_z", zeta_z)):
        _positive(name, z)

    alt = pd_gains(models.altitude_tf(params),
                   second_order_poles(natural_frequency(tr_h), zeta_h))
    pitch_plant = models.pitch_tf(params)
    pitch = pd_gains(pitch_plant, second_order_poles(natural_frequency(tr_theta), zeta_theta))
    # inner closed loop theta/theta_r = kp b0 / (s^2 + (a1 + b0 kd) s + a0 + b0 kp), at s = 0
    b0, _, a0 = _second_order_plant(pitch_plant)
    dc_theta = b0 * pitch.kp / (a0 + b0 * pitch.kp)
    outer = pd_gains(dc_theta * models.lateral_tf(params),
                     second_order_poles(natural_frequency(sep * tr_theta), zeta_z))
    return SLCGains(kp_h=alt.kp, kd_h=alt.kd, kp_theta=pitch.kp, kd_theta=pitch.kd,
                    kp_z=outer.kp, kd_z=outer.kd, dc_theta=float(dc_theta))


# --------------------------------------------------------------- state-space design
def controllability_matrix(A, B) -> np.ndarray:
    """Return ``[B, A B, ..., A^(n-1) B]``, shape ``(n, n m)``.

    Raises
    ------
    ValueError
        If ``A`` is not square or ``B`` has another number of rows.
    """
    A = _square("A", A)
    return _krylov(A, _matrix("B", B, flat="column", rows=A.shape[0]))


def observability_matrix(A, C) -> np.ndarray:
    """Return ``[C; C A; ...; C A^(n-1)]``, shape ``(n p, n)``.

    Raises
    ------
    ValueError
        If ``A`` is not square or ``C`` has another number of columns.
    """
    A = _square("A", A)
    # the dual: observability of (A, C) is controllability of (A^T, C^T)
    return _krylov(A.T, _matrix("C", C, flat="row", cols=A.shape[0]).T).T


def _krylov(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Return ``[B, A B, ..., A^(n-1) B]``."""
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def _rank(M: np.ndarray) -> int:
    """Numerical rank, with the tolerance taken relative to the largest singular value.

    Each column block of a controllability matrix is scaled first, so that the large
    powers of ``A`` do not swamp the small ones (``1/J`` and ``g`` differ by orders).
    """
    norms = np.linalg.norm(M, axis=0)
    norms[norms == 0] = 1.0
    return int(np.linalg.matrix_rank(M / norms, tol=1e-9 * max(M.shape)))


def bass_gura(A, B, poles) -> np.ndarray:
    r"""Return the state-feedback gain ``K`` of a single-input system by the Bass-Gura formula.

    With ``s^n + a_1 s^(n-1) + ... + a_n`` the open-loop and ``s^n + alpha_1 s^(n-1) + ...
    + alpha_n`` the desired characteristic polynomials,

    .. math:: K = (\alpha - a)\,\mathcal{A}^{-1}\,\mathcal{C}^{-1},

    where ``alpha - a`` is the row of coefficient differences, ``C = [B, A B, ...,
    A^(n-1) B]`` the controllability matrix and ``A_a`` the upper-triangular Toeplitz matrix
    with first row ``(1, a_1, ..., a_(n-1))``. Then ``eig(A - B K)`` are the poles.

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    B : array_like, shape (n, 1)
        Input matrix of the single input.
    poles : sequence of n complex
        Desired closed-loop poles: conjugate pairs, negative real parts (repeated poles
        are allowed).

    Returns
    -------
    ndarray, shape (1, n)
        ``K`` for the control ``u = -K x``.

    Raises
    ------
    ValueError
        If ``B`` has more than one column, the number of poles is not ``n``, a pole lacks
        its conjugate or has a non-negative real part, or ``(A, B)`` is not controllable
        (the message gives the rank of the controllability matrix).

    Examples
    --------
    >>> bass_gura([[0, 1], [0, 0]], [[0], [1]], [-1, -2])
    array([[2., 3.]])
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _matrix("B", B, flat="column", rows=n)
    if B.shape[1] != 1:
        raise ValueError(
            f"bass_gura is for a single input: B has {B.shape[1]} columns (shape {B.shape}); "
            "for several inputs use control.place, or design through one input at a time"
        )
    p = _pole_array(poles, n, "bass_gura")
    Cm = controllability_matrix(A, B)
    rank = _rank(Cm)
    if rank < n:
        raise ValueError(
            f"(A, B) is not controllable: its controllability matrix has rank {rank}, not "
            f"{n}, so not every pole can be placed"
        )
    a = _char_coefficients(np.linalg.eigvals(A))
    alpha = _char_coefficients(p)
    Aa = np.eye(n)
    for k in range(1, n):
        Aa += np.diag(np.full(n - k, a[k - 1]), k)
    # K = (alpha - a) Aa^-1 Cm^-1, solved as K (Cm Aa) = alpha - a
    K = np.linalg.solve((Cm @ Aa).T, (alpha - a)).reshape(1, n)
    return K


def reference_gain(A, B, C_r, K) -> float:
    r"""Return the reference gain ``k_r = -1 / (C_r (A - B K)^{-1} B)``.

    With ``u = -K x + k_r r`` the closed loop ``x' = (A - B K) x + B k_r r`` has the DC gain
    ``-C_r (A - B K)^{-1} B k_r`` from ``r`` to ``C_r x``; this ``k_r`` makes it 1, so a
    constant reference is tracked without steady-state error on the nominal model.

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    B : array_like, shape (n, 1)
        Input matrix.
    C_r : array_like, shape (1, n)
        The output to track.
    K : array_like, shape (1, n)
        State-feedback gain, ``u = -K x``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For wrong shapes, a closed loop ``A - B K`` with an eigenvalue at zero (singular),
        or a loop whose DC gain to ``C_r x`` is zero (the output cannot be moved).

    Examples
    --------
    >>> reference_gain([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[2, 3]])
    2.0
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _matrix("B", B, flat="column", rows=n, cols=1)
    C_r = _matrix("C_r", C_r, flat="row", rows=1, cols=n)
    K = _matrix("K", K, flat="row", rows=1, cols=n)
    Acl = A - B @ K
    if np.linalg.cond(Acl) > 1e12:
        raise ValueError(
            "A - B K is singular (a closed-loop pole at s = 0), so the loop has no finite DC "
            f"gain; eigenvalues {_fmt(np.linalg.eigvals(Acl))}"
        )
    dc = float((C_r @ np.linalg.solve(Acl, B)).item())
    if abs(dc) < 1e-12 * max(1.0, np.abs(B).max()):
        raise ValueError("C_r (A - B K)^-1 B is zero: the input cannot move the output C_r x "
                         "in steady state, so no reference gain exists")
    return -1.0 / dc


def augment_integrator(A, B, C_r) -> tuple[np.ndarray, np.ndarray]:
    r"""Append the integral of the tracking error as the last state(s).

    With ``x_I' = r - C_r x`` (BYU convention),

    .. math::

        A_I = \begin{bmatrix} A & 0 \\ -C_r & 0 \end{bmatrix}, \quad
        B_I = \begin{bmatrix} B \\ 0 \end{bmatrix},

    and the control ``u = -K x - k_I x_I``, i.e. ``u = -[K, k_I] [x; x_I]`` with
    ``[K, k_I]`` placed for ``(A_I, B_I)`` (e.g. by :func:`bass_gura`).

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    B : array_like, shape (n, m)
        Input matrix.
    C_r : array_like, shape (q, n)
        The output(s) whose error is integrated (usually one row).

    Returns
    -------
    A_I : ndarray, shape (n + q, n + q)
    B_I : ndarray, shape (n + q, m)

    Examples
    --------
    >>> A_I, B_I = augment_integrator([[0, 1], [0, 0]], [[0], [1]], [[1, 0]])
    >>> A_I
    array([[ 0.,  1.,  0.],
           [ 0.,  0.,  0.],
           [-1., -0.,  0.]])
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _matrix("B", B, flat="column", rows=n)
    C_r = _matrix("C_r", C_r, flat="row", cols=n)
    q, m = C_r.shape[0], B.shape[1]
    A_I = np.block([[A, np.zeros((n, q))], [-C_r, np.zeros((q, q))]])
    B_I = np.vstack([B, np.zeros((q, m))])
    return A_I, B_I


def observer_gain(A, C, poles) -> np.ndarray:
    r"""Return the observer gain ``L`` that puts ``eig(A - L C)`` at the given poles.

    By duality: the observer error ``e' = (A - L C) e`` has the eigenvalues of its
    transpose ``A^T - C^T L^T``, a state-feedback problem for ``(A^T, C^T)``. For one output
    ``L^T`` is :func:`bass_gura` of the dual pair; for several outputs it is placed by
    :func:`scipy.signal.place_poles` (robust pole assignment), which accepts a pole repeated
    up to as many times as there are independent outputs.

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    C : array_like, shape (p, n)
        Measured outputs ``y = C x``.
    poles : sequence of n complex
        Desired observer poles: conjugate pairs, negative real parts.

    Returns
    -------
    ndarray, shape (n, p)
        ``L`` for the observer ``xhat' = A xhat + B u + L (y - C xhat)``.

    Raises
    ------
    ValueError
        If the shapes disagree, the number of poles is not ``n``, a pole lacks its
        conjugate or has a non-negative real part, ``(A, C)`` is not observable (the message
        gives the rank of the observability matrix), or a pole is repeated more often than
        the outputs allow.

    Examples
    --------
    >>> observer_gain([[0, 1], [0, 0]], [[1, 0]], [-10, -10])
    array([[ 20.],
           [100.]])
    """
    A = _square("A", A)
    n = A.shape[0]
    C = _matrix("C", C, flat="row", cols=n)
    p_out = C.shape[0]
    p = _pole_array(poles, n, "observer_gain")
    rank = _rank(observability_matrix(A, C).T)
    if rank < n:
        raise ValueError(
            f"(A, C) is not observable: its observability matrix has rank {rank}, not {n}, "
            "so the outputs do not determine every state and not every observer pole can be "
            "placed"
        )
    if p_out == 1:
        return bass_gura(A.T, C.T, p).T
    C_rank = _rank(C.T)
    values, counts = _multiplicities(p)
    worst = int(np.argmax(counts))
    if counts[worst] > C_rank:
        raise ValueError(
            f"observer_gain: pole {_fmt([values[worst]])} is repeated {counts[worst]} times, but "
            f"C has only {C_rank} independent outputs; a pole can be repeated at most that "
            "often (move the copies apart slightly)"
        )
    key = (A.shape, A.tobytes(), C.shape, C.tobytes(), tuple(np.sort_complex(p).tolist()))
    return _robust_observer_gain(*key).copy()


@functools.lru_cache(maxsize=128)
def _robust_observer_gain(A_shape, A_bytes, C_shape, C_bytes, poles) -> np.ndarray:
    """``L`` by :func:`scipy.signal.place_poles` on the dual pair, cached.

    The robust (Tits-Yang) placement costs milliseconds of Python; a slider panel asks
    for the same design again whenever a slider returns to a value, so the result is kept
    (the function is pure; callers get a copy).
    """
    from scipy.signal import place_poles

    A = np.frombuffer(A_bytes).reshape(A_shape)
    C = np.frombuffer(C_bytes).reshape(C_shape)
    p = np.array(poles, dtype=complex)
    result = place_poles(A.T, C.T, p, method="YT")
    L = np.real(result.gain_matrix).T
    achieved = np.sort_complex(np.linalg.eigvals(A - L @ C))
    if not np.allclose(achieved, np.sort_complex(p), rtol=1e-6, atol=1e-8 * np.abs(p).max()):
        raise ValueError(
            f"observer_gain: placement did not converge (eig(A - L C) = {_fmt(achieved)}, "
            f"wanted {_fmt(p)}); try poles that are not repeated"
        )
    L.flags.writeable = False
    return L


def _multiplicities(p: np.ndarray) -> tuple[list[complex], list[int]]:
    """Group nearly equal poles; return the distinct values and how often each occurs."""
    tol = 1e-9 * max(1.0, float(np.abs(p).max()))
    values: list[complex] = []
    counts: list[int] = []
    for q in p:
        for i, v in enumerate(values):
            if abs(q - v) <= tol:
                counts[i] += 1
                break
        else:
            values.append(complex(q))
            counts.append(1)
    return values, counts
