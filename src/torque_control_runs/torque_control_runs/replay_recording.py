"""What an offline replay needs from a recorded run (ROS-free): `load(path)` reads the
metadata (the controller's parameters at the start, the robot description, the plant's step)
into a `Recording`, whose `iter_steps` streams the `step_stream` steps as the file is read.

A recording whose controller stamped its applied changes (`wait_for_recorder` among its
parameters) or one written by `sim --record` has `exact_changes`: the steps carry the
changes where the controller applied them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from torque_control.errors import TorqueControlError
from torque_control.model import RobotModel
from torque_control.robots import ROBOTS

from . import run_info, steps_beside
from .contract import CONTROLLER
from .mcap_reader import McapRun
from .step_stream import Step, StepStream, StreamStats

# A controller with this parameter (the start handshake) stamps its applied changes, and
# the recorder beside it keeps the publishers' sequence numbers. A simulated recording
# (`sim --record`) has no parameter changes at all: it streams as well.
STAMPS_CHANGES = "wait_for_recorder"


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
    _steps: list | None = field(default=None, repr=False)

    @property
    def aux_period(self) -> int:
        """Steps between two auxiliary publishes (the controller's `state_publish_period`)."""
        period = self.parameters.get("state_publish_period", 1)
        return period if isinstance(period, int) and period > 1 else 1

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


def load(path: str) -> Recording:
    """The run's description (metadata only: the steps are read when iterated); raise
    TorqueControlError when it lacks what a replay needs. Lost messages are located and
    reported when the steps are read, never mispaired."""
    run = McapRun(path, stream=True)
    record = run.metadata.get(run_info.PARAMETERS + CONTROLLER)
    if record is None:
        raise TorqueControlError(f"{path}: no controller parameters recorded (metadata "
                                 f"{run_info.PARAMETERS}controller)")
    parameters, snapshot_ns = run_info.read_parameters(record)
    plant = run.metadata.get(run_info.PARAMETERS + "plant")
    dt = run_info.read_parameters(plant)[0].get("dt") if plant else None
    simulated = run.metadata.get(run_info.RUN, {}).get("recorded_by") == run_info.SIM_RECORDED
    return Recording(path, parameters, _model(parameters, run), snapshot_ns, run.truncated,
                     STAMPS_CHANGES in parameters or simulated,
                     int(round(dt * 1e9)) if isinstance(dt, float) and dt > 0 else 1_000_000)
