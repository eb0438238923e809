"""ROS parameters generated from the core: law names from the registry, gain descriptors from
`Gains.field_specs()`, validation by the core's `validate` (its `GainError` message is the
reason a SetParameters call returns). Nothing here lists a law or a gain by hand.

Gains are namespaced by law (`computed_torque.kp`) and take a scalar or one value per joint,
so they are dynamically typed (double or double array; integers are accepted as numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from torque_control.errors import GainError, TorqueControlError
from torque_control.gains import FieldSpec, Gains
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel


def describe(description: str, read_only: bool = False, lower: float | None = None,
             upper: float = math.inf, **kw) -> ParameterDescriptor:
    """A descriptor; with `lower` a FloatingPointRange [lower, upper] (step 0: continuous)."""
    ranges = [] if lower is None else [FloatingPointRange(from_value=float(lower),
                                                          to_value=float(upper), step=0.0)]
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=ranges, **kw)


def declare(node, specs) -> dict:
    """Declare (name, default, descriptor) triples; return name -> value. Every parameter
    has a real default (an unset one would make the GetParameters service fail as a whole)."""
    return {name: node.declare_parameter(name, default, descriptor).value
            for name, default, descriptor in specs}


def declare_robot(node, with_description: bool = False) -> RobotModel:
    """Declare `robot` (and `robot_description`), then `joints` with the robot's own joints
    as default; return the model of those joints."""
    ro = dict(read_only=True)
    robot = node.declare_parameter("robot", "iiwa", describe(
        "robot name (torque_control.robots: iiwa, panda) or URDF path", **ro)).value
    xml = node.declare_parameter("robot_description", "", describe(
        "URDF XML; overrides `robot` when set", **ro)).value if with_description else ""

    def load(joints=None):
        return (RobotModel(xml, "robot_description", joints) if xml
                else RobotModel.from_urdf(robot, joints))

    model = load()
    joints = node.declare_parameter("joints", list(model.joint_names), describe(
        "controlled joints (default: the robot's own)", **ro)).value
    return model if tuple(joints) == model.joint_names else load(list(joints))


def gain_descriptor(spec: FieldSpec) -> ParameterDescriptor:
    op = ">=" if spec.lower_inclusive else ">"
    shape = "scalar or one value per joint" if spec.per_joint else "scalar"
    return describe(f"{spec.description}; {shape}; {op} {spec.lower:g}, <= {spec.upper:g}",
                    spec.read_only, spec.lower, spec.upper, dynamic_typing=True)


def gain_parameters() -> list[tuple[str, object, ParameterDescriptor]]:
    """(name, default, descriptor) of every gain of every law in the registry."""
    out = []
    for law in law_names():
        for spec in gains_class(law).field_specs():
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            out.append((f"{law}.{spec.name}", default, gain_descriptor(spec)))
    return out


def gains_from_values(law: str, values: dict, n: int) -> Gains:
    """The law's validated gains from parameter values {"<law>.<field>": value}."""
    cls = gains_class(law)
    fields = {}
    for spec in cls.field_specs():
        name = f"{law}.{spec.name}"
        fields[spec.name] = number_or_numbers(name, values[name])
    try:
        return cls(**fields).validate(n)
    except GainError as exc:
        raise GainError(f"{law}.{exc}") from None


def number_or_numbers(name: str, value):
    """A parameter value as float or tuple of floats; anything else is a GainError."""
    if isinstance(value, (bool, str)) or value is None:
        raise GainError(f"{name}: must be a number or an array of numbers, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    try:
        return tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise GainError(f"{name}: must be a number or an array of numbers, got {value!r}") \
            from None


def joint_vector(name: str, value, n: int) -> np.ndarray:
    """A per-joint double array parameter: 1 (for every joint) or n finite values."""
    values = np.asarray(number_or_numbers(name, value), dtype=float).ravel()
    if values.size not in (1, n) or not np.all(np.isfinite(values)):
        raise TorqueControlError(f"{name}: expected 1 or {n} finite values, got "
                                 f"{values.tolist()}")
    return np.broadcast_to(values, (n,)).copy()


@dataclass(frozen=True)
class ControllerSettings:
    """Everything the controller's parameters decide, validated as a whole."""

    controller_type: str
    gains: dict              # law name -> Gains
    qp_enabled: bool
    qp_weighting: str
    qp_solver: str
    torque_limits: np.ndarray  # [N m], symmetric, (n,)
    state_timeout: float       # [s]
    blend_time: float          # [s]


def controller_settings(values: dict, n: int, weightings, solvers) -> ControllerSettings:
    """Validate a full set of controller parameter values; raise TorqueControlError with the
    first reason (parameter name first)."""
    law = values["controller_type"]
    if law not in law_names():
        raise TorqueControlError(f"controller_type: unknown controller {law!r}; valid names: "
                                 f"{', '.join(law_names())}")
    gains = {name: gains_from_values(name, values, n) for name in law_names()}
    for key, choices in (("torque_qp.weighting", weightings), ("torque_qp.solver", solvers)):
        if values[key] not in choices:
            raise TorqueControlError(f"{key}: unknown {values[key]!r}; valid: "
                                     f"{', '.join(choices)}")
    limits = joint_vector("torque_limits", values["torque_limits"], n)
    if np.any(limits <= 0.0):
        raise TorqueControlError(f"torque_limits: must be > 0 N m, got {limits.tolist()}")
    for key in ("state_timeout", "blend_time"):
        x = values[key]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0.0 < x < math.inf:
            raise TorqueControlError(f"{key}: must be a finite number > 0 s, got {x!r}")
    return ControllerSettings(law, gains, bool(values["torque_qp.enabled"]),
                              values["torque_qp.weighting"], values["torque_qp.solver"], limits,
                              float(values["state_timeout"]), float(values["blend_time"]))
