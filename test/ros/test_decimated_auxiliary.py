"""The controller's auxiliary topics at `state_publish_period` k > 1: the command still goes
out for every state, the reference, tracking error and estimates every k-th one, and the
recording of such a bringup still replays exactly (`torque-control replay`) and reports
(`torque-control report`)."""

import os
import subprocess
import sys

import numpy as np
import yaml
from torque_control_runs import contract
from torque_control_runs.mcap_reader import McapRun

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "sim.yaml")
PERIOD = 10
CLI = [sys.executable, "-m", "torque_control_ros.cli"]


def test_decimated_auxiliary_topics_record_replay_and_report(ros_domain, tmp_path):
    with open(CONFIG) as f:
        config = yaml.safe_load(f)
    config["controller"]["ros__parameters"]["state_publish_period"] = PERIOD
    path = tmp_path / "decimated.yaml"
    path.write_text(yaml.safe_dump(config))
    run = tmp_path / "run.mcap"
    out = subprocess.run(CLI + ["bringup", "--config", str(path), "--duration", "1.5",
                                "--output", str(run)], capture_output=True, text=True,
                         cwd=ROOT, timeout=240)
    assert out.returncode == 0 and "bringup: reached 1.5 s of sim time" in out.stdout, \
        out.stdout + out.stderr

    recording = McapRun(str(run))
    commands = list(recording.topic(contract.COMMAND_TOPIC))
    references = [m.decode() for m in recording.topic(contract.REFERENCE_TOPIC)]
    answered = [contract.answered_state_ns(m.decode().layout) for m in commands]
    assert len(commands) >= 0.9 * 1500
    assert np.all(np.diff(answered) == 1_000_000)  # a command for every state
    stamps = np.array([contract.stamp_ns(r.header.stamp) for r in references])
    assert np.all(np.diff(stamps) == PERIOD * 1_000_000)  # a reference every k-th one
    assert set(stamps) <= set(answered)
    counts = recording.counts()
    assert counts[contract.ERROR_TOPIC] == counts[contract.REFERENCE_TOPIC]
    assert abs(counts[contract.ESTIMATES_TOPIC] - len(commands) / PERIOD) <= 2

    replay = subprocess.run(CLI + ["replay", str(run)], capture_output=True, text=True,
                            timeout=240)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    verdict = replay.stdout.strip().splitlines()[-1]
    assert verdict.startswith("replay: OK: max deviation"), replay.stdout
    assert float(verdict.split("max deviation ")[1].split()[0]) <= 1e-9
    assert "lost" not in replay.stdout and "unpaired" not in replay.stdout, replay.stdout

    report = subprocess.run(CLI + ["report", str(run), "--out", str(tmp_path / "report")],
                            capture_output=True, text=True, timeout=240)
    assert report.returncode == 0, report.stdout + report.stderr
    written = os.listdir(tmp_path / "report")
    assert any(name.endswith(".md") for name in written), written
    assert any(name.endswith(".png") for name in written), written
