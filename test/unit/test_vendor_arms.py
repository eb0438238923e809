"""Every law on arms as their manufacturers describe them (issue 21; `vendor_arms.py`),
through the ROS-free harness, the `nominal` scenario, 1 s (docs/claims.md has their 10 s
claims).

Before (2026-12-25): 0 of 112 law runs ran on eight such arms; PyBullet refused seven of them
("Cannot load URDF file", over their meshes)."""

import json
import os
import subprocess

import numpy as np
import pytest
from torque_control.laws import law_names
from torque_control.model import RobotModel
from torque_control.trajectories import MOTION_TORQUE_FRACTION, motion_scale, standard_sinusoid
from torque_control.urdf_edit import CONTINUOUS_RANGE
from torque_control_sim.experiment import prepare_run
from torque_control_sim.plant import PyBulletPlant
from torque_control_sim.scenarios import (PAYLOAD_COM, PAYLOAD_MASS, build_scenario,
                                          payload_mass)

from process_helpers import INSTALL_LIB
from vendor_arms import ARMS, urdf

EXACT = 1e-3  # [rad] RMS: a model-based law on its exact model (docs/claims.md)


@pytest.fixture(scope="module", params=list(ARMS))
def arm(request):
    return request.param, RobotModel.from_urdf(urdf(request.param))


def test_the_plant_is_the_model(arm):
    _, model = arm
    with PyBulletPlant(model) as plant:
        assert plant.check_agreement(states=20, seed=1) < 1e-9


@pytest.mark.parametrize("name, law", [(name, law) for name in ARMS for law in law_names()])
def test_every_law_runs_and_tracks_on_its_exact_model(name, law):
    model = RobotModel.from_urdf(urdf(name))
    run = prepare_run(law, build_scenario("nominal", model), 1.0)
    try:
        metrics = run.simulate().metrics
    finally:
        run.close()
    assert metrics.limit_violations == 0
    assert np.isfinite(metrics.rms_error)
    if law != "pd_gravity":  # the one law without the model's feed-forward
        assert metrics.rms_error < EXACT

def test_continuous_joints_are_unbounded_revolute_joints():
    """Kinova's Jaco: joints 1, 4 and 6 are continuous; one angle each, no position limit near
    (issue 21, item 3; before: refused)."""
    model = RobotModel.from_urdf(urdf("jaco"))
    assert model.continuous_joints == ("j2s6s200_joint_1", "j2s6s200_joint_4",
                                       "j2s6s200_joint_6")
    assert model.n == model.model.nq == model.model.nv == 6  # (not nq = 9: cos, sin pairs)
    for name in model.continuous_joints:
        i = model.joint_names.index(name)
        assert -model.limits.lower[i] == model.limits.upper[i] == CONTINUOUS_RANGE
    q = np.full(model.n, 7.0)  # past a turn: the same dynamics one turn back
    q_back = q.copy()
    for name in model.continuous_joints:
        q_back[model.joint_names.index(name)] -= 2.0 * np.pi
    v, a = np.linspace(-1.0, 1.0, 6), np.linspace(2.0, -2.0, 6)
    np.testing.assert_allclose(model.inverse_dynamics(q, v, a),
                               model.inverse_dynamics(q_back, v, a), rtol=0, atol=1e-9)

def test_the_motion_and_the_payload_are_sized_to_the_arm(arm):
    """Where the iiwa-sized motion or 3 kg would need more than the arm has, they shrink
    (issue 21, item 5): the exact model's torque along the motion within
    MOTION_TORQUE_FRACTION of the limits, the payload half of what the arm holds."""
    name, model = arm
    trajectory = standard_sinusoid(model)
    peak = np.max([np.abs(model.inverse_dynamics(*trajectory.sample(t)))
                   for t in np.arange(0.0, 10.0, 0.01)], axis=0)
    assert np.all(peak <= MOTION_TORQUE_FRACTION * model.limits.effort * 1.01), name
    payload = payload_mass(model)
    assert 0.0 < payload <= PAYLOAD_MASS
    # the arm holds it statically along the motion, within its limits
    held = model.with_payload(payload, PAYLOAD_COM)
    gravity = np.max([np.abs(held.gravity(trajectory.sample(t)[0]))
                      for t in np.arange(0.0, 10.0, 0.05)], axis=0)
    assert np.all(gravity <= model.limits.effort), name
    # only the humanoid arm's motion shrinks (the run's header prints the scale)
    expected_scale = {"talos_left_arm": 0.266}.get(name, 1.0)
    assert motion_scale(model) == pytest.approx(expected_scale, abs=1e-3)


def test_sim_controls_the_arm_without_its_gripper():
    """`sim --joints` (issue 21, item 4): the Panda's 7 arm joints, its two finger joints held
    in the model and the plant alike."""
    arm = ",".join(f"panda_joint{i}" for i in range(1, 8))
    out = subprocess.run([os.path.join(INSTALL_LIB, "torque-control"), "sim", "--controller",
                          "computed_torque", "--robot", urdf("panda_with_fingers"), "--joints",
                          arm, "--duration", "1", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    assert len(metrics["rms_error_per_joint"]) == 7
    assert metrics["rms_error"] < EXACT and metrics["limit_violations"] == 0
