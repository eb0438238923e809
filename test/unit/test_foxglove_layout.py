"""config/foxglove/torque_control.json: valid JSON of Foxglove's layout format (configById of
"Type!id" panels, a mosaic tree naming each panel once), reading only topics the nodes
publish (or the Foxglove 3D panel's /robot_description), through message paths whose fields
exist, with the torque axes spanning exactly the joints' effort limits; and equal to what
scripts/foxglove_layout.py writes for the default robot."""

from __future__ import annotations

import importlib.util
import json
import os
import re

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from torque_control.model import RobotModel
from torque_control.robots import DEFAULT_ROBOT, ROBOTS
from torque_control_ros.controller_status import STATUS_NAME
from torque_control_ros.recorder_node import DEFAULT_TOPICS

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LAYOUT = os.path.join(ROOT, "config", "foxglove", "torque_control.json")
PANEL_TYPES = {"3D", "Plot", "StateTransitions", "DiagnosticSummary", "DiagnosticStatusPanel"}
MESSAGES = {"/controller/tracking_error": Float64MultiArray,
            "/controller/commands": Float64MultiArray, "/joint_states": JointState,
            "/diagnostics": DiagnosticArray, "/robot_description": String}


def generator():
    spec = importlib.util.spec_from_file_location(
        "foxglove_layout", os.path.join(ROOT, "scripts", "foxglove_layout.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def leaves(tree):
    if isinstance(tree, str):
        return [tree]
    assert tree["direction"] in ("row", "column") and 0 < tree["splitPercentage"] < 100
    return leaves(tree["first"]) + leaves(tree["second"])


def test_committed_layout_is_the_generated_one():
    with open(LAYOUT, encoding="utf-8") as f:
        committed = json.load(f)
    assert committed == generator().layout(RobotModel.from_urdf(DEFAULT_ROBOT), DEFAULT_ROBOT), (
        "stale: python scripts/foxglove_layout.py > config/foxglove/torque_control.json")


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_layout_is_foxglove_format_with_every_panel_placed_once(robot):
    data = generator().layout(RobotModel.from_urdf(robot), robot)
    assert set(data) >= {"configById", "layout", "globalVariables", "userNodes",
                         "playbackConfig"}
    placed = leaves(data["layout"])
    assert sorted(placed) == sorted(data["configById"])
    for panel_id in placed:
        kind, _, suffix = panel_id.partition("!")
        assert kind in PANEL_TYPES and suffix, panel_id
    json.loads(json.dumps(data))  # plain JSON values only


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_layout_reads_published_topics_through_existing_fields(robot):
    module, model = generator(), RobotModel.from_urdf(robot)
    data = module.layout(model, robot)
    assert module.topics(data) <= set(DEFAULT_TOPICS) | {"/robot_description"}
    for config in data["configById"].values():
        for p in config.get("paths", []):
            topic, *fields = p["value"].split(".")
            msg = MESSAGES[topic]()
            field, index = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", fields[0]).groups()
            assert hasattr(msg, field), p["value"]
            if index is not None and topic != "/diagnostics":
                limit = 2 * model.n if topic == "/controller/tracking_error" else model.n
                assert int(index) < limit, p["value"]
            assert p["timestampMethod"] == "receiveTime"  # one time base for every panel


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_torque_axes_span_the_effort_limits_with_joint_names(robot):
    model = RobotModel.from_urdf(robot)
    data = generator().layout(model, robot)
    for j, (name, limit) in enumerate(zip(model.joint_names, model.limits.effort)):
        plot = data["configById"][f"Plot!torque_{j + 1}"]
        assert (plot["minYValue"], plot["maxYValue"]) == (-limit, limit)
        assert name in plot["foxglovePanelTitle"]
        assert [p["value"] for p in plot["paths"]] == [f"/controller/commands.data[{j}]",
                                                       f"/joint_states.effort[{j}]"]
    labels = [p["label"] for p in data["configById"]["Plot!tracking_error"]["paths"]]
    assert labels == list(model.joint_names)
    status = data["configById"]["DiagnosticStatusPanel!controller"]
    assert (status["selectedHardwareId"], status["selectedName"]) == (robot, STATUS_NAME)
    assert data["configById"]["3D!arm"]["followTf"] == model.model.frames[1].name
