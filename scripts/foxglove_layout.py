"""Write the Foxglove layout of a run: `python scripts/foxglove_layout.py [--robot iiwa]
> config/foxglove/torque_control.json` (test/unit/test_foxglove_layout.py keeps the committed
file equal to this output for the default robot).

Panels: the 3D view (/robot_description and /tf, /tf_static); the tracking error e of every
joint; per joint the commanded and the applied torque on a y axis spanning exactly the
joint's effort limits (+-tau_max: touching the frame is saturation); the law over time and
the controller's diagnostics. Joint names and limits come from the model, topics from the
nodes. Every path uses the receive (log) time, one time base for all panels.
"""

from __future__ import annotations

import argparse
import json
import sys

from torque_control.model import RobotModel
from torque_control.robots import DEFAULT_ROBOT
from torque_control_ros.controller_status import STATUS_NAME

ERROR = "/controller/tracking_error"   # Float64MultiArray: e (n) then ed (n)
COMMANDS = "/controller/commands"      # Float64MultiArray in the model's joint order
STATES = "/joint_states"               # JointState, effort = the applied (clipped) torque
DIAGNOSTICS = "/diagnostics"
DESCRIPTION, TF, TF_STATIC = "/robot_description", "/tf", "/tf_static"


def path(value: str, label: str) -> dict:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def plot(title: str, paths: list[dict], y_range: tuple[float, float] | None = None) -> dict:
    config = {"foxglovePanelTitle": title, "paths": paths, "showXAxisLabels": True,
              "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
              "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp",
              "sidebarDimension": 240}
    if y_range is not None:
        config["minYValue"], config["maxYValue"] = y_range
    return config


def split(ids: list, direction: str):
    """A balanced tree of panels (Foxglove's mosaic layout), equal shares."""
    if len(ids) == 1:
        return ids[0]
    half = len(ids) // 2
    return {"first": split(ids[:half], direction), "second": split(ids[half:], direction),
            "direction": direction, "splitPercentage": 100.0 * half / len(ids)}


def layout(model: RobotModel, robot: str) -> dict:
    """The layout for `model`, whose controller reports as hardware id `robot`."""
    names, effort = model.joint_names, model.limits.effort
    panels = {
        "3D!arm": {
            "foxglovePanelTitle": "arm",
            "followMode": "follow-pose",
            "followTf": model.model.frames[1].name,  # the root link
            "scene": {},
            "transforms": {},
            "topics": {DESCRIPTION: {"visible": True}},
            "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "size": 2,
                                "divisions": 20, "position": [0, 0, 0]}},
        },
        "Plot!tracking_error": plot(
            "tracking error e = q_d - q [rad]",
            [path(f"{ERROR}.data[{j}]", name) for j, name in enumerate(names)]),
        "StateTransitions!law": {
            "foxglovePanelTitle": "law",
            "paths": [{"value": f'{DIAGNOSTICS}.status[0].values[:]{{key=="law"}}.value',
                       "timestampMethod": "receiveTime", "label": "law"}],
            "isSynced": True,
        },
        "DiagnosticSummary!controller": {"topicToRender": DIAGNOSTICS, "pinnedIds": [],
                                         "hardwareIdFilter": "", "sortByLevel": True},
        "DiagnosticStatusPanel!controller": {"topicToRender": DIAGNOSTICS,
                                             "selectedHardwareId": robot,
                                             "selectedName": STATUS_NAME},
    }
    torque_ids = []
    for j, (name, limit) in enumerate(zip(names, effort)):
        panel_id = f"Plot!torque_{j + 1}"
        panels[panel_id] = plot(
            f"{name} torque [N m], axis = +-{limit:g} limit",
            [path(f"{COMMANDS}.data[{j}]", "commanded"),
             path(f"{STATES}.effort[{j}]", "applied")],
            (-float(limit), float(limit)))
        torque_ids.append(panel_id)
    left = {"first": "3D!arm", "second": "Plot!tracking_error", "direction": "column",
            "splitPercentage": 55.0}
    status = split(["StateTransitions!law", "DiagnosticSummary!controller",
                    "DiagnosticStatusPanel!controller"], "column")
    right = {"first": split(torque_ids, "column"), "second": status, "direction": "column",
             "splitPercentage": 70.0}
    return {"configById": panels, "globalVariables": {}, "userNodes": {},
            "linkedGlobalVariables": [], "playbackConfig": {"speed": 1},
            "layout": {"first": left, "second": right, "direction": "row",
                       "splitPercentage": 50.0}}


def topics(layout_data: dict) -> set[str]:
    """Every topic a panel of the layout reads."""
    found = set()
    for config in layout_data["configById"].values():
        found.update(config.get("topics", {}))
        if "topicToRender" in config:
            found.add(config["topicToRender"])
        for p in config.get("paths", []):
            found.add("/" + p["value"].lstrip("/").split(".")[0])
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name or URDF path")
    args = parser.parse_args(argv)
    json.dump(layout(RobotModel.from_urdf(args.robot), args.robot), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
