"""A node's share of one loop step (ROS-free), per status period: the plant's from a
command's arrival to the next state's publish (lockstep), the controller's from a state's
arrival to its command's publish. Both put `values()` on their /diagnostics.
"""

from __future__ import annotations


class CriticalPath:
    """A node's share of one loop step, per status period: the plant's from a command's
    arrival to the next state's publish (lockstep), the controller's from a state's arrival
    to its command's publish; wall time and this thread's CPU time [s]."""

    def __init__(self):
        self.sum = self.max = self.cpu = 0.0
        self.n = 0

    def add(self, seconds: float, cpu: float) -> None:
        self.sum += seconds
        self.cpu += cpu
        self.max = max(self.max, seconds)
        self.n += 1

    def values(self) -> dict:
        n = max(self.n, 1)
        out = {"critical path mean [us] (period)": f"{1e6 * self.sum / n:.1f}",
               "critical path max [us] (period)": f"{1e6 * self.max:.1f}",
               "critical path CPU mean [us] (period)": f"{1e6 * self.cpu / n:.1f}"}
        self.sum = self.max = self.cpu = 0.0
        self.n = 0
        return out
