"""Offline replay (ROS-free): a recorded run's states, trajectories and parameter changes,
in the order they were recorded, through a controller rebuilt from the recorded
configuration; each torque is compared with the recorded command.

The controller is the one `controller_node` runs (`torque_control.controller.Controller`),
built from the recorded parameters: model and default torque limits from the recorded robot
description; a trajectory starts at its header stamp (0: at the next
state). Command i answers the state whose stamp the i-th `~/reference` carries. A trajectory
applies from the first command recorded after it, a parameter change as placed by `replay`
(see CHANGE_EARLY).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import yaml

from torque_control.controller import Controller
from torque_control.errors import TorqueControlError
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel
from torque_control.robots import ROBOTS
from torque_control.trajectories import SampledTrajectory, from_points

from . import run_info
from .contract import (COMMAND_TOPIC, CONTROLLER, ERROR_TOPIC, EVENTS_TOPIC, REFERENCE_TOPIC,
                       STATE_TOPIC, TRAJECTORY_TOPIC, stamp_ns)
from .mcap_reader import McapRun

DEFAULT_TOLERANCE = 1e-9  # [N m]

# rcl_interfaces/ParameterValue type -> field holding the value
_VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                 5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
                 8: "double_array_value", 9: "string_array_value"}


# --- what a replay needs, read from the file -------------------------------------------
@dataclass
class Step:
    stamp_ns: int
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray                 # recorded command [N m]
    reference: tuple                # recorded (q_d, v_d, a_d)
    state_data: bytes | None        # the recorded JointState (CDR); None: reconstructed
    # before this step: ("trajectory", msg, CDR) / ("parameters", {name: value}, None)
    events: list = field(default_factory=list)


@dataclass
class Recording:
    path: str
    parameters: dict                # the controller's parameters at the start
    model: RobotModel
    steps: list[Step]
    truncated: bool
    reconstructed: int = 0          # states rebuilt from the tracking error (lost ones)
    unpaired: int = 0               # commands minus references: lost by the recorder

    def gaps(self) -> tuple[int, float | None]:
        """(steps missing between the recorded ones, time of the first gap [s]): steps the
        recorder lost (a lockstep run answers every state, one period apart)."""
        stamps = np.array([s.stamp_ns for s in self.steps])
        if stamps.size < 3:
            return 0, None
        periods = np.diff(stamps)
        missing = np.round(periods / np.median(periods)).astype(int) - 1
        if not np.any(missing > 0):
            return 0, None
        return int(np.sum(missing[missing > 0])), float(stamps[np.argmax(missing > 0)] * 1e-9)


def _value(parameter_value):
    name = _VALUE_FIELDS.get(parameter_value.type)
    value = getattr(parameter_value, name) if name else None
    return list(value) if isinstance(value, (list, tuple, np.ndarray)) else value


def _model(parameters: dict, run: McapRun) -> RobotModel:
    joints = list(parameters.get("joints") or []) or None
    robot = parameters.get("robot", "iiwa")
    if joints is None and robot in ROBOTS:
        joints = ROBOTS[robot].joints
    if parameters.get("robot_description"):
        return RobotModel(parameters["robot_description"], "robot_description", joints)
    described = run.metadata.get(run_info.ROBOT_DESCRIPTION)
    if described:
        return RobotModel(described["urdf"], described["source"], joints)
    return RobotModel.from_urdf(robot, joints)


def load(path: str, strict: bool = True) -> Recording:
    """Read a run; raise TorqueControlError when it lacks what a replay needs. Not `strict`
    (for plots): commands and references are paired in order even if some were lost."""
    run = McapRun(path)
    record = run.metadata.get(run_info.PARAMETERS + CONTROLLER)
    if record is None:
        raise TorqueControlError(f"{path}: no controller parameters recorded (metadata "
                                 f"{run_info.PARAMETERS}controller)")
    parameters, snapshot_ns = run_info.read_parameters(record)
    # the events after the snapshot change it: counted where the recorder says how many came
    # before (log times may tie: sim time stands still until the loop starts), else by time
    events_before = int(record.get("_events_before", -1))
    events_seen = 0
    model = _model(parameters, run)
    index = {name: i for i, name in enumerate(model.joint_names)}
    states, commands, references, errors, pending = {}, [], [], [], []
    for m in run.messages:
        if m.topic == STATE_TOPIC:
            msg = m.decode()
            order = [msg.name.index(j) for j in model.joint_names] if set(index) <= set(
                msg.name) else None
            if order is not None and len(msg.position) == len(msg.velocity) == len(msg.name):
                states[stamp_ns(msg.header.stamp)] = (np.asarray(msg.position)[order],
                                                      np.asarray(msg.velocity)[order], m.data)
        elif m.topic == COMMAND_TOPIC:
            commands.append((np.asarray(m.decode().data, dtype=float), pending))
            pending = []
        elif m.topic == REFERENCE_TOPIC:
            msg = m.decode()
            references.append((stamp_ns(msg.header.stamp), np.asarray(msg.position),
                               np.asarray(msg.velocity), np.asarray(msg.effort)))
        elif m.topic == ERROR_TOPIC:
            errors.append(np.asarray(m.decode().data, dtype=float))
        elif m.topic == TRAJECTORY_TOPIC:
            pending.append(("trajectory", m.decode(), m.data))
        elif m.topic == EVENTS_TOPIC:
            events_seen += 1
            if (events_seen <= events_before if events_before >= 0
                    else m.log_time_ns <= snapshot_ns):
                continue
            msg = m.decode()
            if msg.node == "/" + CONTROLLER:
                changes = {p.name: _value(p.value)
                           for p in list(msg.new_parameters) + list(msg.changed_parameters)}
                pending.append(("parameters", changes, None))
    if not references:
        raise TorqueControlError(f"{path}: no {REFERENCE_TOPIC} recorded; cannot tell which "
                                 "state each command answers")
    if len(commands) != len(references) and strict:
        raise TorqueControlError(
            f"{path}: {len(commands)} commands but {len(references)} references recorded: "
            "the recorder lost messages, so commands cannot be paired with their states")
    steps, reconstructed = [], 0
    for k, ((tau, events), (ns, q_d, v_d, a_d)) in enumerate(zip(commands, references)):
        if ns in states:
            q, v, data = states[ns]
        elif len(errors) == len(references):
            # A state the recorder lost: the controller's e = q_d - q and ed = v_d - v give
            # it back (exactly while q is within a factor 2 of q_d, Sterbenz).
            q, v, data = q_d - errors[k][:model.n], v_d - errors[k][model.n:], None
            reconstructed += 1
        elif strict:
            raise TorqueControlError(f"{path}: command {k} answers the state stamped {ns} ns,"
                                     " which is not recorded")
        else:
            continue
        steps.append(Step(ns, q, v, tau, (q_d, v_d, a_d), data, events))
    _first_trajectory_first(steps, pending)
    return Recording(path, parameters, model, steps, run.truncated, reconstructed,
                     abs(len(commands) - len(references)))


def _first_trajectory_first(steps: list[Step], trailing: list) -> None:
    """The controller commands only once it has a trajectory: if the recorder received the
    (latched) first one after some commands, even after the last, it reached the controller
    before them."""
    for k, events in [(k, step.events) for k, step in enumerate(steps)] + [(len(steps),
                                                                            trailing)]:
        for event in events:
            if event[0] == "trajectory":
                if k > 0 and steps:
                    events.remove(event)
                    steps[0].events.insert(0, event)
                return


# --- the controller, rebuilt ------------------------------------------------------------
def _trajectory(msg, model: RobotModel) -> tuple[SampledTrajectory, int] | None:
    """The trajectory as the controller node reads it (`trajectories.from_points`); None
    where the node rejects it."""
    points = msg.points
    try:
        trajectory = from_points(msg.joint_names, [stamp_ns(p.time_from_start) * 1e-9
                                                   for p in points],
                                 [p.positions for p in points], [p.velocities for p in points],
                                 [p.accelerations for p in points], model.joint_names,
                                 model.limits)
    except TorqueControlError:
        return None
    return trajectory, stamp_ns(msg.header.stamp)


def torque_limits(parameters: dict, model: RobotModel) -> np.ndarray:
    """`torque_limits` when set, else the robot description's effort limits (as the
    controller node decides)."""
    limits = parameters.get("torque_limits") or model.limits.effort
    return np.broadcast_to(np.asarray(limits, float), (model.n,)).copy()


def build_controller(model: RobotModel, parameters: dict) -> Controller:
    """The controller node's core from the recorded parameters (limits: `torque_limits`)."""
    return Controller(model, dict(parameters,
                                  torque_limits=torque_limits(parameters, model).tolist()))


