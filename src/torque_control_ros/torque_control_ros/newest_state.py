"""The controller answers the newest state only: its /joint_states subscription keeps one
sample (KEEP_LAST, depth 1), so states that queue up while it computes are replaced by the
newer one instead of being answered late (a late answer is a delay in the loop; under load
that made the realtime loop diverge). In lockstep one state is outstanding at a time, so
every state is still answered once.

`SkippedStates` counts the states the controller never saw from the stamps it did see:
k periods between two consecutive stamps = k - 1 skipped.
"""

from __future__ import annotations

from torque_control_runs import contract

from .node_runtime import qos_profile

NEWEST_STATE_QOS = qos_profile({**contract.SUBSCRIBE_QOS, "depth": 1})


class SkippedStates:
    """Counts stamps missing between consecutive received states, `period_ns` apart."""

    def __init__(self, period_ns: int, max_gap_ns: int = contract.NS):
        self.period_ns, self.max_gap_ns = int(period_ns), int(max_gap_ns)
        self.last_ns: int | None = None
        self.total = 0

    def seen(self, ns: int) -> int:
        """Count the states skipped before the state stamped `ns`; returns how many (a
        repeat, a step back or a jump beyond `max_gap_ns` count none: another clock)."""
        last, self.last_ns = self.last_ns, ns
        if last is None or not 0 < ns - last <= self.max_gap_ns:
            return 0
        skipped = max(0, round((ns - last) / self.period_ns) - 1)
        self.total += skipped
        return skipped
