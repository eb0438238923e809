"""`controller`: model-based torque control, event driven by `/joint_states`.

Per JointState (reordered by name; malformed ones and, once a trajectory is active, implausible
ones (`torque_control.state_guard`) dropped, counted and named on /diagnostics, ERROR while
implausible states arrive; the command is always finite and within torque_limits, see
`Controller`): sample the active trajectory
at the state's stamp, run the law (`controller_type`) and the optional torque QP, publish
- `~/commands` (std_msgs/Float64MultiArray, one torque [N m] per joint, `joints` order),
- `~/reference` (sensor_msgs/JointState: position = q_d, velocity = v_d,
  effort = a_d [rad/s^2], the desired acceleration; same stamp as the state),
- `~/tracking_error` (Float64MultiArray: e = q_d - q then ed = v_d - v),
- `~/parameter_estimates` (Float64MultiArray: pi^) while the law is adaptive,
and at 1 Hz a `diagnostic_msgs/DiagnosticArray` on `/diagnostics`.

Trajectories come on `~/joint_trajectory` (a joint_trajectory_controller's input); the
controller commands nothing until it has one, then follows it from its header stamp (0: from
the first state after it arrives); a bad one is rejected and the previous one stays. Each
state stamp is answered once (the lockstep plant re-sends an unanswered state); only the
newest state is answered (`newest_state`: states queued behind it are skipped and counted),
and each command's layout names the state it answers (`contract.command_label`). Without a
fresh state for `state_timeout` (wall clock) it reports the loss and commands nothing.
Parameters change through the standard services, validated as a whole by the core. The
per-step logic (trajectory, law behind the bumpless switch, torque QP) is
`torque_control.controller.Controller`, which the offline replay runs as well.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from torque_control.controller import DEFAULTS, Controller, positive_seconds
from torque_control.errors import TorqueControlError
from torque_control.laws import law_names
from torque_control.state_guard import StateRejected, default_margin
from torque_control.torque_qp import SOLVERS, WEIGHTINGS
from torque_control.trajectories import DEFAULT_MAX_POINTS
from torque_control_runs import contract
from trajectory_msgs.msg import JointTrajectory

from . import node_runtime
from .controller_status import ControllerStatus
from .newest_state import NEWEST_STATE_QOS, SkippedStates
from .trajectory_loader import TrajectoryLoader
from .conversions import (JointStateReader, float64_field, float_array, joint_state,
                          set_stamp)
from .params import declare, declare_robot, describe, gain_parameters

STATUS_PERIOD = 1.0     # [s] wall
WATCHDOG_PERIOD = 0.02  # [s] wall: how often the state timeout is checked


class ControllerNode(Node):
    def __init__(self):
        super().__init__("controller")
        self.executor_name = node_runtime.declare_executor(self)
        self.model = declare_robot(self, with_description=True)
        self.n = self.model.n
        self.values = declare(self, self._live_parameters())
        self.state_timeout = positive_seconds("state_timeout", self.values["state_timeout"])
        self.controller = Controller(self.model, self.values)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

        self.reader = JointStateReader(self.model.joint_names)
        self.status = ControllerStatus(self.get_parameter("robot").value)
        self.answered_ns = None      # stamp of the last state answered
        self.last_state_wall = None  # monotonic time of the last good state
        self.state_lost = False

        qos = node_runtime.PUBLISH_QOS
        self.command_pub = self.create_publisher(Float64MultiArray, f"~/{contract.COMMANDS}", qos)
        self.reference_pub = self.create_publisher(JointState, f"~/{contract.REFERENCE}", qos)
        self.error_pub = self.create_publisher(Float64MultiArray, f"~/{contract.TRACKING_ERROR}",
                                          qos)
        self.estimate_pub = self.create_publisher(Float64MultiArray,
                                             f"~/{contract.PARAMETER_ESTIMATES}",
                                                  qos)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.skipped = SkippedStates(contract.seconds_to_ns(self.values["control_period"]))
        self.create_subscription(JointState, contract.STATE_TOPIC, self.on_joint_state,
                                 NEWEST_STATE_QOS)
        if not (isinstance(self.values["max_trajectory_points"], int)
                and self.values["max_trajectory_points"] >= 1):
            raise TorqueControlError("max_trajectory_points: must be an integer >= 1, got "
                                     f"{self.values['max_trajectory_points']!r}")
        self.trajectories = TrajectoryLoader(
            self.model.joint_names, self.model.limits, self.values["max_trajectory_points"],
            self._trajectory_accepted, self._trajectory_rejected)
        self.create_subscription(JointTrajectory, f"~/{contract.JOINT_TRAJECTORY}",
                                 self.trajectories.submit, node_runtime.LATCHED_QOS, raw=True)
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.create_timer(WATCHDOG_PERIOD, self.check_state_timeout)
        # One message per topic, refilled every step (see `conversions.float64_field`).
        zeros = np.zeros(self.n)
        self._command_msg = Float64MultiArray()  # labelled with the state it answers
        self._command_dim = MultiArrayDimension(label="", size=self.n, stride=self.n)
        self._command_msg.layout.dim = [self._command_dim]
        self._reference_msg = joint_state(self.model.joint_names, 0, zeros, zeros, zeros)
        self._error_msg = float_array(np.zeros(2 * self.n), (("e|ed", 2), ("joint", self.n)))
        self._estimate_msg = Float64MultiArray()
        self.get_logger().info(f"{self.controller.settings.controller_type} on "
                               f"{self.status.hardware_id} ({self.n} joints); waiting for a "
                               "trajectory")

    # --- parameters ---------------------------------------------------------------------
    def _live_parameters(self):
        return [
            ("controller_type", DEFAULTS["controller_type"],
             describe(f"control law: {', '.join(law_names())}",
                      additional_constraints=f"one of {law_names()}")),
            *gain_parameters(),
            ("torque_qp.enabled", DEFAULTS["torque_qp.enabled"],
             describe("project the torque onto the limits (QP)")),
            ("torque_qp.weighting", DEFAULTS["torque_qp.weighting"],
             describe(f"QP metric Pi: {', '.join(WEIGHTINGS)}")),
            ("torque_qp.solver", DEFAULTS["torque_qp.solver"],
             describe(f"QP solver: {', '.join(SOLVERS)}")),
            ("torque_limits", self.model.limits.effort.tolist(), describe(
                "symmetric torque limits [N m], 1 or n values (default: the robot "
                "description's effort limits)",
                dynamic_typing=True)),
            ("state_timeout", 0.25, describe("no JointState for this long [s] (wall) -> stop "
                                            "commanding", lower=1e-3, upper=60.0)),
            ("blend_time", DEFAULTS["blend_time"], describe(
                "bumpless blend of a law or gain change [s]", lower=0.0, upper=10.0,
                lower_inclusive=False)),
            ("state_guard.position_margin", default_margin(self.model).tolist(), describe(
                "a state further than this outside the joint limits is dropped [rad], 1 or n"
                " values (default: 10 % of each joint's range)", dynamic_typing=True)),
            ("state_guard.velocity_factor", DEFAULTS["state_guard.velocity_factor"], describe(
                "a state with |v| above this times the velocity limit is dropped",
                lower=1e-3, upper=1e3)),
            ("state_guard.max_stamp_jump", DEFAULTS["state_guard.max_stamp_jump"], describe(
                "a state stamped more than this after the last one is dropped [s]",
                lower=1e-6, upper=3600.0)),
            ("torque_rate_limit", [DEFAULTS["torque_rate_limit"]], describe(
                "max |d tau/dt| [N m/s] of the command, 1 or n values; 0: off",
                dynamic_typing=True)),
            ("max_trajectory_points", DEFAULT_MAX_POINTS, describe(
                "a trajectory with more points is refused (read only)", read_only=True)),
            ("control_period", DEFAULTS["control_period"], describe(
                "period the gains must keep stable [s] (gains that would not are refused)",
                lower=1e-6, upper=1.0)),
        ]

    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate the whole candidate set; the old values stay unless it is valid."""
        candidate = dict(self.values)
        for p in params:
            if p.name in candidate:
                candidate[p.name] = p.value
        try:
            self.controller.validate(candidate)
            self._pending = (candidate, positive_seconds("state_timeout",
                                                         candidate["state_timeout"]))
        except TorqueControlError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply a validated set from the next step on (see `Controller.apply`)."""
        self.values, self.state_timeout = self._pending
        if self.controller.apply(self.values):
            settings = self.controller.settings
            self.get_logger().info(f"blending into {settings.controller_type} over "
                                   f"{settings.blend_time} s")

    # --- inputs -------------------------------------------------------------------------
    def _trajectory_rejected(self, reason: str) -> None:  # the loader's thread
        kept = ("the previous one stays active" if self.controller.trajectory
                else "none is active")
        self.get_logger().error(f"trajectory rejected: {reason}; {kept}")

    def _trajectory_accepted(self, trajectory) -> None:  # the loader's thread
        self.get_logger().info(f"trajectory accepted: {trajectory.times.size} points over "
                               f"{trajectory.duration:g} s")

    def on_joint_state(self, msg: JointState) -> None:
        start = time.perf_counter()
        ns = contract.stamp_ns(msg.header.stamp)
        if ns == self.answered_ns:
            return  # a re-sent state that was answered already
        self.skipped.seen(ns)
        new_trajectory = self.trajectories.take()  # read off the control path
        if new_trajectory is not None:            # swapped in at this state boundary
            self.controller.set_trajectory(*new_trajectory)
        try:
            q, v = self.reader.read(msg)
        except TorqueControlError as exc:  # malformed, or non-finite (implausible)
            self.status.count_drop(str(exc), implausible=isinstance(exc, StateRejected))
            return
        controller = self.controller
        if controller.trajectory is None:
            self._state_arrived()
            return
        try:  # finite and within the limits (the core's last stage)
            tau = controller.compute(ns, q, v)
        except StateRejected as exc:
            self.status.count_drop(str(exc), implausible=True)
            return
        self._state_arrived()
        self._command_msg.data = float64_field(tau)
        self._command_dim.label = contract.command_label(ns)
        self.command_pub.publish(self._command_msg)
        self.answered_ns = ns
        reference = self._reference_msg
        set_stamp(reference.header.stamp, ns)
        q_d, v_d, a_d = controller.reference
        reference.position, reference.velocity, reference.effort = (
            float64_field(q_d), float64_field(v_d), float64_field(a_d))
        self.reference_pub.publish(reference)
        self._error_msg.data = float64_field(np.ravel(controller.error))
        self.error_pub.publish(self._error_msg)
        pi_hat = controller.pi_hat
        if pi_hat is not None:
            self._estimate_msg.data = float64_field(pi_hat)
            self.estimate_pub.publish(self._estimate_msg)
        self.status.count_step(time.perf_counter() - start, controller.saturated)

    def _state_arrived(self) -> None:
        self.last_state_wall = time.monotonic()
        if self.state_lost:
            self.state_lost = False
            self.get_logger().info("joint states are back: commanding again")

    def close(self) -> None:  # node_runtime.run calls it before destroy_node
        self.trajectories.close()

    # --- timers -------------------------------------------------------------------------
    def check_state_timeout(self) -> None:
        if self.state_lost or self.last_state_wall is None:
            return
        if time.monotonic() - self.last_state_wall > self.state_timeout:
            self.state_lost = True
            self.get_logger().warn(f"no JointState for {self.state_timeout} s: "
                                   "stopped commanding")

    def publish_status(self) -> None:
        drops, implausible = self.status.period_drops(), self.status.period_implausible()
        controller = self.controller
        events = self.status.period_events(controller.events)
        if drops:
            self.get_logger().warn(f"dropped {drops} input message(s) in the last "
                                   f"{STATUS_PERIOD:g} s: {self.status.last_drop_reason}")
        for kind in ("estimate resets", "law failures"):
            if events[kind]:
                self.get_logger().error(f"{controller.event_reasons[kind]} ({events[kind]} "
                                        f"{kind} in the last {STATUS_PERIOD:g} s)")
        problems = []  # (level, what), all of them in the message
        if self.state_lost:
            problems.append((DiagnosticStatus.ERROR, f"no JointState for "
                             f"{self.state_timeout} s: not commanding"))
        elif self.last_state_wall is None:
            problems.append((DiagnosticStatus.WARN, "waiting for joint states"))
        qp = controller.qp
        if controller.trajectory is None:
            problems.append((DiagnosticStatus.WARN, "waiting for a trajectory"))
        if implausible:
            problems.append((DiagnosticStatus.ERROR, f"implausible states: dropped "
                             f"{implausible} ({self.status.last_drop_reason})"))
        if drops > implausible:
            problems.append((DiagnosticStatus.WARN, f"dropped {drops - implausible} "
                             "message(s)"))
        if events["estimate resets"]:
            problems.append((DiagnosticStatus.ERROR, f"{events['estimate resets']} estimate "
                             "reset(s) to the last good one"))
        if events["law failures"]:
            problems.append((DiagnosticStatus.ERROR, f"{events['law failures']} step(s) "
                             "without a finite law torque: g(q) commanded"))
        level = max((lvl for lvl, _ in problems), default=DiagnosticStatus.OK)
        message = "; ".join(what for _, what in problems) or "tracking"
        law_state = controller.law_state() if self.status.steps else {}
        inside = law_state.get("in_boundary_layer")
        values = {"law": controller.settings.controller_type,
                  "blending": controller.blending,
                  "boundary layer": "n/a" if inside is None else
                  ("inside" if inside else "outside"),
                  "torque_qp": controller.settings.qp_enabled,
                  "skipped states (total)": self.skipped.total,
                  "solver fallbacks": qp.fallbacks if qp else 0,
                  "active torque limits": qp.active_limits if qp else 0}
        self.diagnostics_pub.publish(self.status.build(
            self.get_clock().now().to_msg(), level, message, values, controller.events))


def main(args=None) -> int:
    return node_runtime.run(ControllerNode, args)
