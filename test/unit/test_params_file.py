"""Params files (ROS-free part): the layout, nested names as rcl reads them, the lists rcl
refuses, unknown node and parameter names with the closest valid one."""

from __future__ import annotations

import pytest
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.urdf_edit import CONTINUOUS_RANGE
from torque_control_runs import params_file
from torque_control_runs.params_file import ParamsFileError

from test_cli_inputs import CONTINUOUS_URDF, NO_JOINTS_URDF


def write(tmp_path, text: str) -> str:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return str(path)


def test_sections_are_read_with_nested_names_joined(tmp_path):
    path = write(tmp_path, "controller:\n  ros__parameters:\n    controller_type: pd_gravity\n"
                           "    pd_gravity:\n      kp: 10.0\n      kv: [1.0, 2.0]\n"
                           "/**:\n  ros__parameters:\n    use_sim_time: false\n")
    assert params_file.read(path) == {
        "controller": {"controller_type": "pd_gravity", "pd_gravity.kp": 10.0,
                       "pd_gravity.kv": [1.0, 2.0]},
        "/**": {"use_sim_time": False}}


@pytest.mark.parametrize("text, expected", [
    ("[1, 2]\n", "expected a ROS 2 params file"),
    ("controller:\n  parameters:\n    a: 1\n", "section 'controller': expected a ROS 2"),
    ("controller:\n  ros__parameters:\n    a: 1\n  ros_parameters: {}\n",
     "unknown key 'ros_parameters' (did you mean 'ros__parameters'?)"),
    ("controller:\n  ros__parameters:\n    t: [100, 100.5]\n",
     "controller: t: a list must hold values of one type, got float, int"),
    ("controller: [\n", "is not YAML"),
    ("controller:\n  ros__parameters:\n", "section 'controller': ros__parameters is empty"),
])
def test_a_bad_file_is_one_line(tmp_path, text, expected):
    with pytest.raises(ParamsFileError, match=None) as info:
        params_file.read(write(tmp_path, text))
    assert expected in str(info.value) and "\n" not in str(info.value)
    assert isinstance(info.value, TorqueControlError)


def test_a_missing_file_is_one_line(tmp_path):
    with pytest.raises(ParamsFileError, match="cannot read params file .*No such file"):
        params_file.read(str(tmp_path / "missing.yaml"))


def test_unknown_nodes_name_the_closest_one_and_skip_wildcards():
    sections = {"controler": {}, "/plant": {}, "/**": {}, "/**/trajectory": {}, "xyz": {}}
    problems = params_file.unknown_nodes("f.yaml", sections, ("controller", "plant",
                                                              "trajectory", "recorder"))
    assert problems == [
        "params file f.yaml: unknown node 'controler' (did you mean 'controller'?); nodes: "
        "controller, plant, recorder, trajectory",
        "params file f.yaml: unknown node 'xyz'; nodes: controller, plant, recorder, "
        "trajectory"]


def test_unknown_parameters_name_the_closest_declared_one():
    problems = params_file.unknown_parameters(
        "f.yaml", "controller", ["controler_type", "blend_time", "passivity_adaptive.gama"],
        ["controller_type", "blend_time", "passivity_adaptive.gamma", "state_timeout"])
    assert problems == [
        "params file f.yaml: controller: unknown parameter 'controler_type' (did you mean "
        "'controller_type'?)",
        "params file f.yaml: controller: unknown parameter 'passivity_adaptive.gama' (did you "
        "mean 'passivity_adaptive.gamma'?)"]


def test_a_node_finds_only_its_own_sections():
    sections = {"controller": {}, "/controller": {}, "/ns/controller": {}, "/**": {},
                "plant": {}}
    assert params_file.sections_of(sections, "/controller") == ["controller", "/controller"]
    assert params_file.sections_of(sections, "/ns/controller") == ["/ns/controller"]


def test_continuous_joints_are_controlled_as_unbounded_angles_or_locked(tmp_path):
    urdf = tmp_path / "two.urdf"
    urdf.write_text(CONTINUOUS_URDF)
    both = RobotModel.from_urdf(str(urdf))
    assert both.joint_names == ("j1", "wheel") and both.continuous_joints == ("wheel",)
    assert both.limits.upper[1] == -both.limits.lower[1] == CONTINUOUS_RANGE
    assert both.limits.effort[1] == 20.0 and both.limits.velocity[1] == 3.0  # kept
    locked = RobotModel.from_urdf(str(urdf), joints=["j1"])  # the wheel locked at angle 0
    assert locked.joint_names == ("j1",) and locked.n == 1


def test_a_urdf_without_joints_is_refused(tmp_path):
    urdf = tmp_path / "rock.urdf"
    urdf.write_text(NO_JOINTS_URDF)
    with pytest.raises(TorqueControlError, match="no revolute or prismatic joint to control"):
        RobotModel.from_urdf(str(urdf))
