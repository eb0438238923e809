"""Vendors' arms through the nodes (issue 21, item 8): the trajectory, controller and plant
processes on a URDF as its manufacturer ships it (package:// meshes nowhere on this
machine; the Jaco's continuous joints), in lockstep, reproduce the ROS-free harness to
1e-9 N m in every published torque."""

import numpy as np
import pytest
from ros_testing import DT_NS, STARTUP_TIMEOUT, start_loop, stamp_ns
from torque_control.design import default_gains
from torque_control.laws import make_law
from torque_control_sim.harness import simulate
from torque_control_sim.scenarios import build_scenario

from unit.vendor_arms import urdf  # (test/unit, a namespace package here)

STEPS = 1000


@pytest.mark.parametrize("arm, law", [("ur5", "computed_torque"),
                                      ("jaco", "adaptive_inverse_dynamics")])
def test_a_vendor_arm_runs_through_the_nodes_as_in_the_harness(node_processes, probe, arm,
                                                                law):
    robot = urdf(arm)
    loop = start_loop(node_processes, probe, {"controller_type": law, "robot": robot},
                      plant={"robot": robot}, trajectory={"robot": robot})
    probe.wait_for(lambda: len(loop.commands) >= STEPS, STARTUP_TIMEOUT + STEPS / 50,
                   f"{STEPS} commands")
    for proc in loop.processes():
        assert node_processes.stop(proc) == 0, node_processes.log(proc)
        assert "Traceback" not in node_processes.log(proc)
    loop.close()

    stamps = np.array([stamp_ns(m) for m in loop.references[:STEPS]])
    assert np.array_equal(stamps, np.arange(STEPS) * DT_NS), "one command per step, in order"
    scenario = build_scenario("nominal", robot)
    harness_law = make_law(law, scenario.nominal, default_gains(scenario.nominal, law))
    plant = scenario.make_plant(1e-3)
    try:
        tau_sim = simulate(harness_law, plant, loop.trajectory, STEPS * 1e-3,
                           record_state=False).tau_cmd
    finally:
        plant.close()
    tau_ros = np.array([m.data for m in loop.commands[:STEPS]])
    deviation = np.max(np.abs(tau_ros - tau_sim))
    print(f"{arm} {law}: max |tau_ros - tau_harness| = {deviation:.3e} N m over {STEPS} "
          f"steps, max |tau| = {np.max(np.abs(tau_sim)):.1f} N m")
    assert deviation <= 1e-9
    assert np.max(np.abs(tau_sim)) > 1.0  # a real motion
