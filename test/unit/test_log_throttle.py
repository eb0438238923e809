"""The per-step warnings' guard (`node_runtime.Throttle`): one line per period, checked
before rclpy's logger is called at all (its `throttle_duration_sec` looks up the caller's
frame and source on every call, logged or not: 220-380 us here)."""

import time

from torque_control_ros.node_runtime import Throttle


def test_one_line_per_period():
    throttle = Throttle(0.2)
    assert throttle.due()  # the first one is logged
    assert not any(throttle.due() for _ in range(1000))
    time.sleep(0.25)
    assert throttle.due()
    assert not throttle.due()
