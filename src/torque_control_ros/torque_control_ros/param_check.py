"""A node checks, at start, the parameters its params files give it under its own name.

rclpy hands a node every override of its `--params-file`s, but only the declared ones take
effect: an unknown name (a typo) would silently run with the default. After the node is
built (`node_runtime.run`) each name under its own section (`controller:`, `/controller:`;
wildcard sections are for several nodes and not checked) must be a declared parameter, else
the node exits with 2 and one line naming the closest declared one, unless its parameter
`allow_unknown_parameters` is true (then a warning per name).
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from torque_control_runs import params_file

ALLOW_UNKNOWN = "allow_unknown_parameters"


def params_files(argv) -> list[str]:
    """The `--params-file` arguments among the ROS arguments of a command line."""
    out, ros = [], False
    items = list(argv or [])
    for i, item in enumerate(items):
        if item == "--ros-args":
            ros = True
        elif item == "--":
            ros = False
        elif ros and item == "--params-file" and i + 1 < len(items):
            out.append(items[i + 1])
    return out


def check_overrides(node, argv) -> None:
    """Raise ParamsFileError (one line) for an unknown parameter under the node's name."""
    allow = node.declare_parameter(ALLOW_UNKNOWN, False, ParameterDescriptor(
        description="true: unknown parameters in a params file are warned about, not an "
                    "error at start", read_only=True)).value
    declared = node.list_parameters([], 0).names
    problems = []
    for path in params_files(argv):
        sections = params_file.read(path)
        for section in params_file.sections_of(sections, node.get_fully_qualified_name()):
            problems += params_file.unknown_parameters(path, node.get_name(),
                                                       sections[section], declared)
    if problems and not allow:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise params_file.ParamsFileError(
            f"{problems[0]}{more}; {ALLOW_UNKNOWN}:=true ignores them")
    for line in problems:
        node.get_logger().warning(f"{line} (ignored: {ALLOW_UNKNOWN} is true)")
