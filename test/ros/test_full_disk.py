"""A full disk (a real tmpfs of 512 KiB): the recorder ends the recording with one line, the
other nodes keep running to the end, bringup reports it, and the file is readable and
replays to 1e-9 N m up to the cut."""

import os
import subprocess
import sys

import pytest
from torque_control_runs import offline_replay

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

CONFIG = os.path.join(ROOT, "config", "sim.yaml")
DURATION = 3.0  # [s] sim time: the 512 KiB are full after about a second


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_ends_the_recording_not_the_run(ros_domain, small_disk):
    path = str(small_disk / "run.mcap")
    out = subprocess.run([sys.executable, "-m", "torque_control_ros.cli", "bringup",
                          "--config", CONFIG, "--duration", str(DURATION), "--output", path],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    text = out.stdout + out.stderr
    assert f"bringup: reached {DURATION:g} s of sim time" in text, text  # the run went on
    assert "bringup: the recording ended early: the disk was full" in text, text
    assert out.returncode == 1, text
    full = [line for line in text.splitlines() if "No space left on device" in line]
    assert len(full) == 1 and "the recording" in full[0], text  # one clear line
    assert "Traceback" not in text, text
    for node in ("controller", "trajectory", "plant"):
        assert f"bringup: {node} exited" not in text, text  # they ran to the end, exit 0
    recording = offline_replay.load(path)
    result = offline_replay.replay(recording, keep=False)
    assert recording.truncated
    assert recording.stats.steps > 200, recording.stats
    assert recording.stats.losses == [], recording.stats.losses[:3]
    assert max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
    replay = subprocess.run(["torque-control", "replay", path], capture_output=True, text=True,
                            timeout=120)
    assert replay.returncode == 0 and "file truncated" in replay.stdout, replay.stderr
