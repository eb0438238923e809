"""Mid-run switch from pd_gravity to passivity_adaptive, then new gains of that law, through
the parameter service in the lockstep loop on the payload scenario: accepted, the tracking
error drops, and at each change the torque is the core's bumpless blend and stays within its
bound |d tau| <= dt/T max ||tau_new - tau_old|| + max(||d tau_old||, ||d tau_new||).

The laws' torques are recomputed offline from the received states and references (the laws
are deterministic), so the blend is checked step by step."""

import numpy as np
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from ros_testing import STARTUP_TIMEOUT, start_loop, stamp_ns
from torque_control.design import default_gains
from torque_control.laws import make_law
from torque_control.model import RobotModel
from torque_control_runs import contract
from torque_control_sim.scenarios import build_scenario

BLEND_TIME = 0.05  # [s], the controller's default
DT = 1e-3
SWITCH_AFTER = 1.0  # [s] of sim time
GAINS_AFTER = 2.5   # [s] of sim time after the switch: new gains of the new law
RUN_AFTER = 1.0     # [s] of sim time after that
APPLIED = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)  # the node's


def by_stamp(messages) -> dict:
    return {stamp_ns(m): m for m in messages}


def set_at(probe, loop, t: float, values: dict) -> None:
    probe.wait_for(lambda: loop.sim_time() >= t, STARTUP_TIMEOUT + 60, f"{t} s of sim time")
    request = SetParametersAtomically.Request(parameters=[
        Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    result = probe.call(SetParametersAtomically, "/controller/set_parameters_atomically",
                        request).result
    assert result.successful, result.reason


def first_difference(tau, expected, start: int) -> int:
    """The first step from `start` on where the published torque leaves `expected`."""
    off = np.max(np.abs(tau[start:] - expected[start:]), axis=1) > 1e-9
    assert off.any(), "the change took effect during the run"
    return start + int(np.argmax(off))


def check_blend(tau, tau_old, tau_new, t, k_s, what: str) -> None:
    """The published torque is the linear blend from step k_s on, and within its bound."""
    s = np.clip((t[k_s:] - t[k_s - 1]) / BLEND_TIME, 0.0, 1.0)[:, None]
    blend_end = k_s + int(round(BLEND_TIME / DT)) + 1
    blended = (1.0 - s) * tau_old[k_s:] + s * tau_new[k_s:]
    assert np.max(np.abs(tau[k_s:blend_end] - blended[:blend_end - k_s])) < 1e-9
    window = slice(k_s, blend_end)
    step = np.linalg.norm(np.diff(tau[k_s - 1:blend_end], axis=0), axis=1)
    gap = np.max(np.linalg.norm(tau_new[window] - tau_old[window], axis=1))
    alone = max(np.max(np.linalg.norm(np.diff(tau_old[k_s - 1:blend_end], axis=0), axis=1)),
                np.max(np.linalg.norm(np.diff(tau_new[window], axis=0), axis=1)))
    bound = DT / BLEND_TIME * gap + alone
    jump = np.linalg.norm(tau_new[k_s] - tau[k_s - 1])  # the first step, had it not blended
    print(f"{what} at t = {t[k_s]:.3f} s: max step {np.max(step):.3f} N m <= bound "
          f"{bound:.3f} N m; first step {step[0]:.3f} N m, unblended {jump:.3f} N m")
    assert np.max(step) <= bound
    assert step[0] < 0.5 * jump  # the blend mattered


def test_switch_to_passivity_adaptive_and_new_gains_are_bumpless(node_processes, probe):
    loop = start_loop(node_processes, probe, {"controller_type": "pd_gravity",
                                              "scenario": "payload"})
    model = RobotModel.from_urdf("iiwa")
    uncertainty = build_scenario("payload", model).uncertainty  # the node's design

    def designed(name, **changes):
        return make_law(name, model, default_gains(model, name, uncertainty).replace(**changes))

    # 10x: the composite adaptation leaves little error by then, and the jump of a smaller
    # change is not above the torque's own step for the blend to show (1.5x: 0.17 N m against
    # 0.11 N m; since its adaptation runs at 2 w, 4x: 0.21 N m against 0.13 N m)
    kp = (10.0 * np.asarray(designed("passivity_adaptive").gains.kp)).tolist()
    applied = probe.collect(ParameterEvent, "/controller/applied_parameters", APPLIED)
    set_at(probe, loop, SWITCH_AFTER, {"controller_type": "passivity_adaptive"})
    # GAINS_AFTER from the switch's own step (its stamp on applied_parameters), not from the
    # probe's view of the sim time, which lags by a varying amount (once the adaptation had
    # too little time before the judged window)
    switched = probe.wait_for(lambda: [e for e in list(applied) if any(
        p.name == "controller_type" and p.value.string_value == "passivity_adaptive"
        for p in e.changed_parameters)], STARTUP_TIMEOUT,
        "the switch on /controller/applied_parameters")
    t_law = contract.stamp_ns(switched[0].stamp) * 1e-9
    set_at(probe, loop, t_law + GAINS_AFTER, {"passivity_adaptive.kp": kp})
    t_gains = loop.sim_time()
    probe.wait_for(lambda: loop.sim_time() >= t_gains + RUN_AFTER, 120, "the run after it")
    for proc in loop.processes():
        assert node_processes.stop(proc) == 0, node_processes.log(proc)
    loop.close()

    # Step by step from the first state the probe saw (it may join after the first one).
    states = by_stamp(loop.states)
    steps = min(len(loop.references), len(loop.commands))
    first = next(k for k in range(steps) if stamp_ns(loop.references[k]) in states)
    refs = loop.references[first:steps]
    tau = np.array([c.data for c in loop.commands[first:steps]])
    t = np.array([stamp_ns(r) * 1e-9 for r in refs])
    assert np.allclose(np.diff(t), DT, rtol=0, atol=1e-12), "every step seen, in order"
    x = list(zip(t, *(np.array([getattr(states[stamp_ns(r)], f) for r in refs])
                      for f in ("position", "velocity")),
                 *(np.array([getattr(r, f) for r in refs])
                   for f in ("position", "velocity", "effort"))))

    # The laws recomputed offline: pd_gravity, then passivity_adaptive from the switch,
    # then one with the new kp from the gain change (starting from the estimate of the first).
    pd = designed("pd_gravity")
    tau_pd = np.array([pd.compute(*xk) for xk in x])
    k_law = first_difference(tau, tau_pd, 1)
    assert t[k_law] >= SWITCH_AFTER
    adaptive, stiffer = designed("passivity_adaptive"), None
    tau_a, tau_b = np.full_like(tau, np.nan), np.full_like(tau, np.nan)
    for k in range(k_law, len(x)):  # each law is told what was sent (the blend's torque)
        tau_a[k] = adaptive.compute(*x[k])
        adaptive.observe_applied(tau[k])
    expected = np.where(np.isnan(tau_a), tau_pd, tau_a)
    k_gains = first_difference(tau, expected, k_law + int(round(BLEND_TIME / DT)) + 1)
    adaptive = designed("passivity_adaptive")  # again, to seed at the change
    for k in range(k_law, len(x)):
        if k == k_gains:
            stiffer = designed("passivity_adaptive", kp=tuple(kp))
            stiffer.pi_hat = adaptive.pi_hat
        tau_a[k] = adaptive.compute(*x[k])
        adaptive.observe_applied(tau[k])
        if stiffer is not None:
            tau_b[k] = stiffer.compute(*x[k])
            stiffer.observe_applied(tau[k])
    check_blend(tau, tau_pd, tau_a, t, k_law, "law switch")
    check_blend(tau, tau_a, tau_b, t, k_gains, "gain change")

    q, q_d = np.array([xk[1] for xk in x]), np.array([xk[3] for xk in x])
    error = np.linalg.norm(q_d - q, axis=1)
    before = np.sqrt(np.mean(error[(t >= t[k_law] - 1.0) & (t < t[k_law])] ** 2))
    after = np.sqrt(np.mean(error[(t >= t[k_gains] - 0.5) & (t < t[k_gains])] ** 2))
    print(f"RMS tracking error: {before:.4f} rad before the switch, {after:.4f} rad before "
          "the gain change")
    assert after < 0.5 * before
