"""The recorder node over real DDS: every message at 1 kHz on all default topics, a finalized
file on SIGINT / SIGTERM, readable chunks after SIGKILL."""

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from process_helpers import wait_for
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from torque_control_runs.mcap_reader import McapRun

STEPS = 2000  # 2 s at 1 kHz, 5 topics per step: 10 000 messages + diagnostics


def record_burst(processes, path, steps: int, stop_signal, stall: float = 0.0):
    """Record a burst; with `stall` the recorder is stopped (SIGSTOP) for that long [s] in
    the middle of it, like a recorder starved on a busy machine."""
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={path}")
    publisher = processes.start("burst_publisher.py", str(steps))
    if stall:
        wait_for(lambda: messages_so_far(path), 60, "the first chunk on disk")
        recorder.send_signal(signal.SIGSTOP)
        time.sleep(stall)
        recorder.send_signal(signal.SIGCONT)
    out, _ = publisher.communicate(timeout=120)
    assert publisher.returncode == 0, processes.log("burst_publisher.py")
    published = {line.split()[1]: int(line.split()[2]) for line in out.splitlines()
                 if line.startswith("published ")}
    assert published["/joint_states"] == steps
    code = processes.stop(recorder, stop_signal)
    return published, code


def messages_so_far(path) -> list:
    """The messages of a file being written; none before its header is (the file is
    created empty an instant before the writer's first write)."""
    try:
        return McapRun(path).messages if os.path.exists(path) else []
    except McapError:
        return []


def stamps_ns(messages):
    return np.array([m.decode().header.stamp.sec * 10**9 + m.decode().header.stamp.nanosec
                     for m in messages])


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM])
def test_every_message_is_recorded_and_the_file_finalized(processes, tmp_path, stop_signal):
    path = tmp_path / "run.mcap"
    published, code = record_burst(processes, str(path), STEPS, stop_signal)
    assert code == 0, processes.log("recorder")
    run = McapRun(str(path))
    assert not run.truncated
    counts = run.counts()
    for topic, n in published.items():
        assert counts.get(topic) == n, f"{topic}: published {n}, recorded {counts.get(topic)}"
    stamps = stamps_ns(run.topic("/joint_states"))
    assert np.array_equal(stamps, np.arange(STEPS) * 1_000_000)  # none lost, none reordered
    offered = yaml.safe_load(run.qos["/joint_states"])  # what the graph tells, as rosbag2 has it
    assert [(q["reliability"], q["durability"]) for q in offered] == [("reliable", "volatile")]
    with open(path, "rb") as f:  # summary and index written
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == sum(published.values())
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([Path(path)], default_typestore=typestore) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == published


def test_a_stalled_recorder_catches_up_without_loss(processes, tmp_path):
    path = tmp_path / "stalled.mcap"
    published, code = record_burst(processes, str(path), 4000, signal.SIGINT, stall=0.3)
    assert code == 0
    counts = McapRun(str(path)).counts()
    assert all(counts.get(t) == n for t, n in published.items()), (published, counts)


def test_a_killed_recorder_leaves_its_written_chunks_readable(processes, tmp_path):
    path = tmp_path / "killed.mcap"
    published, code = record_burst(processes, str(path), STEPS, signal.SIGKILL)
    assert code == -signal.SIGKILL
    run = McapRun(str(path))
    assert run.truncated
    stamps = stamps_ns(run.topic("/joint_states"))
    assert len(stamps) > STEPS // 2  # at most the last, unfinished chunk is gone
    assert np.array_equal(stamps, np.arange(len(stamps)) * 1_000_000)
    with open(path, "rb") as f:  # the mcap library's stream mode reads them as well
        topics = []
        try:
            for _, channel, _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                topics.append(channel.topic)
        except Exception:  # EndOfFile at the cut
            pass
    assert topics.count("/joint_states") == len(stamps)


def test_recorder_starts_and_stops_without_publishers(processes, tmp_path):
    path = tmp_path / "empty.mcap"
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={path}")
    wait_for(lambda: "recording" in processes.log("recorder"), 30, "the recorder to start")
    assert processes.stop(recorder) == 0
    run = McapRun(str(path))
    assert not run.truncated and run.messages == []
    assert "torque_control.versions" in run.metadata


def test_records_with_only_the_workspace_install_on_ament_prefix_path(processes, tmp_path):
    """As `source install/setup.bash` leaves it without scripts/env.sh: the PyPI ROS wheels'
    .msg files are under the interpreter's prefix (sys.prefix/share), not on the path."""
    root = Path(__file__).resolve().parents[2] / "install"
    processes.env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        str(p) for p in sorted(root.iterdir()) if p.is_dir() and (p / "share").is_dir())
    assert ".venv" not in processes.env["AMENT_PREFIX_PATH"]
    path = tmp_path / "plain_colcon.mcap"
    published, code = record_burst(processes, str(path), 200, signal.SIGINT)
    assert code == 0, processes.log("recorder")
    counts = McapRun(str(path)).counts()
    assert all(counts.get(t) == n for t, n in published.items()), (published, counts)


def test_a_type_without_definition_fails_at_start_in_one_line(processes, tmp_path):
    recorder = processes.start("recorder", "--ros-args", "-p", f"output:={tmp_path}/x.mcap",
                               "-p", "topics:=['/x:std_msgs/msg/NoSuchType']")
    assert recorder.wait(timeout=60) == 2
    lines = [line for line in processes.log("recorder").splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    assert "std_msgs/msg/NoSuchType" in lines[0] and "share" in lines[0], lines
