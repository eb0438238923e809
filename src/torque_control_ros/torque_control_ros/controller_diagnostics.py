"""The controller node's 1 Hz status on /diagnostics (with the lifecycle state, the law, the
critical path and the core's safety events) and its state-timeout watchdog."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus

STATUS_PERIOD = 1.0     # [s] wall


class ControllerDiagnostics:
    """Mixed into `ControllerNode` (its `controller`, `status`, `diagnostics_pub`, ...)."""

    def check_state_timeout(self) -> None:
        if not self.active or self.state_lost or self.last_state_wall is None:
            return
        if time.monotonic() - self.last_state_wall > self.state_timeout:
            self.state_lost = True
            self.get_logger().warn(f"no JointState for {self.state_timeout} s: "
                                   "stopped commanding")

    def publish_status(self) -> None:
        if self.controller is None:
            self._publish_unconfigured()
            return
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
        if events["clock restarts"]:
            self.get_logger().warn(controller.event_reasons["clock restarts"])
        problems = []  # (level, what), all of them in the message
        if not self.active:
            problems.append((DiagnosticStatus.WARN, "inactive: not commanding"))
        elif self.state_lost:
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
        if events["clock restarts"]:  # a gap, a restarted plant, a replayed bag: left
            problems.append((DiagnosticStatus.WARN, f"{events['clock restarts']} new state "
                             f"clock(s) accepted ({controller.event_reasons['clock restarts']})"))
        level = max((lvl for lvl, _ in problems), default=DiagnosticStatus.OK)
        message = "; ".join(what for _, what in problems) or "tracking"
        law_state = controller.law_state() if self.status.steps else {}
        inside = law_state.get("in_boundary_layer")
        values = {"lifecycle": "active" if self.active else "inactive",
                  "law": controller.settings.controller_type,
                  "blending": controller.blending,
                  "boundary layer": "n/a" if inside is None else
                  ("inside" if inside else "outside"),
                  **controller.switch.law.describe(),
                  "torque_qp": controller.settings.qp_enabled,
                  "skipped states (total)": self.skipped.total,
                  "scheduling": self.scheduling,
                  "state_publish_period": self.state_publish_period,
                  **self.critical.values(),
                  "solver fallbacks": qp.fallbacks if qp else 0,
                  "active torque limits": qp.active_limits if qp else 0}
        self.diagnostics_pub.publish(self.status.build(
            self.get_clock().now().to_msg(), level, message, values, controller.events))


    def _publish_unconfigured(self) -> None:
        error, state = self.configure_error, "finalized" if self.finalized else "unconfigured"
        level, message = ((DiagnosticStatus.ERROR, f"unconfigured: configure failed: {error}")
                          if error else (DiagnosticStatus.WARN, state))
        self.status.hardware_id = self.get_parameter("robot").value
        self.diagnostics_pub.publish(self.status.build(
            self.get_clock().now().to_msg(), level, message, {"lifecycle": state}))
