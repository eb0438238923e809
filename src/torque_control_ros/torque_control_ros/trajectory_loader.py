"""Trajectories of any size off the control path, in a child process.

The child (its own rclpy context and DDS participant, node `<controller>_trajectory_intake`)
subscribes the trajectory topic raw, reads the bytes (`cdr_decode.trajectory_point_arrays`,
strided numpy), validates them (`trajectories.from_points`, the one validation; more than
`max_points` points are refused before the points are read) and hands the
`SampledTrajectory` over: pickled with its arrays out of band, written to one file in
/dev/shm that the parent maps (`np.memmap`, no copy) and unlinks at once. In the
controller's process a receiving thread only unpickles the small rest (the times as a
list) and keeps the result; the state callback swaps it in at a state boundary (`take`,
under a lock). The newest message wins: one read while another waits is replaced.

Why a process: measured on the loaded 2-core machine with a 1 ms heartbeat thread, rclpy
holds the interpreter lock while it takes a serialized message (68-244 ms for a 40 MB,
500k-point one: the loop's gap), and the 1-4 s of reading and validating in a worker thread
still made gaps of up to 366 ms under load (the worker preempted while it holds the lock).
"""

from __future__ import annotations

import collections
import copy
import multiprocessing
import os
import pickle
import tempfile
import threading
import time

import numpy as np
from rclpy.qos import ReliabilityPolicy
from torque_control.errors import TorqueControlError
from torque_control.trajectories import check_point_count, from_points
from torque_control_runs.cdr_decode import trajectory_point_arrays
from torque_control_runs.contract import NS

INTAKE_POLL = 0.1  # [s] the child looks for a stop (or its parent gone) this often
# [s] The child's start to its subscription: 0.3 s idle, > 1.5 s under load (it imports
# rclpy and makes its own DDS participant); past this, configure fails and says so.
SUBSCRIBE_TIMEOUT = 60.0
SUBSCRIPTIONS = 2  # the child's on the topic: transient local and volatile
SHARED_DIR = "/dev/shm" if os.path.isdir("/dev/shm") else None  # else the temp dir


def read(raw, joint_names, limits, max_points: int):
    """(SampledTrajectory in `joint_names` order, start stamp [ns]) of a JointTrajectory's
    CDR bytes; raises TorqueControlError with the reason."""
    try:
        stamp, names, times, q, v, a = trajectory_point_arrays(
            raw, lambda n: check_point_count(n, max_points))
    except TorqueControlError:
        raise  # the size limit (a ValueError too)
    except ValueError as exc:
        raise TorqueControlError(f"trajectory message is malformed ({exc})") from None
    trajectory = from_points(names, times, q, v, a, joint_names, limits, max_points)
    return trajectory, stamp[0] * NS + stamp[1]


def _hand_over(ready) -> tuple:
    """("accepted", pickle head, file, [(offset, size)]): the arrays' bytes in the file."""
    buffers = []
    head = pickle.dumps(ready, protocol=5, buffer_callback=buffers.append)
    fd, path = tempfile.mkstemp(prefix="trajectory_", suffix=".bin", dir=SHARED_DIR)
    spans, offset = [], 0
    with os.fdopen(fd, "wb") as f:
        for buffer in buffers:
            view = buffer.raw()
            f.write(view)
            spans.append((offset, view.nbytes))
            offset += view.nbytes
    return "accepted", head, path, spans


def _take_over(head: bytes, path: str, spans):
    """The parent's side of `_hand_over`: arrays mapped from the file (read only), which is
    unlinked at once (the mapping keeps the pages)."""
    try:
        mapped = np.memmap(path, mode="r") if spans and spans[-1][0] + spans[-1][1] else None
    finally:
        os.unlink(path)
    buffers = [mapped[o:o + n] if n else b"" for o, n in spans]
    return pickle.loads(head, buffers=buffers)


