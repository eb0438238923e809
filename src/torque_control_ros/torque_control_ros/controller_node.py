"""`controller`: model-based torque control, event driven by `/joint_states`.

Per JointState (reordered by name; malformed ones and, once a trajectory is active, implausible
ones (`torque_control.state_guard`) dropped, counted and named on /diagnostics, ERROR while
implausible states arrive; states on a new clock (a gap longer than max_stamp_jump, a
restarted plant, a replayed bag) are answered again after `RECOVERY_STATES` consistent ones,
WARN "new state clock(s) accepted" for that status period; the command is always finite and
within torque_limits, see
`Controller`): sample the active trajectory
at the state's stamp, run the law (`controller_type`) and the optional torque QP, publish
- `~/commands` (`command_topic`; std_msgs/Float64MultiArray, one torque [N m] per joint,
  `command_joints` order, default the model's),
- `~/applied_parameters` (rcl_interfaces/ParameterEvent, latched): each parameter change,
  stamped with the state whose command was the first computed with it (the replay's place),
- `~/reference` (sensor_msgs/JointState: position = q_d, velocity = v_d,
  effort = a_d [rad/s^2], the desired acceleration; same stamp as the state),
- `~/tracking_error` (Float64MultiArray: e = q_d - q then ed = v_d - v),
- `~/parameter_estimates` (Float64MultiArray: pi^) while the law is adaptive,
and at 1 Hz a `diagnostic_msgs/DiagnosticArray` on `/diagnostics` (with the critical path:
state in -> command published, wall and CPU). The command goes out first, the rest after;
`state_publish_period` k (default 1) publishes reference, tracking error and estimates every
k-th answered state only. `scheduling.fifo_priority` / `scheduling.cpus` (`scheduling`)
are applied before rclpy.init.

Trajectories come on `~/joint_trajectory` (a joint_trajectory_controller's input; taken
in a child process, node `<name>_trajectory_intake`, see `trajectory_loader`); the
controller commands nothing until it has one, then follows it from its header stamp (0: from
the first state after it arrives); a bad one is rejected and the previous one stays. Each
state stamp is answered once (the lockstep plant re-sends an unanswered state); only the
newest state is answered (`newest_state`: states queued behind it are skipped and counted),
and each command's layout names the state it answers (`contract.command_label`). Without a
fresh state for `state_timeout` (wall clock) it reports the loss and commands nothing.
With `wait_for_recorder` no state is answered before the recorder is matched on the
per-step topics and says it has read this node's parameters (the start handshake, see the
plant).
Parameters change through the standard services, validated as a whole by the core. The
per-step logic (trajectory, law behind the bumpless switch, torque QP) is
`torque_control.controller.Controller`, which the offline replay runs as well.

A managed (lifecycle) node, as ros2_control manages its controllers; `autostart` (default
true) configures and activates it at start (what bringup and launch rely on; a failing
configure then ends the process with the one-line reason, exit 2):
- configure: load the robot (`robot` or `robot_description`, `joints`), declare what derives
  from it (`joints`, `command_joints`, `torque_limits`, `state_guard.position_margin`: the
  params file's value, else the robot's), validate every parameter as a whole (the core's
  `Controller`), subscribe `state_topic` and `~/joint_trajectory`, create the outputs. A
  failure returns FAILURE, logs the reason on one line and stays unconfigured.
- activate: command from the next state on (`Controller.restart_clock`: a pause may come
  with a jump of the state stamps).
- deactivate: stop commanding (states are not answered; what the robot does then is the
  commanded controller's hold policy); /diagnostics says inactive.
- cleanup, shutdown: unsubscribe, release the outputs and the model.
`robot`, `robot_description`, `joints`, `command_joints`, `state_topic`, `command_topic` are
read at configure: they change only while unconfigured. ros2_control: `state_topic` is
joint_state_broadcaster's /joint_states (extra joints in any order are fine), the command a
JointGroupEffortController's `/<name>/commands` (`command_topic`) in its joint order
(`command_joints`).
"""

from __future__ import annotations

