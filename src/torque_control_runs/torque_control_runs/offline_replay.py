"""Offline replay (ROS-free): a recorded run's states, trajectories and parameter changes,
in the order they were recorded, through a controller rebuilt from the recorded
configuration; each torque is compared with the recorded command.

The controller is the one `controller_node` runs (`torque_control.controller.Controller`),
built from the recorded parameters: model and default torque limits from the recorded robot
description; a trajectory starts at its header stamp (0: at the next state). The steps come
from `step_stream` (commands paired with their states by the publishers' sequence numbers,
losses located), read as the file is: memory stays flat in the recording's length. A
trajectory applies from the first command recorded after it; a parameter change at the
state the controller stamped it with on `~/applied_parameters`, or, in recordings without
that topic, as placed by `replay` from /parameter_events (see CHANGE_EARLY). After a gap (a
step without any recorded state) the replay restarts the adaptive estimate from the one
recorded at the next step; a segment that cannot be restarted exactly is reported, not
counted in the verdict.

Here: the controller rebuilt and the replay loop. The recording's description and its steps
are `replay_recording`'s (`load`), the figures and the verdict `replay_result`'s
(`ReplayResult`); both are importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import yaml

from torque_control import settings
from torque_control.controller import Controller
from torque_control.errors import TorqueControlError
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel
from torque_control.trajectories import SampledTrajectory, from_points
from torque_control.state_guard import StateRejected

from .contract import NS, stamp_ns
# the public API of the replay, whose parts live beside it
from .replay_recording import STAMPS_CHANGES, Recording, load, playable_steps  # noqa: F401
from .replay_result import DEFAULT_TOLERANCE, ReplayResult, Segment, table  # noqa: F401
from .step_stream import Step


# --- the controller, rebuilt ------------------------------------------------------------
def _trajectory(msg, model: RobotModel) -> tuple[SampledTrajectory, int] | None:
    """The trajectory as the controller node reads it (`trajectories.from_points`); None
    where the node rejects it."""
    if isinstance(msg, tuple):  # read as arrays (`cdr_decode.trajectory_point_arrays`)
        (sec, nanosec), names, *fields = msg
        start = sec * NS + nanosec
    else:  # decoded (a schema other than the installed one)
        points, names, start = msg.points, msg.joint_names, stamp_ns(msg.header.stamp)
        fields = ([stamp_ns(p.time_from_start) * 1e-9 for p in points],
                  [p.positions for p in points], [p.velocities for p in points],
                  [p.accelerations for p in points])
    try:
        trajectory = from_points(names, *fields, model.joint_names, model.limits)
    except TorqueControlError:
        return None
    return trajectory, start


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
    try:
        tau = controller.compute(step.stamp_ns, step.q, step.v)
    except StateRejected:  # answered live: the state started a new clock there (a restarted
        if not controller.guard.accept_new_clock(step.stamp_ns):  # or paused plant)
            raise
        tau = controller.compute(step.stamp_ns, step.q, step.v)
    return tau, controller.reference


# --- the replay -------------------------------------------------------------------------
def parse_overrides(items: list[str], law: str) -> dict:
    """`key=value` (YAML value) -> {parameter: value}; a bare gain name means `<law>.gain`."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise TorqueControlError(f"--set {item!r}: expected key=value")
        known = {f"{law}.{s.name}" for s in gains_class(law).field_specs()}
        name = key if "." in key or key in settings.BY_NAME else f"{law}.{key}"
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
           tolerance: float = DEFAULT_TOLERANCE, keep: bool = True,
           steps=None) -> ReplayResult:
    """Replay every recorded step; `overrides` (parameter values) are a what-if: they replace
    the recorded start values, recorded changes of the same parameters are ignored, the
    others applied where the plain replay places them. `keep`: hold the per-step series
    (plots); without it memory is flat in the recording's length. `steps`: the recording's
    steps as another pass gives them (the report's), for a recording whose changes the
    controller stamped (one streaming pass)."""
    overrides = dict(overrides or {})
    parameters = dict(recording.parameters, **overrides)
    if parameters.get("controller_type") not in law_names():
        raise TorqueControlError(f"unknown controller {parameters.get('controller_type')!r}; "
                                 f"valid names: {', '.join(law_names())}")
    if recording.exact_changes:  # placed by the controller: one streaming pass
        return _run(recording, recording.iter_steps(beside=True) if steps is None else steps,
                    parameters, [], None, progress, tolerance, keep, overrides)[0]
    steps = recording.steps
    changes = [_Change(k, payload) for k, step in enumerate(steps)
               for kind, payload, _ in step.events if kind == "parameters"]
    if not overrides:
        return _run(recording, steps, parameters, changes, tolerance, progress, tolerance,
                    keep)[0]
    located = _run(recording, steps, recording.parameters, changes, tolerance, None,
                   tolerance, False)[1]
    changes = [_Change(k, {p: v for p, v in c.values.items() if p not in overrides})
               for k, c in zip(located, changes)]
    return _run(recording, steps, parameters, changes, None, progress, tolerance, keep)[0]


