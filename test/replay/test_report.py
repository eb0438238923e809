"""`torque-control report`: PNGs and a markdown summary from a recorded run."""

import os
import shutil
import subprocess

import numpy as np
from torque_control_runs import offline_replay

FIXTURES = os.path.join(os.path.dirname(__file__), "..", "fixtures")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_report_of_an_adaptive_run(tmp_path):
    run = os.path.join(FIXTURES, "passivity_adaptive.mcap")
    out = subprocess.run([shutil.which("torque-control"), "report", run, "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in ("tracking", "tracking_error", "torques", "parameter_estimates",
                 "law_signals", "loop_timing"):
        with open(tmp_path / f"{name}.png", "rb") as f:
            assert f.read(8) == PNG_MAGIC, name
    summary = (tmp_path / "summary.md").read_text()
    recording = offline_replay.load(run)
    e = np.array([s.reference[0] - s.q for s in recording.steps])
    rms = np.sqrt(np.mean(e ** 2, axis=0))
    for name, value in zip(recording.model.joint_names, rms):
        assert f"| {name} | {value:.3e} |" in summary  # the RMS column, per joint
    assert "time in saturation" in summary and "solver fallbacks" in summary
    assert "Replay check" in summary and "(OK at 1e-09 N m)" in summary
    assert str(tmp_path / "summary.md") in out.stdout
