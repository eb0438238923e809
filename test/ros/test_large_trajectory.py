"""Trajectories of any size do not stall the loop (issue 10, item 5): while a lockstep loop
runs, a 500k-point (40 MB) trajectory is sent; the controller takes it in a child process,
reads it off the control path and swaps it in at a state boundary. Before: 500k points
froze the loop 7-9 s; then, taken in the controller's process, rclpy's take alone held
its interpreter 68-244 ms. The gaps are measured between the commands' DDS source
timestamps (the controller's publish times): the probe's own arrival times also hold its
own stalls (its 40 MB publish took 72-441 ms; a 440 ms "gap" it saw was 39 ms at the
controller).
One point more than `max_trajectory_points` is refused with the reason (the old trajectory
stays); a negative time_from_start is refused."""

import struct
import time

import numpy as np
from rclpy.serialization import deserialize_message
from ros_testing import EVERY_MESSAGE, LATCHED, STARTUP_TIMEOUT, start_loop
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

POINTS = 500_000
STATE_TIMEOUT = 0.25  # [s] the controller's default


def _align(buf: bytearray, to: int) -> None:
    buf.extend(b"\0" * (-(len(buf) - 4) % to))


def encode(names, times, positions) -> bytes:
    """A JointTrajectory's CDR (stamp 0: start on receipt), points at rest (empty v, a);
    from point 1 on every point starts 4 bytes past an 8-byte boundary (the count, then the
    positions aligned), so they are written as one record array."""
    buf = bytearray(b"\x00\x01\x00\x00")
    buf += struct.pack("<iI", 0, 0)
    for text in [""]:
        buf += struct.pack("<I", len(text) + 1) + text.encode() + b"\0"
    _align(buf, 4)
    buf += struct.pack("<I", len(names))
    for name in names:
        _align(buf, 4)
        buf += struct.pack("<I", len(name) + 1) + name.encode() + b"\0"
    _align(buf, 4)
    buf += struct.pack("<I", len(times))
    n = positions.shape[1]
    stamps = np.round(np.asarray(times, float) * 1e9).astype(np.int64)
    for k in range(min(1, len(times))):
        _align(buf, 4)
        buf += struct.pack("<I", n)
        _align(buf, 8)
        buf += positions[k].tobytes()
        buf += b"\0" * 12  # velocities, accelerations, effort: empty (aligned: 4 each)
        buf += struct.pack("<iI", *divmod(int(stamps[k]), 1_000_000_000))
    if len(times) > 1:
        assert (len(buf) - 4) % 8 == 4
        rows = np.zeros(len(times) - 1, np.dtype([("n", "<u4"), ("q", "<f8", (n,)),
                                                  ("empty", "V12"), ("sec", "<i4"),
                                                  ("nanosec", "<u4")]))
        rows["n"], rows["q"] = n, positions[1:]
        rows["sec"], rows["nanosec"] = np.divmod(stamps[1:], 1_000_000_000)
        buf += rows.tobytes()
    _align(buf, 4)
    return bytes(buf)


def test_the_encoder_is_cdr():
    names = ["a", "bcd"]
    positions = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    raw = encode(names, [0.0, 0.5, 1.25], positions)
    msg = deserialize_message(raw, JointTrajectory)
    assert list(msg.joint_names) == names
    assert [list(p.positions) for p in msg.points] == positions.tolist()
    assert [p.time_from_start.nanosec for p in msg.points] == [0, 500_000_000, 250_000_000]


def test_a_huge_trajectory_neither_stalls_the_loop_nor_is_lost(node_processes, probe):
    loop = start_loop(node_processes, probe, {"controller_type": "pd_gravity",
                                              "max_trajectory_points": POINTS})
    published = []  # [s] each command's source timestamp (system clock, at the controller)
    probe.node.create_subscription(
        Float64MultiArray, "/controller/commands",
        lambda m, info: published.append(info["source_timestamp"] * 1e-9), EVERY_MESSAGE)
    probe.wait_for(lambda: len(loop.commands) > 300, STARTUP_TIMEOUT, "the loop running")
    names = list(loop.states[0].name)
    target = loop.trajectory.sample(0.0)[0] + 0.05
    times = np.arange(POINTS) * 1e-3
    big = encode(names, times, np.tile(target, (POINTS, 1)))
    too_big = encode(names, np.arange(POINTS + 1) * 1e-3, np.tile(target, (POINTS + 1, 1)))
    negative = encode(names, [-0.5, 1.0], np.tile(target, (2, 1)))
    publisher = probe.node.create_publisher(JointTrajectory, "/controller/joint_trajectory",
                                            LATCHED)
    log = lambda: node_processes.log(loop.controller)  # noqa: E731

    def logged(text: str, timeout: float, what: str) -> None:
        try:
            probe.wait_for(lambda: text in log(), timeout, what)
        except AssertionError as exc:
            raise AssertionError(f"{exc}; controller log: {log()[-1500:]}") from None
    sent_at, sent_wall = time.monotonic(), time.time()
    publisher.publish(big)
    logged(f"trajectory accepted: {POINTS} points", 120.0, "the big trajectory accepted")
    accepted_at = time.monotonic()
    # The probe's own inboxes lag behind the loop after its 40 MB publish (its spin thread
    # shares the interpreter with it), so the swap is waited for, not assumed after a sleep.
    at_target = lambda r: np.allclose(r.position, target, atol=1e-12)  # noqa: E731
    probe.wait_for(lambda: any(map(at_target, list(loop.references)[-10:])), 60.0,
                   "the big trajectory followed")
    followed_at = time.monotonic()
    first = next(i for i, r in enumerate(list(loop.references)) if at_target(r))
    probe.wait_for(lambda: len(loop.references) > first + 100, 30.0, "the loop going on")
    window = np.array([t for t in published if t >= sent_wall])
    gaps = np.diff(window)
    gap, gap_at = float(np.max(gaps)), float(window[np.argmax(gaps)] - sent_wall)
    print(f"\n{POINTS} points ({len(big) / 1e6:.0f} MB): accepted {accepted_at - sent_at:.2f} s"
          f" after it was sent; {len(window)} commands meanwhile, the longest gap between "
          f"two {gap * 1e3:.1f} ms ({gap_at:.2f} s after it was sent); the probe saw it "
          f"followed {followed_at - accepted_at:.2f} s after it was accepted")
    assert gap < STATE_TIMEOUT
    assert all(map(at_target, list(loop.references)[first:]))  # swapped once, for good

    publisher.publish(too_big)
    logged(f"trajectory rejected: trajectory has {POINTS + 1} points, more than "
           f"max_trajectory_points {POINTS}; the previous one stays active", 120.0,
           "the oversized trajectory refused")
    publisher.publish(negative)
    logged("trajectory rejected: trajectory point 0 has a negative time_from_start (-0.5 s)",
           30.0, "the negative time refused")
    count = len(loop.references)
    probe.wait_for(lambda: len(loop.references) > count + 100, 30.0, "the loop going on")
    assert all(map(at_target, list(loop.references)[count:]))
    codes = [node_processes.stop(p) for p in loop.processes()]
    assert codes == [0, 0, 0]
