"""Bumpless switching: the documented bound on the torque jump, estimate carry-over."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.blend import BumplessSwitch
from torque_control.errors import TorqueControlError
from torque_control.laws import make_law
from torque_control.model import RobotModel

DT = 1e-3


@pytest.fixture(scope="module")
def model():
    return RobotModel.from_urdf("iiwa")


def fixed_state(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, 7)
    return q, rng.uniform(-1, 1, 7), q + rng.normal(0, 0.05, 7), rng.normal(0, 0.2, 7), \
        rng.normal(0, 1.0, 7)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), shape=st.sampled_from(["linear", "smooth"]),
       blend_time=st.floats(0.005, 0.2))
def test_torque_jump_is_bounded_by_the_blend_slope(model, seed, shape, blend_time):
    """With a fixed state the laws' torques are constant, so every step's change is the
    switch's own: <= s'_max dt / T ||tau_new - tau_old||; without blending it is the whole
    difference."""
    x = fixed_state(model, seed)
    old, new = make_law("pd_gravity", model), make_law("computed_torque", model)
    gap = np.linalg.norm(new.compute(0.0, *x) - old.compute(0.0, *x))
    switch = BumplessSwitch(old, blend_time, shape)
    taus = [switch.compute(k * DT, *x) for k in range(5)]
    switch.switch_to(new, 4 * DT)
    taus += [switch.compute(k * DT, *x) for k in range(5, 5 + int(blend_time / DT) + 3)]
    jumps = np.linalg.norm(np.diff(taus, axis=0), axis=1)
    assert jumps.max() <= switch.max_slope * DT / blend_time * gap * (1 + 1e-9) + 1e-9
    assert_allclose(taus[-1], new.compute(0.0, *x), rtol=1e-12)
    assert not switch.blending and gap > 1.0


def test_switch_during_a_blend_stays_continuous(model):
    x = fixed_state(model, 1)
    laws = [make_law(n, model) for n in ("pd_gravity", "computed_torque", "passivity")]
    switch = BumplessSwitch(laws[0], 0.05)
    taus = [switch.compute(0.0, *x)]
    switch.switch_to(laws[1], 0.0)
    taus += [switch.compute(k * DT, *x) for k in range(1, 20)]
    switch.switch_to(laws[2])
    taus += [switch.compute(k * DT, *x) for k in range(20, 100)]
    gaps = [np.linalg.norm(a.compute(0.0, *x) - b.compute(0.0, *x)) for a in laws for b in laws]
    assert np.linalg.norm(np.diff(taus, axis=0), axis=1).max() <= 2 * DT / 0.05 * max(gaps)
    assert_allclose(taus[-1], laws[2].compute(0.0, *x))


def test_adaptive_estimate_is_carried_over(model):
    x = fixed_state(model, 2)
    old = make_law("adaptive_inverse_dynamics", model)
    new = make_law("passivity_adaptive", model)
    switch = BumplessSwitch(old)
    for k in range(50):
        switch.compute(k * DT, *x)
    assert not np.allclose(old.pi_hat, model.pi)
    switch.switch_to(new)
    assert_allclose(new.pi_hat, old.pi_hat)
    assert switch.state()["blend_weight"] == 0.0


def test_bad_blend_settings(model):
    law = make_law("pd_gravity", model)
    with pytest.raises(TorqueControlError, match="blend_time"):
        BumplessSwitch(law, 0.0)
    with pytest.raises(TorqueControlError, match="unknown blend shape"):
        BumplessSwitch(law, shape="cubic")
