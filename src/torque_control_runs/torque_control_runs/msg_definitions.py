"""ROS 2 message definitions (ROS-free): the `ros2msg` text rosbag2 stores as an MCAP schema,
read from the installed `.msg` files wherever rclpy finds the types: `share/` of every
AMENT_PREFIX_PATH entry, of the interpreter's prefix (the PyPI ROS wheels install there, a
venv without AMENT_PREFIX_PATH), the prefix above the message package's Python module (a
system install found through PYTHONPATH), and /opt/ros/jazzy. A type found nowhere raises
`MissingDefinition`, one line naming the type and the places looked in, except the few
types a run writes that may not be installed (`CARRIED`: tf2_msgs is no PyPI wheel), whose
text is carried here, the Jazzy .msg file as is."""

from __future__ import annotations

import importlib.util
import os
import re
import sys

from torque_control.errors import TorqueControlError

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
_DELIMITER = "=" * 80 + "\n"
# pkg/msg/Type -> its .msg file (ros2/geometry2, jazzy), used where it is not installed
CARRIED = {"tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n"}


class MissingDefinition(TorqueControlError):
    """No .msg file of a type in any of the places rclpy finds types in."""


def _module_shares(package: str) -> list[str]:
    """share/ of the install prefix of the package's Python module (<prefix>/lib/pythonX.Y/
    site-packages/<package>): where its .msg files are installed. It is not imported."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):  # refused (a ROS-free process) or not a package
        return []
    if spec is None or not spec.submodule_search_locations:
        return []
    here = os.path.abspath(list(spec.submodule_search_locations)[0])
    while os.path.dirname(here) != here:
        here = os.path.dirname(here)
        if os.path.basename(here) in ("site-packages", "dist-packages"):
            return [os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(here))),
                                 "share")]
    return []


def _share_dirs(package: str) -> list[str]:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    dirs = [os.path.join(p, "share") for p in prefixes if p]
    dirs += [os.path.join(sys.prefix, "share"), *_module_shares(package), "/opt/ros/jazzy/share"]
    return list(dict.fromkeys(os.path.normpath(d) for d in dirs))


def normalize_type(type_name: str, package: str) -> str:
    """'Header' / 'std_msgs/Header' / 'std_msgs/msg/Header' -> 'std_msgs/msg/Header'."""
    parts = type_name.split("/")
    if len(parts) == 1:
        return "std_msgs/msg/Header" if type_name == "Header" else f"{package}/msg/{type_name}"
    return f"{parts[0]}/msg/{parts[-1]}"


def _msg_file(msg_type: str) -> str:
    package, _, name = msg_type.split("/")
    shares = _share_dirs(package)
    for share in shares:
        path = os.path.join(share, package, "msg", name + ".msg")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as f:
                return f.read()
    if msg_type in CARRIED:
        return CARRIED[msg_type]
    raise MissingDefinition(f"no message definition of {msg_type} ({package}/msg/{name}.msg) "
                            f"in {', '.join(shares)} (AMENT_PREFIX_PATH, the interpreter's "
                            "prefix, the package's install prefix)")


def _dependencies(msg_type: str) -> list[str]:
    package = msg_type.split("/")[0]
    deps = set()
    for line in _msg_file(msg_type).splitlines():
        fields = line.split("#", 1)[0].split()
        if len(fields) < 2:
            continue
        base = re.sub(r"(\[.*\]|<=\d+)$", "", fields[0])
        if base not in _PRIMITIVES:
            deps.add(normalize_type(base, package))
    return sorted(deps)


def message_definition(msg_type: str) -> str:
    """Full ros2msg text of `pkg/msg/Type` as rosbag2 stores it: the type's .msg file, then
    each dependency (depth first, once) after a `====` line and `MSG: pkg/Type`."""
    msg_type = normalize_type(msg_type, "")
    seen = {msg_type}
    text = []

    def append(t: str) -> None:
        text.append(_msg_file(t))
        for dep in _dependencies(t):
            if dep not in seen:
                seen.add(dep)
                package, _, name = dep.split("/")
                text.append(f"\n{_DELIMITER}MSG: {package}/{name}\n")
                append(dep)

    append(msg_type)
    return "".join(text)


def message_definition_or_none(msg_type: str) -> str | None:
    try:
        return message_definition(msg_type)
    except MissingDefinition:
        return None
