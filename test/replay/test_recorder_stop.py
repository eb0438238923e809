"""A second SIGINT while the recorder stops (a terminal's Ctrl-C and launch's forwarded one, a
few ms apart; or a burst of them) cannot cut its drain or its close: the file is finalized
(summary and index), not truncated, and replays to 1e-9 N m."""

import os
import signal
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from process_helpers import ROOT, wait_for
from torque_control_runs import offline_replay
from torque_control_runs.contract import COMMAND_TOPIC
from torque_control_runs.mcap_reader import McapRun

CONFIG = os.path.join(ROOT, "config", "sim.yaml")
STEPS = 500  # commands recorded before the stop: half a second of the run


def commands_on_disk(path: str) -> int:
    """Commands, not states: the lockstep plant re-sends its first state every 0.05 s until
    the controller answers (26 re-sends once under load), and only answers are compared."""
    if not os.path.exists(path):
        return 0
    try:
        return sum(m.topic == COMMAND_TOPIC
                   for m in McapRun(path, stream=True).iter_messages())
    except Exception:  # noqa: BLE001 - a chunk being written: not yet
        return 0


@pytest.mark.parametrize("repeat", ["twice", "burst"])
def test_sigint_again_while_stopping_leaves_a_finalized_file_that_replays(processes,
                                                                          tmp_path, repeat):
    path = str(tmp_path / f"{repeat}.mcap")
    args = ("--ros-args", "--params-file", CONFIG)
    recorder = processes.start("recorder", *args, "-p", f"output:={path}")
    others = [processes.start(name, *args, "-p", "wait_for_recorder:=true")
              for name in ("controller", "trajectory", "plant")]
    wait_for(lambda: commands_on_disk(path) >= STEPS, 180, f"{STEPS} commands on disk")
    for proc in others + [recorder]:  # Ctrl-C in the terminal reaches every node
        proc.send_signal(signal.SIGINT)
    time.sleep(0.005)
    recorder.send_signal(signal.SIGINT)  # launch forwards it once more
    if repeat == "burst":  # and again, all through the drain and the close
        while recorder.poll() is None:
            recorder.send_signal(signal.SIGINT)
            time.sleep(0.005)
    assert recorder.wait(timeout=60) == 0, processes.log("recorder")
    assert "Traceback" not in processes.log("recorder")
    run = McapRun(path)
    assert not run.truncated
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == len(run.messages)
    result = offline_replay.replay(offline_replay.load(path), keep=False)
    assert result.compared >= STEPS
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
