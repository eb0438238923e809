"""`plant`: the simulated arm (PyBullet) behind a forward-effort-controller interface.

Subscribes `command_topic` (std_msgs/Float64MultiArray, one torque per joint in `joints`
order, as ros2_controllers' forward effort controller takes); publishes `/joint_states`
(position, velocity and the applied, clipped effort of the last step; stamped with sim time)
and `/clock`, and as the robot's robot_state_publisher would `/robot_description` and, where
tf2_msgs is installed, `/tf_static` and `/tf` (`robot_state`).

Modes:
- `realtime`: one step every `dt` of wall time, taken on the plant's own thread asleep until
  each step is due (an executor timer's callback waited behind commands and /diagnostics:
  8.5 % deadline misses in the bench's real-time run against 0.4-0.5 % now), with the
  latest command (zero-order hold) if it is fresh: a command that names the state it
  answers (`contract.command_label`) is applied while that state is at most
  `command_max_age` (sim time, default 0.005 s) older than the one the step starts from; a
  command without the name while it is at most `command_timeout` (wall) old. A step whose
  command is older waits for the answer (`stale_command` wait, the default): sim time
  stops until it comes, so a starved controller slows the simulation down instead of
  leaving the arm in open loop; after `max_wait` (0.5 s wall) of waiting, or
  `command_timeout` without any command, the step holds (below), and after a wait that ran
  out the steps hold until a fresh command is applied. `stale_command` hold
  holds at once and keeps sim time to the wall clock: a stiff hold between late answers
  kicks the arm, and under a CPU hog the loop left the motion's range by 2.1 rad
  (docs/reliability.md). A tick that comes late takes one step
  (`max_catch_up`, default 1) and the schedule restarts there: sim time falls behind wall
  time (the real-time factor on /diagnostics drops below 1, as Gazebo's does) instead of
  taking the missed steps in a burst. A burst is a stretch of open loop no physical arm has
  (its physics is not starved when the computer is): with 20 such steps a starved
  passivity_adaptive loop left the motion's range by 0.7-2.5 rad (docs/reliability.md).
- `lockstep`: one step per command answering the latest state, as fast as the loop goes;
  the run is deterministic. A command naming another state is dropped (counted, warned).
  It starts once `wait_for_subscribers` subscriptions of /joint_states (every one the graph
  shows) and a command publisher are matched, and with `wait_for_recorder` once the recorder
  is among them (the controller waits for it on its own topics the same way): however the
  nodes are started, the recording holds the first step. While no answer comes the latest
  state is re-sent every 0.05 s (same stamp; the controller answers a stamp once), so a
  controller that gets its trajectory late still gets a state.
The realtime plant measures its own schedule (`plant_status`: deadline misses, start
lateness against its 1 ms grid) and publishes it with its counts on `/diagnostics` at 1 Hz;
in lockstep the status carries its critical path (command in -> next state published).
`/joint_states` is published first, then `/clock` and the robot state (off the critical
path). `scheduling.fifo_priority` / `scheduling.cpus` (`scheduling`) are applied before
rclpy.init.
Hold (realtime): `torque_control.hold` with the nominal model (the driver does not know a
payload): tau = g(q) + M(q) (hold_stiffness (q_h - q) - hold_damping v) around the position
q_h where the hold started, projected within the torque limits in the M^-1 metric. Without any
command for `command_timeout` it warns once per outage; holds for stale commands are counted
and logged at most once a second; the totals are logged at exit.
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.value_rules import joint_vector
from torque_control.errors import TorqueControlError
from torque_control.hold import DEFAULT_DAMPING, DEFAULT_STIFFNESS, Hold
from torque_control.model import RobotModel
from torque_control_sim.plant import PyBulletPlant
from torque_control_runs import cdr_templates, contract
from torque_control_sim.scenarios import build_scenario, scenario_names

from . import node_runtime, plant_status, scheduling
from .conversions import read_command
from .params import declare, declare_robot, describe
from .robot_state import RobotStatePublisher

MODES = ("realtime", "lockstep")
STALE_COMMAND = ("wait", "hold")  # realtime: what a step whose command is too old does
LOCKSTEP_RESEND_PERIOD = 0.05  # [s] wall time
STATUS_PERIOD = 1.0  # [s] wall, /diagnostics


class PlantNode(Node):
    def __init__(self):
        super().__init__("plant")
        self.executor_name = node_runtime.declare_executor(self)
        self.scheduling = scheduling.declare(self)  # applied before rclpy.init
        model = declare_robot(self)
        p = self._declare(model)
        if p["mode"] not in MODES:
            raise TorqueControlError(f"mode: unknown {p['mode']!r}; use one of {MODES}")
        scenario = build_scenario(p["scenario"], model, p["seed"])
        self.nominal = scenario.nominal
        self.n = model.n
        limits = declare(self, [("torque_limits", scenario.torque_limits.tolist(), describe(
            "actuator limits [N m] the applied torque is clipped to, 1 or n values (default: "
            "the scenario's)", read_only=True, dynamic_typing=True))])["torque_limits"]
        self.plant = PyBulletPlant(scenario.truth, p["dt"],
                                   joint_vector("torque_limits", limits, self.n),
                                   scenario.friction, scenario.disturbance, p["gui"],
                                   [d for d in p["mesh_search_paths"].split(os.pathsep) if d])
        for note in self.plant.notes:
            self.get_logger().warning(note)
        self.joint_names = model.joint_names
        self.hold = Hold(self.nominal, p["hold_stiffness"], p["hold_damping"], p["dt"],
                         self.plant.torque_limits)
        self.command_timeout = p["command_timeout"]
        self.max_catch_up = p["max_catch_up"]
        if isinstance(self.max_catch_up, bool) or not isinstance(self.max_catch_up, int) or \
                self.max_catch_up < 1:
            raise TorqueControlError(f"max_catch_up: expected an integer >= 1, got "
                                     f"{self.max_catch_up!r}")
        self.command_max_age_ns = contract.seconds_to_ns(p["command_max_age"])
        if p["stale_command"] not in STALE_COMMAND:
            raise TorqueControlError(f"stale_command: unknown {p['stale_command']!r}; use one "
                                     f"of {STALE_COMMAND}")
        self.wait_for_answer = p["stale_command"] == "wait"
        self.max_wait = p["max_wait"]
        self.lockstep = p["mode"] == "lockstep"
        self.plant.reset(joint_vector("initial_positions", p["initial_positions"], self.n),
                         joint_vector("initial_velocities", p["initial_velocities"], self.n))
        self.state_ns = contract.seconds_to_ns(self.plant.state()[0])  # the latest state's
        self.tick_state_ns = self.state_ns  # realtime: the state the current tick started from

        self._state_cdr = cdr_templates.JointStateCdr(self.joint_names)
        self.state_pub = self.create_publisher(JointState, contract.STATE_TOPIC,
                                               node_runtime.PUBLISH_QOS)
        self.clock_pub = self.create_publisher(Clock, contract.CLOCK_TOPIC,
                                               node_runtime.PUBLISH_QOS)
        self.robot_state = RobotStatePublisher(self, model)
        self.command_sub = self.create_subscription(
            Float64MultiArray, p["command_topic"], self.on_command, node_runtime.SUBSCRIBE_QOS)
        self.command = None            # latest valid command, and when it came (monotonic)
        self.command_time = -np.inf
        self.command_state_ns = None   # the stamp of the state it answers (None: unnamed)
        self.holding = False           # watchdog engaged (no command for command_timeout)
        self.held = None               # why the last step held: None, "stale", "timeout"
        # the per-step warnings, each at most once a second (see `node_runtime.Throttle`)
        self._dropped_log, self._wait_log, self._stale_log = (
            node_runtime.Throttle(1.0) for _ in range(3))
        self.counts = {"steps": 0, "applied": 0, "stale": 0, "timeout": 0, "dropped": 0,
                       "waited": 0}
        self.lockstep_steps = 0
        self._command_in = None  # when the command being stepped came (lockstep)
        self.critical = plant_status.CriticalPath()
        self.last_publish = time.perf_counter()
        if self.lockstep:
            self.create_timer(LOCKSTEP_RESEND_PERIOD / 2, self.resend_if_unanswered)
        else:
            self.dt = p["dt"]
            self.steps_due_from = None  # the wall-clock schedule: step k at + k dt
            self.steps_taken = 0
            self.schedule = plant_status.Schedule(self.dt)  # measured by the plant itself
            self._command_lock = threading.Lock()  # on_command (executor) vs the steps
            self._answered = threading.Event()  # a command came (wakes a waiting step)
            self._waiting = False  # the next step waits for an answer (counted once)
            self._wait_started = 0.0
            self._wait_ran_out = False  # holds, not waits, until a fresh command is applied
            self._stop = threading.Event()
            self._stepper = threading.Thread(target=self._run_schedule, name="plant steps",
                                             daemon=True)
            self._step_error = None
            self.create_timer(0.1, self._check_steps)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS_TOPIC,
                                                     10)
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.get_logger().info(
            f"{self.get_parameter('robot').value} ({self.n} joints), scenario "
            f"{p['scenario']}, dt {p['dt']} s, {p['mode']}, commands on {p['command_topic']}")
        # Lockstep: the first state goes out from the resend timer once enough subscribers
        # are matched; realtime steps from the start.
        self.waiting_for = p["wait_for_subscribers"] if self.lockstep else 0
        self.recorder = contract.RECORDER if p["wait_for_recorder"] else ""
        if not self.lockstep:
            self._stepper.start()
        if not self.lockstep:
            self.publish_state()

    def _declare(self, model: RobotModel) -> dict:
        ro = dict(read_only=True)
        return declare(self, [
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

    # --- stepping -----------------------------------------------------------------------
    def on_command(self, msg: Float64MultiArray) -> None:
        self._command_in = time.perf_counter(), time.thread_time()
        try:
            tau = read_command(msg, self.n)
        except TorqueControlError as exc:
            if self._dropped_log.due():
                self.get_logger().warn(f"command dropped: {exc}")
            return
        state_ns = contract.answered_state_ns(msg.layout)
        if self.lockstep and state_ns is not None and state_ns != self.state_ns:
            self.counts["dropped"] += 1
            if self._dropped_log.due():
                self.get_logger().warn(f"command dropped: it answers the state stamped "
                                       f"{state_ns} ns, not the latest ({self.state_ns} ns)")
            return
        if self.lockstep:
            self.command, self.command_time, self.command_state_ns = (tau, time.monotonic(),
                                                                      state_ns)
        else:  # the three together: the step thread judges them as one
            with self._command_lock:
                self.command, self.command_time, self.command_state_ns = (
                    tau, time.monotonic(), state_ns)
            self._answered.set()
        if self.holding:
            self.holding = False
            self.get_logger().info("commands are back: watchdog hold released")
        if self.lockstep and not self.waiting_for:  # no step before the first state is out
            self.lockstep_steps += 1
            self.step(tau)
            self.critical.add(self.last_publish - self._command_in[0],
                              self.last_publish_cpu - self._command_in[1])

    def _run_schedule(self) -> None:
        """Realtime: the steps on their own thread, asleep until the next step is due
        (clock_nanosleep), instead of an executor timer, whose callback waits behind the
        executor's other work (commands, /diagnostics) and its wait set."""
        try:
            while not self._stop.is_set():
                due = (time.monotonic() if self.steps_due_from is None else
                       self.steps_due_from + self.steps_taken * self.dt)
                delay = due - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                with self._command_lock:
                    self._answered.clear()
                    waiting = self._waits()
                    if not waiting:
                        self.realtime_tick()
                if waiting:  # until the answer comes, or a step later to look again
                    self._answered.wait(self.dt)
        except Exception as exc:  # raised in the executor (`_check_steps`) unless stopping
            if self.context.ok() and not self._stop.is_set():
                self._step_error = exc

    def _check_steps(self) -> None:
        if self._step_error is not None:
            raise self._step_error

    def _waits(self) -> bool:
        """Whether the next step waits for the answer to a newer state (`stale_command`):
        up to max_wait per wait; after a wait ran out, the steps hold until a fresh command
        is applied (a controller that keeps answering old states does not stop sim time)."""
        self.tick_state_ns = self.state_ns
        if self._wait_ran_out or not (self.wait_for_answer and self._stale()):
            self._waiting = False
            return False
        now = time.monotonic()
        if self._waiting and now - self._wait_started > self.max_wait:
            self._waiting, self._wait_ran_out = False, True
            self.get_logger().warn(f"no answer within max_wait {self.max_wait:g} s: holding "
                                   "the arm until a fresh command comes")
            return False
        if not self._waiting:
            self._waiting, self._wait_started = True, now
            self.counts["waited"] += 1
            if self._wait_log.due():
                self.get_logger().warn(
                    f"waiting for the controller: the latest command answers the state of "
                    f"{(self.state_ns - self.command_state_ns) * 1e-6:.0f} ms ago "
                    f"(command_max_age {self.command_max_age_ns * 1e-9:g} s); "
                    f"{self.counts['waited']} of {self.counts['steps']} steps waited so far")
        return True

    def realtime_tick(self) -> None:
        """The steps due by now on the wall-clock schedule: one, or after a late wake-up
        the ones missed while they are at most `max_catch_up` (default 1: none); further
        behind, the schedule restarts at this tick and sim time falls behind wall time."""
        # Step k is due at steps_due_from + k dt (the step thread wakes then); a tick before
        # the next step's due time moves the schedule there, so a step's lateness is its
        # wake-up's jitter plus the steps before it.
        now = time.monotonic()
        if self.steps_due_from is None or now < self.steps_due_from + self.steps_taken * self.dt:
            self.steps_due_from = now - self.steps_taken * self.dt
        due = int((now - self.steps_due_from) / self.dt) + 1 - self.steps_taken
        due_at = self.steps_due_from + self.steps_taken * self.dt  # the next step's
        if due > self.max_catch_up:  # too far behind: restart the schedule at this tick
            self.schedule.restart(due - 1)
            self.steps_due_from = now - self.steps_taken * self.dt
            due = 1  # its lateness is still taken against when it was due (due_at)
        # Catch-up steps follow each other at once: the controller cannot answer the states
        # between them, so a command's age is taken against the state this tick started from
        self.tick_state_ns = self.state_ns
        for k in range(due):
            if k:
                due_at = self.steps_due_from + self.steps_taken * self.dt
            self.steps_taken += 1
            self.realtime_step()
            self.schedule.step(now - due_at, time.monotonic() - due_at)
            now = time.monotonic()

    def realtime_step(self) -> None:
        self.counts["steps"] += 1
        _, q, v = self.plant.state()
        why = self._why_hold()
        if why is None:
            self.counts["applied"] += 1
            self.held = None
            self._wait_ran_out = False
            self.step(self.command)
            return
        self.counts[why] += 1
        if why == "timeout" and not self.holding:
            self.holding = True
            if not self._wait_ran_out:  # (else its warning named the cause)
                self.get_logger().warn(
                    f"no command for {self.command_timeout} s: holding the arm (gravity "
                    f"compensation + stiffness {self.hold.kp:g} 1/s^2, damping "
                    f"{self.hold.kd:g} 1/s)")
        elif why == "stale" and self._stale_log.due():
            self.get_logger().warn(
                f"holding: the latest command answers the state of "
                f"{(self.state_ns - self.command_state_ns) * 1e-6:.0f} ms ago (command_max_age"
                f" {self.command_max_age_ns * 1e-9:g} s); {self.counts['stale']} of "
                f"{self.counts['steps']} steps held so far")
        if self.held is None:
            self.hold.start(q)  # around where the arm is when the hold begins
        self.held = why
        self.step(self.hold.torque(q, v))

    def _why_hold(self) -> str | None:
        """None when the latest command is fresh (see the module docstring), else why not."""
        if time.monotonic() - self.command_time > self.command_timeout:
            return "timeout"
        return "stale" if self._stale() else None

    def _stale(self) -> bool:
        """The latest command answers a state more than command_max_age older than the
        tick's."""
        return self.command_state_ns is not None and not (
            0 <= self.tick_state_ns - self.command_state_ns <= self.command_max_age_ns)

    def resend_if_unanswered(self) -> None:
        if self.waiting_for:  # not started yet: the first answer must not be lost either
            if (self.state_pub.get_subscription_count() < self.waiting_for
                    or self.command_sub.get_publisher_count() < 1
                    or not node_runtime.matched_with(self, self.state_pub, self.recorder)):
                if self.recorder:  # a recorder that never comes (or records other topics)
                    self.get_logger().info("waiting for the controller and the recorder on "
                                           f"{contract.STATE_TOPIC}", throttle_duration_sec=5.0)
                return
            self.waiting_for = 0
            self.publish_state()
        elif time.perf_counter() - self.last_publish >= LOCKSTEP_RESEND_PERIOD:
            self.publish_state()

    def step(self, tau: np.ndarray) -> None:
        self.plant.step(tau)
        self.publish_state()

    def publish_state(self) -> None:
        t, q, v = self.plant.state()
        ns = self.state_ns = contract.seconds_to_ns(t)
        # As CDR bytes from a template refilled in place (`cdr_templates`: no message object,
        # no serialization). /joint_states first: it is the critical path (the controller
        # answers it); the rest after.
        self.state_pub.publish(self._state_cdr.encode(ns, q, v, self.plant.applied_torque))
        self.last_publish, self.last_publish_cpu = time.perf_counter(), time.thread_time()
        self.clock_pub.publish(cdr_templates.clock_cdr(ns))
        self.robot_state.publish(ns, q)

    def publish_status(self) -> None:
        """The 1 Hz /diagnostics: steps, holds, and in realtime the measured schedule."""
        c = self.counts
        values = {"mode": "lockstep" if self.lockstep else "realtime",
                  "scheduling": self.scheduling, "sim time [s]": f"{self.state_ns * 1e-9:.3f}",
                  **{f"{k} (total)": v for k, v in c.items()}}
        level, message = DiagnosticStatus.OK, "stepping"
        if self.lockstep:
            values["lockstep steps (total)"] = self.lockstep_steps
            values.update(self.critical.values())
        else:
            schedule, bad = self.schedule.values()
            values["steps on the schedule (total)"] = self.schedule.steps
            values.update(schedule)
            if bad:
                level, message = DiagnosticStatus.WARN, (
                    f"deadline misses: {schedule['deadline misses (period)']} in the last "
                    f"{STATUS_PERIOD:g} s")
            if self.holding:
                level, message = DiagnosticStatus.WARN, "holding: no command"
        self.diagnostics_pub.publish(plant_status.status(
            self.get_clock().now().to_msg(), self.get_parameter("robot").value, message, level,
            values))

    def quiesce(self) -> None:
        """The last step, before the flush (`node_runtime.run`): a step thread publishing
        on during it blocked there for 2-3 s, and that stall was the run's worst lateness."""
        if not self.lockstep:
            self._stop.set()
            self._stepper.join(timeout=1.0)

    def destroy_node(self):
        self.quiesce()
        c = self.counts
        if not self.lockstep:
            self.get_logger().info(
                f"realtime: {c['steps']} steps, {c['applied']} with a command, {c['waited']} "
                f"waited for it, {c['stale']} held (command older than command_max_age), "
                f"{c['timeout']} held (no command); deadline misses {self.schedule.misses} "
                f"({self.schedule.miss_percent():.3f} %), start lateness p99 "
                f"{self.schedule.run.percentile_us(99):.0f} us, max "
                f"{self.schedule.run.max * 1e6:.0f} us; real-time factor "
                f"{self.schedule.real_time_factor():.3f}; {self.scheduling}")
        elif c["dropped"]:
            self.get_logger().info(f"lockstep: {c['dropped']} commands for another state "
                                   "dropped")
        self.plant.close()
        return super().destroy_node()


def main(args=None) -> int:
    return node_runtime.run(PlantNode, args, scheduled="plant")
