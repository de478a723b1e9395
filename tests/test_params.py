import dataclasses
import math

import numpy as np
import pytest

from vtolbook import VTOLParams
from vtolbook.params import FEASIBLE_THRUST_TO_WEIGHT, PARAMS_ENV_VAR

REPORT = dict(mc=2.0, Jc=0.009, mr=0.3, ml=0.3, d=0.28, mu=0.21)  # VTOL report, section 1


def test_default_is_the_seed_vehicle_of_the_report():
    p = VTOLParams()
    assert p == VTOLParams.seed()
    for name, value in REPORT.items():
        assert getattr(p, name) == value
    assert p.f_max == 10.0  # report, section 8f


def test_seed_cannot_hover_but_controlbook_can():
    seed, cb = VTOLParams.seed(), VTOLParams.controlbook()
    assert seed.weight == pytest.approx(25.506)  # "25.5 N" in the report, DESIGN.md
    assert 2 * seed.f_max < seed.weight
    assert not seed.can_hover
    assert cb.hover_force == pytest.approx(14.715)
    assert cb.can_hover


def test_derived_quantities():
    p = VTOLParams(mc=1.0, Jc=0.01, mr=0.4, ml=0.2, d=0.5, mu=0.1, g=10.0, f_max=20.0)
    assert p.total_mass == pytest.approx(1.6)
    assert p.inertia == pytest.approx(0.01 + 0.6 * 0.25)
    f_l, f_r = p.hover_rotor_forces
    assert f_l + f_r == pytest.approx(p.hover_force)
    # torque balance about the pod: the heavier right rotor needs more thrust
    assert p.d * (f_r - f_l) == pytest.approx(p.hover_torque)
    assert p.hover_torque == pytest.approx((0.4 - 0.2) * 10.0 * 0.5)
    assert f_r > f_l
    assert p.thrust_to_weight == pytest.approx(40.0 / 16.0)
    # centre of mass: (mc * 0 + ml * (-d) + mr * d) / M along the arm
    assert p.cm_offset == pytest.approx((0.4 - 0.2) * 0.5 / 1.6)
    # parallel-axis theorem: J about the pod centre = J_cm + M e^2
    assert p.inertia_about_cm + p.total_mass * p.cm_offset**2 == pytest.approx(p.inertia)
    assert VTOLParams.controlbook().inertia_about_cm == VTOLParams.controlbook().inertia


def test_seed_inertia_is_not_Jc():
    p = VTOLParams.seed()
    assert p.inertia == pytest.approx(0.05604)
    assert p.inertia / p.Jc > 6


