"""Recordings whose auxiliary topics (reference, tracking error, estimates) come only every
Nth step (the controller's `state_publish_period`): replay and report pair each command
with its state all the same; the steps are those of the commands."""

import os
import shutil
import subprocess

import numpy as np
import pytest
from torque_control_runs import offline_replay, run_info, synthetic
from torque_control_runs.contract import ERROR_TOPIC, ESTIMATES_TOPIC, REFERENCE_TOPIC
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter

FIXTURES = os.path.join(os.path.dirname(__file__), "..", "fixtures")
AUXILIARY = (REFERENCE_TOPIC, ERROR_TOPIC, ESTIMATES_TOPIC)
EVERY = 10


def decimated_copy(src: str, dst: str, every: int) -> int:
    """The fixture with its auxiliary topics kept every `every`-th step only, numbered as
    their publishers would number them then (1, 2, ...), and `state_publish_period` in the
    controller's parameters; returns the number of commands."""
    run = McapRun(src)
    name = run_info.PARAMETERS + "controller"
    numbers, commands = {}, 0
    with McapRunWriter(dst) as w:
        for record, data in run.metadata.items():
            if record == name:
                values, stamp = run_info.read_parameters(data)
                data = run_info.parameters_record(dict(values, state_publish_period=every),
                                                  stamp)
            if record != "rosbag2":
                w.add_metadata(record, data)
        for topic, msg_type in run.types.items():
            w.add_topic(topic, msg_type)
        first = {}
        for m in run.messages:
            sequence = m.sequence
            if m.topic in AUXILIARY:
                step = m.sequence - first.setdefault(m.topic, m.sequence)
                if step % every:
                    continue
                sequence = numbers[m.topic] = numbers.get(m.topic, 0) + 1
            commands += m.topic == "/controller/commands"
            w.write_cdr(m.topic, m.data, m.log_time_ns, m.publish_time_ns, sequence)
    return commands


@pytest.mark.parametrize("law", ["passivity_adaptive", "computed_torque"])
def test_a_decimated_fixture_replays_every_command(tmp_path, law):
    path = str(tmp_path / f"{law}_every_{EVERY}.mcap")
    commands = decimated_copy(os.path.join(FIXTURES, f"{law}.mcap"), path, EVERY)
    counts = McapRun(path).counts()
    assert counts[REFERENCE_TOPIC] == -(-commands // EVERY)
    recording = offline_replay.load(path)
    assert recording.aux_period == EVERY
    result = offline_replay.replay(recording, keep=False)
    assert result.compared == commands  # every command paired with its state and compared
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
    assert recording.stats.losses == [] and recording.stats.holes == 0
    with_reference = [s for s in recording.steps if s.reference is not None]
    assert len(with_reference) == counts[REFERENCE_TOPIC]


def test_the_report_of_a_decimated_run(tmp_path):
    path = str(tmp_path / "decimated.mcap")
    decimated_copy(os.path.join(FIXTURES, "passivity_adaptive.mcap"), path, EVERY)
    out = subprocess.run([shutil.which("torque-control"), "report", path, "--out",
                          str(tmp_path / "report")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    summary = (tmp_path / "report" / "summary.md").read_text()
    assert "(OK at 1e-09 N m)" in summary
    assert (tmp_path / "report" / "parameter_estimates.png").is_file()


def test_a_synthetic_run_with_decimated_topics_replays(tmp_path):
    """The ROS-free long-run writer with the node's command labels, every EVERY-th step."""
    path = str(tmp_path / "synthetic.mcap")
    steps = synthetic.write(path, 2.0, "passivity_adaptive", EVERY)
    out = subprocess.run([shutil.which("torque-control"), "replay", path],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"replay: {steps} steps" in out.stdout and "replay: OK" in out.stdout
