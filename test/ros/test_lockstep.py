"""Lockstep closed loop through the three node processes == the ROS-free harness, to 1e-9 in
every published torque: the ROS layer adds nothing but transport.

The harness runs on the SampledTrajectory read from the very message the trajectory node
sent, with the same law, gains, scenario and torque QP; the plant starts where the harness
resets its plant (the trajectory's first point)."""

import numpy as np
import pytest
from ros_testing import DT_NS, STARTUP_TIMEOUT, start_loop, stamp_ns
from torque_control.design import default_gains
from torque_control.laws import make_law
from torque_control.torque_qp import TorqueQP
from torque_control_sim.harness import simulate
from torque_control_sim.scenarios import build_scenario

STEPS = 1500  # 1.5 s of sim time at 1 kHz, unless a case says otherwise
KP = [500.0, 600.0, 300.0, 300.0, 50.0, 40.0, 20.0]  # per joint, not the defaults

CASES = {
    "pd_gravity-nominal": dict(controller_type="pd_gravity", scenario="nominal",
                               gains={"kp": KP}),
    "passivity_adaptive-payload-qp": dict(controller_type="passivity_adaptive",
                                          scenario="payload", gains={"gamma_mass": 2.0},
                                          qp=("mass_inverse", "dual")),
    # The standard motion first needs more than a saturated joint's limit after 3.03 s.
    "computed_torque-saturation-qp-osqp": dict(controller_type="computed_torque",
                                               scenario="saturation", gains={},
                                               qp=("mass_inverse", "primal"), steps=3500),
}


def harness_torques(case, trajectory, steps: int):
    scenario = build_scenario(case["scenario"], "iiwa")
    law_name = case["controller_type"]
    # The node's defaults: designed from the model for the scenario's stated uncertainty.
    law = make_law(law_name, scenario.nominal, default_gains(
        scenario.nominal, law_name, scenario.uncertainty).replace(**case["gains"]))
    qp = None
    if "qp" in case:
        qp = TorqueQP(scenario.nominal, *case["qp"], -scenario.torque_limits,
                      scenario.torque_limits)
    plant = scenario.make_plant(1e-3)
    try:
        return simulate(law, plant, trajectory, steps * 1e-3, qp, record_state=False).tau_cmd
    finally:
        plant.close()


@pytest.mark.parametrize("name", list(CASES))
def test_lockstep_nodes_reproduce_the_harness(node_processes, probe, name):
    case = CASES[name]
    steps = case.get("steps", STEPS)
    law = case["controller_type"]
    params = {"controller_type": law, "scenario": case["scenario"],
              **{f"{law}.{k}": v for k, v in case["gains"].items()}}
    if "qp" in case:
        params.update({"torque_qp.enabled": True, "torque_qp.weighting": case["qp"][0],
                       "torque_qp.solver": case["qp"][1]})
    loop = start_loop(node_processes, probe, params)
    probe.wait_for(lambda: len(loop.commands) >= steps, STARTUP_TIMEOUT + steps / 50,
                   f"{steps} commands")
    for proc in loop.processes():
        assert node_processes.stop(proc) == 0, node_processes.log(proc)
        assert "Traceback" not in node_processes.log(proc)
    loop.close()

    stamps = np.array([stamp_ns(m) for m in loop.references[:steps]])
    assert np.array_equal(stamps, np.arange(steps) * DT_NS), "one command per step, in order"
    tau_ros = np.array([m.data for m in loop.commands[:steps]])
    tau_sim = harness_torques(case, loop.trajectory, steps)
    deviation = np.max(np.abs(tau_ros - tau_sim))
    print(f"{name}: max |tau_ros - tau_harness| = {deviation:.3e} N m over {steps} steps, "
          f"max |tau| = {np.max(np.abs(tau_sim)):.1f} N m")
    assert deviation <= 1e-9
    assert np.max(np.abs(tau_sim)) > 1.0  # a real motion, not a trivial zero run
    if case["scenario"] == "saturation":  # the QP did work: torques on their limits
        limits = build_scenario("saturation", "iiwa").torque_limits
        assert np.any(np.isclose(np.abs(tau_ros), limits, rtol=0, atol=1e-6))
