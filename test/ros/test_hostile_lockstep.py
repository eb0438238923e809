"""A hostile publisher on /joint_states during a lockstep run of the default adaptive law with
the real plant: one state with |q| = 1e308, one with |v| = 1e308, one NaN, one 1e6 rad out of
the limits, one stamped +1000 s, one backwards. Before, the estimate became NaN, no further
state was answered and neither a law switch nor restoring the gains recovered. Now each is
dropped and reported, every plant state is answered, the estimate stays finite, and a law
switch and restoring the gains go through while the loop runs."""

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from ros_testing import EVERY_MESSAGE, STARTUP_TIMEOUT, start_loop, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control_ros.conversions import joint_state

LAW = "passivity_adaptive"
NS = 1_000_000_000


def set_now(probe, values: dict) -> None:
    request = SetParametersAtomically.Request(parameters=[
        Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    result = probe.call(SetParametersAtomically, "/controller/set_parameters_atomically",
                        request).result
    assert result.successful, result.reason


def test_hostile_states_in_a_lockstep_run_neither_poison_nor_stall_it(node_processes, probe):
    estimates = probe.collect(Float64MultiArray, "/controller/parameter_estimates",
                              EVERY_MESSAGE)
    diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
    hostile_pub = probe.node.create_publisher(JointState, "/joint_states", EVERY_MESSAGE)
    loop = start_loop(node_processes, probe, {"controller_type": LAW})
    hostile_stamps = set()

    def plant_ns() -> int:  # the probe hears its own hostile states too: not the plant's
        return max((stamp_ns(s) for s in list(loop.states)[-50:]
                    if stamp_ns(s) not in hostile_stamps), default=0)

    plant_time = lambda: plant_ns() * 1e-9  # noqa: E731

    wait_sim = lambda t, what: probe.wait_for(lambda: plant_time() >= t,  # noqa: E731
                                              STARTUP_TIMEOUT + 60, what)
    wait_sim(0.5, "0.5 s of sim time")
    names = list(loop.states[-1].name)
    q0 = np.array(loop.states[-1].position)
    one = np.eye(len(names))[1]
    hostile = [(q0 + 1e308 * one, 0 * q0, 500_000), (q0, 1e308 * one, 500_000),
               (np.where(one > 0, np.nan, q0), 0 * q0, 500_000), (q0 + 1e6 * one, 0 * q0, 500_000),
               (q0, 0 * q0, 1000 * NS), (q0, 0 * q0, -50_000_000)]
    sent_at = []
    for q, v, offset in hostile:
        last = plant_ns()
        msg = joint_state(names, 0, q, v, 0 * q)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(last + offset, NS)
        if offset > 0:  # a stamp the plant never sent (the backwards one it did)
            hostile_stamps.add(last + offset)
        hostile_pub.publish(msg)
        sent_at.append(last)
        wait_sim(last * 1e-9 + 0.01, "10 ms more")
    t_hostile = plant_time()
    wait_sim(t_hostile + 0.5, "0.5 s after the hostile states")  # not stalled
    set_now(probe, {"controller_type": "pd_gravity"})             # a switch and back
    wait_sim(plant_time() + 0.2, "0.2 s of pd_gravity")
    set_now(probe, {"controller_type": LAW})
    wait_sim(plant_time() + 0.3, f"0.3 s of {LAW} again")
    assert node_processes.stop(loop.plant) == 0, node_processes.log(loop.plant)

    def unanswered():  # the probe may lag behind the 1 kHz topics on a loaded machine
        plant_stamps = {stamp_ns(s) for s in loop.states} - hostile_stamps  # it hears both
        answered = {stamp_ns(r) for r in loop.references}
        after = sorted(s for s in plant_stamps if s > sent_at[0])
        return after, answered, [s for s in after[:-1] if s not in answered]

    try:
        probe.wait_for(lambda: not unanswered()[2], 60.0, "an answer to every plant state")
    finally:
        for proc in loop.processes()[1:]:
            assert node_processes.stop(proc) == 0, node_processes.log(proc)
        after, answered, missing = unanswered()
        loop.close()
    assert not missing, f"{len(missing)} of {len(after)} plant states not answered"
    assert not answered & hostile_stamps, "a hostile state was answered"
    assert all(np.all(np.isfinite(c.data)) for c in loop.commands)
    assert estimates and all(np.all(np.isfinite(e.data)) for e in estimates)
    statuses = [m.status[0] for m in diagnostics]
    assert any(s.level == DiagnosticStatus.ERROR and "implausible states" in s.message
               for s in statuses)
    totals = [int(kv.value) for s in statuses for kv in s.values
              if kv.key == "implausible states (total)"]
    # The controller takes the newest state only (`newest_state`): a hostile state the next
    # plant state replaced in its queue was never processed, neither counted nor answered.
    assert 0 < max(totals) <= len(hostile)
    frozen = [int(kv.value) for s in statuses for kv in s.values
              if kv.key == "adaptation frozen steps (total)"]  # the adaptive law's counter
    assert frozen and min(frozen) >= 0
    print(f"\nlockstep: {len(after) - len(missing)}/{len(after)} plant states after the "
          f"{len(hostile)} hostile ones answered ({max(totals)} of them taken and dropped, "
          f"the others replaced by a newer state); {len(estimates)} estimates, all finite; "
          f"max |tau| {max(np.max(np.abs(c.data)) for c in loop.commands):.4g} N m")
