"""Every setting of the trajectory node, declared once (as the controller's in `settings`):
the node's ROS descriptors (`torque_control_ros.params.parameters(..., table=BY_NAME)`), its
checks (`Setting.check`: the same reason at start and on a live set) and its table in
docs/parameters.md (`torque_control_runs.parameters_doc`) come from `TRAJECTORY`.

A default of None is the model's or the ROS contract's (`model_default` says which); the node
passes those. `when`: "live" (changes at runtime), "start" (read once, read only).
"""

from __future__ import annotations

import math

from . import settings
from .settings import Setting
from .time_scaling import DEFAULT_TORQUE_MARGIN, TIME_SCALINGS
from .value_rules import Bounds

MOTIONS = ("sinusoid", "waypoints", "hold", "excitation")
# Where the node takes the switch of a live time scaling: this long [s] of state time after
# the newest reference of the controller (the new trajectory must reach it before).
DEFAULT_SWITCH_LEAD = 0.25

_S = Setting
_START = "start"
_POSITIVE = Bounds(0.0, math.inf, False)
TRAJECTORY: tuple[Setting, ...] = (
    _S("robot", "text", "iiwa", settings.BY_NAME["robot"].description, when=_START),
    _S("joints", "texts", None, "controlled joints", when=_START,
       model_default="the robot's own"),
    _S("topic", "text", None, "where the JointTrajectory is sent", when=_START,
       model_default="the controller's ~/joint_trajectory"),
    _S("reference_topic", "text", None,
       "the controller's ~/reference, read for the state clock and the path point reached "
       "(a live time scaling's switch)", when=_START,
       model_default="the controller's ~/reference"),
    _S("motion", "choice", "sinusoid", "the motion", choices=MOTIONS, when=_START,
       noun="motion"),
    _S("duration", "float", 10.0, "length of the sinusoid or hold [s]", Bounds(1e-3, 1e6),
       when=_START),
    _S("sample_dt", "float", 0.01, "spacing of the trajectory points [s]",
       Bounds(1e-4, 10.0), when=_START),
    _S("wait_for_recorder", "bool", False, "send once the recorder is matched", when=_START),
    _S("time_scaling", "choice", "none",
       "limits: retimed so that the model's torque stays within time_scaling.torque_margin "
       "x torque_limits; a live change continues from the path point reached",
       choices=TIME_SCALINGS),
    _S("time_scaling.torque_margin", "float", DEFAULT_TORQUE_MARGIN,
       "fraction of torque_limits the retimed motion may need", Bounds(0.0, 1.0, False)),
    _S("time_scaling.switch_lead", "float", DEFAULT_SWITCH_LEAD,
       "a live change of the time scaling takes effect this long after the controller's "
       "newest reference [s] (state time); the old timing runs until then",
       Bounds(1e-3, 60.0)),
    _S("torque_limits", "floats", None,
       "symmetric torque limits of the time scaling [N m], 1 or n values", _POSITIVE,
       when=_START, model_default="the robot description's effort limits"),
    _S("sinusoid.center", "floats", None, "[rad], 1 or n values", Bounds(-math.inf),
       when=_START, model_default="trajectories.standard_sinusoid's"),
    _S("sinusoid.amplitude", "floats", None, "[rad], 1 or n values", Bounds(-math.inf),
       when=_START, model_default="trajectories.standard_sinusoid's"),
    _S("sinusoid.frequency", "floats", None, "[Hz], 1 or n values", Bounds(-math.inf),
       when=_START, model_default="trajectories.standard_sinusoid's"),
    _S("sinusoid.phase", "floats", (0.0,), "[rad], 1 or n values", Bounds(-math.inf),
       when=_START),
    _S("waypoints.times", "floats", None, "[s], increasing, one per row of positions",
       Bounds(0.0), when=_START, model_default="[0, duration]"),
    _S("waypoints.positions", "floats", None, "[rad], N x n values row-major",
       Bounds(-math.inf), when=_START, model_default="the neutral posture, twice"),
    _S("hold.positions", "floats", None, "[rad], 1 or n values", Bounds(-math.inf),
       when=_START, model_default="the neutral posture"),
    _S("excitation.file", "text", "",
       "motion excitation: the file `torque-control excitation` wrote (a Fourier excitation "
       "for identification, at rest at both ends; its own duration)", when=_START),
)

BY_NAME = {s.name: s for s in TRAJECTORY}
LIVE = tuple(s.name for s in TRAJECTORY if s.when == "live")
# Per joint (1 or n values); the waypoints' lists have their own lengths.
PER_JOINT = ("torque_limits", "sinusoid.center", "sinusoid.amplitude", "sinusoid.frequency",
             "sinusoid.phase", "hold.positions")
# The node's other parameters: rclpy's own, and the process's executor (`torque_control_ros`).
OTHER_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service", "executor")


def check(values: dict, n: int) -> dict:
    """Every value whose name is a setting, checked (`Setting.check`, n joints for the per-joint
    ones); raises TorqueControlError "<name>: <why>" on the first bad one."""
    return {name: BY_NAME[name].check(value, n if name in PER_JOINT else None)
            for name, value in values.items() if name in BY_NAME}
