"""`controller`: model-based torque control, event driven by `/joint_states`.

Per JointState (reordered by name; bad ones dropped and counted): sample the active trajectory
at the state's stamp, run the law (`controller_type`) and the optional torque QP, publish
- `~/commands` (std_msgs/Float64MultiArray, one torque [N m] per joint, `joints` order),
- `~/reference` (sensor_msgs/JointState: position = q_d, velocity = v_d,
  effort = a_d [rad/s^2], the desired acceleration; same stamp as the state),
- `~/tracking_error` (Float64MultiArray: e = q_d - q then ed = v_d - v),
- `~/parameter_estimates` (Float64MultiArray: pi^) while the law is adaptive,
- `~/applied_parameters` (rcl_interfaces/ParameterEvent, latched): each parameter change,
  stamped with the state whose command was the first computed with it (the replay's place),
and at 1 Hz a `diagnostic_msgs/DiagnosticArray` on `/diagnostics`.
With `wait_for_recorder` no state is answered before the recorder is matched on the
per-step topics (the start handshake, see the plant).

Trajectories come on `~/joint_trajectory` (a joint_trajectory_controller's input); the
controller commands nothing until it has one, then follows it from its header stamp (0: from
the first state after it arrives); a bad one is rejected and the previous one stays. Each
state stamp is answered once (the lockstep plant re-sends an unanswered state). Without a
fresh state for `state_timeout` (wall clock) it reports the loss and commands nothing.
Parameters change through the standard services, validated as a whole by the core. The
per-step logic (trajectory, law behind the bumpless switch, torque QP) is
`torque_control.controller.Controller`, which the offline replay runs as well.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control.controller import DEFAULTS, Controller, positive_seconds
from torque_control.errors import TorqueControlError
from torque_control.laws import law_names
from torque_control.torque_qp import SOLVERS, WEIGHTINGS
from torque_control_runs import contract
from trajectory_msgs.msg import JointTrajectory

from . import node_runtime
from .controller_status import ControllerStatus
from .conversions import (JointStateReader, float64_field, float_array, joint_state,
                          read_trajectory, set_stamp)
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
        self._await_recorder = self.declare_parameter("wait_for_recorder", False, describe(
            "answer no state before the recorder is matched on the per-step topics",
            read_only=True)).value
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
        self.applied_pub = self.create_publisher(ParameterEvent, f"~/{contract.APPLIED_PARAMETERS}",
                                                 node_runtime.APPLIED_QOS)
        # Parameter messages applied, not yet stamped with a state; the first stamped event
        # carries every live value: the run's start set, whenever the recorder reads them
        self._applied = [Parameter(name, value=value).to_parameter_msg()
                         for name, value in self.values.items()]
        self.create_subscription(JointState, contract.STATE_TOPIC, self.on_joint_state,
                                 node_runtime.SUBSCRIBE_QOS)
        self.create_subscription(JointTrajectory, f"~/{contract.JOINT_TRAJECTORY}",
                                 self.on_trajectory,
                                 node_runtime.LATCHED_QOS)
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.create_timer(WATCHDOG_PERIOD, self.check_state_timeout)
        # One message per topic, refilled every step (see `conversions.float64_field`).
        zeros = np.zeros(self.n)
        self._command_msg = Float64MultiArray()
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
                "bumpless blend of a law or gain change [s]", lower=0.0, upper=10.0)),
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
        self._applied += [p.to_parameter_msg() for p in params]
        if self.controller.apply(self.values):
            settings = self.controller.settings
            self.get_logger().info(f"blending into {settings.controller_type} over "
                                   f"{settings.blend_time} s")

    # --- inputs -------------------------------------------------------------------------
    def on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            trajectory, start_ns = read_trajectory(msg, self.model.joint_names,
                                                   self.model.limits)
        except TorqueControlError as exc:
            kept = ("the previous one stays active" if self.controller.trajectory
                    else "none is active")
            self.get_logger().error(f"trajectory rejected: {exc}; {kept}")
            return
        self.controller.set_trajectory(trajectory, start_ns)
        self.get_logger().info(f"trajectory accepted: {trajectory.times.size} points over "
                               f"{trajectory.duration:g} s")

    def on_joint_state(self, msg: JointState) -> None:
        start = time.perf_counter()
        ns = contract.stamp_ns(msg.header.stamp)
        if ns == self.answered_ns:
            return  # a re-sent state that was answered already
        try:
            q, v = self.reader.read(msg)
        except TorqueControlError as exc:
            self.status.count_drop(str(exc))
            return
        self.last_state_wall = time.monotonic()
        if self.state_lost:
            self.state_lost = False
            self.get_logger().info("joint states are back: commanding again")
        controller = self.controller
        if controller.trajectory is None or (self._await_recorder
                                              and not self._recorder_matched()):
            return
        if self._applied:  # the changes act from this state on: say so, with its stamp
            event = ParameterEvent(node=self.get_fully_qualified_name(),
                                   changed_parameters=self._applied)
            set_stamp(event.stamp, ns)
            self.applied_pub.publish(event)
            self._applied = []
        try:
            tau = controller.compute(ns, q, v)
        except np.linalg.LinAlgError as exc:  # e.g. a singular estimated mass matrix
            tau = np.full(self.n, np.nan)
            self.get_logger().error(f"{controller.settings.controller_type}: {exc}",
                                    throttle_duration_sec=1.0)
        if not np.all(np.isfinite(tau)):  # nothing sent: the plant's watchdog holds the arm
            self.status.count_drop("the law gave a non-finite torque; nothing sent")
            return
        self._command_msg.data = float64_field(tau)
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

    def _recorder_matched(self) -> bool:
        """The start handshake (once): the recorder is matched on every per-step topic."""
        publishers = (self.command_pub, self.reference_pub, self.error_pub, self.estimate_pub)
        if all(node_runtime.matched_with(self, p, contract.RECORDER) for p in publishers):
            self._await_recorder = False
        else:  # a recorder that never comes (or records other topics) would stop the run here
            self.get_logger().info("waiting for the recorder on the per-step topics",
                                   throttle_duration_sec=5.0)
        return not self._await_recorder

    # --- timers -------------------------------------------------------------------------
    def check_state_timeout(self) -> None:
        if self.state_lost or self.last_state_wall is None:
            return
        if time.monotonic() - self.last_state_wall > self.state_timeout:
            self.state_lost = True
            self.get_logger().warn(f"no JointState for {self.state_timeout} s: "
                                   "stopped commanding")

    def publish_status(self) -> None:
        drops = self.status.period_drops()
        if drops:
            self.get_logger().warn(f"dropped {drops} input message(s) in the last "
                                   f"{STATUS_PERIOD:g} s: {self.status.last_drop_reason}")
        problems = []  # (level, what), all of them in the message
        if self.state_lost:
            problems.append((DiagnosticStatus.ERROR, f"no JointState for "
                             f"{self.state_timeout} s: not commanding"))
        elif self.last_state_wall is None:
            problems.append((DiagnosticStatus.WARN, "waiting for joint states"))
        controller, qp = self.controller, self.controller.qp
        if controller.trajectory is None:
            problems.append((DiagnosticStatus.WARN, "waiting for a trajectory"))
        if drops:
            problems.append((DiagnosticStatus.WARN, f"dropped {drops} message(s)"))
        level = max((lvl for lvl, _ in problems), default=DiagnosticStatus.OK)
        message = "; ".join(what for _, what in problems) or "tracking"
        law_state = controller.law_state() if self.status.steps else {}
        inside = law_state.get("in_boundary_layer")
        values = {"law": controller.settings.controller_type,
                  "blending": controller.blending,
                  "boundary layer": "n/a" if inside is None else
                  ("inside" if inside else "outside"),
                  "torque_qp": controller.settings.qp_enabled,
                  "solver fallbacks": qp.fallbacks if qp else 0,
                  "active torque limits": qp.active_limits if qp else 0}
        self.diagnostics_pub.publish(self.status.build(
            self.get_clock().now().to_msg(), level, message, values))


def main(args=None) -> int:
    return node_runtime.run(ControllerNode, args)
