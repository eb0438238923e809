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
"""

from __future__ import annotations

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
from torque_control.state_guard import StateRejected

from . import run_info, steps_beside
from .decimate import Decimated
from .contract import CONTROLLER, NS, stamp_ns
from .mcap_reader import McapRun
from .step_stream import Step, StepStream, StreamStats  # noqa: F401 (Step: the API)

DEFAULT_TOLERANCE = 1e-9  # [N m]
# A controller with this parameter (the start handshake) stamps its applied changes, and
# the recorder beside it keeps the publishers' sequence numbers. A simulated recording
# (`sim --record`) has no parameter changes at all: it streams as well.
_STAMPS_CHANGES = "wait_for_recorder"
_SIMULATED = "torque-control sim --record"


# --- what a replay needs, read from the file -------------------------------------------
@dataclass
class Recording:
    path: str
    parameters: dict                # the controller's parameters at the start
    model: RobotModel
    snapshot_ns: int
    truncated: bool = False
    exact_changes: bool = False     # parameter changes stamped by the controller
    period_ns: int = 1_000_000      # the plant's step (its recorded `dt`)
    stats: StreamStats | None = None  # after a pass over the steps
    types: dict = field(default_factory=dict)  # topic -> type, after a pass
    counts: dict = field(default_factory=dict)  # topic -> messages, after a pass

    @property
    def aux_period(self) -> int:
        """Steps between two auxiliary publishes (the controller's `state_publish_period`)."""
        period = self.parameters.get("state_publish_period", 1)
        return period if isinstance(period, int) and period > 1 else 1
    _steps: list | None = field(default=None, repr=False)

    def iter_steps(self, observe: Callable | None = None, beside: bool = False):
        """The steps, read from the file as they come (each pass reads it again). `observe`
        (the report) is a route as `McapRun.iter_routed` takes: its handlers get their
        channels' messages of the pass too. `counts` afterwards: messages per topic.
        `beside`: read by a child process where there are two cores (`steps_beside`;
        without `state_data`)."""
        if beside and observe is None and steps_beside.available():
            yield from steps_beside.steps(self)
            return
        run = McapRun(self.path, stream=True)
        stream = StepStream(self.model.joint_names, self.snapshot_ns, self.exact_changes,
                            aux_period=self.aux_period)
        route = stream.route if observe is None else _both(observe, stream.route)
        try:
            yield from run.iter_routed(route)
            yield from stream.finish()
        except TorqueControlError as exc:
            raise TorqueControlError(f"{self.path}: {exc}") from None
        self.truncated, self.stats, self.types = run.truncated, stream.stats, run.types
        self.counts = run.counts_read()

    @property
    def steps(self) -> list[Step]:
        """All steps in memory (plots, tests); a replay streams them instead."""
        if self._steps is None:
            self._steps = list(self.iter_steps())
        return self._steps

    def _stats(self) -> StreamStats:
        if self.stats is None:
            self.steps
        return self.stats

    @property
    def reconstructed(self) -> int:
        return self._stats().reconstructed

    @property
    def unpaired(self) -> int:
        return self._stats().unpaired

    def gaps(self) -> tuple[int, float | None]:
        """(steps without any recorded state, time of the first one [s])."""
        stats = self._stats()
        holes = [loss.t for loss in stats.losses if loss.what.startswith("state lost")]
        return stats.holes, (holes[0] if holes else None)


def _both(first: Callable, second: Callable) -> Callable:
    """A route giving each channel's messages to `first`'s handler (an observer: it returns
    nothing), then to `second`'s (whose steps are yielded)."""
    def route(*channel):
        a, b = first(*channel), second(*channel)
        if a is None or b is None:
            return b if a is None else a

        def both(*message):
            a(*message)
            return b(*message)
        return both
    return route


def playable_steps(recording: Recording) -> list[Step]:
    """The steps with a state (a live replay sends each), a gap's events carried onward."""
    out, carried = [], []
    for step in recording.steps:
        if step.q is None:
            carried += step.events
            continue
        if carried:
            step.events[:0], carried = carried, []
        out.append(step)
    return out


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
    """The run's description (metadata only: the steps are read when iterated); raise
    TorqueControlError when it lacks what a replay needs. `strict` is kept for callers:
    lost messages are located and reported either way, never mispaired."""
    run = McapRun(path, stream=True)
    record = run.metadata.get(run_info.PARAMETERS + CONTROLLER)
    if record is None:
        raise TorqueControlError(f"{path}: no controller parameters recorded (metadata "
                                 f"{run_info.PARAMETERS}controller)")
    parameters, snapshot_ns = run_info.read_parameters(record)
    plant = run.metadata.get(run_info.PARAMETERS + "plant")
    dt = run_info.read_parameters(plant)[0].get("dt") if plant else None
    simulated = run.metadata.get(run_info.RUN, {}).get("recorded_by") == _SIMULATED
    return Recording(path, parameters, _model(parameters, run), snapshot_ns, run.truncated,
                     _STAMPS_CHANGES in parameters or simulated,
                     int(round(dt * 1e9)) if isinstance(dt, float) and dt > 0 else 1_000_000)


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
@dataclass
class Segment:
    """Steps replayed from one start (the file's, or the step after a gap)."""
    start_t: float
    end_t: float
    steps: int = 0
    exact: bool = True
    why: str = ""             # how it was restarted, or why it cannot be exact
    deviation: float = 0.0    # max |replayed - recorded| over it [N m]


class ReplayResult:
    """The replay's figures, accumulated step by step (flat memory); with `keep` also the
    series (t, tau, tau_recorded, signals) for plots, `decimate.Decimated` (every step of a
    run of up to PLOT_POINTS steps, evenly thinned beyond)."""

    BLOCK = 4096  # steps compared at once (numpy over a block, in step order)

    def __init__(self, joint_names, keep: bool, tolerance: float | None):
        n = len(joint_names)
        self.joint_names = tuple(joint_names)
        self.keep, self.tolerance = keep, tolerance
        self._exact_deviation = np.zeros(n)   # max over the exactly replayed segments
        self._reference_deviation = np.zeros(n)
        self._compared = self._over = 0
        self.uncompared = 0
        self._first_over_t = None
        self._worst = (0.0, 0.0, 0, 0.0, 0.0)  # |diff|, t, joint, replayed, recorded
        self.segments: list[Segment] = []
        self._sum_squares = np.zeros(n)       # of tau - tau_recorded over the exact steps
        self._series = Decimated()            # (t, tau, tau_recorded, law state)
        # The block to compare, filled in place (no per-step arrays): t, tau, recorded;
        # the runs of one segment and exactness in it, (first row, segment, exact)
        self._t, self._tau, self._recorded = (np.empty(self.BLOCK), np.empty((self.BLOCK, n)),
                                              np.empty((self.BLOCK, n)))
        self._rows, self._runs = 0, []
        # q_d replayed and recorded, to take the max of their difference
        self._q_d, self._q_d_recorded = np.empty((2, self.BLOCK, n))
        self._references = 0

    def add(self, step: Step, tau: np.ndarray, desired: tuple, law_state) -> None:
        """One replayed step; `law_state()` gives the law's signals, asked for only where
        the plot series keeps the step. The comparison runs per block (`_flush`)."""
        t = step.stamp_ns * 1e-9
        segment = self.segments[-1]
        segment.steps += 1
        segment.end_t = t
        if step.reference is not None:
            k = self._references
            self._q_d[k], self._q_d_recorded[k] = desired[0], step.reference[0]
            self._references = k + 1
            if k + 1 == self.BLOCK:
                self._flush_references()
        if step.tau is None:
            self.uncompared += 1
            return
        k, runs = self._rows, self._runs
        if not runs or runs[-1][1] is not segment or runs[-1][2] != segment.exact:
            runs.append((k, segment, segment.exact))
        # copied in: a law may hand out its own buffer, reused at the next step
        self._t[k], self._tau[k], self._recorded[k] = t, tau, step.tau
        self._rows = k + 1
        if self.keep and self._series.due():  # copies, not views of the block
            self._series.append((t, self._tau[k].copy(), self._recorded[k].copy(),
                                 law_state()))
        elif self.keep:
            self._series.skip()
        if k + 1 >= self.BLOCK:
            self._flush()

    def _flush_references(self) -> None:
        k, self._references = self._references, 0
        if k:
            self._reference_deviation = np.maximum(self._reference_deviation, np.max(
                np.abs(self._q_d[:k] - self._q_d_recorded[:k]), axis=0))

    def _flush(self) -> None:
        self._flush_references()
        rows, runs = self._rows, self._runs
        self._rows, self._runs = 0, []
        for i, (start, segment, exact) in enumerate(runs):  # in step order
            end = runs[i + 1][0] if i + 1 < len(runs) else rows
            self._compare(self._t[start:end], self._tau[start:end],
                          self._recorded[start:end], segment, exact)

    def _compare(self, t: np.ndarray, tau: np.ndarray, recorded: np.ndarray,
                 segment: "Segment", exact: bool) -> None:
        """One run of rows (views of the block: only figures are kept)."""
        diff = np.abs(tau - recorded)
        worst = np.max(diff, axis=1)
        segment.deviation = max(segment.deviation, float(np.max(worst)))
        if not exact:
            return
        self._compared += len(t)
        self._exact_deviation = np.maximum(self._exact_deviation, np.max(diff, axis=0))
        self._sum_squares += np.sum(diff ** 2, axis=0)
        if self.tolerance is not None:
            over = worst > self.tolerance
            self._over += int(np.count_nonzero(over))
            if self._first_over_t is None and over.any():
                self._first_over_t = float(t[np.argmax(over)])
        k = int(np.argmax(worst))  # the first of equal maxima, as step by step
        if worst[k] > self._worst[0]:
            j = int(np.argmax(diff[k]))
            self._worst = (float(worst[k]), float(t[k]), j, float(tau[k, j]),
                           float(recorded[k, j]))

    def _flushed(self, name: str):
        self._flush()
        return getattr(self, name)

    compared = property(lambda self: self._flushed("_compared"))
    over = property(lambda self: self._flushed("_over"))
    first_over_t = property(lambda self: self._flushed("_first_over_t"))
    worst = property(lambda self: self._flushed("_worst"))
    exact_deviation = property(lambda self: self._flushed("_exact_deviation"))
    reference_deviation = property(lambda self: self._flushed("_reference_deviation"))
    sum_squares = property(lambda self: self._flushed("_sum_squares"))

    @property
    def deviation(self) -> np.ndarray:
        """max_k |tau - tau_recorded| per joint [N m], over the exactly replayed steps."""
        return self.exact_deviation

    @property
    def rms(self) -> np.ndarray:
        """RMS of tau - tau_recorded per joint over the exactly replayed steps [N m]."""
        return np.sqrt(self.sum_squares / max(self.compared, 1))

    @property
    def t(self) -> np.ndarray:
        return self._series.column(0)

    @property
    def tau(self) -> np.ndarray:
        return self._series.column(1, len(self.joint_names))

    @property
    def tau_recorded(self) -> np.ndarray:
        return self._series.column(2, len(self.joint_names))

    @property
    def signals(self) -> dict:
        """Signals present at every kept step as arrays (a law switch changes the set)."""
        rows = [row[3] for row in self._series.rows]
        names = set.intersection(*(set(r) for r in rows)) if rows else set()
        return {name: np.array([np.asarray(r[name], dtype=float) for r in rows])
                for name in sorted(names)}

    def verdict(self, tolerance: float) -> tuple[bool, str]:
        """(within tolerance, one readable line saying so or where and by how much not)."""
        worst, t, j, replayed, recorded = self.worst
        if worst <= tolerance:
            return True, (f"replay: OK: max deviation {worst:.3e} N m <= tolerance "
                          f"{tolerance:g} N m")
        return False, (f"replay: MISMATCH: {self.joint_names[j]} deviates by {worst:.3e} N m "
                       f"> tolerance {tolerance:g} N m; {self.over} of {self.compared} steps "
                       f"off, the first at t = {self.first_over_t:.3f} s; worst at "
                       f"t = {t:.3f} s: replayed {replayed:.9g}, recorded {recorded:.9g}")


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
                _STAMPS_CHANGES in recording.parameters:  # DDS numbering: 1 is the first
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
