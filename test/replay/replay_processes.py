"""Processes for the ROS tests of test/replay: an isolated DDS domain per test session, local
discovery only, and every started process ended (by its pid) when the test is over.
(The fixtures are registered by test/replay/conftest.py.)"""

import os
import shutil
import subprocess
import sys

import pytest
from process_helpers import claim_ros_domain, kill_all, stop

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="session")
def ros_env():
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(claim_ros_domain(1 + os.getpid() % 200))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Processes:
    def __init__(self, env, log_dir):
        self.env = env
        self.log_dir = log_dir
        self.started = []

    def start(self, name: str, *args) -> subprocess.Popen:
        """Start an executable of the workspace (or a python script of test/replay)."""
        if name.endswith(".py"):
            cmd = [sys.executable, os.path.join(HERE, name), *args]
        else:
            exe = shutil.which(name, path=self.env["PATH"])
            assert exe, f"{name} not on PATH: run scripts/setup.sh and source scripts/env.sh"
            cmd = [exe, *args]
        log = open(os.path.join(self.log_dir, f"{os.path.basename(name)}.log"), "w")
        proc = subprocess.Popen(cmd, env=self.env, stdout=subprocess.PIPE, stderr=log,
                                text=True)
        self.started.append(proc)
        return proc

    stop = staticmethod(stop)

    def log(self, name: str) -> str:
        with open(os.path.join(self.log_dir, f"{name}.log")) as f:
            return f.read()

    def close(self) -> None:
        kill_all(self.started)


@pytest.fixture
def processes(ros_env, tmp_path):
    procs = Processes(ros_env, str(tmp_path))
    yield procs
    procs.close()
