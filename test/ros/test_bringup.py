"""`torque-control bringup`: runs the loop from config/sim.yaml for a sim-time duration and
records it, stops every node cleanly on Ctrl-C, and fails when a node dies."""

import os
import re
import signal
import subprocess
import sys

import numpy as np
import yaml
from torque_control_runs.mcap_reader import McapRun

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "sim.yaml")


def bringup(*args, **kw) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "torque_control_ros.cli", "bringup", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT, env=os.environ.copy(), **kw)


def started_pids(output: str) -> list[int]:
    line = next(x for x in output.splitlines() if x.startswith("bringup: started"))
    return [int(p) for p in re.findall(r"pid (\d+)", line)]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_runs_the_configured_loop_for_the_duration_and_records_it(ros_domain, tmp_path):
    run = tmp_path / "run.mcap"
    out, _ = bringup("--config", CONFIG, "--duration", "1.5", "--output", str(run)) \
        .communicate(timeout=180)
    assert "bringup: reached 1.5 s of sim time" in out, out
    assert re.search(r"bringup: t = +\d+\.\d+ s  \|e\| = ", out), out
    assert "Traceback" not in out, out
    assert not any(alive(p) for p in started_pids(out))
    recording = McapRun(str(run))
    stamps = np.unique([m.decode().header.stamp.sec * 10**9 + m.decode().header.stamp.nanosec
                        for m in recording.topic("/controller/reference")])
    # Every step from the one the recorder matched first (DDS discovery) to the end.
    assert stamps[-1] >= 1_490_000_000 and len(stamps) >= 0.9 * 1500, len(stamps)
    assert np.all(np.diff(stamps) == 1_000_000)
    assert recording.counts()["/controller/commands"] >= 0.9 * 1500


def test_ctrl_c_stops_every_node_cleanly(ros_domain):
    proc = bringup("--config", CONFIG, "--no-record")
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "|e| =" in line:  # the loop runs
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    assert "bringup: stopping" in out and "Traceback" not in out, out
    assert not any(alive(p) for p in started_pids(out))


def test_a_node_that_dies_makes_it_fail(ros_domain, tmp_path):
    with open(CONFIG) as f:
        config = yaml.safe_load(f)
    config["plant"]["ros__parameters"]["mode"] = "warp"
    broken = tmp_path / "broken.yaml"
    broken.write_text(yaml.safe_dump(config))
    proc = bringup("--config", str(broken), "--no-record")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2, out
    assert "plant exited at start with 2" in out, out  # at once, with its reason
    assert "mode: unknown 'warp'" in out, out
