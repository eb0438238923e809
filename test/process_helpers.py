"""What the test suites share for waiting and for the processes they start (imported by
test/conftest.py and test/replay/replay_processes.py; test/ is on sys.path via conftest)."""

from __future__ import annotations

import signal
import subprocess
import time

POLL = 0.02  # [s] between two looks at a predicate


def wait_for(predicate, timeout: float, what: str):
    """Poll until `predicate()` is truthy (returned) or fail after `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(POLL)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> int:
    """Send `sig` (unless it has ended) and return its exit code."""
    if proc.poll() is None:
        proc.send_signal(sig)
    return proc.wait(timeout=timeout)


def kill_all(procs) -> None:
    """End every process still running (by its own pid), and reap it."""
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