def _restart(controller: Controller, step: Step) -> tuple[bool, str]:
    """After a gap: continue the law from what the file says at `step`; (exact, how/why)."""
    if controller.blending:
        return False, "a law switch was blending across the gap"
    if controller.settings.qp_enabled:
        return False, "the torque QP's warm start is not recorded"
    estimate = getattr(controller.switch.law, "estimate", None)
    if estimate is None:
        return True, "the law keeps no state: exact after the gap"
    if step.estimate is None:
        return False, "no recorded estimate at the restart"
    estimate.restart(step.estimate, step.stamp_ns * 1e-9)
    prediction = getattr(controller.switch.law, "prediction", None)
    if prediction is not None:  # its last state is in the gap: rebuilt at this step
        prediction.reset()
    return True, "restarted from the recorded estimate"


def _reseed(controller: Controller, step: Step) -> bool:
    """The step after a restart: the estimate again from the file (the update at the
    restart lacked the prediction error's previous state, which now is this law's again);
    False where the file has no estimate there."""
    estimate = getattr(controller.switch.law, "estimate", None)
    if estimate is None or step.estimate is None:
        return estimate is None
    estimate.restart(step.estimate)  # its dt stays the step's: the prediction error runs
    return True


FIRST_SEQUENCE = 1  # a publisher's first sample (the recorder keeps DDS's numbering)
_START_SEARCH = 100000  # [steps] how far back a missed start is looked for


def _missed_start(controller: Controller, step: Step, period_ns: int) -> tuple[bool, str]:
    """The recording begins after the run's first steps (the recorder came late): find the
    trajectory's start on the state clock (a trajectory that starts at the next state) from
    the recorded reference, then restart as after a gap."""
    missed = step.sequence - FIRST_SEQUENCE
    if controller.start_ns is None and step.reference is not None:
        for k in [missed] + [j for j in range(_START_SEARCH) if j != missed]:
            start = step.stamp_ns - k * period_ns
            if np.max(np.abs(controller.trajectory.sample((step.stamp_ns - start) * 1e-9)[0]
                             - step.reference[0])) <= 1e-12:
                controller.start_ns = start
                break
        else:
            return False, f"the first {missed} steps are not recorded; the trajectory's start " \
                "is not found"
    exact, why = _restart(controller, step)
    return exact, f"the first {missed} steps are not recorded; {why}"


def _run(recording: Recording, steps, parameters: dict, changes: list[_Change],
         placement_tolerance: float | None, progress, tolerance: float | None, keep: bool,
         ignored: dict | None = None) -> tuple[ReplayResult, list[int]]:
    """The replay loop; with `placement_tolerance` [N m] changes acting on the torque are placed
    as described above, without it at their step. Returns the result and where each change
    was applied."""
    controller = build_controller(recording.model, parameters)
    result = ReplayResult(recording.model.joint_names, keep, tolerance)
    pending, located = list(changes), []
    total = len(steps) if isinstance(steps, list) else 0
    every = max(1, total // 10) if total else 10000
    gap = reseed = False
    started = False
    for k, step in enumerate(steps):
        if not started:  # the controller's first stamped event: its values at the start
            start = {p: v for kind, payload, _ in step.events if kind == "applied"
                     for p, v in payload.items() if p not in (ignored or {})}
            if start:
                controller = build_controller(recording.model, {**parameters, **start})
        for kind, payload, _ in step.events:
            if kind == "trajectory":
                _set_trajectory(controller, payload)
            elif kind == "applied" and started:
                controller.apply({p: v for p, v in payload.items() if p not in (ignored or {})})
        started = True
        if controller.trajectory is None:
            raise TorqueControlError(f"{recording.path}: command {k} was recorded before "
                                     "any valid trajectory")
        if step.q is None:  # a gap: nothing to compute; the next step restarts
            gap = True
            continue
        t = step.stamp_ns * 1e-9
        if not result.segments and step.sequence > FIRST_SEQUENCE and \
                STAMPS_CHANGES in recording.parameters:  # DDS numbering: 1 is the first
            exact, why = _missed_start(controller, step, recording.period_ns)
            result.segments.append(Segment(t, t, exact=exact, why=why))
            reseed = exact
        elif not result.segments:
            result.segments.append(Segment(t, t, why="from the start"))
        elif gap:
            exact, why = _restart(controller, step)
            result.segments.append(Segment(t, t, exact=exact, why=why))
            gap, reseed = False, exact
        elif reseed:
            if not _reseed(controller, step):
                segment = result.segments[-1]
                segment.exact = False
                segment.why += "; no recorded estimate at the step after it"
            reseed = False
        computed = None
        while pending:
            change = pending[0]
            searching = placement_tolerance is not None and _acts_on_torque(change.values)
            if k < change.step - (CHANGE_EARLY if searching else 0):
                break
            if searching and k < change.step + CHANGE_LATE and step.tau is not None:
                before = controller.snapshot()  # the trial step, taken back if it misses
                computed = _compute(controller, step)
                if np.max(np.abs(computed[0] - step.tau)) <= placement_tolerance:
                    break
                controller.restore(before)
                computed = None
            controller.apply(change.values)
            located.append(k)
            pending.pop(0)
        tau, desired = computed or _compute(controller, step)
        result.add(step, tau, desired, controller.law_state)
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1, total)
    located += [c.step for c in pending]  # recorded after the last command
    result._flush()  # every segment's deviation complete
    return result, located
