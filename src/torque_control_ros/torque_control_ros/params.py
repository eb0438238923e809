"""ROS parameters generated from the core's settings (`torque_control.settings`: names, kinds,
defaults, bounds, choices, descriptions, when they are read), validated by the core
(`Controller.validate`: its message is the reason a SetParameters call returns). Nothing here
lists a law, a gain or a bound by hand.

Gains are namespaced by law (`computed_torque.kp`) and take a scalar or one value per joint,
so they are dynamically typed (double or double array; integers are accepted as numbers).
"""

from __future__ import annotations

import math

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from torque_control.value_rules import Bounds, number_or_numbers
from rcl_interfaces.msg import IntegerRange
from torque_control import settings
from torque_control.design import Uncertainty
from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel

from .param_numbers import declare_parameter


def describe(description: str, read_only: bool = False, lower: float | None = None,
             upper: float = math.inf, lower_inclusive: bool = True,
             **kw) -> ParameterDescriptor:
    """A descriptor; with `lower` the rule `>= lower (> lower) and <= upper` in
    additional_constraints, enforced on declaration and every set (see `param_numbers`)."""
    if lower is None:
        return ParameterDescriptor(description=description, read_only=read_only, **kw)
    bounds = Bounds(float(lower), float(upper), lower_inclusive)
    return ParameterDescriptor(description=description, read_only=read_only,
                               additional_constraints=bounds.text(), **kw)


def declare(node, specs) -> dict:
    """Declare (name, default, descriptor) triples; return name -> value. Every parameter
    has a real default (an unset one would make the GetParameters service fail as a whole).
    Integers are accepted for doubles (`param_numbers`)."""
    return {name: declare_parameter(node, name, default, descriptor).value
            for name, default, descriptor in specs}


def declare_robot(node, with_description: bool = False) -> RobotModel:
    """Declare `robot` (and `robot_description`), then `joints` with the robot's own joints
    as default; return the model of those joints."""
    ro = dict(read_only=True)
    robot = node.declare_parameter("robot", "iiwa", describe(ROBOT_HELP, **ro)).value
    xml = node.declare_parameter("robot_description", "", describe(
        DESCRIPTION_HELP, **ro)).value if with_description else ""
    model = _load(robot, xml)
    joints = node.declare_parameter("joints", list(model.joint_names), describe(
        JOINTS_HELP, **ro)).value
    return model if tuple(joints) == model.joint_names else _load(robot, xml, list(joints))


ROBOT_HELP = settings.BY_NAME["robot"].description
DESCRIPTION_HELP = settings.BY_NAME["robot_description"].description
JOINTS_HELP = "controlled joints (default: the robot's own)"
CONFIGURE_TIME = "; read at configure: changes only while unconfigured"


def _load(robot: str, xml: str, joints=None) -> RobotModel:
    return (RobotModel(xml, "robot_description", joints) if xml
            else RobotModel.from_urdf(robot, joints))


def declare_robot_source(node) -> None:
    """`robot` and `robot_description` of a managed node: read by each configure
    (`load_robot`), so they change while it is unconfigured."""
    node.declare_parameter("robot", "iiwa", describe(ROBOT_HELP + CONFIGURE_TIME))
    node.declare_parameter("robot_description", "",
                           describe(DESCRIPTION_HELP + CONFIGURE_TIME))


class RobotDefaults:
    """Parameters whose defaults come from the loaded robot (`joints`, torque limits, ...)
    in a managed node: the first configure declares them (the params file's or -p value,
    else the robot's default); they stay declared after a cleanup, and one still at the
    default it was given takes the next robot's default at the next configure."""

    def __init__(self, node):
        self.node = node
        self.given: dict[str, object] = {}  # name -> the default it was last given

    def value(self, name: str, default: list, descriptor: ParameterDescriptor):
        node = self.node
        if not node.has_parameter(name):
            value = declare_parameter(node, name, default, descriptor).value
        else:
            value = node.get_parameter(name).value
            if _same(value, self.given.get(name)) and not _same(value, default):
                (result,) = node.set_parameters([Parameter(name, value=default)])
                if not result.successful:
                    raise TorqueControlError(f"{name}: {result.reason}")
                value = default
        self.given[name] = default
        return value


