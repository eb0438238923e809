"""The trajectory node's `motion: excitation` (issue 23 item 2): it sends the excitation file
`torque-control excitation` writes, sampled every `sample_dt`, at rest at both ends; a missing,
unreadable or other robot's file is one line and exit 2."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from ros_testing import LATCHED, STARTUP_TIMEOUT
from torque_control.model import RobotModel
from torque_control.trajectories import standard_sinusoid
from torque_control_ros.conversions import read_trajectory
from torque_control_runs import contract
from trajectory_msgs.msg import JointTrajectory

from torque_control.excitation import FourierExcitation, _coefficients

MODEL = RobotModel.from_urdf("iiwa")


def short_excitation(model, seed, period=2.0):
    """A 3-harmonic series at rest at the standard motion's start (as test_identify_cli's)."""
    x = np.random.default_rng(seed).standard_normal(2 * model.n * 2) * 0.15  # [rad/s]
    return FourierExcitation(standard_sinusoid(model).q0, *_coefficients(x, model.n, 3),
                             period)


def write(path, motion, joints=None) -> str:
    document = dict(motion.as_dict(), joints=list(joints or MODEL.joint_names))
    path.write_text(yaml.safe_dump(document))
    return str(path)


def test_the_excitation_file_is_sent_sampled(node_processes, probe, tmp_path):
    motion = short_excitation(MODEL, 0)
    sent = probe.collect(JointTrajectory, contract.TRAJECTORY_TOPIC, LATCHED)
    proc = node_processes.start("trajectory", params={
        "motion": "excitation", "excitation.file": write(tmp_path / "e.yaml", motion),
        "sample_dt": 0.01})
    probe.wait_for(lambda: sent, STARTUP_TIMEOUT, "the trajectory")
    received = read_trajectory(sent[0], MODEL.joint_names, MODEL.limits)[0]
    expected = motion.to_points(0.01)
    assert_allclose(received.times, expected.times, atol=1e-9)
    assert_allclose(received.positions, expected.positions, atol=1e-12)
    assert_allclose(received.velocities, expected.velocities, atol=1e-12)
    assert_allclose(received.velocities[[0, -1]], 0.0, atol=1e-9)  # at rest at both ends
    assert received.duration == pytest.approx(motion.duration)
    sent.close()
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


@pytest.mark.parametrize("case, reason", [
    ("unset", "excitation.file: not set (motion: excitation needs the file"),
    ("missing", "cannot read the excitation"),
    ("not an excitation", "excitation file: expected a mapping with type: fourier_excitation"),
    ("another robot", "excitation for joints ['a', 'b'], the robot has"),
])
def test_a_bad_excitation_file_is_one_line_and_exit_2(node_processes, tmp_path, case, reason):
    files = {"unset": "", "missing": str(tmp_path / "nowhere.yaml")}
    if case == "not an excitation":
        (tmp_path / "x.yaml").write_text(yaml.safe_dump({"type": "sinusoid"}))
        files[case] = str(tmp_path / "x.yaml")
    if case == "another robot":
        files[case] = write(tmp_path / "other.yaml", short_excitation(MODEL, 1), ["a", "b"])
    proc = node_processes.start("trajectory", params={"motion": "excitation",
                                                      "excitation.file": files[case]})
    assert proc.wait(timeout=60) == 2
    errors = [line for line in node_processes.log(proc).splitlines() if line.strip()]
    assert len(errors) == 1 and reason in errors[0], errors
