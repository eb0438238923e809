"""Every setting of the controller, declared once: name, kind, default, bounds or choices,
description, and when it is read. The core's checks (`Controller.validate`, the offline
replay's `--set`), the ROS parameter descriptors (`torque_control_ros.params`) and
docs/parameters.md all come from `CONTROLLER`, so they accept and refuse the same values
with the same reason (`Setting.check`).

Kinds: "float", "floats" (one value for every joint, or one per joint), "int", "bool",
"choice" (one of `choices`), "text", "texts". `when`: "live" (changes at runtime),
"configure" (read by each configure of the managed node), "start" (read once, read-only).
A default of None is the model's (`model_default` says which).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import TorqueControlError
from .gains import FieldSpec
from .laws import gains_class, law_names
from .state_guard import DEFAULT_MAX_STAMP_JUMP, DEFAULT_VELOCITY_FACTOR
from .torque_qp import SOLVERS, WEIGHTINGS
from .trajectories import DEFAULT_MAX_POINTS
from .value_rules import Bounds, number_or_numbers


@dataclass(frozen=True)
class Setting:
    """One setting (see the module docstring)."""

    name: str
    kind: str
    default: object
    description: str
    bounds: Bounds | None = None
    choices: tuple = ()
    when: str = "live"
    model_default: str = ""   # where a None default comes from
    noun: str = ""            # a choice's kind in its message ("controller")

    def check(self, value, n: int | None = None):
        """The value as the core uses it (float, tuple of floats, int, bool, str, list of
        str); raises TorqueControlError "<name>: <why>, got <value>" otherwise."""
        kind, name = self.kind, self.name
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                noun = f"{self.noun} " if self.noun else ""
                raise TorqueControlError(f"{name}: unknown {noun}{value!r}; valid names: "
                                         f"{', '.join(self.choices)}")
            return value
        if kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise TorqueControlError(f"{name}: must be true or false, got {value!r}")
            return bool(value)
        if kind == "text":
            if not isinstance(value, str):
                raise TorqueControlError(f"{name}: must be a string, got {value!r}")
            return value
        if kind == "texts":
            if isinstance(value, str) or not all(isinstance(x, str) for x in value):
                raise TorqueControlError(f"{name}: must be a list of strings, got {value!r}")
            return list(value)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise TorqueControlError(f"{name}: must be an integer, got {value!r}")
            value = int(value)
        else:
            value = number_or_numbers(name, value)
            if kind == "float" and not isinstance(value, float):
                raise TorqueControlError(f"{name}: must be a number, got {list(value)}")
            if kind == "floats":
                values = np.atleast_1d(np.asarray(value, float))
                if n is not None and values.size not in (1, n):
                    raise TorqueControlError(f"{name}: expected 1 or {n} finite values, got "
                                             f"{values.tolist()}")
                if not np.all(np.isfinite(values)):
                    raise TorqueControlError(f"{name}: must be finite, got {values.tolist()}")
            elif not math.isfinite(value):
                raise TorqueControlError(f"{name}: must be finite, got {value}")
        reason = self.bounds.violation(name, value) if self.bounds else None
        if reason:
            raise TorqueControlError(reason)
        return value

    @property
    def rule(self) -> str:
        """The rule in words, for descriptions and docs."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        return self.bounds.text() if self.bounds else ""


def gain_setting(law: str, spec: FieldSpec) -> Setting:
    """A law's gain as a setting, `<law>.<gain>`: its default is designed from the model."""
    if spec.choices:
        return Setting(f"{law}.{spec.name}", "choice", spec.default, spec.description,
                       choices=spec.choices, when="start" if spec.read_only else "live")
    return Setting(f"{law}.{spec.name}", "floats" if spec.per_joint else "float", spec.default,
                   spec.description, Bounds(spec.lower, spec.upper, spec.lower_inclusive),
                   when="start" if spec.read_only else "live",
                   model_default="designed from the model (design.default_values)")


def gain_settings() -> tuple[Setting, ...]:
    return tuple(gain_setting(law, spec) for law in law_names()
                 for spec in gains_class(law).field_specs())