def _same(a, b) -> bool:
    """Two parameter values alike (lists, arrays and tuples by their items)."""
    if isinstance(a, str) or isinstance(b, str) or a is None or b is None:
        return a == b
    return list(np.atleast_1d(a)) == list(np.atleast_1d(b))


def load_robot(node, defaults: RobotDefaults) -> RobotModel:
    """The model of `robot` (or `robot_description`) and its `joints` (default: the
    robot's own), as configure loads it."""
    robot = node.get_parameter("robot").value
    xml = node.get_parameter("robot_description").value
    model = _load(robot, xml)
    joints = defaults.value("joints", list(model.joint_names),
                            describe(JOINTS_HELP + CONFIGURE_TIME))
    return model if tuple(joints) == model.joint_names else _load(robot, xml, list(joints))


def declare_uncertainty(node) -> Uncertainty:
    """Declare what the controller is told about the truth (read-only `uncertainty.*`, the
    fields of `design.Uncertainty`), from which its default gains are designed."""
    ro = dict(read_only=True, dynamic_typing=True)
    described = {
        "payload_mass": "stated payload mass range [lo, hi] at the last body [kg]",
        "payload_com": "the payload's centre of mass in the last joint's frame [m] (x, y, z)",
        "inertia_scale": "every link's mass and inertia within [lo, hi] times the nominal",
        "viscous": "|b - b^| per joint, the error of friction.viscous [N m s/rad], 1 or n values",
        "coulomb": "|f_c - f_c^| per joint, the error of friction.coulomb [N m], 1 or n values",
    }
    default = Uncertainty()
    values = {}
    for field, text in described.items():
        value = node.declare_parameter(f"uncertainty.{field}", list(getattr(default, field)),
                                       describe(text, **ro)).value
        values[field] = tuple(np.atleast_1d(number_or_numbers(f"uncertainty.{field}",
                                                                          value)))
    try:
        return Uncertainty(**values).validate()
    except TorqueControlError as exc:
        raise TorqueControlError(f"uncertainty.{exc}") from None


def descriptor(setting: settings.Setting) -> ParameterDescriptor:
    """The ROS descriptor of a core setting: its description with the rule, read only for
    a setting read at start, the bounds enforced (`param_numbers`), dynamically typed where
    it takes one value or one per joint."""
    text = setting.description
    if setting.when == "configure":
        text += CONFIGURE_TIME
    read_only = setting.when == "start"
    if setting.choices:
        return describe(f"{text}; one of {', '.join(setting.choices)}", read_only,
                        additional_constraints=f"one of {list(setting.choices)}")
    if setting.kind == "int":
        b = setting.bounds
        return describe(f"{text}; {b.text()}", read_only, integer_range=[IntegerRange(
            from_value=int(b.lower), to_value=int(b.upper), step=1)])
    if setting.bounds is None:
        return describe(text, read_only)
    b, per_joint = setting.bounds, setting.kind == "floats"
    shape = "; scalar or one value per joint" if per_joint else ""
    return describe(f"{text}{shape}; {b.text()}", read_only, b.lower, b.upper,
                    b.lower_inclusive, dynamic_typing=per_joint)


def parameters(names, defaults: dict | None = None, table=None) -> list[tuple]:
    """(name, default, descriptor) of the named settings of `table` ({name: Setting};
    default the controller's, `settings.BY_NAME`); `defaults` for those whose default is
    the model's. Tuples become lists (ROS arrays)."""
    table = settings.BY_NAME if table is None else table
    out = []
    for name in names:
        setting = table[name]
        default = (defaults or {}).get(name, setting.default)
        out.append((name, list(default) if isinstance(default, tuple) else default,
                    descriptor(setting)))
    return out


def gain_parameters(defaults: dict) -> list[tuple[str, object, ParameterDescriptor]]:
    """(name, default, descriptor) of every gain of every law in the registry; `defaults`
    {"<law>.<gain>": value} are the model's designed ones (`design.default_values`), one value
    per joint where the gain is per joint (a scalar set later still means every joint)."""
    return parameters([s.name for s in settings.gain_settings()], defaults)
