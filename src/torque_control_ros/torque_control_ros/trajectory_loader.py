"""Trajectories of any size off the control path: the controller's trajectory subscription
takes the serialized message (raw: no per-point Python objects in the executor), a worker
thread reads it (`cdr_decode.trajectory_point_arrays`, strided numpy) and validates it
(`trajectories.from_points`, the one validation), and the state callback swaps the result in
at a state boundary (`take`, under a lock). More than `max_points` points are refused before
the points are read. The newest message wins: one still waiting when another comes is
replaced."""

from __future__ import annotations

import threading

from torque_control.errors import TorqueControlError
from torque_control.trajectories import check_point_count, from_points
from torque_control_runs.cdr_decode import trajectory_point_arrays
from torque_control_runs.contract import NS


class TrajectoryLoader:
    def __init__(self, joint_names, limits, max_points: int, log_accepted, log_rejected):
        self.joint_names, self.limits, self.max_points = list(joint_names), limits, max_points
        self._log_accepted, self._log_rejected = log_accepted, log_rejected
        self._lock = threading.Condition()
        self._raw: bytes | None = None   # waiting to be read
        self._ready = None               # (SampledTrajectory, start_ns), read and valid
        self._stop = False
        self._thread = threading.Thread(target=self._work, name="trajectory_loader",
                                        daemon=True)
        self._thread.start()

    def submit(self, raw: bytes) -> None:
        with self._lock:
            self._raw = raw
            self._lock.notify()

    def take(self):
        """The newest valid trajectory read since the last call, or None."""
        if self._ready is None:  # the common case: no lock
            return None
        with self._lock:
            ready, self._ready = self._ready, None
        return ready

    def close(self) -> None:
        with self._lock:
            self._stop = True
            self._lock.notify()
        self._thread.join(timeout=5.0)

    def read(self, raw: bytes):
        """(SampledTrajectory in the model's joint order, start stamp [ns]); raises
        TorqueControlError with the reason."""
        try:
            stamp, names, times, q, v, a = trajectory_point_arrays(
                raw, lambda n: check_point_count(n, self.max_points))
        except TorqueControlError:
            raise  # the size limit (a ValueError too)
        except ValueError as exc:
            raise TorqueControlError(f"trajectory message is malformed ({exc})") from None
        trajectory = from_points(names, times, q, v, a, self.joint_names, self.limits,
                                 self.max_points)
        return trajectory, stamp[0] * NS + stamp[1]

    def _work(self) -> None:
        while True:
            with self._lock:
                while self._raw is None and not self._stop:
                    self._lock.wait()
                if self._stop:
                    return
                raw, self._raw = self._raw, None
            try:
                ready = self.read(raw)
            except TorqueControlError as exc:
                self._log_rejected(str(exc))
                continue
            with self._lock:
                self._ready = ready
            self._log_accepted(ready[0])
