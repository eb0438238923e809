"""A recorded run's control steps, read as the file is (ROS-free): each command paired with
the state it answered, located losses instead of mispairing.

The controller publishes, per answered state, `~/commands`, `~/reference` (stamped with the
state), `~/tracking_error` and, while adaptive, `~/parameter_estimates`. Each publisher
numbers its samples (the recorder keeps that number as the MCAP `sequence`, the source time
as `publish_time`), so the k-th command answers the state whose stamp the k-th reference
carries: commands and references pair by sequence number, whatever the order the recorder
received them in, and a missing number is a lost message with its topic, step and time.
A step whose state is lost is rebuilt from the tracking error (e = q_d - q, ed = v_d - v:
exact while q is within a factor 2 of q_d, Sterbenz); one whose reference is lost takes the
one state recorded between its neighbours' stamps. A step with no state at all is a hole
(`Step.q is None`): the replay restarts after it from the recorded estimate. A command whose
reference the recorder did not get at the end of the file (the stop) is a trailing unpaired
command: reported, and replayed when its state is recorded.

Memory is bounded: a step is given out `LAG` steps after it (with what arrived by then),
so a replay of any length holds a few thousand steps. The messages are read by
`recorded_messages`; the steps, losses and figures are `recorded_steps`' types.
"""

from __future__ import annotations

from collections import deque
from functools import partial

from torque_control.errors import TorqueControlError

from .cdr_decode import Float64ArrayData, JointStateArrays
from .contract import (APPLIED_TOPIC, COMMAND_TOPIC, CONTROLLER, ERROR_TOPIC, ESTIMATES_TOPIC,
                       EVENTS_TOPIC, FLOAT_ARRAY, REFERENCE_TOPIC, STATE_TOPIC,
                       TRAJECTORY_TOPIC, stamp_ns)
from .recorded_messages import (Channel, parameter_changes, read_array, read_command,
                                read_joint_state, read_trajectory)
from .recorded_steps import Loss, Step, StreamStats  # noqa: F401 (the stream's API)

LAG = 5000  # [steps] a step's late parts are waited for this long (the recorder's backlog)


