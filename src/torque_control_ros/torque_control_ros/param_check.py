"""A node checks, at start, the parameters its params files give it under its own name.

rclpy hands a node every override of its `--params-file`s, but only the declared ones take
effect: an unknown name (a typo) would silently run with the default. After the node is
built (`node_runtime.run`) each name under its own section (`controller:`, `/controller:`;
wildcard sections are for several nodes and not checked) must be a declared parameter, else
the node exits with 2 and one line naming the closest declared one, unless
`allow_unknown_parameters` is true (then a warning per name). That switch is read from the
same command line (`-p allow_unknown_parameters:=true`, or the node's section) and not
declared: a declaration after the start would be one more /parameter_events message.
"""

from __future__ import annotations

import yaml
from torque_control_runs import params_file

ALLOW_UNKNOWN = "allow_unknown_parameters"


def ros_arguments(argv) -> tuple[list[str], dict[str, str]]:
    """(`--params-file` paths, {name: value} of `-p name:=value`) among the ROS arguments."""
    files, params, ros = [], {}, False
    items = list(argv or [])
    for i, item in enumerate(items):
        if item == "--ros-args":
            ros = True
        elif item == "--":
            ros = False
        elif ros and i + 1 < len(items) and item == "--params-file":
            files.append(items[i + 1])
        elif ros and i + 1 < len(items) and item in ("-p", "--param"):
            name, sep, value = items[i + 1].partition(":=")
            if sep:
                params[name] = value
    return files, params


def _true(value) -> bool:
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return False
    return value is True


def check_overrides(node, argv) -> None:
    """Raise ParamsFileError (one line) for an unknown parameter under the node's name."""
    files, params = ros_arguments(argv)
    name, fqn = node.get_name(), node.get_fully_qualified_name()
    allow = any(_true(params.get(key)) for key in (ALLOW_UNKNOWN, f"{name}:{ALLOW_UNKNOWN}"))
    declared = set(node.list_parameters([], 0).names)
    # a managed node declares some only at configure (the lifecycle controller's robot-derived
    # ones): they are known names all the same
    declared |= set(getattr(node, "declared_at_configure", lambda: ())())
    problems = []
    for path in files:
        sections = params_file.read(path)
        for section in params_file.sections_of(sections, fqn):
            given = sections[section]
            allow = allow or _true(given.get(ALLOW_UNKNOWN))
            problems += params_file.unknown_parameters(
                path, name, [k for k in given if k != ALLOW_UNKNOWN], declared)
    if problems and not allow:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise params_file.ParamsFileError(
            f"{problems[0]}{more}; {ALLOW_UNKNOWN}:=true ignores them")
    for line in problems:
        node.get_logger().warning(f"{line} (ignored: {ALLOW_UNKNOWN} is true)")
