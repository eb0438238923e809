"""ROS parameters generated from the core: law names from the registry, gain descriptors from
`Gains.field_specs()`, validation by the core (`torque_control.controller`: its `GainError`
message is the reason a SetParameters call returns). Nothing here lists a law or a gain by hand.

Gains are namespaced by law (`computed_torque.kp`) and take a scalar or one value per joint,
so they are dynamically typed (double or double array; integers are accepted as numbers).
"""

from __future__ import annotations

import math

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from torque_control.controller import number_or_numbers
from torque_control.design import Uncertainty
from torque_control.errors import TorqueControlError
from torque_control.gains import FieldSpec
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel

from .param_numbers import Bounds, declare_parameter


def describe(description: str, read_only: bool = False, lower: float | None = None,
             upper: float = math.inf, lower_inclusive: bool = True,
             **kw) -> ParameterDescriptor:
    """A descriptor; with `lower` the rule `>= lower (> lower) and <= upper` in
    additional_constraints, enforced on declaration and every set, and a FloatingPointRange
    only where the rule is closed (see `param_numbers`)."""
    if lower is None:
        return ParameterDescriptor(description=description, read_only=read_only, **kw)
    bounds = Bounds(float(lower), float(upper), lower_inclusive)
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=bounds.ranges(),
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


ROBOT_HELP = "robot name (torque_control.robots: iiwa, panda) or URDF path"
DESCRIPTION_HELP = "URDF XML; overrides `robot` when set"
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


def gain_descriptor(spec: FieldSpec) -> ParameterDescriptor:
    if spec.choices:
        return describe(f"{spec.description}; one of {', '.join(spec.choices)}",
                        spec.read_only, additional_constraints=f"one of {list(spec.choices)}")
    shape = "scalar or one value per joint" if spec.per_joint else "scalar"
    rule = Bounds(spec.lower, spec.upper, spec.lower_inclusive).text()
    return describe(f"{spec.description}; {shape}; {rule}", spec.read_only, spec.lower,
                    spec.upper, spec.lower_inclusive, dynamic_typing=True)


def gain_parameters(defaults: dict) -> list[tuple[str, object, ParameterDescriptor]]:
    """(name, default, descriptor) of every gain of every law in the registry; `defaults`
    {"<law>.<gain>": value} are the model's designed ones (`design.default_values`), one value
    per joint where the gain is per joint (a scalar set later still means every joint)."""
    out = []
    for law in law_names():
        for spec in gains_class(law).field_specs():
            name = f"{law}.{spec.name}"
            default = defaults.get(name, spec.default)
            default = list(default) if isinstance(default, tuple) else default
            out.append((name, default, gain_descriptor(spec)))
    return out