class StepStream:
    """Route a file's channels through `route` (`McapRun.iter_routed`), then `finish`;
    both yield ready Steps."""

    def __init__(self, joint_names, snapshot_ns: int, exact_changes: bool, lag: int = LAG,
                 aux_period: int = 1):
        # the auxiliary topics (reference, tracking error, estimates) every aux_period-th
        # step only (the controller's `state_publish_period`): their numbers are not the
        # steps'; a step is the command's, its state the one its label names, its reference
        # the one stamped with that state (if published at that step)
        self.decimated = aux_period > 1
        self.by_stamp: dict[int, tuple] = {}  # decimated: state stamp -> reference, its seq
        self.joint_names = tuple(joint_names)
        self.n = len(self.joint_names)
        self.snapshot_ns = snapshot_ns
        self.exact_changes = exact_changes
        self.lag = lag
        self.stats = StreamStats()
        self.states: dict[int, tuple] = {}
        self._state_order: deque = deque()
        self.commands: dict[int, tuple] = {}   # seq -> (tau, publish ns, events)
        self.references: dict[int, tuple] = {}  # seq -> (stamp, q_d, v_d, a_d)
        self.errors: dict[int, object] = {}     # seq -> message (decoded where needed)
        self.estimates: deque = deque()         # (publish ns, pi^ message)
        self._state_arrays, self._reference_arrays = JointStateArrays(), JointStateArrays()
        self._order = (None, None)              # (names, their indexes of joint_names)
        self.pending: list = []                 # events until the next command
        self.head: list = []                    # the first trajectory: before step 0
        self.applied: deque = deque()           # (stamp, changes)
        self.next: int | None = None
        self.trajectory_seen = False
        self.estimating = False  # the law publishes estimates (seen one)
        self.last_reference = -1
        self.high = -1
        self.last_stamp = -1
        self.period = 0
        self._guessed = 0  # holes since the last known stamp
        self.emitted = 0
        self.previous_hole = False
        self._handlers = {STATE_TOPIC: self._on_state, COMMAND_TOPIC: self._on_command,
                          REFERENCE_TOPIC: self._on_reference, ERROR_TOPIC: self._on_error,
                          ESTIMATES_TOPIC: self._on_estimate,
                          TRAJECTORY_TOPIC: self._on_trajectory}
        if exact_changes:
            self._handlers[APPLIED_TOPIC] = self._on_applied
        else:
            self._handlers[EVENTS_TOPIC] = self._on_parameter_event

    # --- input ------------------------------------------------------------------------
    def route(self, topic: str, msg_type: str, installed: bool, decoder):
        """The handler of one channel's messages (`McapRun.iter_routed`): the steps they
        complete (given out only as the newest command or reference number grows:
        `_ready`); None for a topic the steps do not use (skipped unread)."""
        take = self._handlers.get(topic)
        if take is None:
            return None
        arrays = Float64ArrayData() if installed and msg_type == FLOAT_ARRAY else None
        return partial(take, Channel(topic, msg_type, installed, decoder, arrays))

    def _on_state(self, ch, sequence, log_time, publish_time, data):
        stamp, names, position, velocity, _ = read_joint_state(ch, data, self._state_arrays)
        if not len(position) == len(velocity) == len(names):
            return ()
        if names != self._order[0]:
            self._order = (names, None if not set(self.joint_names) <= set(names) else (
                [names.index(j) for j in self.joint_names]))
        order = self._order[1]
        if order is None:
            return ()
        if stamp <= self.last_stamp:
            return ()  # a re-sent state answered already
        if stamp not in self.states:
            self._state_order.append(stamp)
        if names != self.joint_names:
            position, velocity = position[order], velocity[order]
        self.states[stamp] = (position, velocity, data)
        return ()

    # a command, reference or error whose step was given out already (its parts came more
    # than LAG late) is dropped
    def _on_command(self, ch, sequence, log_time, publish_time, data):
        if self.next is not None and sequence < self.next:
            return ()
        tau, answered = read_command(ch, data) if self.decimated else (read_array(ch, data), None)
        self.commands[sequence] = (tau, publish_time, self.pending, answered)
        self.pending = []
        return self._seen(sequence)

    def _on_reference(self, ch, sequence, log_time, publish_time, data):
        if self.next is not None and sequence < self.next:
            return ()
        stamp, _, q_d, v_d, a_d = read_joint_state(ch, data, self._reference_arrays)
        self.stats.references += 1
        if self.decimated:
            self.by_stamp[stamp] = ((stamp, q_d, v_d, a_d), sequence)
            return ()
        self.references[sequence] = (stamp, q_d, v_d, a_d)
        if sequence > self.last_reference:
            self.last_reference = sequence
        return self._seen(sequence)

    def _on_error(self, ch, sequence, log_time, publish_time, data):
        if self.next is None or sequence >= self.next:
            self.errors[sequence] = (ch, data)  # decoded where a state is rebuilt
        return ()

    def _on_estimate(self, ch, sequence, log_time, publish_time, data):
        self.estimates.append((publish_time, (ch, data)))
        self.estimating = True
        return ()

    def _on_trajectory(self, ch, sequence, log_time, publish_time, data):
        event = ("trajectory", read_trajectory(ch, data), data)
        if not self.trajectory_seen and not self.emitted:
            self.head.append(event)  # the first one reached the controller first
        else:
            self.pending.append(event)
        self.trajectory_seen = True
        return self._ready()

    def _on_applied(self, ch, sequence, log_time, publish_time, data):
        msg = ch.decoder(data)
        self.applied.append((stamp_ns(msg.stamp), parameter_changes(msg)))
        return self._ready()

    def _on_parameter_event(self, ch, sequence, log_time, publish_time, data):
        if log_time > self.snapshot_ns:
            msg = ch.decoder(data)
            if msg.node == "/" + CONTROLLER:
                self.pending.append(("parameters", parameter_changes(msg), None))
        return self._ready()

    def finish(self):
        if not self.stats.references:
            raise TorqueControlError(f"no {REFERENCE_TOPIC} recorded; cannot tell which "
                                     "state each command answers")
        out = []
        while self.next is not None and self.next <= self.high:
            trailing = self.next > self.last_reference and self.next in self.commands
            if self.decimated:  # a command at the stop whose state was not recorded
                command = self.commands.get(self.next)
                trailing = command is not None and command[3] not in self.states
            step = self._emit(self.next, trailing)
            if step is not None:
                out.append(step)
            self.next += 1
        if out:  # the first trajectory recorded after the last command reached it first
            out[0].events[:0] = self.head
        return out

    def _seen(self, seq: int):
        if seq <= self.high:
            return ()
        self.high = seq
        if self.next is None:
            self.next = seq
        return self._ready()

    # --- output -----------------------------------------------------------------------
    def _ready(self) -> list:
        out = []
        if not self.trajectory_seen:  # the controller commands only once it has one
            return out
        # LAG steps behind the newest: the parts of a step, and a parameter change stamped
        # with it, may reach the recorder in any order within its backlog
        while self.next is not None and self.next <= self.high - self.lag:
            step = self._emit(self.next, False)
            if step is not None:
                out.append(step)
            self.next += 1
        return out

    def _stamp_between(self, seq: int) -> int | None:
        """The one recorded state after the last step and before the next reference."""
        following = self.references.get(seq + 1)
        upper = following[0] if following else None
        inside = [s for s in self._state_order if s > self.last_stamp and
                  (upper is None or s < upper) and s in self.states]
        if upper is None and self.period:
            inside = [s for s in inside if s <= self.last_stamp + self.period]
        return inside[0] if len(inside) == 1 else None

    def _emit(self, seq: int, trailing: bool) -> Step | None:
        command = self.commands.pop(seq, None)
        if self.decimated:
            return self._emit_decimated(seq, command, trailing)
        reference = self.references.pop(seq, None)
        error = self.errors.pop(seq, None)
        if command is None and reference is None and error is None:
            return None  # not a step of this controller (numbering starts elsewhere)
        stamp = reference[0] if reference else self._stamp_between(seq)
        return self._step(seq, command, reference, error, stamp, trailing, True)

    def _emit_decimated(self, seq: int, command, trailing: bool) -> Step | None:
        if command is None:  # lost: its state is the one recorded before the next's
            following = self.commands.get(seq + 1)
            stamp = self._stamp_before(following[3] if following else None)
        elif command[3] is not None:
            stamp = command[3]
        else:  # a command without the label (sim --record): the next state's
            stamp = next((s for s in self._state_order if s > self.last_stamp and
                          s in self.states), None)
        reference = error = None
        if stamp is not None and stamp in self.by_stamp:
            reference, aux = self.by_stamp.pop(stamp)
            error = self.errors.pop(aux, None)
        return self._step(seq, command, reference, error, stamp, trailing, False)

    def _stamp_before(self, upper: int | None) -> int | None:
        inside = [s for s in self._state_order if s > self.last_stamp and
                  (upper is None or s < upper) and s in self.states]
        return inside[0] if len(inside) == 1 else None

    def _step(self, seq, command, reference, error, stamp, trailing: bool,
              references_every_step: bool) -> Step | None:
        t = stamp * 1e-9 if stamp is not None else None
        if command is not None and stamp is not None and 0 <= stamp < self.last_stamp:
            # answered, so the controller took it as a new clock; the pairing by stamps
            # assumes one clock (a plant restarted at 0 would pair with the wrong states)
            raise TorqueControlError(
                f"the state clock goes back at command {seq} ({self.last_stamp * 1e-9:.6f} s "
                f"-> {t:.6f} s: a restarted plant); replaying across a clock that goes back "
                "is not supported: split the recording there")
        stats = self.stats
        if trailing:
            stats.trailing += 1
        elif command is None:
            stats.losses.append(Loss(COMMAND_TOPIC, seq, t, "command lost: the step is "
                                     "replayed, not compared"))
        if reference is None and not trailing and references_every_step:
            stats.losses.append(Loss(REFERENCE_TOPIC, seq, t, "reference lost"))
        q = v = data = None
        if stamp is not None and stamp in self.states:
            q, v, data = self.states[stamp]
            if reference is None and references_every_step:
                stats.inferred += 1
        elif reference is not None and error is not None:
            error = read_array(*error)
            q, v = reference[1] - error[:self.n], reference[2] - error[self.n:]
            stats.reconstructed += 1
        if trailing and q is None:
            stats.losses.append(Loss(COMMAND_TOPIC, seq, t, "trailing command: its state "
                                     "and reference were not recorded (the stop)"))
            return None
        if q is None:
            stats.holes += 1
            stats.losses.append(Loss(STATE_TOPIC, seq, t, "state lost (and its tracking "
                                     "error): a gap"))
        if stamp is None:  # a hole's stamp, guessed: it does not move the clock on (the
            # controller may skip states, so the next known stamp can be earlier)
            self._guessed += 1
            stamp = self.last_stamp + self._guessed * self.period
        else:
            self._guessed = 0
            if self.last_stamp >= 0 and stamp > self.last_stamp:  # the smallest step seen:
                spacing = stamp - self.last_stamp  # the state period (skips are longer)
                self.period = min(self.period, spacing) if self.period else spacing
            self.last_stamp = max(self.last_stamp, stamp)
        self._forget_states()
        events = self.head + (command[2] if command else [])
        self.head = []
        while self.applied and self.applied[0][0] <= stamp:
            events.append(("applied", self.applied.popleft()[1], None))
        estimate = None
        if command is not None:
            while self.estimates and self.estimates[0][0] < command[1]:
                self.estimates.popleft()
            following = self.commands.get(seq + 1)
            if self.estimates and (following is None or self.estimates[0][0] < following[1]):
                estimate = self.estimates[0][1]
        self.previous_hole = q is None
        self.emitted += 1
        stats.steps += 1
        return Step(stamp, q, v, None if command is None else command[0],
                    None if reference is None else reference[1:], data, events, estimate, seq)

    def _forget_states(self) -> None:
        order, states = self._state_order, self.states
        while order and order[0] <= self.last_stamp:
            stamp = order.popleft()
            states.pop(stamp, None)
            self.by_stamp.pop(stamp, None)