_S = Setting
_CONFIGURE = "configure"
CONTROLLER: tuple[Setting, ...] = (
    _S("controller_type", "choice", "pd_gravity", "control law", choices=tuple(law_names()),
       noun="controller"),
    _S("torque_qp.enabled", "bool", False, "project the torque onto the limits (QP)"),
    _S("torque_qp.weighting", "choice", "mass_inverse", "QP metric Pi", choices=WEIGHTINGS),
    _S("torque_qp.solver", "choice", "dual", "QP solver", choices=SOLVERS),
    _S("torque_limits", "floats", None, "symmetric torque limits [N m], 1 or n values",
       Bounds(0.0, math.inf, False), model_default="the robot description's effort limits"),
    _S("blend_time", "float", 0.05, "bumpless blend of a law or gain change [s]",
       Bounds(0.0, 10.0, False)),
    _S("state_guard.position_margin", "floats", None,
       "a state further than this outside the joint limits is dropped [rad], 1 or n values",
       Bounds(0.0), model_default="10 % of each joint's range"),
    _S("state_guard.velocity_factor", "float", DEFAULT_VELOCITY_FACTOR,
       "a state with |v| above this times the velocity limit is dropped", Bounds(1e-3, 1e3)),
    _S("state_guard.max_stamp_jump", "float", DEFAULT_MAX_STAMP_JUMP,
       "a state stamped more than this after the last one is dropped [s]",
       Bounds(1e-6, 3600.0)),
    _S("torque_rate_limit", "floats", (0.0,),
       "max |d tau/dt| [N m/s] of the command, 1 or n values; 0: off", Bounds(0.0)),
    _S("friction.viscous", "floats", (0.0,),
       "the model's viscous friction b [N m s/rad] of tau_f^ = b v + f_c tanh(v / v_s), "
       "compensated by every law (the adaptive ones start their estimate there), 1 or n "
       "values", Bounds(0.0, 1e4)),
    _S("friction.coulomb", "floats", (0.0,),
       "the model's Coulomb friction f_c [N m], 1 or n values (at most the torque limit)",
       Bounds(0.0, 1e5)),
    _S("friction.smoothing", "float", 0.05, "v_s of the smoothed sign tanh(v / v_s) [rad/s]",
       Bounds(1e-4, 10.0)),
    _S("control_period", "float", 1e-3,
       "period the gains must keep stable [s] (gains that would not are refused)",
       Bounds(1e-6, 1.0)),
    _S("state_timeout", "float", 0.25,
       "no JointState for this long [s] (wall) -> stop commanding", Bounds(1e-3, 60.0)),
    _S("max_trajectory_points", "int", DEFAULT_MAX_POINTS,
       "a trajectory with more points is refused", Bounds(1, 1e9), when="start"),
    _S("state_publish_period", "int", 1,
       "publish ~/reference, ~/tracking_error and ~/parameter_estimates every this many "
       "answered states (1: every one; the command goes out every state, first)",
       Bounds(1, 1_000_000), when="start"),
    _S("autostart", "bool", True,
       "configure and activate at start (false: wait for the lifecycle services)",
       when="start"),
    _S("wait_for_recorder", "bool", False,
       "answer no state before the recorder is matched on the per-step topics and has "
       "this node's parameters", when="start"),
    _S("robot", "text", "iiwa", "robot name (torque_control.robots: iiwa, panda) or URDF path",
       when=_CONFIGURE),
    _S("robot_description", "text", "", "URDF XML; overrides `robot` when set", when=_CONFIGURE),
    _S("joints", "texts", None, "controlled joints", when=_CONFIGURE,
       model_default="the robot's own"),
    _S("command_joints", "texts", None,
       "the commanded controller's joint order (e.g. a ros2_control "
       "JointGroupEffortController's joints)", when=_CONFIGURE,
       model_default="the value of `joints`"),
    _S("state_topic", "text", "/joint_states",
       "sensor_msgs/JointState input (e.g. ros2_control's joint_state_broadcaster)",
       when=_CONFIGURE),
    _S("command_topic", "text", "~/commands",
       "std_msgs/Float64MultiArray torque output (e.g. a ros2_control "
       "JointGroupEffortController's /<name>/commands)", when=_CONFIGURE),
) + gain_settings()

BY_NAME = {s.name: s for s in CONTROLLER}
# The controller node's other parameters: declared by rclpy itself, the process's scheduling
# and executor (`torque_control_ros`), and what the default gains are designed for.
OTHER_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service", "executor",
                         "scheduling.fifo_priority", "scheduling.cpus",
                         "uncertainty.payload_mass", "uncertainty.payload_com",
                         "uncertainty.inertia_scale", "uncertainty.viscous",
                         "uncertainty.coulomb")
# The values `Controller` takes from the settings (the rest are the node's)
CORE = ("controller_type", "torque_qp.enabled", "torque_qp.weighting", "torque_qp.solver",
        "torque_limits", "blend_time", "state_guard.position_margin",
        "state_guard.velocity_factor", "state_guard.max_stamp_jump", "torque_rate_limit",
        "friction.viscous", "friction.coulomb", "friction.smoothing", "control_period")


def defaults() -> dict:
    """{name: default} of the core's settings with a fixed default."""
    return {name: BY_NAME[name].default for name in CORE if BY_NAME[name].default is not None}


def is_gain(name: str) -> bool:
    return name.split(".", 1)[0] in law_names()


def check_known(values: dict, n: int | None = None) -> dict:
    """Every value whose name is a setting other than a gain, checked (`Setting.check`);
    the gains are their laws' check (`Gains.validate`). Unknown names are left alone."""
    return {name: BY_NAME[name].check(value, n) for name, value in values.items()
            if name in BY_NAME and not is_gain(name)}
