"""`ReplayResult.of_arrays`, the live replay's verdict: the figures the offline replay's
`ReplayResult` gives, from torques computed elsewhere."""

import numpy as np
from numpy.testing import assert_allclose

from torque_control_runs.replay_result import ReplayResult

NAMES = ("a", "b", "c")
RNG = np.random.default_rng(22)


def test_equal_torques_are_ok_and_an_offset_is_located():
    t = np.arange(100) * 1e-3
    recorded = RNG.normal(size=(100, 3))
    ok, line = ReplayResult.of_arrays(NAMES, t, recorded.copy(), recorded, 1e-9).verdict(1e-9)
    assert ok and line.startswith("replay: OK: max deviation 0.000e+00 N m")
    replayed = recorded.copy()
    replayed[[40, 70], 1] += [2e-6, 5e-6]  # the worst at step 70, the first off at 40
    result = ReplayResult.of_arrays(NAMES, t, replayed, recorded, 1e-9)
    ok, line = result.verdict(1e-9)
    assert not ok
    assert "b deviates by 5.000e-06 N m" in line and "2 of 100 steps off" in line
    assert "the first at t = 0.040 s" in line and "worst at t = 0.070 s" in line
    assert_allclose(result.deviation, [0.0, 5e-6, 0.0], atol=1e-15)
    assert_allclose(result.rms, np.sqrt(np.array([0.0, 4e-12 + 25e-12, 0.0]) / 100), rtol=1e-6)


def test_no_compared_step_is_ok():
    result = ReplayResult.of_arrays(NAMES, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), 1e-9)
    assert result.verdict(1e-9)[0] and result.compared == 0
