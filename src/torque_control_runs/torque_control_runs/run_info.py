"""What a recorded run says about itself, in MCAP metadata records (ROS-free).

Records (name: keys):
- `torque_control.versions`: package and library versions of the recording process.
- `torque_control.parameters:<node>`: the node's full parameter set at the start of the run,
  one key per parameter, each value as plain text that YAML reads back (`100.0`,
  `computed_torque`, `[1.0, 2.0]`, `true`; a string YAML would read as something else is
  quoted: `'1.0'`); `_stamp_ns` is when it was read (the run's log time base),
  `_events_before` how many /parameter_events the file holds from before then.
- `torque_control.robot_description`: `source` (robot name or URDF path) and `urdf` (text).
- `torque_control.run`: free keys (`scenario`, `command_topic`, `recorded_by`, `log_time`:
  the time base of the log times, `stamps` or `system`, docs/recordings.md ...).
Changes after the start travel on `/parameter_events`, recorded like any topic.
"""

from __future__ import annotations

import platform
from importlib import metadata

import yaml

VERSIONS = "torque_control.versions"
PARAMETERS = "torque_control.parameters:"
ROBOT_DESCRIPTION = "torque_control.robot_description"
RUN = "torque_control.run"
SIM_RECORDED = "torque-control sim --record"  # its `recorded_by` for a simulated run

_DISTRIBUTIONS = ("torque_control", "torque_control_ros", "torque_control_sim", "pin",
                  "pybullet", "numpy", "mcap", "mcap-ros2-support", "rclpy")


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _DISTRIBUTIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def parameters_record(parameters: dict, stamp_ns: int, events_before: int | None = None
                      ) -> dict[str, str]:
    """`events_before`: how many /parameter_events messages the file holds from before the
    parameters were read (the later ones change them); unset, the log times tell."""
    record = {name: plain_text(value) for name, value in sorted(parameters.items())}
    record["_stamp_ns"] = str(stamp_ns)
    if events_before is not None:
        record["_events_before"] = str(events_before)
    return record


def plain_text(value) -> str:
    """A parameter value as one line of YAML flow text, without the document end marker
    (`...`) PyYAML writes after a plain scalar, and never wrapped."""
    text = yaml.safe_dump(_plain(value), default_flow_style=True, width=float("inf")).strip()
    return text[:-len("\n...")].rstrip() if text.endswith("\n...") else text


def read_parameters(record: dict[str, str]) -> tuple[dict, int]:
    """(parameters, stamp_ns) of a `torque_control.parameters:<node>` record."""
    values = {k: yaml.safe_load(v) for k, v in record.items() if not k.startswith("_")}
    return values, int(record.get("_stamp_ns", 0))


def ros_parameters_file(parameters: dict, node: str) -> str:
    """A `--params-file` that starts `node` with the recorded parameters (unset ones and
    empty arrays left out: they stay at the node's defaults)."""
    tree: dict = {}
    for name, value in sorted(parameters.items()):
        # wait_for_recorder: the start handshake of a recorded run, not of a replay
        if value is None or value == [] or name in ("use_sim_time", "wait_for_recorder"):
            continue
        *path, leaf = name.split(".")
        branch = tree
        for part in path:
            branch = branch.setdefault(part, {})
        branch[leaf] = _plain(value)
    # The record may hold more than this node version declares (a sim recording's scenario
    # and seed, a parameter of an older version): not a typo, so the node goes on.
    tree["allow_unknown_parameters"] = True
    return yaml.safe_dump({node: {"ros__parameters": tree}}, sort_keys=False)


def robot_record(source: str, urdf_xml: str) -> dict[str, str]:
    return {"source": source, "urdf": urdf_xml}


def _plain(value):
    """Parameter value as plain YAML (numpy arrays and tuples become lists)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(x) for x in value]
    return value
