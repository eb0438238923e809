"""The /tf transforms of `kinematics.LinkTransforms`, composed from the root link, put every
link where pinocchio's forward kinematics of the full URDF model and PyBullet put it, on the
iiwa and the Panda (fingers at the position the model locks them)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from torque_control.kinematics import LinkTransforms, urdf_joints
from torque_control.model import RobotModel
from torque_control_sim import _quiet_pybullet  # noqa: F401  (no build-time line on stderr)

import pybullet as p  # noqa: E402

ROBOTS = ("iiwa", "panda")
seeds = st.integers(0, 2**32 - 1)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    model = RobotModel.from_urdf(request.param)
    return model, LinkTransforms(model)


def random_q(model, seed) -> np.ndarray:
    return np.random.default_rng(seed).uniform(model.limits.lower, model.limits.upper)


def se3(translation, xyzw) -> pin.SE3:
    return pin.SE3(pin.Quaternion(np.asarray(xyzw)).matrix(), np.asarray(translation))


def composed(transforms: LinkTransforms, q) -> dict[str, pin.SE3]:
    """World pose of every link: the transforms chained from the root, as tf does."""
    edges = {t.child: (t.parent, se3(t.translation, t.rotation)) for t in transforms.static}
    translations, rotations = transforms.moving(q)
    for parent, child, t, r in zip(transforms.parents, transforms.children, translations,
                                   rotations):
        edges[child] = (parent, se3(t, r))
    roots = {parent for parent, _ in edges.values()} - set(edges)
    assert len(roots) == 1, roots
    world = {roots.pop(): pin.SE3.Identity()}
    while len(world) <= len(edges):
        for child, (parent, edge) in edges.items():
            if parent in world and child not in world:
                world[child] = world[parent] * edge
    return world


def full_model_q(full: pin.Model, model: RobotModel, q) -> np.ndarray:
    """q of the full URDF model: controlled joints from q, locked ones at the model's lock."""
    q_full = np.clip(pin.neutral(full), full.lowerPositionLimit, full.upperPositionLimit)
    for name, value in zip(model.joint_names, q):
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    return q_full


def test_every_urdf_joint_is_published_once(robot):
    model, transforms = robot
    names = [t.joint for t in transforms.static] + list(transforms.joints)
    assert sorted(names) == sorted(j[0] for j in urdf_joints(model.urdf_xml))
    assert transforms.joints == model.joint_names
    for t in transforms.static:
        assert_allclose(np.linalg.norm(t.rotation), 1.0, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(seed=seeds)
def test_composed_transforms_are_pinocchio_forward_kinematics(robot, seed):
    model, transforms = robot
    q = random_q(model, seed)
    world = composed(transforms, q)
    full = pin.buildModelFromUrdf(model.urdf_path)  # the unreduced model: fingers as joints
    data = full.createData()
    pin.framesForwardKinematics(full, data, full_model_q(full, model, q))
    for link, pose in world.items():
        expected = data.oMf[full.getFrameId(link, pin.BODY)]
        assert_allclose(pose.translation, expected.translation, atol=1e-12, err_msg=link)
        assert_allclose(pose.rotation, expected.rotation, atol=1e-12, err_msg=link)


def test_moving_reuses_its_arrays_and_keeps_unit_quaternions(robot):
    model, transforms = robot
    t1, r1 = transforms.moving(random_q(model, 1))
    first = r1.copy()
    t2, r2 = transforms.moving(random_q(model, 2))
    assert t1 is t2 and r1 is r2
    assert not np.allclose(first, r2)
    assert_allclose(np.linalg.norm(r2, axis=1), 1.0, atol=1e-12)


@pytest.fixture(scope="module")
def bullet():
    client = p.connect(p.DIRECT)
    yield client
    p.disconnect(client)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_composed_transforms_are_pybullet_link_frames(robot, bullet, seed):
    model, transforms = robot
    q = random_q(model, seed)
    body = p.loadURDF(model.urdf_path, useFixedBase=True, physicsClientId=bullet)
    try:
        index = {p.getJointInfo(body, i, physicsClientId=bullet)[1].decode(): i
                 for i in range(p.getNumJoints(body, physicsClientId=bullet))}
        for name, value in zip(model.joint_names, q):
            p.resetJointState(body, index[name], value, physicsClientId=bullet)
        world = composed(transforms, q)
        # PyBullet reports the base's inertial frame: the base link frame is its
        # pose times the inverse of the base's local inertial frame.
        com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=bullet)
        local_pos, local_orn = p.getDynamicsInfo(body, -1, physicsClientId=bullet)[3:5]
        base = se3(com_pos, com_orn) * se3(local_pos, local_orn).inverse()
        root = next(link for link, pose in world.items() if pose.isIdentity())
        frames = {root: base}
        for name, i in index.items():
            state = p.getLinkState(body, i, computeForwardKinematics=True,
                                   physicsClientId=bullet)
            child = p.getJointInfo(body, i, physicsClientId=bullet)[12].decode()
            frames[child] = se3(state[4], state[5])
        assert set(frames) == set(world)
        for link, pose in world.items():
            relative = base.inverse() * frames[link]  # PyBullet in its base link frame
            assert_allclose(pose.translation, relative.translation, atol=1e-6, err_msg=link)
            assert_allclose(pose.rotation, relative.rotation, atol=1e-6, err_msg=link)
    finally:
        p.removeBody(body, physicsClientId=bullet)
