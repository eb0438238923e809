"""What the test suites share for waiting and for the processes they start (imported by
test/conftest.py and test/replay/replay_processes.py; test/ is on sys.path via conftest)."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import tempfile
import time

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
INSTALL_LIB = os.path.join(ROOT, "install", "torque_control_ros", "lib", "torque_control_ros")
POLL = 0.02  # [s] between two looks at a predicate
DOMAINS = range(1, 201)  # ROS_DOMAIN_IDs the test sessions of this machine share out
_claimed = []  # lock files held for this process's lifetime


def claim_ros_domain(preferred: int) -> int:
    """A ROS_DOMAIN_ID no other test session on this machine holds: an exclusive lock on a
    file per domain, held until this process ends (pid-derived ids collide now and then
    when several suites run at once, and a shared domain mixes their messages)."""
    start = DOMAINS.index(preferred) if preferred in DOMAINS else 0
    for k in range(len(DOMAINS)):
        domain = DOMAINS[(start + k) % len(DOMAINS)]
        path = os.path.join(tempfile.gettempdir(), f"torque_control_ros_domain_{domain}.lock")
        f = open(path, "a")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _claimed.append(f)
        return domain
    raise RuntimeError(f"every ROS_DOMAIN_ID in {DOMAINS} is held by another test session")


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


def children(pid: int) -> list[int]:
    """The live processes whose parent is `pid` (from /proc)."""
    found = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if fields[1] == str(pid) and fields[0] != "Z":  # fields: state, ppid, ...
            found.append(int(entry))
    return found


def end_leftovers(timeout: float = 30.0) -> list[int]:
    """SIGINT every child of this process still running (a bringup a failed test left: its
    nodes would answer the next module's), then SIGKILL after `timeout`; returns their pids."""
    left = children(os.getpid())
    for pid in left:
        os.kill(pid, signal.SIGINT)
    deadline = time.monotonic() + timeout
    for pid in left:
        while time.monotonic() < deadline and _running(pid):
            time.sleep(POLL)
        if _running(pid):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
    return left


def _running(pid: int) -> bool:
    try:  # reaps it if it has ended (it is this process's child)
        return os.waitpid(pid, os.WNOHANG) == (0, 0)
    except ChildProcessError:
        return False


class NodeProcesses:
    """Executables of lib/torque_control_ros started with a params file; logs in `log_dir`."""

    def __init__(self, log_dir: str):
        self.log_dir = log_dir
        self.started: list[subprocess.Popen] = []

    def start(self, executable: str, node_name: str | None = None, params: dict | None = None,
              *args: str) -> subprocess.Popen:
        """`executable` with `params` for node `node_name` (default: the executable's name)."""
        name = node_name or executable
        tag = f"{name}-{len(self.started)}"
        cmd = [os.path.join(INSTALL_LIB, executable), *args]
        if params is not None:
            path = os.path.join(self.log_dir, f"{tag}.yaml")
            with open(path, "w") as f:
                yaml.safe_dump({name: {"ros__parameters": params}}, f)
            cmd += ["--ros-args", "--params-file", path]
        log = open(os.path.join(self.log_dir, f"{tag}.log"), "w")
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())
        proc.log_path = log.name
        self.started.append(proc)
        return proc

    stop = staticmethod(stop)

    @staticmethod
    def log(proc: subprocess.Popen) -> str:
        with open(proc.log_path) as f:
            return f.read()

    def close(self) -> None:
        kill_all(self.started)
