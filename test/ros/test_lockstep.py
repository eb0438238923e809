"""Lockstep closed loop through the three node processes == the ROS-free harness, to 1e-9 in
every published torque: the ROS layer adds nothing but transport.

The harness runs on the SampledTrajectory read from the very message the trajectory node
sent, with the same law, gains, scenario and torque QP; the plant starts where the harness
resets its plant (the trajectory's first point)."""

import numpy as np
import pytest
from ros_testing import DT_NS, STARTUP_TIMEOUT, start_loop, stamp_ns
from torque_control.laws import gains_class, make_law
from torque_control.torque_qp import TorqueQP
from torque_control_sim.harness import simulate
from torque_control_sim.scenarios import build_scenario

STEPS = 1500  # 1.5 s of sim time at 1 kHz
KP = [500.0, 600.0, 300.0, 300.0, 50.0, 40.0, 20.0]  # per joint, not the defaults

CASES = {
    "pd_gravity-nominal": dict(controller_type="pd_gravity", scenario="nominal",
                               gains={"kp": KP}),
    "passivity_adaptive-payload-qp": dict(controller_type="passivity_adaptive",
                                          scenario="payload", gains={"gamma_mass": 2.0},
                                          qp=("mass_inverse", "dual")),
}


def harness_torques(case, trajectory):
    scenario = build_scenario(case["scenario"], "iiwa")
    law_name = case["controller_type"]
    law = make_law(law_name, scenario.nominal, gains_class(law_name)(**{
        k: tuple(v) if isinstance(v, list) else v for k, v in case["gains"].items()}))
    qp = None
    if "qp" in case:
        qp = TorqueQP(scenario.nominal, *case["qp"], -scenario.torque_limits,
                      scenario.torque_limits)
    plant = scenario.make_plant(1e-3)
    try:
        return simulate(law, plant, trajectory, STEPS * 1e-3, qp, record_state=False).tau_cmd
    finally:
        plant.close()


@pytest.mark.parametrize("name", list(CASES))
def test_lockstep_nodes_reproduce_the_harness(node_processes, probe, name):
    case = CASES[name]
    law = case["controller_type"]
    params = {"controller_type": law, "scenario": case["scenario"],
              **{f"{law}.{k}": v for k, v in case["gains"].items()}}
    if "qp" in case:
        params.update({"torque_qp.enabled": True, "torque_qp.weighting": case["qp"][0],
                       "torque_qp.solver": case["qp"][1]})
    loop = start_loop(node_processes, probe, params)
    probe.wait_for(lambda: len(loop.commands) >= STEPS, STARTUP_TIMEOUT + STEPS / 50,
                   f"{STEPS} commands")
    for proc in loop.processes():
        assert node_processes.stop(proc) == 0, node_processes.log(proc)
        assert "Traceback" not in node_processes.log(proc)
    loop.close()

    stamps = np.array([stamp_ns(m) for m in loop.references[:STEPS]])
    assert np.array_equal(stamps, np.arange(STEPS) * DT_NS), "one command per step, in order"
    tau_ros = np.array([m.data for m in loop.commands[:STEPS]])
    tau_sim = harness_torques(case, loop.trajectory)
    deviation = np.max(np.abs(tau_ros - tau_sim))
    print(f"{name}: max |tau_ros - tau_harness| = {deviation:.3e} N m over {STEPS} steps, "
          f"max |tau| = {np.max(np.abs(tau_sim)):.1f} N m")
    assert deviation <= 1e-9
    assert np.max(np.abs(tau_sim)) > 1.0  # a real motion, not a trivial zero run
