"""Scenarios combine with + (issue 23 item 4: `--scenario payload+friction`): each part's
truth, friction, disturbance, limits and stated uncertainty together; bad names refused."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from torque_control.errors import TorqueControlError
from torque_control_sim.scenarios import build_scenario


def test_payload_and_friction_together_are_each_part():
    both = build_scenario("payload+friction", "iiwa")
    payload, friction = build_scenario("payload", "iiwa"), build_scenario("friction", "iiwa")
    assert_allclose(both.truth.pi, payload.truth.pi, rtol=0, atol=0)
    assert_allclose(both.friction.viscous, friction.friction.viscous, rtol=0, atol=0)
    assert_allclose(both.friction.coulomb, friction.friction.coulomb, rtol=0, atol=0)
    assert both.uncertainty.payload_mass == payload.uncertainty.payload_mass
    assert both.uncertainty.viscous == friction.uncertainty.viscous
    assert both.uncertainty.coulomb == friction.uncertainty.coulomb
    assert "payload" in both.description and "friction" in both.description


def test_the_payload_goes_on_the_scaled_links_in_any_order():
    a = build_scenario("payload+inertia_error", "iiwa", seed=3)
    b = build_scenario("inertia_error+payload", "iiwa", seed=3)
    scaled = build_scenario("inertia_error", "iiwa", seed=3).truth
    assert_allclose(a.truth.pi, b.truth.pi, rtol=0, atol=0)
    payload_mass = build_scenario("payload", "iiwa").uncertainty.payload_mass[1]
    assert a.truth.pi[0::10].sum() == pytest.approx(scaled.pi[0::10].sum() + payload_mass)


def test_saturation_and_disturbance_keep_their_limits_and_pulses():
    both = build_scenario("saturation+disturbance", "panda")
    assert_allclose(both.torque_limits, build_scenario("saturation", "panda").torque_limits)
    assert both.disturbance is not None and both.friction is None
    assert np.all(both.truth.pi == both.nominal.pi)


@pytest.mark.parametrize("name, reason", [
    ("payload+windy", "unknown scenario 'windy'; valid names: nominal, payload"),
    ("payload+payload", "combine distinct scenarios other than nominal"),
    ("nominal+friction", "combine distinct scenarios other than nominal"),
    ("", "unknown scenario ''"),
])
def test_a_bad_combination_is_refused_with_the_reason(name, reason):
    with pytest.raises(TorqueControlError, match=reason):
        build_scenario(name, "iiwa")


def test_a_payload_mass_needs_the_payload_among_the_parts():
    assert build_scenario("payload+friction", "iiwa", payload=1.0).uncertainty.payload_mass == \
        (0.0, 1.0)
    with pytest.raises(TorqueControlError, match="applies to the payload scenario only"):
        build_scenario("friction+disturbance", "iiwa", payload=1.0)
