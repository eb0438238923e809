"""The machine's timer floor, the limit of the real-time section: a bare Python thread that
sleeps to 1 ms deadlines as the plant's step thread does (absolute deadlines, `time.sleep`),
at the plant's SCHED_FIFO priority where the OS allows, busy for about a plant step's work
after each wake-up. A wake-up later than the period minus that work is a step the plant
could not have finished before the next one was due, whatever its code. Measured in a child
process (the bench keeps its own scheduling). ROS-free.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

PERIOD = 1e-3  # [s] the plant's dt in the bench's real-time run
WORK = 300e-6  # [s] busy after each wake-up: about the plant's step (its thread's CPU a step)


def run(seconds: float, priority: int = 0, work: float = WORK) -> dict:
    """The floor measured for `seconds` in a child process (SCHED_FIFO `priority`, 0: normal
    scheduling): wake-up lateness and the share of periods woken too late to finish."""
    out = subprocess.run([sys.executable, "-m", __name__, str(seconds), str(priority),
                          str(work)], capture_output=True, text=True, timeout=seconds + 60,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(seconds: float, priority: int, work: float) -> dict:
    policy = "normal"
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            policy = f"SCHED_FIFO {priority}"
        except (OSError, AttributeError):
            policy = "normal (SCHED_FIFO refused)"
    n = max(1, int(seconds / PERIOD))
    late = np.empty(n)
    due = time.monotonic() + 0.01
    for k in range(n):
        delay = due - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
        woke = time.monotonic()
        late[k] = woke - due
        while time.monotonic() - woke < work:  # the step's work (busy, holding the GIL)
            pass
        # the next step; past it already, the schedule restarts at this one, as the plant's
        # does (`max_catch_up` 1): no burst of steps that are all late
        due += PERIOD
        if due < time.monotonic():
            due = woke + PERIOD
    us = late * 1e6
    return {"seconds": seconds, "policy": policy, "work_us": work * 1e6, "periods": n,
            "late_p50_us": float(np.percentile(us, 50)),
            "late_p99_us": float(np.percentile(us, 99)), "late_max_us": float(us.max()),
            "too_late_percent": float(100.0 * np.mean(late > PERIOD - work))}


if __name__ == "__main__":
    print(json.dumps(measure(float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]))))
