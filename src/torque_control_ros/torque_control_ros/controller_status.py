"""The controller's counters and its 1 Hz `diagnostic_msgs/DiagnosticArray` status.

Counts per status period (reset when a status is built) and in total: steps, saturated steps,
dropped input messages (with the last reason; implausible states, refused by the core's
`StateGuard`, also on their own), compute time of the state callback, and the core's safety
events (`Controller.events`: estimate resets, law failures, clipped, rate limited).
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
        self.implausible = self._implausible = 0                # of the dropped ones
        self._events_seen: dict = {}                            # event totals at the last build

    def count_step(self, loop_time: float, saturated: bool) -> None:
        self.steps += 1
        self._steps += 1
        self.saturated += saturated
        self._saturated += saturated
        self._loop_sum += loop_time
        self._loop_max = max(self._loop_max, loop_time)

    def count_drop(self, reason: str, implausible: bool = False) -> None:
        self.dropped += 1
        self._dropped += 1
        self.implausible += implausible
        self._implausible += implausible
        self.last_drop_reason = reason

    def period_implausible(self) -> int:
        return self._implausible

    def period_events(self, totals: dict) -> dict:
        """Each event's count since the last status (from the core's totals)."""
        return {k: v - self._events_seen.get(k, 0) for k, v in totals.items()}

    def period_drops(self) -> int:
        return self._dropped

    def build(self, stamp, level: int, message: str, values: dict,
              events: dict | None = None) -> DiagnosticArray:
        """The status of the period that ends now; `values` are the law's / node's extras,
        `events` the core's event totals."""
        events = events or {}
        period = self.period_events(events)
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
            "implausible states (period)": self._implausible,
            "implausible states (total)": self.implausible,
            **{f"{k} (period)": v for k, v in period.items()},
            **{f"{k} (total)": v for k, v in events.items()},
            "loop time mean [ms]": f"{mean_ms:.4f}",
            "loop time max [ms]": f"{1e3 * self._loop_max:.4f}",
        }
        self._steps = self._saturated = self._dropped = self._implausible = 0
        self._events_seen = dict(events)
        self._loop_sum = self._loop_max = 0.0
        status = DiagnosticStatus(level=level, name=STATUS_NAME, message=message,
                                  hardware_id=self.hardware_id,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in fields.items()])
        return DiagnosticArray(header=Header(stamp=stamp), status=[status])
