"""The generated arms (arms.py): pinocchio and PyBullet agree on them, and the core runs on
them with gains of their length (revolute and prismatic joints alike)."""

import json
import os
import subprocess

import numpy as np
import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import arms
from torque_control import design
from torque_control.controller import Controller
from torque_control.laws import law_names
from torque_control.model import RobotModel
from torque_control.trajectories import standard_sinusoid
from torque_control_sim.plant import PyBulletPlant
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario


@pytest.fixture(scope="module", params=list(arms.GENERATED_ARMS))
def arm(request, tmp_path_factory):
    path = arms.write_arm(str(tmp_path_factory.mktemp("arms")), request.param)
    return request.param, path, RobotModel.from_urdf(path)


def test_pinocchio_and_pybullet_inverse_dynamics_agree(arm):
    _, _, model = arm
    plant = PyBulletPlant(model)
    rng = np.random.default_rng(0)
    try:
        for _ in range(20):
            q = rng.uniform(model.limits.lower, model.limits.upper)
            v, a = rng.uniform(-1, 1, model.n), rng.uniform(-3, 3, model.n)
            tau = p.calculateInverseDynamics(plant.body, q.tolist(), v.tolist(), a.tolist(),
                                             physicsClientId=plant.client)
            assert_allclose(tau, model.inverse_dynamics(q, v, a), rtol=0, atol=1e-9)
    finally:
        plant.close()


def test_joint_kinds_follow_the_parameters(arm):
    name, _, model = arm
    kinds = [model.model.joints[i].shortname() for i in range(1, model.model.njoints)]
    want = ["JointModelP" if j.kind == "prismatic" else "JointModelR"
            for j in arms.GENERATED_ARMS[name]]
    assert [k[:len(w)] for k, w in zip(kinds, want)] == want
    assert model.n == len(want)


def test_designed_defaults_have_the_arm_length_and_run_in_the_controller(arm):
    _, _, model = arm
    values = design.default_values(model)
    assert all(len(v) == model.n for k, v in values.items() if isinstance(v, list))
    for law in ("pd_gravity", "passivity_robust", "adaptive_inverse_dynamics"):
        controller = Controller(model, {"controller_type": law,
                                        "torque_limits": model.limits.effort.tolist()})
        controller.set_trajectory(standard_sinusoid(model, 1.0).to_points(1e-3), 0)
        q0 = standard_sinusoid(model).q0
        tau = controller.compute(0, q0, np.zeros(model.n))
        assert tau.shape == (model.n,) and np.all(np.isfinite(tau))
    # A scalar still means every joint.
    Controller(model, {"torque_limits": 10.0, "pd_gravity.kp": 50.0})


def test_torque_control_sim_runs_on_the_arm(arm):
    name, path, model = arm
    out = subprocess.run(["torque-control", "sim", "--robot", path, "--controller",
                          "passivity_robust", "--scenario", "nominal", "--duration", "0.5",
                          "--json"], capture_output=True, text=True, check=True,
                         env=dict(os.environ))
    summary = json.loads(out.stdout)
    assert len(summary["rms_error_per_joint"]) == model.n
    assert summary["rms_error"] < 1e-3  # the exact-model claim


@st.composite
def random_arms(draw):
    """2 to 4 joints, each revolute or prismatic about x, y or z, random link sizes."""
    joints = []
    for i in range(draw(st.integers(2, 4))):
        kind = draw(st.sampled_from(["revolute", "prismatic"])) if i > 0 else "revolute"
        length = draw(st.floats(0.1, 0.5))
        lower, upper = ((-2.5, 2.5) if kind == "revolute" else (0.02, 0.3))
        joints.append(arms.Joint(kind, draw(st.sampled_from("xyz")), length,
                                 draw(st.floats(0.3, 5.0)), lower, upper,
                                 velocity=2.0 if kind == "revolute" else 0.5, effort=500.0,
                                 direction=draw(st.sampled_from("xyz"))))
    return joints


@settings(max_examples=8, deadline=None)
@given(joints=random_arms())
def test_any_generated_arm_gets_designed_gains_and_tracks_on_the_exact_model(tmp_path_factory,
                                                                             joints):
    """Nothing in the design knows a robot: on random arms the defaults validate, have the
    arm's length, and computed torque on the exact model tracks below 1e-3 rad."""
    path = arms.write_arm(str(tmp_path_factory.mktemp("random")), "random", joints)
    model = RobotModel.from_urdf(path)
    assert model.n == len(joints)
    for law in law_names():
        gains = design.default_gains(model, law).validate(model.n)
        assert all(len(v) == model.n for v in gains.as_dict().values() if isinstance(v, tuple))
    scenario = build_scenario("nominal", model)
    run = prepare_run("computed_torque", scenario, 1.0)
    try:
        assert run.simulate().metrics.rms_error < 1e-3
    finally:
        run.close()
