"""A Ray cluster of `nodes` nodes on loopback, 1 CPU each (the two-scales check of
docs/sweeps.md): `ray start --head` and `ray start --address` each with `--block`, in a
process group of its own, so that stopping it ends exactly these nodes' processes
(`ray stop` would end every Ray of the machine)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time

RAY = os.path.join(os.path.dirname(sys.executable), "ray")
START_DEADLINE = 300.0  # [s]: a generous bound on a busy machine, not a timed expectation


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node(*args) -> subprocess.Popen:
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_worker_niceness="0")
    return subprocess.Popen([RAY, "start", "--block", "--num-cpus", "1", *args], env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _stop(node: subprocess.Popen) -> None:
    if node.poll() is None:
        os.killpg(node.pid, signal.SIGTERM)
    try:
        node.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(node.pid, signal.SIGKILL)
        node.wait()


def _cpus(address: str) -> int:
    """The cluster's CPUs as `ray status` reports them (0 while it does not answer)."""
    probe = subprocess.run([RAY, "status", "--address", address], capture_output=True,
                           text=True, env=dict(os.environ))
    if probe.returncode != 0:
        return 0
    for line in probe.stdout.splitlines():
        words = line.split()
        if len(words) == 2 and words[1] == "CPU" and "/" in words[0]:
            return int(float(words[0].split("/")[1]))
    return 0


@contextlib.contextmanager
def local_cluster(nodes: int = 2):
    """Yields the head's address once all `nodes` have joined."""
    port = free_port()
    address = f"127.0.0.1:{port}"
    started = [_node("--head", "--port", str(port), "--include-dashboard", "false")]
    try:
        end = time.monotonic() + START_DEADLINE
        while _cpus(address) < 1:  # the event: the head answers
            _alive(started, end, "the head node")
        started += [_node("--address", address) for _ in range(nodes - 1)]
        while _cpus(address) < nodes:  # every node joined
            _alive(started, end, "a worker node")
        yield address
    finally:
        for node in reversed(started):
            _stop(node)


def _alive(started: list, end: float, what: str) -> None:
    if any(n.poll() is not None for n in started):
        raise RuntimeError(f"{what} exited at start")
    if time.monotonic() > end:
        raise RuntimeError(f"{what} did not come up within {START_DEADLINE:g} s")