@pytest.mark.parametrize("field", ["mc", "Jc", "mr", "ml", "d", "g", "f_max"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_non_positive_or_non_finite_fields_are_rejected(field, bad):
    with pytest.raises(ValueError, match=field):
        VTOLParams.seed().replace(**{field: bad})


def test_negative_drag_rejected_zero_drag_allowed():
    with pytest.raises(ValueError, match="mu"):
        VTOLParams(mu=-0.1)
    assert VTOLParams(mu=0.0).mu == 0.0


def test_non_numbers_rejected():
    with pytest.raises(TypeError, match="mc"):
        VTOLParams(mc="2")


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        VTOLParams().mc = 3.0


def test_from_env():
    assert VTOLParams.from_env({}) == VTOLParams.seed()
    assert VTOLParams.from_env({PARAMS_ENV_VAR: "controlbook"}) == VTOLParams.controlbook()
    assert VTOLParams.from_env({PARAMS_ENV_VAR: " Seed "}) == VTOLParams.seed()
    with pytest.raises(ValueError, match="quadcopter"):
        VTOLParams.from_env({PARAMS_ENV_VAR: "quadcopter"})


def test_from_env_reads_os_environ(monkeypatch):
    monkeypatch.setenv(PARAMS_ENV_VAR, "controlbook")
    assert VTOLParams.from_env() == VTOLParams.controlbook()


def test_feasible_variant():
    seed = VTOLParams.seed()
    feasible = VTOLParams.seed_feasible()
    assert feasible.can_hover
    assert 2 * feasible.f_max == pytest.approx(FEASIBLE_THRUST_TO_WEIGHT * seed.weight)
    # everything but the rotor limit is the report's vehicle
    assert feasible.replace(f_max=seed.f_max) == seed
    assert seed.hoverable() == feasible
    cb = VTOLParams.controlbook()
    assert cb.hoverable() is cb
    with pytest.raises(ValueError, match="thrust-to-weight"):
        seed.with_thrust_to_weight(-1.0)


def test_perturbed_is_within_bounds_and_reproducible():
    p = VTOLParams.controlbook()
    q = p.perturbed(0.2, rng=1)
    assert q == p.perturbed(0.2, rng=np.random.default_rng(1))
    assert q != p
    for name in ("mc", "Jc", "mr", "ml", "d", "mu"):
        ratio = getattr(q, name) / getattr(p, name)
        assert 0.8 <= ratio <= 1.2
    assert (q.g, q.f_max) == (p.g, p.f_max)
    assert p.perturbed(0.0, rng=3) == p
    with pytest.raises(ValueError, match="alpha"):
        p.perturbed(1.5)


CONTROLBOOK = dict(mc=1.0, Jc=0.0042, mr=0.25, ml=0.25, d=0.3, mu=0.1, g=9.81, f_max=10.0)


def test_controlbook_is_the_byu_vehicle():
    # the BYU controlbook's VTOL parameter file (design study F), as DESIGN.md quotes it
    p = VTOLParams.controlbook()
    assert dataclasses.asdict(p) == CONTROLBOOK


def test_from_env_blank_means_the_default():
    for blank in ("", "   "):
        assert VTOLParams.from_env({PARAMS_ENV_VAR: blank}) == VTOLParams.seed()


def test_thrust_to_weight_below_one_is_a_valid_vehicle_that_cannot_hover():
    p = VTOLParams.controlbook().with_thrust_to_weight(0.5)
    assert p.thrust_to_weight == pytest.approx(0.5)
    assert 2 * p.f_max == pytest.approx(0.5 * p.weight)
    assert not p.can_hover
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="thrust-to-weight"):
            p.with_thrust_to_weight(bad)


@pytest.mark.parametrize("alpha", [1.0, -0.1, math.nan])
def test_perturbed_refuses_alpha_outside_zero_to_one(alpha):
    with pytest.raises(ValueError, match="alpha"):
        VTOLParams.controlbook().perturbed(alpha)


def test_perturbed_factors_spread_uniformly_over_the_whole_band():
    """Over 400 seeds each field's factor fills [1 - alpha, 1 + alpha] evenly.

    A band drawn half as wide, shifted, or inverted (dividing by the factor) shows in the
    extremes or the mean. The seeds are fixed, so the test is deterministic; the margins are
    those a correct implementation meets with any seeds: 400 uniform draws all miss the end
    2 % of the band with probability 0.98**400 = 3e-4, and their mean lies within 4 standard
    errors (alpha / sqrt(3 * 400)) of 1.
    """
    p = VTOLParams.controlbook()
    alpha = 0.2
    fields = ("mc", "Jc", "mr", "ml", "d", "mu")
    factors = np.array([[getattr(p.perturbed(alpha, rng=seed), f) / getattr(p, f)
                         for f in fields] for seed in range(400)])
    assert np.all(factors >= 1 - alpha) and np.all(factors <= 1 + alpha)
    np.testing.assert_allclose(factors.min(axis=0), 1 - alpha, atol=0.02 * 2 * alpha)
    np.testing.assert_allclose(factors.max(axis=0), 1 + alpha, atol=0.02 * 2 * alpha)
    # uniform: mean 1, standard deviation alpha / sqrt(3) per field
    np.testing.assert_allclose(factors.mean(axis=0), 1.0, atol=4 * alpha / np.sqrt(3 * 400))
    np.testing.assert_allclose(factors.std(axis=0), alpha / np.sqrt(3), rtol=0.15)
    # independent: the fields of one vehicle are not scaled alike
    assert np.all(np.ptp(factors, axis=1) > 0)
    assert np.max(np.abs(np.corrcoef(factors.T) - np.eye(len(fields)))) < 0.2


def test_can_hover_includes_a_rotor_share_exactly_at_the_limit():
    # exact in binary: each rotor's hover share is (0.5 + 0.25) * 10 = 7.5 N
    p = VTOLParams(mc=1.0, Jc=0.004, mr=0.25, ml=0.25, d=0.3, mu=0.1, g=10.0, f_max=7.5)
    assert p.hover_rotor_forces == (7.5, 7.5)
    assert p.can_hover and p.thrust_to_weight == 1.0
    assert not p.replace(f_max=7.5 - 1e-9).can_hover


def test_a_light_vehicle_can_hover():
    # hover shares below 1 N: nothing in can_hover may assume newton-sized rotors
    p = VTOLParams(mc=0.1, Jc=1e-5, mr=0.01, ml=0.01, d=0.05, mu=0.01, g=9.81, f_max=1.0)
    assert max(p.hover_rotor_forces) < 1.0
    assert p.can_hover


def test_is_symmetric_tolerates_rounding_only():
    # the rotor masses agree to 1e-12 relative (a rounding of the same number), not to 1e-9
    p = VTOLParams.controlbook()
    assert p.is_symmetric
    assert p.replace(mr=p.ml * (1 + 1e-13)).is_symmetric
    assert not p.replace(mr=p.ml * (1 + 1e-10)).is_symmetric
