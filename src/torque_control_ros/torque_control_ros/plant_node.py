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
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.value_rules import joint_vector
from torque_control.errors import TorqueControlError
from torque_control.hold import Hold
from torque_control_sim.effects import MeasurementNoise
from torque_control_sim.plant import PyBulletPlant
from torque_control_runs import cdr_templates, contract
from torque_control_sim.scenarios import build_scenario

from . import node_runtime, plant_status, scheduling
from .conversions import read_command
from .critical_path import CriticalPath
from .params import declare_robot
from .plant_parameters import declare_plant, declare_torque_limits
from .plant_realtime import RealtimeSteps
from .robot_state import RobotStatePublisher

LOCKSTEP_RESEND_PERIOD = 0.05  # [s] wall time
STATUS_PERIOD = 1.0  # [s] wall, /diagnostics


class PlantNode(RealtimeSteps, Node):
    """The node: parameters (`plant_parameters`), the lockstep hot path (command in ->
    step -> /joint_states), the realtime schedule (`plant_realtime`), the 1 Hz status."""

    def __init__(self):
        super().__init__("plant")
        self.executor_name = node_runtime.declare_executor(self)
        self.scheduling = scheduling.declare(self)  # applied before rclpy.init
        model = declare_robot(self)
        p = declare_plant(self, model)
        scenario = build_scenario(p["scenario"], model, p["seed"])
        self.nominal = scenario.nominal
        self.n = model.n
        limits = declare_torque_limits(self, scenario)
        noise = (p["measurement_noise.position"], p["measurement_noise.velocity"])
        self.plant = PyBulletPlant(scenario.truth, p["dt"],
                                   joint_vector("torque_limits", limits, self.n),
                                   scenario.friction, scenario.disturbance, p["gui"],
                                   [d for d in p["mesh_search_paths"].split(os.pathsep) if d],
                                   MeasurementNoise(self.n, *noise, p["seed"]) if any(noise)
                                   else None)
        for note in self.plant.notes:
            self.get_logger().warning(note)
        self.joint_names = model.joint_names
        self.hold = Hold(self.nominal, p["hold_stiffness"], p["hold_damping"], p["dt"],
                         self.plant.torque_limits)
        self.command_timeout = p["command_timeout"]
        self.max_catch_up = p["max_catch_up"]
        self.command_max_age_ns = contract.seconds_to_ns(p["command_max_age"])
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
        self.critical = CriticalPath()
        self.last_publish = time.perf_counter()
        if self.lockstep:
            self.create_timer(LOCKSTEP_RESEND_PERIOD / 2, self.resend_if_unanswered)
        else:
            self.start_schedule(p["dt"])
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
        else:
            self.take_command(tau, state_ns)
        if self.holding:
            self.holding = False
            self.get_logger().info("commands are back: watchdog hold released")
        if self.lockstep and not self.waiting_for:  # no step before the first state is out
            self.lockstep_steps += 1
            self.step(tau)
            self.critical.add(self.last_publish - self._command_in[0],
                              self.last_publish_cpu - self._command_in[1])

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
            self.stop_schedule()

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