def _set_trajectory(controller: Controller, msg) -> None:
    accepted = _trajectory(msg, controller.model)
    if accepted is not None:
        controller.set_trajectory(*accepted)


def _compute(controller: Controller, step: Step) -> tuple[np.ndarray, tuple]:
    return controller.compute(step.stamp_ns, step.q, step.v), controller.reference


# --- the replay -------------------------------------------------------------------------
@dataclass
class ReplayResult:
    t: np.ndarray              # (K,) [s]
    tau: np.ndarray            # (K, n) replayed
    tau_recorded: np.ndarray   # (K, n)
    reference_deviation: np.ndarray  # (n,) max |q_d replayed - q_d recorded| [rad]
    signals: dict              # law.state() per step: name -> (K, ...) array
    joint_names: tuple

    @property
    def deviation(self) -> np.ndarray:
        """max_k |tau - tau_recorded| per joint [N m]."""
        if len(self.t) == 0:
            return np.zeros(len(self.joint_names))
        return np.max(np.abs(self.tau - self.tau_recorded), axis=0)


def parse_overrides(items: list[str], law: str) -> dict:
    """`key=value` (YAML value) -> {parameter: value}; a bare gain name means `<law>.gain`."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise TorqueControlError(f"--set {item!r}: expected key=value")
        known = {f"{law}.{s.name}" for s in gains_class(law).field_specs()}
        name = key if "." in key or key in ("torque_limits",) else f"{law}.{key}"
        if name.startswith(f"{law}.") and name not in known:
            raise TorqueControlError(f"--set {key}: {law} has no gain {name.split('.', 1)[1]!r}"
                                     f"; gains are {sorted(k.split('.', 1)[1] for k in known)}")
        out[name] = yaml.safe_load(text)
    return out


# A parameter change reaches the recorder on /parameter_events, the commands it affects on
# other topics, so their order in the file is only as good as the recorder's receipt (a
# backlog on one subscription shifts it by up to that backlog). A change that acts on the
# torque is therefore placed at the first step, from EARLY steps before its place in the file
# to LATE after it, whose recorded command the unchanged controller does not reproduce.
CHANGE_EARLY, CHANGE_LATE = 50, 2000  # [steps]


@dataclass
class _Change:
    step: int       # the step it precedes in the file
    values: dict


def _acts_on_torque(values: dict) -> bool:
    laws = tuple(f"{name}." for name in law_names())
    return any(k in ("controller_type", "blend_time", "torque_limits")
               or k.startswith(("torque_qp.",) + laws) for k in values)


def replay(recording: Recording, overrides: dict | None = None,
           progress: Callable[[int, int], None] | None = None,
           tolerance: float = DEFAULT_TOLERANCE) -> ReplayResult:
    """Replay every recorded step; `overrides` (parameter values) are a what-if: they replace
    the recorded start values, recorded changes of the same parameters are ignored, the
    others applied where the plain replay places them."""
    overrides = dict(overrides or {})
    parameters = dict(recording.parameters, **overrides)
    if parameters.get("controller_type") not in law_names():
        raise TorqueControlError(f"unknown controller {parameters.get('controller_type')!r}; "
                                 f"valid names: {', '.join(law_names())}")
    changes = [_Change(k, payload) for k, step in enumerate(recording.steps)
               for kind, payload, _ in step.events if kind == "parameters"]
    if not overrides:
        return _run(recording, parameters, changes, tolerance, progress)[0]
    located = _run(recording, recording.parameters, changes, tolerance, None)[1]
    changes = [_Change(k, {p: v for p, v in c.values.items() if p not in overrides})
               for k, c in zip(located, changes)]
    return _run(recording, parameters, changes, None, progress)[0]


def _run(recording: Recording, parameters: dict, changes: list[_Change],
         placement_tolerance: float | None, progress) -> tuple[ReplayResult, list[int]]:
    """The replay loop; with `placement_tolerance` [N m] changes acting on the torque are placed
    as described above, without it at their step. Returns the result and where each change
    was applied."""
    controller = build_controller(recording.model, parameters)
    steps = recording.steps
    n = recording.model.n
    tau = np.empty((len(steps), n))
    signals: dict[str, list] = {}
    deviation = np.zeros(n)
    pending, located = list(changes), []
    every = max(1, len(steps) // 10)
    for k, step in enumerate(steps):
        for kind, payload, _ in step.events:
            if kind == "trajectory":
                _set_trajectory(controller, payload)
        if controller.trajectory is None:
            raise TorqueControlError(f"{recording.path}: command {k} was recorded before "
                                     "any valid trajectory")
        computed = None
        while pending:
            change = pending[0]
            searching = placement_tolerance is not None and _acts_on_torque(change.values)
            if k < change.step - (CHANGE_EARLY if searching else 0):
                break
            if searching and k < change.step + CHANGE_LATE:
                trial = copy.deepcopy(controller)
                computed = _compute(trial, step)
                if np.max(np.abs(computed[0] - step.tau)) <= placement_tolerance:
                    controller = trial
                    break
                computed = None
            controller.apply(change.values)
            located.append(k)
            pending.pop(0)
        tau[k], desired = computed or _compute(controller, step)
        deviation = np.maximum(deviation, np.abs(desired[0] - step.reference[0]))
        for name, value in controller.law_state().items():
            signals.setdefault(name, []).append(np.asarray(value, dtype=float))
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1, len(steps))
    located += [c.step for c in pending]  # recorded after the last command
    result = ReplayResult(np.array([s.stamp_ns * 1e-9 for s in steps]), tau,
                          np.array([s.tau for s in steps]).reshape(len(steps), n), deviation,
                          _stack(signals, len(steps)), recording.model.joint_names)
    return result, located


def table(joint_names, columns: dict) -> str:
    """Markdown table: one row per joint, one column per (title: (n,) values)."""
    lines = ["| joint | " + " | ".join(columns) + " |", "|" + "---|" * (len(columns) + 1)]
    for i, name in enumerate(joint_names):
        lines.append(f"| {name} | " + " | ".join(f"{v[i]:.3e}" for v in columns.values())
                     + " |")
    return "\n".join(lines)


def verdict(joint_names, t, tau, tau_recorded, tolerance: float) -> tuple[bool, str]:
    """(within tolerance, one readable line saying so or where and by how much not)."""
    diff = np.abs(np.asarray(tau) - np.asarray(tau_recorded))
    worst = float(np.max(diff, initial=0.0))
    if worst <= tolerance:
        return True, (f"replay: OK: max deviation {worst:.3e} N m <= tolerance "
                      f"{tolerance:g} N m")
    over = np.any(diff > tolerance, axis=1)
    k, j = np.unravel_index(np.argmax(diff), diff.shape)
    return False, (f"replay: MISMATCH: {joint_names[j]} deviates by {worst:.3e} N m > "
                   f"tolerance {tolerance:g} N m; {int(np.count_nonzero(over))} of {len(over)} "
                   f"steps off, the first at t = {t[np.argmax(over)]:.3f} s; worst at "
                   f"t = {t[k]:.3f} s: replayed {tau[k][j]:.9g}, recorded "
                   f"{tau_recorded[k][j]:.9g}")


def _stack(signals: dict, k: int) -> dict:
    """Signals present at every step as arrays (a law switch changes the set)."""
    return {name: np.array(values) for name, values in signals.items() if len(values) == k}
