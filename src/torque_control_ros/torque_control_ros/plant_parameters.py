"""The plant node's parameters (all read only, read at start): `declare_plant(node, model)`
declares them and refuses a bad mode, `stale_command` or `max_catch_up` in one line
(`TorqueControlError`, exit 2 through `node_runtime.run`); `declare_torque_limits` the
actuator limits, whose default is the scenario's.
"""

from __future__ import annotations

from torque_control.errors import TorqueControlError
from torque_control.hold import DEFAULT_DAMPING, DEFAULT_STIFFNESS
from torque_control.model import RobotModel
from torque_control_runs import contract
from torque_control_sim.scenarios import scenario_names

from .params import declare, describe

MODES = ("realtime", "lockstep")
STALE_COMMAND = ("wait", "hold")  # realtime: what a step whose command is too old does


def declare_plant(node, model: RobotModel) -> dict:
    """The plant's parameters, declared on `node`, checked: {name: value}."""
    p = _declare(node, model)
    if p["mode"] not in MODES:
        raise TorqueControlError(f"mode: unknown {p['mode']!r}; use one of {MODES}")
    catch_up = p["max_catch_up"]
    if isinstance(catch_up, bool) or not isinstance(catch_up, int) or catch_up < 1:
        raise TorqueControlError(f"max_catch_up: expected an integer >= 1, got {catch_up!r}")
    if p["stale_command"] not in STALE_COMMAND:
        raise TorqueControlError(f"stale_command: unknown {p['stale_command']!r}; use one "
                                 f"of {STALE_COMMAND}")
    return p


def declare_torque_limits(node, scenario) -> list:
    """`torque_limits` [N m], 1 or n values; default: the scenario's."""
    return declare(node, [("torque_limits", scenario.torque_limits.tolist(), describe(
        "actuator limits [N m] the applied torque is clipped to, 1 or n values (default: "
        "the scenario's)", read_only=True, dynamic_typing=True))])["torque_limits"]


def _declare(node, model: RobotModel) -> dict:
    ro = dict(read_only=True)
    return declare(node, [
        ("scenario", "nominal",
         describe(f"truth vs nominal model: {', '.join(scenario_names())}", **ro)),
        ("seed", 0, describe("seed of the scenario's random parts", **ro)),
        ("dt", 1e-3, describe("simulation step [s]", lower=1e-5, upper=0.1, **ro)),
        ("mode", "realtime", describe(f"stepping: {', '.join(MODES)}", **ro)),
        ("gui", False, describe("open the PyBullet GUI", **ro)),
        ("mesh_search_paths", "", describe(
            "gui: where package://PKG/... meshes are looked for first, as PKG/... (paths "
            "separated by ':'; then the ament index and ROS_PACKAGE_PATH). Without the "
            "GUI the plant loads no geometry", **ro)),
        ("command_topic", contract.COMMAND_TOPIC,
         describe("effort command topic (Float64MultiArray in joints order)", **ro)),
        ("command_timeout", 0.05, describe(
            "no command for this long [s] (wall) -> hold: gravity compensation + damping",
            lower=1e-3, upper=10.0, **ro)),
        ("command_max_age", 0.005, describe(
            "realtime: a command answering a state older than this (sim time) [s] than "
            "the step's is not applied (see stale_command)", lower=0.0, upper=10.0, **ro)),
        ("stale_command", "wait", describe(
            "realtime, a step whose command is older than command_max_age: wait (sim "
            "time waits for the answer, up to max_wait) or hold (at once; "
            "sim time keeps to the wall clock)", **ro)),
        ("max_wait", 0.5, describe(
            "realtime, stale_command wait: the longest a step waits for a late answer "
            "[s] (wall; then the steps hold until a fresh command is applied). Longer "
            "than command_timeout: the arm does not move while sim time waits, and a "
            "hold entered at speed kicks it",
            lower=1e-3, upper=10.0, **ro)),
        ("hold_stiffness", DEFAULT_STIFFNESS, describe(
            "hold: tau = g(q) + M(q) (hold_stiffness (q_h - q) - hold_damping v) [1/s^2] "
            "around the position where the hold started (nominal model)", lower=0.0,
            upper=1e8, **ro)),
        ("hold_damping", DEFAULT_DAMPING, describe(
            "hold: the velocity gain [1/s] (see hold_stiffness); the hold's sampled loop "
            "must be stable at dt", lower=0.0, upper=1e4, **ro)),
        ("max_catch_up", 1, describe(
            "realtime: most steps a late tick takes at once to catch up with the wall "
            "clock (open loop: the controller cannot answer in between); further behind, "
            "the schedule restarts and sim time falls behind wall time (1: no catch-up)",
            **ro)),
        ("wait_for_subscribers", 1, describe(
            "lockstep: the first state goes out once /joint_states has this many matched "
            "subscriptions (the controller, and a recorder that should see every step)",
            **ro)),
        ("wait_for_recorder", False, describe(
            "lockstep: the first state goes out once the recorder node is matched on "
            "/joint_states as well", **ro)),
        ("initial_positions", model.neutral().tolist(), describe(
            "q0 [rad], 1 or n values (default: the neutral posture)", dynamic_typing=True,
            **ro)),
        ("initial_velocities", [0.0], describe("v0 [rad/s], 1 or n values",
                                               dynamic_typing=True, **ro)),
    ])
