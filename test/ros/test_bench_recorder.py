"""The recorder section of `make bench` keeps working (its figures are measured there, not
judged here): the recorder node and the bare reader (its limit) each against the bench's
1 kHz publisher, real processes over this session's DDS domain."""

from torque_control_ros.bench import recording

SECONDS = 3.0
PER_STEP_TOPICS = 5  # state, command, reference, tracking error, estimates (+ 1 Hz diagnostics)


def test_the_recorder_and_its_limit_are_measured_on_the_same_stream(ros_domain):
    expected = PER_STEP_TOPICS * int(SECONDS * 1000) + int(SECONDS)
    rec = recording.recorder_run(int(ros_domain), SECONDS)
    assert rec["messages"] == expected and rec["recorder_exit_code"] == 0, rec
    assert rec["lost"] == 0 and not rec["truncated"], rec
    floor = recording.take_floor(int(ros_domain), SECONDS)
    assert floor["messages"] == expected, floor
    assert 0.0 < floor["cpu_us_per_message"] and 0.0 < rec["cpu_us_per_message"]
