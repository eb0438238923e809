"""timing_switch.switch (docs/math.md section 10): the switched trajectory is the old one
over its head, q_d is continuous where the new timing takes over, the tail is the new timing
(v = q' sd, a = q'' sd^2 + q' sdd), its path time is the path's, and none -> limits -> none
ends where the path does. iiwa, `saturation` limits, margin 0.95."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from torque_control.errors import TorqueControlError
from torque_control.time_scaling import retime
from torque_control.timing_switch import Unscaled, locate, switch, timed
from torque_control.trajectories import standard_sinusoid
from torque_control_sim.scenarios import build_scenario

DT, LEAD = 0.01, 0.25


@pytest.fixture(scope="module")
def setup():
    scenario = build_scenario("saturation", "iiwa")
    motion = standard_sinusoid(scenario.nominal, 5.0)
    retimed = retime(motion, scenario.nominal, scenario.torque_limits, 0.95, dt=DT)
    return motion, retimed


def _samples(trajectory, times):
    return [np.array(x) for x in zip(*(trajectory.sample(t) for t in times))]


def test_time_at_inverts_path_time(setup):
    _, retimed = setup
    times = np.linspace(0.0, retimed.duration, 97)
    back = [retimed.time_at(retimed.path_time(t)) for t in times]
    assert_allclose(back, times, atol=1e-9)


@pytest.mark.parametrize("elapsed", [0.1, 1.337, 4.9, 6.0])
def test_none_to_limits_keeps_the_head_and_continues_the_path(setup, elapsed):
    motion, retimed = setup
    old = timed(motion.to_points(DT), Unscaled(motion.duration))
    out = switch(motion, old, elapsed, retimed, LEAD, DT)
    new = out.timed.trajectory
    head = np.arange(0.0, out.switch - DT, 0.001)  # (the last step reaches the new point)
    for a, b in zip(_samples(new, head), _samples(old.trajectory, head + out.offset)):
        assert_allclose(a, b, rtol=0.0, atol=1e-9)  # (time rounding, 1/h^2 in a)
    # q_d continuous at the switch: the old motion's point there, at the new path speed
    k = int(np.searchsorted(new.times, out.switch - 1e-12))
    q, dq, _ = motion.sample(out.path_time)
    assert_allclose(new.positions[k], old.trajectory.sample(out.offset + out.switch)[0],
                    atol=1e-9)
    _, sd, _ = retimed.path_state(retimed.time_at(out.path_time))
    assert_allclose(new.velocities[k], dq * sd, atol=1e-9)
    assert_allclose(new.positions[k], q, atol=1e-9)
    # the tail is the path at the switched trajectory's own path time
    for tau in new.times[k::37]:
        assert_allclose(new.sample(tau)[0], motion.sample(out.timed.path_time(tau))[0],
                        atol=1e-9)
    assert_allclose(new.positions[-1], motion.sample(motion.duration)[0], atol=1e-9)


def test_none_limits_none_ends_as_the_motion_does(setup):
    motion, retimed = setup
    first = timed(motion.to_points(DT), Unscaled(motion.duration))
    to_limits = switch(motion, first, 1.0, retimed, LEAD, DT)
    back = switch(motion, to_limits.timed, 1.5, Unscaled(motion.duration), LEAD, DT)
    trajectory = back.timed.trajectory
    # unscaled again: the rest of the path at its own speed, to its end
    s0 = back.path_time
    assert s0 > to_limits.path_time
    assert_allclose(trajectory.duration - back.switch, motion.duration - s0, atol=DT)
    assert_allclose(trajectory.positions[-1], motion.sample(motion.duration)[0], atol=1e-9)
    tau = back.switch + 0.5
    assert_allclose(trajectory.sample(tau)[1], motion.sample(s0 + 0.5)[1], atol=1e-6)


def test_a_lead_not_above_zero_is_refused(setup):
    motion, retimed = setup
    old = timed(motion.to_points(DT), Unscaled(motion.duration))
    with pytest.raises(TorqueControlError, match="lead and dt must be > 0"):
        switch(motion, old, 1.0, retimed, 0.0, DT)


@pytest.mark.parametrize("tau", [0.0, 0.0007, 1.234567891, 3.3, 5.0])
def test_locate_finds_the_time_of_a_reference(setup, tau):
    motion, retimed = setup
    for trajectory in (motion.to_points(DT), retimed.trajectory):
        q, v, _ = trajectory.sample(tau)
        assert locate(trajectory, q, v) == pytest.approx(tau, abs=1e-9)


def test_locate_refuses_a_point_off_the_trajectory(setup):
    motion, _ = setup
    trajectory = motion.to_points(DT)
    q, v, _ = trajectory.sample(1.0)
    assert locate(trajectory, q + 1e-6, v) is None