import time
import traceback

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from torque_control import settings
from torque_control.controller import Controller
from torque_control.errors import TorqueControlError
from torque_control.state_guard import StateRejected
from torque_control_runs import array_layouts, cdr_templates, contract

from . import node_runtime, scheduling
from .critical_path import CriticalPath
from .controller_diagnostics import STATUS_PERIOD, ControllerDiagnostics
from .controller_parameters import VALUE_PARAMETERS, ControllerParameters
from .controller_status import ControllerStatus
from .conversions import JointStateReader, command_order, set_stamp
from .newest_state import NEWEST_STATE_QOS, SkippedStates
from .params import (RobotDefaults, declare, declare_robot_source, declare_uncertainty,
                     descriptor, load_robot, parameters)
from .trajectory_loader import TrajectoryLoader

WATCHDOG_PERIOD = 0.02  # [s] wall: how often the state timeout is checked
CONFIGURE_ERRORS = (TorqueControlError, ParameterException, NameValidationException)
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class ControllerNode(ControllerParameters, ControllerDiagnostics, LifecycleNode):
    def __init__(self):
        super().__init__("controller")
        self.executor_name = node_runtime.declare_executor(self)
        start = declare(self, parameters(("autostart", "wait_for_recorder",
                                          "state_publish_period")))
        autostart, self._await_recorder = start["autostart"], start["wait_for_recorder"]
        self._described_by_recorder = False  # the recording holds this node's parameters
        self._described_sub = self.create_subscription(
            String, contract.DESCRIBED_TOPIC, self._on_described,
            node_runtime.LATCHED_QOS) if self._await_recorder else None
        self.state_publish_period = settings.BY_NAME["state_publish_period"].check(
            start["state_publish_period"])
        declare_robot_source(self)
        self.uncertainty = declare_uncertainty(self)
        self.scheduling = scheduling.declare(self)
        declare(self, parameters(("state_topic", "command_topic")))
        declare(self, parameters(VALUE_PARAMETERS))
        self.robot_defaults = RobotDefaults(self)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)

        self.model = self.controller = None   # while unconfigured
        self.active = False
        self.configure_error = None  # why the last configure failed
        self.finalized = False       # shut down: no configure any more
        self.status = ControllerStatus(self.get_parameter("robot").value)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.applied_pub = self.create_publisher(
            ParameterEvent, f"~/{contract.APPLIED_PARAMETERS}", node_runtime.APPLIED_QOS)
        self._applied = []  # Parameter messages applied, not yet stamped with a state
        self._publishers_made, self._subscriptions_made = [], []  # by configure
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.create_timer(WATCHDOG_PERIOD, self.check_state_timeout)
        if autostart:
            self._autostarting = True  # the reason is the process's one error line
            configured = self.trigger_configure() == SUCCESS
            self._autostarting = False
            if not configured:  # exit 2 with the reason, as before the lifecycle
                raise TorqueControlError(str(self.configure_error))
            self.trigger_activate()

    # --- lifecycle ----------------------------------------------------------------------
    _autostarting = False

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except CONFIGURE_ERRORS as exc:
            self._release()
            self.configure_error = exc
            if not self._autostarting:
                one_line = "; ".join(filter(None, map(str.strip, str(exc).splitlines())))
                self.get_logger().error(f"configure failed: {one_line}")
            return FAILURE
        except Exception:  # a bug: rclpy would turn it into ERROR without a word
            self.get_logger().error(f"configure failed:\n{traceback.format_exc()}")
            raise
        self.configure_error = None
        self.get_logger().info(f"{self.controller.settings.controller_type} on "
                               f"{self.status.hardware_id} ({self.n} joints); waiting for a "
                               "trajectory")
        return SUCCESS

    def _configure(self) -> None:
        self.model = load_robot(self, self.robot_defaults)
        self.n = self.model.n
        self.values = {name: self.get_parameter(name).value for name in VALUE_PARAMETERS}
        for name, default, described in self._robot_parameters():
            self.values[name] = self.robot_defaults.value(name, default, described)
        self.command_joint_names = list(self.robot_defaults.value(
            "command_joints", list(self.model.joint_names),
            descriptor(settings.BY_NAME["command_joints"])))
        self.command_order = command_order(self.model.joint_names, self.command_joint_names)
        self.controller = Controller(self.model, self.values)  # checks every value
        self.state_timeout = self.values["state_timeout"]
        # Parameter messages applied, not yet stamped with a state; the first stamped event
        # carries every live value: the run's start set, whenever the recorder reads them
        self._applied = [Parameter(name, value=value).to_parameter_msg()
                         for name, value in self.values.items()]

        self.reader = JointStateReader(self.model.joint_names)
        self.status = ControllerStatus(self.get_parameter("robot").value)
        self.answered_ns = None      # stamp of the last state answered
        self.answered = 0            # states answered (the auxiliary topics' decimation)
        self.critical = CriticalPath()  # state in -> command out, per status period
        self.last_state_wall = None  # monotonic time of the last good state
        self.state_lost = False

        qos, made = node_runtime.PUBLISH_QOS, self._publishers_made
        topic = self._topic
        for name, msg_type, attribute in (
                (topic("command_topic"), Float64MultiArray, "command_pub"),
                (f"~/{contract.REFERENCE}", JointState, "reference_pub"),
                (f"~/{contract.TRACKING_ERROR}", Float64MultiArray, "error_pub"),
                (f"~/{contract.PARAMETER_ESTIMATES}", Float64MultiArray, "estimate_pub")):
            made.append(self.create_lifecycle_publisher(msg_type, name, qos))
            setattr(self, attribute, made[-1])
        self.skipped = SkippedStates(contract.seconds_to_ns(self.values["control_period"]))
        points = self.values["max_trajectory_points"]
        self.trajectories = TrajectoryLoader(  # taken, read and validated off the control path
            self.model.joint_names, self.model.limits, points, self._trajectory_accepted,
            self._trajectory_rejected, self.resolve_topic_name(f"~/{contract.JOINT_TRAJECTORY}"),
            self.get_name(), self.get_namespace())
        self._subscriptions_made += [
            self.create_subscription(JointState, topic("state_topic"),
                                     self.on_joint_state, NEWEST_STATE_QOS)]
        # One CDR template per topic, refilled and published as bytes every step (no message
        # object to fill, no serialization: `cdr_templates`). Layouts name the entries
        # (`array_layouts`), as the sim recording's do.
        names = self.model.joint_names
        # the command's last dim (size 1) names the state it answers (`contract.command_label`)
        self._command_cdr = cdr_templates.Float64MultiArrayCdr(array_layouts.command_blocks(
            self.command_joint_names) + ((contract.command_label(0), 1),))
        self._reference_cdr = cdr_templates.JointStateCdr(names)
        self._error_cdr = cdr_templates.Float64MultiArrayCdr(array_layouts.error_blocks(names))
        self._estimate_cdr = cdr_templates.Float64MultiArrayCdr(array_layouts.estimate_blocks(
            names, self.model.pi.size))
        # configured (and so active) means a trajectory sent from now on is taken
        self.trajectories.wait_subscribed(self)

    def _topic(self, parameter: str) -> str:
        """The topic name of `parameter`, refused on one line if rcl would not take it."""
        value = self.get_parameter(parameter).value
        try:
            self.resolve_topic_name(value)
        except Exception as exc:  # rclpy's RCLError, with the rule and a source location
            why = str(exc).splitlines()[0].removeprefix("failed to resolve name: ")
            raise TorqueControlError(f"{parameter}: invalid topic name {value!r}: "
                                     f"{why.split(', at ')[0]}") from exc
        return value

    def _release(self) -> None:
        """Undo configure (or what a failed one created)."""
        self.active = False
        for publisher in self._publishers_made:
            self.destroy_lifecycle_publisher(publisher)
        for subscription in self._subscriptions_made:
            self.destroy_subscription(subscription)
        self._publishers_made, self._subscriptions_made = [], []
        if getattr(self, "trajectories", None) is not None:
            self.trajectories.close()
            self.trajectories = None
        self.model = self.controller = None

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.controller.restart_clock()
        self.last_state_wall, self.state_lost = None, False
        self.active = True
        self.get_logger().info("active: commanding from the next joint state")
        return super().on_activate(state)  # enables the lifecycle publishers

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info("inactive: stopped commanding")
        result = super().on_deactivate(state)
        self.publish_status()  # say so at once
        return result

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self.get_logger().info("unconfigured: robot released")
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self.finalized = True
        return super().on_shutdown(state)

    # --- inputs -------------------------------------------------------------------------
    def _trajectory_rejected(self, reason: str) -> None:  # the loader's thread
        kept = ("the previous one stays active" if self.controller.trajectory
                else "none is active")
        self.get_logger().error(f"trajectory rejected: {reason}; {kept}")

    def _trajectory_accepted(self, trajectory) -> None:  # the loader's thread
        self.get_logger().info(f"trajectory accepted: {trajectory.times.size} points over "
                               f"{trajectory.duration:g} s")

    def on_joint_state(self, msg: JointState) -> None:
        if not self.active:
            return  # inactive: not commanding
        start, start_cpu = time.perf_counter(), time.thread_time()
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
        if controller.trajectory is None or (self._await_recorder
                                              and not self._recorder_matched()):
            self._state_arrived()
            return
        try:  # finite and within the limits (the core's last stage)
            tau = controller.compute(ns, q, v)
        except StateRejected as exc:
            self.status.count_drop(str(exc), implausible=True)
            return
        # The critical path first: the command, then everything else (auxiliary topics)
        self.command_pub.publish(self._command_cdr.encode(  # in its joint order
            tau[self.command_order], contract.command_label(ns)))
        self.critical.add(time.perf_counter() - start, time.thread_time() - start_cpu)
        self.answered_ns = ns
        if self._applied:  # the changes acted from this state on: say so, with its stamp
            event = ParameterEvent(node=self.get_fully_qualified_name(),
                                   changed_parameters=self._applied)
            set_stamp(event.stamp, ns)
            self.applied_pub.publish(event)
            self._applied = []
        self._state_arrived()
        if self.answered % self.state_publish_period == 0:
            self._publish_auxiliary(ns)
        self.answered += 1
        self.status.count_step(time.perf_counter() - start, controller.saturated)

    def _publish_auxiliary(self, ns: int) -> None:
        """~/reference (stamped with the state), ~/tracking_error, ~/parameter_estimates."""
        controller = self.controller
        self.reference_pub.publish(self._reference_cdr.encode(ns, *controller.reference))
        self.error_pub.publish(self._error_cdr.encode(np.ravel(controller.error)))
        pi_hat = controller.pi_hat
        if pi_hat is not None:
            self.estimate_pub.publish(self._estimate_cdr.encode(pi_hat))

    def _state_arrived(self) -> None:
        self.last_state_wall = time.monotonic()
        if self.state_lost:
            self.state_lost = False
            self.get_logger().info("joint states are back: commanding again")

    def _on_described(self, msg: String) -> None:
        if self.get_fully_qualified_name() in msg.data.split("\n"):
            self._described_by_recorder = True

    def _recorder_matched(self) -> bool:
        """The start handshake (once): the recorder is matched on every per-step topic and
        has this node's parameters (a recording stopped before it read them would not
        replay)."""
        publishers = (self.command_pub, self.reference_pub, self.error_pub, self.estimate_pub)
        if self._described_by_recorder and all(
                node_runtime.matched_with(self, p, contract.RECORDER) for p in publishers):
            self._await_recorder = False
            self.destroy_subscription(self._described_sub)
        else:  # a recorder that never comes (or records other topics) would stop the run here
            self.get_logger().info("waiting for the recorder on the per-step topics and for "
                                   "it to read this node's parameters",
                                   throttle_duration_sec=5.0)
        return not self._await_recorder

    def close(self) -> None:  # node_runtime.run calls it before destroy_node
        if getattr(self, "trajectories", None) is not None:
            self.trajectories.close()

def main(args=None) -> int:
    return node_runtime.run(ControllerNode, args, scheduled="controller")
