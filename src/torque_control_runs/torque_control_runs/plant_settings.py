"""Every setting of the plant node, declared once (`torque_control.settings.Setting`): the
node's descriptors and checks and docs/parameters.md come from `PLANT`. All are read once at
start (read only); a default of None is the robot's or the scenario's (`model_default`)."""

from __future__ import annotations

import math

from torque_control.hold import DEFAULT_DAMPING, DEFAULT_STIFFNESS
from torque_control.settings import Setting
from torque_control.value_rules import Bounds
from torque_control_sim.effects import MAX_POSITION_NOISE, MAX_VELOCITY_NOISE
from torque_control_sim.scenarios import scenario_names

from . import contract

MODES = ("realtime", "lockstep")
STALE_COMMAND = ("wait", "hold")  # realtime: what a step whose command is too old does


def _s(name, kind, default, description, bounds=None, choices=(), model_default=""):
    return Setting(name, kind, default, description, bounds, choices, "start", model_default)


PLANT: tuple[Setting, ...] = (
    _s("robot", "text", "iiwa", "robot name (torque_control.robots: iiwa, panda) or URDF path"),
    _s("joints", "texts", None, "controlled joints", model_default="the robot's own"),
    _s("scenario", "text", "nominal",
       f"truth vs nominal model: {', '.join(scenario_names())}, or several joined by + "
       "(payload+friction)"),
    _s("seed", "int", 0, "seed of the scenario's random parts and of the measurement noise",
       Bounds(0, 2 ** 31 - 1)),
    _s("measurement_noise.position", "float", 0.0,
       "standard deviation of the Gaussian noise on the published q [rad] (not on the "
       "physics)", Bounds(0.0, MAX_POSITION_NOISE)),
    _s("measurement_noise.velocity", "float", 0.0,
       "standard deviation of the Gaussian noise on the published v [rad/s]",
       Bounds(0.0, MAX_VELOCITY_NOISE)),
    _s("dt", "float", 1e-3, "simulation step [s]", Bounds(1e-5, 0.1)),
    _s("mode", "choice", "realtime", "stepping", choices=MODES),
    _s("gui", "bool", False, "open the PyBullet GUI"),
    _s("mesh_search_paths", "text", "",
       "gui: where package://PKG/... meshes are looked for first, as PKG/... (paths "
       "separated by ':'; then the ament index and ROS_PACKAGE_PATH). Without the GUI the "
       "plant loads no geometry"),
    _s("command_topic", "text", contract.COMMAND_TOPIC,
       "effort command topic (Float64MultiArray in joints order)"),
    _s("command_timeout", "float", 0.05,
       "no command for this long [s] (wall) -> hold: gravity compensation + damping",
       Bounds(1e-3, 10.0)),
    _s("command_max_age", "float", 0.005,
       "realtime: a command answering a state older than this (sim time) [s] than the "
       "step's is not applied (see stale_command)", Bounds(0.0, 10.0)),
    _s("stale_command", "choice", "wait",
       "realtime, a step whose command is older than command_max_age: wait (sim time waits "
       "for the answer, up to max_wait) or hold (at once; sim time keeps to the wall clock)",
       choices=STALE_COMMAND),
    _s("max_wait", "float", 0.5,
       "realtime, stale_command wait: the longest a step waits for a late answer [s] (wall; "
       "then the steps hold until a fresh command is applied). Longer than command_timeout: "
       "the arm does not move while sim time waits, and a hold entered at speed kicks it",
       Bounds(1e-3, 10.0)),
    _s("hold_stiffness", "float", DEFAULT_STIFFNESS,
       "hold: tau = g(q) + M(q) (hold_stiffness (q_h - q) - hold_damping v) [1/s^2] around "
       "the position where the hold started (nominal model)", Bounds(0.0, 1e8)),
    _s("hold_damping", "float", DEFAULT_DAMPING,
       "hold: the velocity gain [1/s] (see hold_stiffness); the hold's sampled loop must be "
       "stable at dt", Bounds(0.0, 1e4)),
    _s("max_catch_up", "int", 1,
       "realtime: most steps a late tick takes at once to catch up with the wall clock "
       "(open loop: the controller cannot answer in between); further behind, the schedule "
       "restarts and sim time falls behind wall time (1: no catch-up)", Bounds(1, 1000)),
    _s("wait_for_subscribers", "int", 1,
       "lockstep: the first state goes out once /joint_states has this many matched "
       "subscriptions (the controller, and a recorder that should see every step)",
       Bounds(0, 1000)),
    _s("wait_for_recorder", "bool", False,
       "lockstep: the first state goes out once the recorder node is matched on "
       "/joint_states as well"),
    _s("initial_positions", "floats", None, "q0 [rad], 1 or n values",
       model_default="the neutral posture"),
    _s("initial_velocities", "floats", (0.0,), "v0 [rad/s], 1 or n values"),
    _s("torque_limits", "floats", None,
       "actuator limits [N m] the applied torque is clipped to, 1 or n values",
       Bounds(0.0, math.inf, False), model_default="the scenario's"),
)
PLANT_BY_NAME = {s.name: s for s in PLANT}
