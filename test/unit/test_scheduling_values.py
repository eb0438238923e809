"""The nodes' scheduling parameters as read before rclpy.init (`scheduling.given`,
`parse_cpus`), and the plant's schedule figures (`plant_status`): lateness percentiles and
deadline misses from known step times."""

import numpy as np
import pytest
import yaml
from torque_control.errors import TorqueControlError
from torque_control_ros import plant_status, scheduling


def test_cpu_lists_as_taskset_takes_them():
    assert scheduling.parse_cpus("") == set()
    assert scheduling.parse_cpus("1") == {1}
    assert scheduling.parse_cpus("0, 2-3") == {0, 2, 3}
    assert scheduling.parse_cpus(1) == {1}
    assert scheduling.parse_cpus([0, 1]) == {0, 1}
    for bad in ("a", "3-1", "-1", True):
        with pytest.raises(TorqueControlError, match="scheduling.cpus"):
            scheduling.parse_cpus(bad)


def test_values_come_from_the_params_file_then_the_command_line(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"scheduling.cpus": "0"}},
        "plant": {"ros__parameters": {"scheduling": {"fifo_priority": 80}}},
        "controller": {"ros__parameters": {"scheduling.fifo_priority": 70}}}))
    argv = ["plant", "--ros-args", "--params-file", str(path)]
    assert scheduling.given("plant", argv) == {"scheduling.fifo_priority": 80,
                                               "scheduling.cpus": "0"}
    assert scheduling.given("controller", argv)["scheduling.fifo_priority"] == 70
    argv += ["-p", "scheduling.fifo_priority:=5", "-p", "scheduling.cpus:=[0, 1]"]
    assert scheduling.given("plant", argv) == {"scheduling.fifo_priority": 5,
                                               "scheduling.cpus": [0, 1]}
    assert scheduling.given("plant", ["plant"]) == {}


@pytest.mark.parametrize("priority", [-1, 100, 1.5, True, "high"])
def test_a_bad_priority_is_refused_before_anything_changes(priority):
    argv = ["plant", "--ros-args", "-p", f"scheduling.fifo_priority:={priority}"]
    with pytest.raises(TorqueControlError, match=r"scheduling.fifo_priority: expected an "
                                                 r"integer in \[0, 99\]"):
        scheduling.apply_from_args("plant", argv)


def test_lateness_percentiles_to_a_bin():
    lateness = plant_status.Lateness()
    rng = np.random.default_rng(0)
    samples = rng.uniform(0.0, 2e-3, 10_000)
    for x in samples:
        lateness.add(float(x))
    for p in (50, 99):
        assert abs(lateness.percentile_us(p) - np.percentile(samples, p) * 1e6) <= \
            plant_status.BIN_US
    assert lateness.max == pytest.approx(samples.max())
    lateness.add(1.0)  # beyond the histogram: the last bin, the max exact
    assert lateness.max == 1.0 and lateness.percentile_us(100) == 1e6


def test_a_miss_is_a_state_published_after_the_next_step_was_due():
    schedule = plant_status.Schedule(1e-3)
    schedule.step(0.0, 0.4e-3)    # on time
    schedule.step(0.7e-3, 1.1e-3)  # started late, published after the next was due: missed
    schedule.step(0.2e-3, 0.9e-3)  # late start, in time
    schedule.restart(3)            # three steps never taken
    assert (schedule.steps, schedule.misses, schedule.skipped) == (3, 4, 3)
    assert schedule.miss_percent() == pytest.approx(100 * 4 / 6)
    values, bad = schedule.values()
    assert values["deadline misses (period)"] == 4 and bad
    values, bad = schedule.values()  # a new period
    assert values["deadline misses (period)"] == 0 and values["deadline misses (total)"] == 4
