"""RobotModel: the identities every law relies on, on both robots, and its error messages."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from torque_control.errors import ModelError
from torque_control.model import RobotModel

ROBOTS = ("iiwa", "panda")


@pytest.fixture(scope="module", params=ROBOTS)
def model(request):
    return RobotModel.from_urdf(request.param)


def random_state(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    v, x, y = (rng.uniform(-1, 1, model.n) * model.limits.velocity for _ in range(3))
    return q, v, x, y


seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=30, deadline=None)
@given(seed=seeds)
def test_regressor_times_pi_is_rnea(model, seed):
    q, v, a, _ = random_state(model, seed)
    assert_allclose(model.regressor(q, v, a) @ model.pi, model.inverse_dynamics(q, v, a),
                    rtol=1e-10, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(seed=seeds)
def test_slotine_li_regressor(model, seed):
    q, v, v_r, a_r = random_state(model, seed)
    expected = model.mass_matrix(q) @ a_r + model.coriolis_matrix(q, v) @ v_r + model.gravity(q)
    assert_allclose(model.slotine_li_regressor(q, v, v_r, a_r) @ model.pi, expected,
                    rtol=1e-10, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(seed=seeds)
def test_mdot_minus_2c_is_skew_symmetric(model, seed):
    q, v, _, _ = random_state(model, seed)
    h = 1e-6  # Mdot by central differences along v: independent of pinocchio's C
    mdot = (model.mass_matrix(q + h * v) - model.mass_matrix(q - h * v)) / (2 * h)
    s = mdot - 2 * model.coriolis_matrix(q, v)
    assert_allclose(s + s.T, 0.0, atol=1e-6)


def test_inverse_dynamics_is_m_a_plus_c_v_plus_g(model):
    q, v, a, _ = random_state(model, 7)
    tau = model.mass_matrix(q) @ a + model.coriolis_matrix(q, v) @ v + model.gravity(q)
    assert_allclose(model.inverse_dynamics(q, v, a), tau, atol=1e-9)


def test_mass_matrix_symmetric_positive_definite(model):
    q = random_state(model, 3)[0]
    m = model.mass_matrix(q)
    assert_allclose(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0


def test_panda_fingers_locked():
    panda = RobotModel.from_urdf("panda")
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.limits.effort.tolist() == [87.0] * 4 + [12.0] * 3


def test_limits_from_urdf_and_overrides():
    iiwa = RobotModel.from_urdf("iiwa", limits={"effort": 100.0})
    assert_allclose(iiwa.limits.effort, 100.0)
    assert_allclose(iiwa.limits.velocity, 10.0)
    assert_allclose(iiwa.limits.upper[0], 2.96705972839)


def test_payload_adds_mass_at_com():
    iiwa = RobotModel.from_urdf("iiwa")
    heavy = iiwa.with_payload(3.0, com=(0.0, 0.0, 0.05))
    d = heavy.pi - iiwa.pi
    assert_allclose(d[:-10], 0.0, atol=1e-12)  # only the last body changes
    assert_allclose(d[-10], 3.0)  # mass
    assert_allclose(d[-9:-6], [0.0, 0.0, 0.15], atol=1e-12)  # first moment m c
    q = iiwa.neutral() + 0.3
    extra = heavy.gravity(q) - iiwa.gravity(q)
    assert np.abs(extra).max() > 0.1


def test_inertia_scale_scales_every_body():
    iiwa = RobotModel.from_urdf("iiwa")
    scaled = iiwa.with_inertia_scale(1.2)
    assert_allclose(scaled.pi, 1.2 * iiwa.pi, rtol=1e-12, atol=1e-15)
    q, v, a, _ = random_state(iiwa, 11)
    assert_allclose(scaled.inverse_dynamics(q, v, a) - scaled.gravity(q),
                    1.2 * (iiwa.inverse_dynamics(q, v, a) - iiwa.gravity(q)), rtol=1e-9)


def test_estimate_model_from_parameters():
    iiwa = RobotModel.from_urdf("iiwa")
    heavy = iiwa.with_payload(2.0)
    estimate = iiwa.copy()
    estimate.set_parameters(heavy.pi)
    q, v, a, _ = random_state(iiwa, 5)
    assert_allclose(estimate.inverse_dynamics(q, v, a), heavy.inverse_dynamics(q, v, a),
                    atol=1e-9)
    assert_allclose(iiwa.parameters(), iiwa.pi)  # the copy left the original alone


def test_missing_file_is_one_line_error(tmp_path):
    with pytest.raises(ModelError, match="URDF file not found") as err:
        RobotModel.from_urdf(str(tmp_path / "nope.urdf"))
    assert "\n" not in str(err.value)


def test_malformed_urdf_is_one_line_error(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError, match="malformed URDF") as err:
        RobotModel.from_urdf(str(bad))
    assert "\n" not in str(err.value)


def test_unknown_joint_is_named():
    with pytest.raises(ModelError, match="unknown joint.*'elbow'"):
        RobotModel.from_urdf("iiwa", joints=["elbow"])


def test_missing_limit_asks_for_it(tmp_path):
    urdf = tmp_path / "one.urdf"
    urdf.write_text("""<robot name="one">
      <link name="base"/>
      <link name="arm"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>
        <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="0"/></joint>
    </robot>""")
    with pytest.raises(ModelError, match="no effort limit for joint.*'j'"):
        RobotModel.from_urdf(str(urdf))
    one = RobotModel.from_urdf(str(urdf), limits={"effort": 5.0})
    assert one.n == 1 and one.limits.effort[0] == 5.0
