"""Processes for the ROS benchmarks: the bare ping-pong, and RSS of a running process."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys


def executable(name: str) -> str:
    """The installed executable `name` (a node, `torque-control`) on PATH."""
    path = shutil.which(name)
    if path is None:
        raise RuntimeError(f"executable {name!r} not on PATH: source scripts/env.sh")
    return path


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env


def pingpong(executor: str, count: int, domain_id: int) -> dict:
    """Round trips per second of JointState -> Float64MultiArray between two processes."""
    env = ros_env(domain_id)
    module = [sys.executable, "-m", "torque_control_ros.bench.pingpong"]
    pong = subprocess.Popen(module + ["pong", "--executor", executor], env=env)
    try:
        out = subprocess.run(module + ["ping", "--executor", executor, "--count", str(count)],
                             env=env, capture_output=True, text=True, timeout=120, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])
    finally:
        stop(pong)


def stop(process: subprocess.Popen, timeout: float = 5.0) -> None:
    if process.poll() is None:
        process.send_signal(subprocess.signal.SIGINT)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def peak_rss_mib(pid: int) -> float:
    """VmHWM (peak resident set) of a live process, in MiB."""
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")
