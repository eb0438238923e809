"""The controller's counters and its 1 Hz `diagnostic_msgs/DiagnosticArray` status.

Counts per status period (reset when a status is built) and in total: steps, saturated steps,
dropped input messages (with the last reason), compute time of the state callback.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

STATUS_NAME = "torque_control: controller"


class ControllerStatus:
    def __init__(self, hardware_id: str):
        self.hardware_id = hardware_id
        self.steps = self.saturated = self.dropped = 0          # totals
        self._steps = self._saturated = self._dropped = 0       # this period
        self._loop_sum = self._loop_max = 0.0
        self.last_drop_reason = ""

    def count_step(self, loop_time: float, saturated: bool) -> None:
        self.steps += 1
        self._steps += 1
        self.saturated += saturated
        self._saturated += saturated
        self._loop_sum += loop_time
        self._loop_max = max(self._loop_max, loop_time)

    def count_drop(self, reason: str) -> None:
        self.dropped += 1
        self._dropped += 1
        self.last_drop_reason = reason

    def period_drops(self) -> int:
        return self._dropped

    def build(self, stamp, level: int, message: str, values: dict) -> DiagnosticArray:
        """The status of the period that ends now; `values` are the law's / node's extras."""
        mean_ms = 1e3 * self._loop_sum / self._steps if self._steps else 0.0
        fields = {
            **values,
            "steps (period)": self._steps,
            "steps (total)": self.steps,
            "saturated steps (period)": self._saturated,
            "saturated steps (total)": self.saturated,
            "dropped messages (period)": self._dropped,
            "dropped messages (total)": self.dropped,
            "last drop reason": self.last_drop_reason,
            "loop time mean [ms]": f"{mean_ms:.4f}",
            "loop time max [ms]": f"{1e3 * self._loop_max:.4f}",
        }
        self._steps = self._saturated = self._dropped = 0
        self._loop_sum = self._loop_max = 0.0
        status = DiagnosticStatus(level=level, name=STATUS_NAME, message=message,
                                  hardware_id=self.hardware_id,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in fields.items()])
        return DiagnosticArray(header=Header(stamp=stamp), status=[status])
