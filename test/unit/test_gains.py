"""Gains: every invalid value raises one GainError naming the field; frequency helpers."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control import bounds, design
from torque_control.errors import GainError, TorqueControlError
from torque_control.gains import Gains, pd_from_frequency
from torque_control.laws import gains_class, law_names, make_law
from torque_control.laws._adaptation_gains import MIN_PARAMETER_RANGE
from torque_control.laws.passivity_robust import PassivityRobustGains
from torque_control.laws.robust_inverse_dynamics import RobustInverseDynamicsGains
from torque_control.model import RobotModel

N = 7


@pytest.fixture(scope="module")
def iiwa():
    return RobotModel.from_urdf("iiwa")


def invalid_values(spec):
    """(value, why) pairs that violate the field's metadata."""
    if spec.choices:
        return [("sliding", "one of"), (1.0, "one of"), ("", "one of")]
    out = [(math.nan, "finite"), (math.inf, "finite"), ("stiff", "number")]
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


@pytest.mark.parametrize("law", ["pd_gravity", "passivity", "passivity_robust",
                                 "passivity_adaptive"])
def test_torque_defaults_follow_the_model_reference_inertia(iiwa, law):
    kp, kv = pd_from_frequency(np.full(N, design.BANDWIDTH), design.DAMPING,
                               bounds.reference_inertia(iiwa))
    g = design.default_gains(iiwa, law)
    assert_allclose(g.kp, kp) and assert_allclose(g.kv, kv)
    assert len(g.kp) == N and make_law(law, iiwa).gains == g  # None means designed


def test_acceleration_defaults_are_the_bandwidth_per_joint(iiwa):
    g = design.default_gains(iiwa, "computed_torque")
    assert_allclose(g.kp, np.full(N, design.BANDWIDTH ** 2))
    assert_allclose(g.kv, np.full(N, 2.0 * design.DAMPING * design.BANDWIDTH))


def test_robust_defaults_are_the_computed_bound(iiwa):
    unc = design.Uncertainty(inertia_scale=(0.9, 1.1))
    g = design.default_gains(iiwa, "robust_inverse_dynamics", unc)
    _, v_d, a_d = design.DesignContext(iiwa).samples
    computed = RobustInverseDynamicsGains.from_uncertainty(
        iiwa, float(np.max(np.linalg.norm(a_d, axis=1))), inertia_scale=(0.9, 1.1),
        velocity_limit=design.VELOCITY_MARGIN * np.max(np.abs(v_d), axis=0))
    assert (g.rho, g.alpha, g.mass_model) == (computed.rho, computed.alpha, "nominal")
    assert 0.11 < g.alpha < 0.2 and g.robust_term == "implicit"
    computed = PassivityRobustGains.from_uncertainty(iiwa, 0.1, 0.0, 0.05)
    assert design.default_gains(iiwa, "passivity_robust", unc).rho == computed.rho > 0.0
    assert design.default_gains(iiwa, "passivity_robust").rho == 0.0  # exact model


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_adaptation_gains_scale_with_each_body(iiwa, law):
    """Gamma^-1 = gamma S^2: the ratio of two bodies' mass rates is their boxes' ratio."""
    unc = design.Uncertainty(payload_mass=(0.0, 3.0))
    g = design.default_gains(iiwa, law, unc)
    lower, upper = bounds.parameter_box(iiwa.pi, g.parameter_range, g.payload_mass_max,
                                        g.payload_radius)
    half_mass = 0.5 * (upper - lower)[::10]
    rate = 1.0 / np.asarray(g.gamma_mass)
    assert_allclose(rate / rate[0], (half_mass / half_mass[0]) ** 2, rtol=1e-9)
    assert g.payload_mass_max == 3.0 and g.parameter_range == MIN_PARAMETER_RANGE


def test_default_values_are_parameter_values_of_the_model_length(iiwa):
    values = design.default_values(iiwa)
    assert len(values["passivity.kp"]) == N and isinstance(values["passivity.kp"], list)
    assert values["robust_inverse_dynamics.robust_term"] == "implicit"
    assert set(values) == {f"{law}.{s.name}" for law in law_names()
                           for s in gains_class(law).field_specs()}


def test_from_uncertainty_keeps_other_gains(iiwa):
    g = RobustInverseDynamicsGains.from_uncertainty(iiwa, 5.0, inertia_scale=(0.95, 1.05),
                                                    samples=50, eps=0.2, kp=100.0, kv=20.0)
    assert (g.eps, g.kp, g.kv) == (0.2, 100.0, 20.0) and g.validate(N).rho > 0.0
    assert [f.name for f in dataclasses.fields(g)][:2] == ["kp", "kv"]
