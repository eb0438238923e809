"""Golden fixtures (test/fixtures, `make fixtures`): every law replays to 1e-9 N m, and the
replay command fails readably when the controller no longer produces the recorded torques."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from torque_control.laws import law_names
from torque_control_runs import offline_replay, run_info
from torque_control_runs.mcap_reader import McapRun
from torque_control_runs.mcap_writer import McapRunWriter

FIXTURES = os.path.join(os.path.dirname(__file__), "..", "fixtures")
MAX_FIXTURE_BYTES = 2_000_000


def fixture(law: str) -> str:
    return os.path.join(FIXTURES, f"{law}.mcap")


def torque_control(*args):
    exe = shutil.which("torque-control")
    assert exe, "torque-control is not on PATH (source scripts/env.sh after scripts/setup.sh)"
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("law", law_names())
def test_every_law_has_a_small_fixture_that_replays_exactly(law):
    path = fixture(law)
    assert os.path.isfile(path), f"no fixture for {law}: run `make fixtures`"
    assert os.path.getsize(path) < MAX_FIXTURE_BYTES
    recording = offline_replay.load(path)
    assert recording.parameters["controller_type"] == law
    assert len(recording.steps) >= 1000  # over a second at 1 kHz
    result = offline_replay.replay(recording)
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE, (
        f"{law}: replay deviates by {np.max(result.deviation):.3e} N m")
    assert np.max(result.reference_deviation) < 1e-12  # same trajectory sampling


def _copy_with_parameters(src: str, dst: str, changes: dict, keep=lambda k, m: True) -> None:
    """The same recording, but its controller parameter record says `changes` (and only the
    messages `keep(index, message)` accepts)."""
    run = McapRun(src)
    name = run_info.PARAMETERS + "controller"
    with McapRunWriter(dst) as w:
        for record, data in run.metadata.items():
            if record == name:
                values, stamp = run_info.read_parameters(data)
                data = run_info.parameters_record(dict(values, **changes), stamp)
            if record != "rosbag2":
                w.add_metadata(record, data)
        for topic, msg_type in run.types.items():
            w.add_topic(topic, msg_type)
        for k, m in enumerate(run.messages):
            if keep(k, m):  # the publisher's numbering kept: a dropped one is a lost one
                w.write_cdr(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)


def test_replay_command_passes_on_a_fixture():
    out = torque_control("replay", fixture("computed_torque"))
    assert out.returncode == 0, out.stderr
    assert "replay: OK" in out.stdout
    for name in offline_replay.load(fixture("computed_torque")).model.joint_names:
        assert name in out.stdout  # the per-joint table


def test_a_changed_gain_makes_the_replay_fail_readably(tmp_path):
    recording = offline_replay.load(fixture("computed_torque"))
    kp = np.broadcast_to(recording.parameters["computed_torque.kp"], (recording.model.n,))
    changed = str(tmp_path / "changed_gain.mcap")
    _copy_with_parameters(fixture("computed_torque"), changed,
                          {"computed_torque.kp": (1.01 * np.asarray(kp)).tolist()})
    out = torque_control("replay", changed)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "MISMATCH" in out.stderr and "tolerance 1e-09 N m" in out.stderr
    assert any(name in out.stderr for name in recording.model.joint_names)


def test_states_lost_by_the_recorder_are_rebuilt_from_the_tracking_error(tmp_path):
    lossy = str(tmp_path / "lossy.mcap")
    _copy_with_parameters(fixture("passivity_adaptive"), lossy, {},
                          lambda k, m: not (m.topic == "/joint_states" and 200 <= k < 600))
    recording = offline_replay.load(lossy)
    assert recording.reconstructed > 50
    assert np.max(offline_replay.replay(recording).deviation) <= 1e-9
    out = torque_control("replay", lossy)
    assert out.returncode == 0 and "rebuilt from the tracking error" in out.stdout


def test_lost_commands_are_located_and_the_rest_still_replays(tmp_path):
    lossy = str(tmp_path / "lost_command.mcap")
    _copy_with_parameters(fixture("passivity_adaptive"), lossy, {},
                          lambda k, m: not (m.topic == "/controller/commands" and k % 97 == 0))
    recording = offline_replay.load(lossy)
    result = offline_replay.replay(recording)
    lost = [loss for loss in recording.stats.losses if loss.topic == "/controller/commands"]
    assert len(lost) == 1500 - McapRun(lossy).counts()["/controller/commands"] > 10
    # each step is still computed from its state (the estimate stays exact), only not compared
    assert result.uncompared == len(lost) and len(result.segments) == 1
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
    out = torque_control("replay", lossy)
    assert out.returncode == 0, out.stderr
    assert f"lost: /controller/commands #{lost[0].sequence} (t = " in out.stderr


def _drop(topics, first: int, last: int):
    """keep(): drop the messages of `topics` whose sequence is in [first, last]."""
    return lambda k, m: not (m.topic in topics and first <= m.sequence <= last)


GAP = ("/joint_states", "/controller/tracking_error")


def test_a_gap_is_located_and_the_rest_replays_from_the_recorded_estimate(tmp_path):
    """Steps without any state: the adaptive law restarts from the recorded estimate."""
    lossy = str(tmp_path / "gap.mcap")
    _copy_with_parameters(fixture("passivity_adaptive"), lossy, {}, _drop(GAP, 300, 309))
    recording = offline_replay.load(lossy)
    result = offline_replay.replay(recording)
    assert recording.stats.holes == 10
    holes = [loss for loss in recording.stats.losses if loss.topic == "/joint_states"]
    assert [h.sequence for h in holes] == list(range(300, 310))
    assert abs(holes[0].t - 0.300) < 1e-9  # the step's stamp, from its reference
    assert [(s.exact, s.why) for s in result.segments] == [
        (True, "from the start"), (True, "restarted from the recorded estimate")]
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
    out = torque_control("replay", lossy)
    assert out.returncode == 0, out.stderr
    assert "10 steps without any recorded state, the first at t = 0.300 s" in out.stderr


def test_a_gap_that_cannot_be_restarted_exactly_is_reported(tmp_path):
    lossy = str(tmp_path / "gap_no_estimate.mcap")
    gap, no_estimate = _drop(GAP, 300, 310), _drop(("/controller/parameter_estimates",), 300,
                                                   311)  # nor at the step after the gap
    _copy_with_parameters(fixture("passivity_adaptive"), lossy, {},
                          lambda k, m: gap(k, m) and no_estimate(k, m))
    result = offline_replay.replay(offline_replay.load(lossy))
    second = result.segments[1]
    assert not second.exact and second.why == "no recorded estimate at the restart"
    assert second.deviation > 0  # the estimate missed 11 updates
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE  # the exact part
    out = torque_control("replay", lossy)
    assert "NOT EXACT, no recorded estimate at the restart" in out.stderr, out.stderr


def test_a_trailing_unpaired_command_is_reported_not_refused(tmp_path):
    """The stop: the last state answered, its reference not recorded."""
    cut = str(tmp_path / "trailing.mcap")
    _copy_with_parameters(fixture("pd_gravity"), cut, {},
                          _drop(("/controller/reference", "/controller/tracking_error"),
                                1499, 1499))
    recording = offline_replay.load(cut)
    result = offline_replay.replay(recording)
    assert recording.stats.trailing == 1 and recording.stats.losses == []
    assert result.compared == 1500  # its state is recorded: replayed and compared
    out = torque_control("replay", cut)
    assert out.returncode == 0 and "1 trailing unpaired command(s)" in out.stdout, out.stderr


def test_a_trajectory_recorded_late_still_replays(tmp_path):
    """The latched trajectory may reach the recorder after the controller's first commands
    (even after the last one): it reached the controller before them."""
    late = str(tmp_path / "late_trajectory.mcap")
    _copy_with_parameters(fixture("computed_torque"), late, {},
                          lambda k, m: m.topic != "/controller/joint_trajectory")
    run = McapRun(fixture("computed_torque"))
    with McapRunWriter(late + ".2") as w:  # the same, with the trajectory written last
        for record, data in McapRun(late).metadata.items():
            if record != "rosbag2":
                w.add_metadata(record, data)
        for topic, msg_type in run.types.items():
            w.add_topic(topic, msg_type)
        for m in McapRun(late).messages + run.topic("/controller/joint_trajectory"):
            w.write_cdr(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    result = offline_replay.replay(offline_replay.load(late + ".2"))
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE


def test_what_if_reports_the_torque_difference_and_succeeds():
    out = torque_control("replay", fixture("computed_torque"), "--controller", "pd_gravity",
                         "--set", "kp=10")
    assert out.returncode == 0, out.stderr
    assert "what-if" in out.stdout and "pd_gravity.kp=10" in out.stdout
    rows = [line for line in out.stdout.splitlines() if line.startswith("| lbr_iiwa")]
    assert len(rows) == 7 and any(float(r.split("|")[2]) > 1e-3 for r in rows)


def test_a_gain_the_sampled_loop_cannot_hold_is_refused_as_the_node_refuses_it():
    # kp = 100 N m/rad on the iiwa wrist (0.9e-3 kg m^2) with kv = 0.04: zeta 0.07, below the
    # omega T / 4 = 0.08 that the held torque needs at 1 kHz (gain_limits).
    out = torque_control("replay", fixture("computed_torque"), "--controller", "pd_gravity",
                         "--set", "kp=100")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "pd_gravity.kp/kv: joint 7 would make the loop at T = 0.001 s unstable" in out.stderr


def test_unknown_gain_is_a_one_line_error():
    out = torque_control("replay", fixture("computed_torque"), "--set", "nope=1")
    assert out.returncode == 2
    assert "no gain 'nope'" in out.stderr and "Traceback" not in out.stderr


def test_regenerated_fixture_equals_the_committed_one(tmp_path):
    """`make fixtures` is deterministic and names no path of the machine that ran it (the
    URDF's meshes by package:// URI), so it is byte-identical in any checkout; and the
    committed fixture is up to date with the code (else: run `make fixtures`, review,
    commit)."""
    sys.path.insert(0, FIXTURES)
    import regenerate

    fresh = regenerate.regenerate("pd_gravity", str(tmp_path))
    checkout = os.path.dirname(os.path.dirname(os.path.abspath(FIXTURES)))
    here = [os.path.abspath(p).encode() for p in (checkout, sys.prefix, str(tmp_path))]
    with open(fresh, "rb") as f:
        reader = make_reader(f)
        texts = [v.encode() for m in reader.iter_metadata() for v in m.metadata.values()]
        texts += [message.data for _, _, message in reader.iter_messages()]
    assert not [p for p in here for text in texts if p in text]
    with open(fresh, "rb") as a, open(fixture("pd_gravity"), "rb") as b:
        assert a.read() == b.read(), "test/fixtures is stale: run `make fixtures`"


def test_a_hole_after_skipped_states_is_located_not_refused(tmp_path):
    """Realtime: the controller skips states it was too late for, so answered stamps are
    1-3 periods apart. A step whose reference and state were both lost gets a guessed stamp;
    it must not overtake the next known one (a 60 s real-time run stopped there: "the state
    clock goes back")."""
    lossy = str(tmp_path / "skips_and_hole.mcap")
    skipped = _drop(("/joint_states", "/controller/commands", "/controller/reference",
                     "/controller/tracking_error", "/controller/parameter_estimates"), 1, 2)
    hole = _drop(("/joint_states", "/controller/reference", "/controller/tracking_error"),
                 300, 300)  # its command is recorded
    # (a law without state: steps 1 and 2 were computed in the fixture, not in this file)
    _copy_with_parameters(fixture("pd_gravity"), lossy, {},
                          lambda k, m: skipped(k, m) and hole(k, m))
    recording = offline_replay.load(lossy)
    result = offline_replay.replay(recording)  # (stamps read while it replays)
    holes = [loss for loss in recording.stats.losses if loss.topic == "/joint_states"]
    assert [h.sequence for h in holes] == [300]
    assert np.max(result.deviation) <= offline_replay.DEFAULT_TOLERANCE
