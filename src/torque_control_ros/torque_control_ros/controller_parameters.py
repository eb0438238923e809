"""The controller node's parameters: which settings it declares when (from
`torque_control.settings`), and the two callbacks that validate a set as a whole through the
core (`Controller.validate`) and apply it from the next step on (`Controller.apply`)."""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from torque_control import settings
from torque_control.design import default_values
from torque_control.errors import TorqueControlError
from torque_control.state_guard import default_margin

from .params import gain_parameters, parameters

# Read at configure, so they change only while unconfigured.
CONFIGURE_PARAMETERS = tuple(s.name for s in settings.CONTROLLER if s.when == "configure")
# Declared at start; their values go to the core (`Controller`), which checks them all.
VALUE_PARAMETERS = tuple(s.name for s in settings.CONTROLLER if s.default is not None and (
    s.when == "live" and not settings.is_gain(s.name) or s.name == "max_trajectory_points"))
# Declared by configure: their defaults come from the loaded robot.
ROBOT_PARAMETERS = ("torque_limits", "state_guard.position_margin")


class ControllerParameters:
    """Mixed into `ControllerNode` (its `model`, `controller`, `values`, `uncertainty`)."""

    @staticmethod
    def declared_at_configure() -> list[str]:
        """The names configure declares (`_robot_parameters`, `joints`, `command_joints`):
        known before it, for the params-file check (`param_check`)."""
        gains = [s.name for s in settings.gain_settings()]
        return [*gains, *ROBOT_PARAMETERS, "joints", "command_joints"]

    def _robot_parameters(self):
        """The live parameters whose defaults come from the loaded robot (the gains are
        designed from its model and the stated uncertainty)."""
        return [*gain_parameters(default_values(self.model, self.uncertainty)),
                *parameters(ROBOT_PARAMETERS, {
                    "torque_limits": self.model.limits.effort.tolist(),
                    "state_guard.position_margin": default_margin(self.model).tolist()})]

    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate the whole candidate set; the old values stay unless it is valid.
        Unconfigured, anything goes: the next configure validates."""
        if self.controller is None:
            return SetParametersResult(successful=True)
        for p in params:
            if p.name in CONFIGURE_PARAMETERS and p.value != self.get_parameter(p.name).value:
                return SetParametersResult(successful=False, reason=(
                    f"{p.name}: read-only while configured (cleanup, set, configure)"))
        candidate = dict(self.values)
        for p in params:
            if p.name in candidate:
                candidate[p.name] = p.value
        try:
            self.controller.validate(candidate)
            self._pending = (candidate, float(candidate["state_timeout"]))
        except TorqueControlError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply a validated set from the next step on (see `Controller.apply`)."""
        if self.controller is None:
            return
        params = [p for p in params if p.name in self.values]  # a later declaration
        if not params:  # (allow_unknown_parameters, at start) is no change
            return
        self.values, self.state_timeout = self._pending
        self._applied += [p.to_parameter_msg() for p in params]
        if self.controller.apply(self.values):
            applied = self.controller.settings
            self.get_logger().info(f"blending into {applied.controller_type} over "
                                   f"{applied.blend_time} s")
