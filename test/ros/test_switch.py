"""Mid-run switch from pd_gravity to passivity_adaptive through the parameter service, in the
lockstep loop on the payload scenario: accepted, the tracking error then drops, and the torque
at the switch is the core's bumpless blend and stays within its bound
|d tau| <= dt/T max ||tau_new - tau_old|| + max(||d tau_old||, ||d tau_new||) (linear blend).

The two laws' torques are recomputed offline from the recorded states and references (both
are deterministic), so the blend is checked step by step."""

import numpy as np
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_testing import STARTUP_TIMEOUT, start_loop, stamp_ns
from torque_control.laws import make_law
from torque_control.model import RobotModel

BLEND_TIME = 0.05  # [s], the controller's default
DT = 1e-3
SWITCH_AFTER = 1.0  # [s] of sim time
RUN_AFTER = 3.0     # [s] of sim time after the switch


def by_stamp(messages) -> dict:
    return {stamp_ns(m): m for m in messages}


def test_switch_to_passivity_adaptive_is_bumpless_and_tracks_better(node_processes, probe):
    loop = start_loop(node_processes, probe, {"controller_type": "pd_gravity",
                                              "scenario": "payload"})
    probe.wait_for(lambda: loop.sim_time() >= SWITCH_AFTER, STARTUP_TIMEOUT + 30,
                   f"{SWITCH_AFTER} s of sim time")
    request = SetParameters.Request(parameters=[
        Parameter("controller_type", value="passivity_adaptive").to_parameter_msg()])
    (result,) = probe.call(SetParameters, "/controller/set_parameters", request).results
    assert result.successful, result.reason
    t_set = loop.sim_time()
    probe.wait_for(lambda: loop.sim_time() >= t_set + RUN_AFTER, 120, "the run after it")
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
    q = np.array([states[stamp_ns(r)].position for r in refs])
    v = np.array([states[stamp_ns(r)].velocity for r in refs])
    q_d, v_d, a_d = (np.array([getattr(r, f) for r in refs])
                     for f in ("position", "velocity", "effort"))
    steps = len(refs)

    model = RobotModel.from_urdf("iiwa")
    old = make_law("pd_gravity", model)
    tau_old = np.array([old.compute(*x) for x in zip(t, q, v, q_d, v_d, a_d)])
    k_s = int(np.argmax(np.max(np.abs(tau - tau_old), axis=1) > 1e-9))
    assert k_s > 0 and t[k_s] >= SWITCH_AFTER, "the switch took effect during the run"
    new = make_law("passivity_adaptive", model)
    tau_new = np.full_like(tau, np.nan)
    for k in range(k_s, steps):
        tau_new[k] = new.compute(t[k], q[k], v[k], q_d[k], v_d[k], a_d[k])

    # The blend, step by step: weight s = (t - t_switch)/T from the last step before it.
    s = np.clip((t[k_s:] - t[k_s - 1]) / BLEND_TIME, 0.0, 1.0)[:, None]
    blended = (1.0 - s) * tau_old[k_s:] + s * tau_new[k_s:]
    assert np.max(np.abs(tau[k_s:] - blended)) < 1e-9

    window = slice(k_s, k_s + int(round(BLEND_TIME / DT)) + 1)
    step = np.linalg.norm(np.diff(tau[k_s - 1:window.stop], axis=0), axis=1)
    gap = np.max(np.linalg.norm(tau_new[window] - tau_old[window], axis=1))
    alone = max(np.max(np.linalg.norm(np.diff(tau_old[k_s - 1:window.stop], axis=0), axis=1)),
                np.max(np.linalg.norm(np.diff(tau_new[window], axis=0), axis=1)))
    bound = DT / BLEND_TIME * gap + alone
    print(f"switch at t = {t[k_s]:.3f} s: max step {np.max(step):.3f} N m <= bound "
          f"{bound:.3f} N m; first step {step[0]:.3f} N m, unblended "
          f"{np.linalg.norm(tau_new[k_s] - tau[k_s - 1]):.3f} N m")
    assert np.max(step) <= bound
    jump = np.linalg.norm(tau_new[k_s] - tau[k_s - 1])  # the first step, had it not blended
    assert step[0] < 0.1 * jump

    error = np.linalg.norm(q_d - q, axis=1)
    before = np.sqrt(np.mean(error[(t >= t[k_s] - 1.0) & (t < t[k_s])] ** 2))
    after = np.sqrt(np.mean(error[t >= t[-1] - 1.0] ** 2))
    print(f"RMS tracking error: {before:.4f} rad before, {after:.4f} rad in the last second")
    assert after < 0.5 * before