def _intake_main(topic: str, node_name: str, namespace: str, joint_names, limits,
                 max_points: int, conn, parent_pid: int) -> None:
    """The child: subscribe `topic` raw, read and validate each message, hand the result or
    the reason to the parent; end when the parent says stop, closes the pipe or is gone."""
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import DurabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import JointTrajectory

    from .node_runtime import LATCHED_QOS

    seen = collections.deque(maxlen=8)  # the samples last taken, by writer-side identity

    def on_raw(raw: bytes, info: dict) -> None:
        sample = (info["source_timestamp"], info["publication_sequence_number"])
        if sample in seen:  # a latched writer's sample reaches both subscriptions
            return
        seen.append(sample)
        try:
            conn.send(_hand_over(read(raw, joint_names, limits, max_points)))
        except TorqueControlError as exc:
            conn.send(("rejected", str(exc)))

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is the parent's to handle
    if hasattr(os, "sched_setscheduler"):  # a SCHED_FIFO parent's policy is inherited: the
        try:                               # seconds of reading must not take a core from it
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(0, range(os.cpu_count() or 1))
        except OSError:
            pass
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(node_name, namespace=namespace, start_parameter_services=False)
    # A transient-local reader takes a latched writer's message sent before it started (the
    # trajectory node's) but matches no volatile writer (`ros2 topic pub`'s, a
    # joint_trajectory_controller client's): one subscription of each.
    # (The volatile one says it where a writer matches neither: a best-effort one.)
    volatile = copy.copy(LATCHED_QOS)
    volatile.durability = DurabilityPolicy.VOLATILE
    node.create_subscription(JointTrajectory, topic, on_raw, LATCHED_QOS, raw=True,
                             event_callbacks=SubscriptionEventCallbacks(
                                 incompatible_qos=lambda event: None))
    every_writer = node.create_subscription(JointTrajectory, topic, on_raw, volatile, raw=True)
    conn.send(("subscribed",))  # the parent says ready only from here on (`wait_subscribed`)
    expected = None  # the writers the parent knows, to be matched before it says ready
    try:
        while os.getppid() == parent_pid:
            if conn.poll():
                what, *rest = conn.recv()
                if what != "expect":
                    break  # stop
                expected = rest[0]
            if expected is not None and every_writer.get_publisher_count() >= expected:
                conn.send(("matched",))
                expected = None
            rclpy.spin_once(node, timeout_sec=INTAKE_POLL if expected is None else 0.005)
    except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError, EOFError):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class TrajectoryLoader:
    """Takes `topic` in its child process; `take()` the newest valid trajectory."""

    def __init__(self, joint_names, limits, max_points: int, log_accepted, log_rejected,
                 topic: str, node_name: str, namespace: str = "/"):
        self._log_accepted, self._log_rejected = log_accepted, log_rejected
        self._lock = threading.Lock()
        self._ready = None               # (SampledTrajectory, start_ns), read and valid
        self._topic, self._node_name = topic, f"{node_name}_trajectory_intake"
        self._seen = set()  # "subscribed", "matched": the child's word (`wait_subscribed`)
        self._conn, child = multiprocessing.Pipe()
        context = multiprocessing.get_context("spawn")  # no forked copy of rclpy's threads
        self._process = context.Process(
            target=_intake_main, name=self._node_name, daemon=True,
            args=(topic, self._node_name, namespace, list(joint_names),
                  limits, max_points, child, os.getpid()))
        self._process.start()
        child.close()
        self._thread = threading.Thread(target=self._receive, name="trajectory_intake",
                                        daemon=True)
        self._thread.start()

    def wait_subscribed(self, graph, timeout: float = SUBSCRIBE_TIMEOUT) -> None:
        """Return once the child's subscriptions are in `graph`'s view (the parent node's)
        and have matched every reliable writer of the topic that view holds: a trajectory
        sent from then on is taken (a volatile writer's message sent before its reader
        matched is lost for good). Raises TorqueControlError if the child ends first or this
        takes over `timeout` s."""
        deadline = time.monotonic() + timeout

        def wait(done, what: str) -> None:
            while not done():
                if not self._process.is_alive():
                    raise TorqueControlError(f"the trajectory intake for {self._topic} ended "
                                             f"(exit code {self._process.exitcode}) before "
                                             f"it {what}")
                if time.monotonic() > deadline:
                    raise TorqueControlError(f"the trajectory intake for {self._topic} has "
                                             f"not {what} within {timeout:g} s")
                time.sleep(0.005)  # the graph changes by DDS discovery: polled

        wait(lambda: "subscribed" in self._seen and sum(
            info.node_name == self._node_name
            for info in graph.get_subscriptions_info_by_topic(self._topic)) >= SUBSCRIPTIONS,
            "subscribed")
        writers = sum(info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                      for info in graph.get_publishers_info_by_topic(self._topic))
        self._conn.send(("expect", writers))
        wait(lambda: "matched" in self._seen, f"matched the topic's {writers} writer(s)")

    def take(self):
        """The newest valid trajectory read since the last call, or None."""
        if self._ready is None:  # the common case: no lock
            return None
        with self._lock:
            ready, self._ready = self._ready, None
        return ready

    def _receive(self) -> None:
        while True:
            try:
                what, *rest = self._conn.recv()
            except (EOFError, OSError):
                return
            if what in ("subscribed", "matched"):
                self._seen.add(what)
                continue
            if what == "rejected":
                self._log_rejected(rest[0])
                continue
            try:
                ready = _take_over(*rest)
            except (OSError, ValueError, pickle.UnpicklingError) as exc:  # not a trajectory's
                self._log_rejected(f"trajectory hand-over failed ({exc})")
                continue
            with self._lock:
                self._ready = ready
            self._log_accepted(ready[0])

    def close(self) -> None:
        try:
            self._conn.send(("stop",))
        except OSError:
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=2.0)
        self._conn.close()
        self._thread.join(timeout=2.0)
