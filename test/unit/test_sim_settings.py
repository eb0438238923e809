"""`sim --params-file` and `--set`: the controller node's names and checks in the ROS-free
run. A set gain changes the run exactly as the gain changes the law; a params file and the
same --set give the same run; every bad input is one line, exit 2, with the node's reason."""

from __future__ import annotations

import json
import subprocess

import pytest
from torque_control.controller import Controller
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario

SIM = ["sim", "--controller", "computed_torque", "--duration", "0.3", "--json"]
PARAMS = """controller:
  ros__parameters:
    computed_torque.kp: 900.0
    computed_torque.kv: 60.0
    state_timeout: 0.5
"""


def sim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["torque-control", *SIM, *args], capture_output=True, text=True,
                          timeout=300)


def metrics(result: subprocess.CompletedProcess) -> dict:
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_a_set_gain_is_the_law_with_that_gain():
    out = metrics(sim("--set", "computed_torque.kp=900", "--set", "computed_torque.kv=60"))
    run = prepare_run("computed_torque", build_scenario("nominal", "iiwa", 0), 0.3,
                      kp=900.0, kv=60.0)
    try:
        expected = run.simulate().metrics.as_dict()
    finally:
        run.close()
    assert out["rms_error"] == pytest.approx(expected["rms_error"], rel=1e-12)
    assert out["rms_error"] != metrics(sim())["rms_error"]  # the default gains differ


def test_the_params_file_the_node_loads_is_the_same_run(tmp_path):
    path = tmp_path / "controller.yaml"
    path.write_text(PARAMS)
    from_file = sim("--params-file", str(path))
    assert "not used by sim: state_timeout" in from_file.stderr
    assert metrics(from_file)["rms_error"] == metrics(
        sim("--set", "computed_torque.kp=900", "--set", "computed_torque.kv=60"))["rms_error"]


def node_reason(name: str, value) -> str:
    """What the controller (node or offline replay) says to the same value."""
    model = RobotModel.from_urdf("iiwa")
    with pytest.raises(TorqueControlError) as info:
        Controller(model, {"torque_limits": model.limits.effort.tolist()}).validate(
            {name: value})
    return str(info.value)


BAD = {
    "unknown name": (["--set", "computed_torqe.kp=1"],
                     "--set computed_torqe.kp: unknown parameter (did you mean "
                     "'computed_torque.kp'?)"),
    "a node setting sim has no use for": (["--set", "blend_time=1"],
                                          "--set blend_time: a controller node setting that "
                                          "sim does not use"),
    "no =": (["--set", "computed_torque.kp"], "expected NAME=VALUE"),
    "not YAML": (["--set", "computed_torque.kp=[1"], "the value is not YAML"),
    "out of bounds": (["--set", "computed_torque.kp=-1"],
                      node_reason("computed_torque.kp", -1.0)),
    "unknown weighting": (["--set", "torque_qp.weighting=cubic"],
                          node_reason("torque_qp.weighting", "cubic")),
    "wrong length": (["--set", "computed_torque.kv=[1, 2]"],
                     node_reason("computed_torque.kv", [1.0, 2.0])),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_a_bad_setting_is_one_line_and_exit_2(case):
    args, reason = BAD[case]
    result = sim(*args)
    assert result.returncode == 2 and result.stdout == "", result.stdout
    (line,) = result.stderr.strip().splitlines()
    assert reason in line, line


def test_an_unknown_name_in_the_params_file_is_refused(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text(PARAMS.replace("computed_torque.kv", "computed_torque.kd"))
    result = sim("--params-file", str(path))
    assert result.returncode == 2
    assert "controller: computed_torque.kd: unknown parameter (did you mean " \
           "'computed_torque.kv'?)" in result.stderr


def test_set_friction_is_the_law_with_that_friction_and_its_recording_replays(tmp_path):
    """`--set friction.*` on the friction scenario: the law compensates that friction, and the
    recording (its friction among the controller parameters) replays exactly."""
    from torque_control.friction import JointFriction

    scenario = build_scenario("friction", "iiwa", 0)
    truth = scenario.friction
    path = tmp_path / "friction.mcap"
    out = metrics(sim("--scenario", "friction", "--record", str(path),
                      "--set", f"friction.viscous={truth.viscous.tolist()}",
                      "--set", f"friction.coulomb={truth.coulomb.tolist()}"))
    friction = JointFriction(scenario.nominal.n, truth.viscous, truth.coulomb, 0.05)
    run = prepare_run("computed_torque", scenario, 0.3, friction=friction)
    try:
        expected = run.simulate().metrics.as_dict()
    finally:
        run.close()
    assert out["rms_error"] == pytest.approx(expected["rms_error"], rel=1e-12)
    assert out["rms_error"] < metrics(sim("--scenario", "friction"))["rms_error"] / 10.0
    replay = subprocess.run(["torque-control", "replay", str(path)], capture_output=True,
                            text=True, timeout=300)
    assert replay.returncode == 0 and "replay: OK" in replay.stdout, replay.stdout + replay.stderr
