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

import multiprocessing
import os
import pickle
import tempfile
import threading

import numpy as np
from torque_control.errors import TorqueControlError
from torque_control.trajectories import check_point_count, from_points
from torque_control_runs.cdr_decode import trajectory_point_arrays
from torque_control_runs.contract import NS

INTAKE_POLL = 0.1  # [s] the child looks for a stop (or its parent gone) this often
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
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import JointTrajectory

    from .node_runtime import LATCHED_QOS

    def on_raw(raw: bytes) -> None:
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
    node.create_subscription(JointTrajectory, topic, on_raw, LATCHED_QOS, raw=True)
    try:
        while not conn.poll() and os.getppid() == parent_pid:
            rclpy.spin_once(node, timeout_sec=INTAKE_POLL)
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
        self._conn, child = multiprocessing.Pipe()
        context = multiprocessing.get_context("spawn")  # no forked copy of rclpy's threads
        self._process = context.Process(
            target=_intake_main, name=f"{node_name}_trajectory_intake", daemon=True,
            args=(topic, f"{node_name}_trajectory_intake", namespace, list(joint_names),
                  limits, max_points, child, os.getpid()))
        self._process.start()
        child.close()
        self._thread = threading.Thread(target=self._receive, name="trajectory_intake",
                                        daemon=True)
        self._thread.start()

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
