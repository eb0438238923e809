"""A recording across a new state clock (a plant paused past max_stamp_jump): the controller
refused the first candidates of the new clock and answered from the 5th on (its recovery,
torque_control.state_guard); the replay answers the same states, on the same time base."""

import pytest
from torque_control.state_guard import RECOVERY_STATES
from torque_control_runs import offline_replay, synthetic
from torque_control_runs.contract import COMMAND_TOPIC, STATE_TOPIC
from torque_control_runs.mcap_reader import McapRun


@pytest.mark.parametrize("law", ["pd_gravity", "passivity_adaptive"])
def test_a_run_across_a_forward_clock_jump_replays_exactly(tmp_path, law):
    path = str(tmp_path / "jump.mcap")
    steps = synthetic.write(path, 2.0, law, 1, clock_jump=(1000, 5.0))
    counts = McapRun(path).counts()
    assert counts[STATE_TOPIC] == steps
    assert counts[COMMAND_TOPIC] == steps - (RECOVERY_STATES - 1)  # the refused candidates
    result = offline_replay.replay(offline_replay.load(path), keep=False)
    ok, line = result.verdict(1e-9)
    assert ok, line
    assert [s.steps for s in result.segments] == [steps - (RECOVERY_STATES - 1)]  # no gap


def test_a_run_across_a_clock_that_goes_back_is_refused_in_one_line(tmp_path):
    """A plant restarted at an earlier sim time: the controller answers it (a new clock),
    but the replay pairs commands with states by their stamps on one clock; it says so
    instead of comparing against wrongly paired states."""
    import shutil
    import subprocess

    path = str(tmp_path / "back.mcap")
    synthetic.write(path, 2.0, "pd_gravity", 1, clock_jump=(1000, -0.8))
    out = subprocess.run([shutil.which("torque-control"), "replay", path],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "the state clock goes back at command" in lines[0], lines
