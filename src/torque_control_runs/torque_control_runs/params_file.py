"""ROS 2 params files (`node_name: ros__parameters: {...}`) checked for names (ROS-free).

rcl applies a params file's values to the parameters a node declares and silently keeps the
rest, so a typo (`controler_type`, a section `controler:`) would run with defaults. Here a
section is read as the node will see it (nested keys joined with dots, as rcl does), and a
name that is not known is reported with the closest known one (difflib).

Used by `torque-control bringup --config` (node names) and by every node at start
(`torque_control_ros.param_check`: the parameters under its own name).
"""

from __future__ import annotations

import difflib

import yaml
from torque_control.errors import TorqueControlError

PARAMETERS_KEY = "ros__parameters"


class ParamsFileError(TorqueControlError):
    """A params file that cannot be read, is not a params file, or names unknown things."""


def did_you_mean(name: str, valid) -> str:
    """' (did you mean 'x'?)' for the closest valid name, or ''."""
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def read(path: str) -> dict[str, dict[str, object]]:
    """{section name: {parameter name: value}} of a params file; ParamsFileError (one
    line) when the file cannot be read or has not the params file layout."""
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ParamsFileError(f"cannot read params file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"params file {path} is not YAML: "
                              f"{str(exc).splitlines()[0]}") from None
    layout = "expected a ROS 2 params file (node_name: ros__parameters: ...)"
    if not isinstance(data, dict) or not data:
        raise ParamsFileError(f"params file {path}: {layout}")
    out = {}
    for section, body in data.items():
        if not isinstance(body, dict) or PARAMETERS_KEY not in body:
            raise ParamsFileError(f"params file {path}: section {section!r}: {layout}")
        extra = [k for k in body if k != PARAMETERS_KEY]
        if extra:
            raise ParamsFileError(f"params file {path}: section {section!r}: unknown key "
                                  f"{extra[0]!r}{did_you_mean(str(extra[0]), [PARAMETERS_KEY])}"
                                  f"; only {PARAMETERS_KEY} belongs there")
        parameters = body[PARAMETERS_KEY]
        if parameters is None:  # rcl refuses the whole file
            raise ParamsFileError(f"params file {path}: section {section!r}: "
                                  f"{PARAMETERS_KEY} is empty (remove the section)")
        if not isinstance(parameters, dict):
            raise ParamsFileError(f"params file {path}: section {section!r}: "
                                  f"{PARAMETERS_KEY} must be a mapping")
        out[str(section)] = flatten(parameters)
        for name, value in out[str(section)].items():
            _check_list(path, section, name, value)
    return out


def _check_list(path: str, section: str, name: str, value) -> None:
    """rcl refuses the whole file (every node fails to start) for a list of mixed types,
    [100, 100.5] included; say which parameter it is."""
    if isinstance(value, list) and len({type(x) for x in value}) > 1:
        kinds = ", ".join(sorted({type(x).__name__ for x in value}))
        raise ParamsFileError(f"params file {path}: {section}: {name}: a list must hold "
                              f"values of one type, got {kinds} (write 100.0, not 100, "
                              "among doubles)")


def flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    """Nested mappings as rcl reads them: {"a": {"b": 1}} -> {"a.b": 1}."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def is_wildcard(section: str) -> bool:
    """`/**`, `/**/controller`, `contr*`: rcl applies them to every matching node."""
    return "*" in section


def section_node(section: str) -> str:
    """The node name a section is for: `controller`, `/controller`, `/ns/controller`."""
    return section.rsplit("/", 1)[-1]


def sections_of(sections: dict, fully_qualified_name: str) -> list[str]:
    """The sections of one node (by its exact name; wildcard sections excluded)."""
    bare = fully_qualified_name.rsplit("/", 1)[-1]
    names = {fully_qualified_name, fully_qualified_name.lstrip("/")}
    if fully_qualified_name == "/" + bare:
        names.add(bare)
    return [s for s in sections if s in names]


def unknown_nodes(path: str, sections: dict, known) -> list[str]:
    """One message per section that names no known node (wildcards are not checked)."""
    known = sorted(known)
    return [f"params file {path}: unknown node {section!r}"
            f"{did_you_mean(section_node(section), known)}; nodes: {', '.join(known)}"
            for section in sections if not is_wildcard(section)
            and section_node(section) not in known]


def unknown_parameters(path: str, node: str, given, declared) -> list[str]:
    """One message per given parameter name the node does not declare."""
    declared = sorted(declared)
    return [f"params file {path}: {node}: unknown parameter {name!r}"
            f"{did_you_mean(name, declared)}" for name in given if name not in declared]
