"""A full disk (a real tmpfs): the recorder ends the recording with one line, the other nodes
keep running to the end, bringup reports it, and the file is readable and replays to 1e-9 N m
up to the cut.

The disk is filled up by the test once the recorder says it has every node's parameters (a
recording without them cannot be replayed): before, a 512 KiB disk filled about a second
into the run, and a CI run once filled it before the controller's parameters had come."""

import errno
import os
import signal
import subprocess
import sys
import threading

import pytest
from torque_control_runs import offline_replay

from process_helpers import ROOT, wait_for

CONFIG = os.path.join(ROOT, "config", "sim.yaml")
DURATION = 6.0  # [s] sim time (the run records ~0.5 MB a second: 8 MiB do not fill by then)
NODES = ("controller", "plant", "trajectory")
RECORDED_FIRST = 512 * 1024  # [bytes] of the run on disk before it is filled (> 200 steps)


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_ends_the_recording_not_the_run(ros_domain, small_disk):
    path = str(small_disk / "run.mcap")
    proc = subprocess.Popen([sys.executable, "-m", "torque_control_ros.cli", "bringup",
                             "--config", CONFIG, "--duration", str(DURATION), "--output", path],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:  # filled once the recorder has every node's parameters and the run's first chunks
        wait_for(lambda: proc.poll() is not None or (
            os.path.exists(path) and os.path.getsize(path) > RECORDED_FIRST and all(
                any(f"parameters of /{node}:" in line for line in list(lines))
                for node in NODES)), 120, "every node's parameters and the first chunks on disk")
        filled = proc.poll() is None and fill(small_disk)
        proc.wait(timeout=300)
    finally:  # a failed test leaves no nodes behind: they would answer the next module's
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=120)
    reader.join(timeout=30)
    text = "".join(lines)
    assert filled is True, f"the run ended before the disk was filled:\n{text}"
    assert f"bringup: reached {DURATION:g} s of sim time" in text, text  # the run went on
    assert "bringup: the recording ended early: the disk was full" in text, text
    assert proc.returncode == 1, text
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


def fill(disk) -> bool:
    """Take every free byte of the disk: the recorder's next write fails. Unbuffered: a
    buffered file's close would write its rest again and raise (ENOSPC)."""
    try:
        with open(disk / "filler", "wb", buffering=0) as f:
            while True:
                f.write(b"\0" * 65536)
    except OSError as exc:
        return exc.errno == errno.ENOSPC
