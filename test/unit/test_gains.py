"""Gains: every invalid value raises one GainError naming the field; frequency helpers."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control import bounds
from torque_control.errors import GainError, TorqueControlError
from torque_control.gains import IIWA_REFERENCE_INERTIA, Gains, pd_from_frequency
from torque_control.laws import gains_class, law_names, make_law
from torque_control.laws.passivity_robust import PassivityRobustGains
from torque_control.laws.robust_inverse_dynamics import RobustInverseDynamicsGains
from torque_control.model import RobotModel

N = 7


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


def invalid_values(spec):
    """(value, why) pairs that violate the field's metadata."""
    out = [(math.nan, "finite"), (math.inf, "finite")]
    out.append((spec.lower - 1.0, ">=" if spec.lower_inclusive else ">"))
    if not spec.lower_inclusive:
        out.append((spec.lower, ">"))
    if math.isfinite(spec.upper):
        out.append((spec.upper + 1.0, "<="))
    out.append(((1.0, 2.0, 3.0), "expected"))
    return out


CASES = [(name, spec.name, value, why) for name in law_names()
         for spec in gains_class(name).field_specs() for value, why in invalid_values(spec)]


@pytest.mark.parametrize("law,field,value,why", CASES)
def test_every_invalid_value_names_its_field(law, field, value, why):
    gains = gains_class(law)().replace(**{field: value})
    with pytest.raises(GainError) as info:
        gains.validate(N)
    assert str(info.value).startswith(f"{field}:") and why in str(info.value)


@pytest.mark.parametrize("law", law_names())
def test_defaults_are_valid_for_the_iiwa(law):
    assert gains_class(law)().validate(N) is not None


def test_robust_alpha_must_be_below_one():
    with pytest.raises(GainError, match=r"^alpha: must be < 1"):
        RobustInverseDynamicsGains(alpha=1.0).validate(N)


def test_per_joint_vector_and_scalar():
    g = gains_class("computed_torque")(kp=(1, 2, 3, 4, 5, 6, 7))
    assert_allclose(g.validate(N).vector("kp", N), np.arange(1, 8))
    assert_allclose(g.vector("kv", N), np.full(N, 40.0))


def test_unknown_gain_and_wrong_class(iiwa):
    with pytest.raises(GainError, match="unknown gain"):
        gains_class("passivity")().replace(kq=1.0)
    with pytest.raises(TypeError, match="passivity takes PassivityGains"):
        make_law("passivity", iiwa, gains_class("computed_torque")())
    with pytest.raises(TorqueControlError, match="valid names"):
        make_law("pid", iiwa)


def test_pd_from_frequency():
    assert pd_from_frequency(20.0, 1.0) == (400.0, 40.0)
    kp, kv = pd_from_frequency([10.0, 20.0], 0.5)
    assert_allclose(kp, (100.0, 400.0)) and assert_allclose(kv, (10.0, 20.0))
    kp, kv = pd_from_frequency(20.0, 1.0, inertia=(2.0, 0.5))
    assert_allclose(kp, (800.0, 200.0)) and assert_allclose(kv, (80.0, 20.0))
    g = gains_class("computed_torque").from_frequency(10.0, 0.7)
    assert_allclose((g.kp, g.kv), (100.0, 14.0))
    assert issubclass(gains_class("computed_torque"), Gains)


def test_torque_defaults_follow_the_iiwa_reference_inertia(iiwa):
    assert_allclose(IIWA_REFERENCE_INERTIA, bounds.reference_inertia(iiwa), rtol=0.01)
    kp, kv = pd_from_frequency(20.0, 1.0, IIWA_REFERENCE_INERTIA)
    assert gains_class("passivity")().kp == kp and gains_class("pd_gravity")().kv == kv


def test_robust_defaults_cover_the_computed_bound(iiwa):
    computed = RobustInverseDynamicsGains.from_uncertainty(
        iiwa, qdd_max=10.0, inertia_scale=(0.9, 1.1), velocity_limit=2.0)
    default = RobustInverseDynamicsGains()
    assert computed.rho <= default.rho < 1.1 * computed.rho
    assert computed.alpha <= default.alpha < 1.05 * computed.alpha
    computed = PassivityRobustGains.from_uncertainty(iiwa)
    assert computed.rho <= PassivityRobustGains().rho < 1.1 * computed.rho


def test_from_uncertainty_keeps_other_gains(iiwa):
    g = RobustInverseDynamicsGains.from_uncertainty(iiwa, 5.0, inertia_scale=(0.95, 1.05),
                                                    samples=50, eps=0.2, kp=100.0, kv=20.0)
    assert (g.eps, g.kp, g.kv) == (0.2, 100.0, 20.0) and g.validate(N).rho > 0.0
    assert [f.name for f in dataclasses.fields(g)][:2] == ["kp", "kv"]
