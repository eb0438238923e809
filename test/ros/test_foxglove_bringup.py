"""A short `torque-control bringup` recording carries what Foxglove draws (test/
foxglove_checks.py): /robot_description from the plant, /tf_static and /tf (derived by the
recorder where tf2_msgs is missing, published by the plant where it is installed) matching
LinkTransforms at the recorded q, joint-named layouts, plain metadata, sim-time log times;
and it still replays exactly."""

import os
import subprocess
import sys

from torque_control_runs import offline_replay

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from foxglove_checks import check_recording  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_bringup_recording_carries_what_foxglove_draws(ros_domain, tmp_path):
    run = tmp_path / "run.mcap"
    out = subprocess.run([sys.executable, "-m", "torque_control_ros.cli", "bringup",
                          "--config", os.path.join(ROOT, "config", "sim.yaml"),
                          "--duration", "1.0", "--output", str(run)], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         timeout=180).stdout
    assert "bringup: reached 1 s of sim time" in out, out
    assert "no /tf derived" not in out, out
    counts = check_recording(str(run), min_steps=900, exact=False)
    assert counts["/robot_description"] == counts["/tf_static"] == 1
    result = offline_replay.replay(offline_replay.load(str(run)))
    assert len(result.t) >= 900 and result.deviation.max() <= 1e-9


def test_recorder_refuses_an_unknown_log_time_in_one_line(node_processes, tmp_path):
    recorder = node_processes.start("recorder", None, {"log_time": "wall",
                                                       "output": str(tmp_path / "x.mcap")})
    assert recorder.wait(timeout=60) == 2
    log = node_processes.log(recorder)
    assert "log_time: unknown 'wall'; use stamps or system" in log and "Traceback" not in log
