"""Physical parameters of the planar VTOL vehicle.

Every number the book uses for the vehicle lives in one frozen dataclass,
:class:`VTOLParams`. Linear models, simulators and gain designs take a
``VTOLParams`` and derive what they need from it; nothing else in the package
stores a physical number.

Two presets exist:

* :meth:`VTOLParams.seed` -- the vehicle of the VTOL design-study report
  (section 1 of the report, rotor limit from its section 8f). This is the
  default, and it **cannot hover**: its weight is 25.5 N, its two rotors give
  at most 20 N.
* :meth:`VTOLParams.controlbook` -- the vehicle of Beard, McLain, Peterson &
  Killpack, *Introduction to Feedback Control using Design Studies* (BYU),
  design study F.

Wherever the rotor limit matters the chapters fly :meth:`VTOLParams.hoverable`,
which keeps a vehicle that can hover as it is and gives one that cannot rotors
with a thrust-to-weight ratio of 2 (:meth:`VTOLParams.seed_feasible` for the
seed vehicle); chapter 1 explains that choice.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

__all__ = ["VTOLParams", "PARAMS_ENV_VAR"]

#: Environment variable that selects the book's vehicle (``seed`` or ``controlbook``).
PARAMS_ENV_VAR = "VTOLBOOK_PARAMS"

#: Thrust-to-weight ratio given to a vehicle whose own rotors cannot lift it.
FEASIBLE_THRUST_TO_WEIGHT = 2.0

# Fields scaled by :meth:`VTOLParams.perturbed`; gravity is not a vehicle property. This order
# fixes which random factor scales which field, so a seeded perturbed() vehicle stays the same
# vehicle; it is not the parameter order of the book (that is the field order below).
_PHYSICAL_FIELDS = ("mc", "Jc", "mr", "ml", "d", "mu")


@dataclass(frozen=True)
class VTOLParams:
    """Physical parameters of the planar VTOL (SI units throughout).

    Parameters
    ----------
    mc : float
        Mass of the centre pod, kg.
    Jc : float
        Moment of inertia of the centre pod about its centre, kg m^2.
    ml : float
        Mass of the left rotor (treated as a point mass), kg.
    mr : float
        Mass of the right rotor (treated as a point mass), kg.
    d : float
        Distance from the pod centre to each rotor, m.
    mu : float
        Momentum-drag coefficient acting on the horizontal velocity, kg/s.
    g : float
        Gravitational acceleration, m/s^2.
    f_max : float
        Thrust limit of each rotor, N: each rotor force lies in ``[0, f_max]``.

    Raises
    ------
    ValueError
        If a mass, inertia, length, gravity or thrust limit is not a positive
        finite number, or the drag coefficient is negative or not finite. The
        message names the field and its value.

    Examples
    --------
    >>> p = VTOLParams.controlbook()
    >>> round(p.hover_force, 4)
    14.715
    >>> VTOLParams().can_hover
    False
    """

    # Defaults: the VTOL design-study report's vehicle (its section 1, "M_c" ... "mu"),
    # g as in its section 11 matrices, rotor limit "0 <= f <= 10 N" from its section 8f.
    mc: float = 2.0
    Jc: float = 0.009
    ml: float = 0.3
    mr: float = 0.3
    d: float = 0.28
    mu: float = 0.21
    g: float = 9.81
    f_max: float = 10.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise TypeError(
                    f"VTOLParams.{field.name} must be a real number, got {value!r}"
                )
            if not math.isfinite(value):
                raise ValueError(f"VTOLParams.{field.name} must be finite, got {value!r}")
            if field.name == "mu":
                if value < 0:
                    raise ValueError(
                        f"VTOLParams.mu (drag coefficient) must be >= 0 kg/s, got {value!r}"
                    )
            elif value <= 0:
                raise ValueError(f"VTOLParams.{field.name} must be > 0, got {value!r}")
            # store plain floats so presets compare equal whatever numeric type came in
            object.__setattr__(self, field.name, float(value))

    # ------------------------------------------------------------------ presets
    @classmethod
    def seed(cls) -> VTOLParams:
        """Return the vehicle of the VTOL design-study report (the book's default).

        Masses, inertia, arm and drag from the report's section 1; g = 9.81 m/s^2
        as in its section 11 matrices; the 10 N rotor limit from its section 8f.
        With these numbers the vehicle cannot hover (see :attr:`can_hover`).
        """
        return cls()

    @classmethod
    def controlbook(cls) -> VTOLParams:
        """Return the vehicle of the BYU controlbook, design study F.

        Pod 1 kg and 0.0042 kg m^2, rotors 0.25 kg each at 0.3 m, drag 0.1 kg/s,
        rotor limit 10 N (controlbook, VTOL parameter file); the limit and g = 9.81 m/s^2
        are the seed vehicle's, the fields' defaults.
        """
        return cls(mc=1.0, Jc=0.0042, ml=0.25, mr=0.25, d=0.3, mu=0.1)

    @classmethod
    def seed_feasible(cls) -> VTOLParams:
        """Return the seed vehicle with rotors that can lift it.

        Same masses, inertia, arm and drag as :meth:`seed`; the rotor limit is
        raised to a thrust-to-weight ratio of 2 (each rotor can carry the whole
        weight, so at hover each rotor sits at half its range).
        """
        return cls.seed().with_thrust_to_weight(FEASIBLE_THRUST_TO_WEIGHT)

    @classmethod
    def from_env(cls, environ: dict[str, str] | None = None) -> VTOLParams:
        """Return the vehicle named by ``$VTOLBOOK_PARAMS`` (``seed`` by default).

        Parameters
        ----------
        environ : mapping, optional
            Where to look the variable up; ``os.environ`` by default.

        Raises
        ------
        ValueError
            If the variable is set to anything but ``seed`` or ``controlbook``.
        """
        env = os.environ if environ is None else environ
        name = env.get(PARAMS_ENV_VAR, "").strip().lower() or "seed"
        presets = {"seed": cls.seed, "controlbook": cls.controlbook}
        if name not in presets:
            raise ValueError(
                f"{PARAMS_ENV_VAR}={env.get(PARAMS_ENV_VAR)!r} is not a vehicle; "
                f"use one of {sorted(presets)}"
            )
        return presets[name]()

    # ---------------------------------------------------------------- variants
    def replace(self, **changes: float) -> VTOLParams:
        """Return a copy with some fields changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    def with_thrust_to_weight(self, ratio: float) -> VTOLParams:
        """Return a copy whose two rotors together give ``ratio`` times the weight.

        Parameters
        ----------
        ratio : float
            Total maximum thrust ``2 f_max`` divided by the weight; must exceed 1
            for the vehicle to hover with thrust to spare.
        """
        if not (math.isfinite(ratio) and ratio > 0):
            raise ValueError(f"thrust-to-weight ratio must be a positive number, got {ratio!r}")
        return self.replace(f_max=ratio * self.hover_force / 2.0)

    def hoverable(self) -> VTOLParams:
        """Return this vehicle if it can hover, else the same vehicle with uprated rotors.

        The uprated rotors have a thrust-to-weight ratio of 2 (see
        :meth:`seed_feasible`). Chapters call this wherever the rotor limit matters.
        """
        return self if self.can_hover else self.with_thrust_to_weight(FEASIBLE_THRUST_TO_WEIGHT)

    def perturbed(self, alpha: float, rng: np.random.Generator | int | None = None) -> VTOLParams:
        """Return a vehicle with each physical parameter scaled by a random factor.

        Each of ``mc, Jc, ml, mr, d, mu`` is multiplied by an independent factor
        drawn uniformly from ``[1 - alpha, 1 + alpha]``; ``g`` and ``f_max`` are
        kept (they are not uncertain properties of the airframe).

        Parameters
        ----------
        alpha : float
            Relative uncertainty, ``0 <= alpha < 1``.
        rng : numpy.random.Generator or int or None
            Random generator, or a seed for :func:`numpy.random.default_rng`.
        """
        if not (math.isfinite(alpha) and 0 <= alpha < 1):
            raise ValueError(f"alpha must lie in [0, 1), got {alpha!r}")
        rng = np.random.default_rng(rng)
        factors = rng.uniform(1 - alpha, 1 + alpha, size=len(_PHYSICAL_FIELDS))
        return self.replace(**{name: getattr(self, name) * factors[i]
                               for i, name in enumerate(_PHYSICAL_FIELDS)})

    # ------------------------------------------------------- derived quantities
    @property
    def total_mass(self) -> float:
        """Total mass ``mc + ml + mr``, kg."""
        return self.mc + self.ml + self.mr

    @property
    def inertia(self) -> float:
        """Pitch inertia about the pod centre, ``Jc + (ml + mr) d^2``, kg m^2."""
        return self.Jc + (self.ml + self.mr) * self.d**2

    @property
    def weight(self) -> float:
        """Weight ``(mc + ml + mr) g``, N."""
        return self.total_mass * self.g

    @property
    def hover_force(self) -> float:
        """Total rotor thrust at hover, N (equal to the weight)."""
        return self.weight

    @property
    def hover_torque(self) -> float:
        """Rotor torque at hover, N m: ``(mr - ml) g d``, zero for equal rotor masses."""
        return (self.mr - self.ml) * self.g * self.d

    @property
    def hover_rotor_forces(self) -> tuple[float, float]:
        """Rotor forces ``(f_l, f_r)`` at hover, N."""
        # F = f_l + f_r = weight and d (f_r - f_l) = (mr - ml) g d
        return (self.mc / 2 + self.ml) * self.g, (self.mc / 2 + self.mr) * self.g

    @property
    def thrust_to_weight(self) -> float:
        """Thrust-to-weight ratio ``2 f_max / weight``; the vehicle can hover only if >= 1."""
        return 2.0 * self.f_max / self.weight

    @property
    def cm_offset(self) -> float:
        """Distance of the centre of mass from the pod centre along the arm, m.

        ``(m_r - m_l) d / M``: positive towards the right rotor, zero for equal rotors.
        """
        return (self.mr - self.ml) * self.d / self.total_mass

    @property
    def inertia_about_cm(self) -> float:
        """Pitch inertia about the centre of mass, ``J - M e^2`` with ``e`` the offset, kg m^2.

        Equal to :attr:`inertia` for equal rotor masses.
        """
        return self.inertia - self.total_mass * self.cm_offset**2

    @property
    def can_hover(self) -> bool:
        """Whether each rotor's hover share lies within ``[0, f_max]``.

        The shares ``(m_c/2 + m_l) g`` and ``(m_c/2 + m_r) g`` are positive for every
        vehicle, so only the upper limit is checked.
        """
        return all(f <= self.f_max for f in self.hover_rotor_forces)

    @property
    def is_symmetric(self) -> bool:
        """Whether the two rotors have equal mass (the longitudinal/lateral split is exact)."""
        return math.isclose(self.ml, self.mr, rel_tol=1e-12)  # abs_tol 0 (the default)
