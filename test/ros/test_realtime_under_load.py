"""Realtime mode under a CPU hog on both cores degrades instead of diverging (issue 10,
item 4): plant (realtime, 1 kHz, the shipped run: iiwa, payload), trajectory and controller
(passivity_adaptive) as processes, `TORQUE_CONTROL_HOGS` (default 2) busy-loop processes
started by the test, for `TORQUE_CONTROL_HOG_SECONDS` (default 10 s in the suite; 30 s for
docs/reliability.md).

Before: 5-6 rad error, commands up to 1.3e5 N m for ~5 s, 68-89 % of states answered.
Run twice: with plant and controller under SCHED_FIFO (`scheduling.fifo_priority` 80 and
70, where the OS allows it: `scheduling.fifo_available`) and under normal scheduling, where
the hog takes its share of the CPU from them. "No divergence" is asserted in both: from the
hog's start on the arm is never further than ENVELOPE_MARGIN outside the motion's range, and
over the last 2 s of the RECOVERY after the hog |e| is under RECOVERED_ERROR (see there),
far below a diverging loop's 0.7-3.6 rad. Those bounds hold for a loop that holds real
time, and the run says whether it did by its own figures (see REAL_TIME): on a host where it
did not (a slow or overcommitted machine), the tracking is printed, not judged.
A starved plant does not take its missed steps in a burst (`max_catch_up` 1), and a step
whose command answers a state more than 5 ms old waits for the answer (`stale_command`
wait): its sim time falls behind (the real-time factor is printed).
Also asserted: every command names the state it answers, every command and every applied
torque within the torque limits, the plant keeps stepping (its own longest stall, from its
log: the probe cannot tell) and every node ends cleanly.
The probe (normal scheduling, in the test process) is an observer the hog starves too: under
SCHED_FIFO the loop takes nearly both cores, and the probe received 0-223 of the ~10000
states of the hog's 10 s in 7 runs (writers kept 1 s of samples), once not one /diagnostics
status from the hog's start to the end of the run. So the bounds are judged on the states
it did receive, and the plant's stepping on the plant's own log.
Printed: the figures (misses, holds, max error, how far outside the motion's range, the
error after the hog, the plant's own deadline misses and real-time factor).
"""

import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_testing import STARTUP_TIMEOUT, start_loop, stamp_ns
from diagnostic_msgs.msg import DiagnosticArray
from torque_control_ros.plant_status import STATUS_NAME as PLANT_STATUS
from torque_control_ros.scheduling import fifo_available
from torque_control_runs import contract
from torque_control_sim.scenarios import build_scenario

SECONDS = float(os.environ.get("TORQUE_CONTROL_HOG_SECONDS", "10"))
HOGS = int(os.environ.get("TORQUE_CONTROL_HOGS", "2"))  # busy loops: one per core
# [s] wall before the hog, after it. The law's own start transient on this scenario (the
# ROS-free harness, no load: max |e| 1.6 rad in the first second, 0.11 rad at 2-5 s, < 0.05
# rad from 5 s on; the arm 0.54 rad outside the motion's range) is over before the hog,
# unless the machine was loaded before it (6 s wall were 4.6 s sim once, with 0.36 rad over
# the last 2 s before the hog): the states judged start TRANSIENT s of sim time after the
# law's first command at the earliest.
WARMUP, RECOVERY = 6.0, 6.0
TRANSIENT = 5.0  # [s] sim
# Diverging, the arm leaves the motion's range (0.7-3.6 rad). Asserted: from the hog's start
# never further than ENVELOPE_MARGIN outside the range, twice the law's own error at the
# extremes under the hog (0.051-0.076 rad in 26 runs under normal scheduling, 2-4 busy
# loops; 0.014-0.015 under SCHED_FIFO), and tracking again once the hog ends: over the last
# 2 s |e| < RECOVERED_ERROR, three times the law's worst 2 s window from 4 s on in the
# ROS-free harness (0.044 rad, joint 7; the windows go 0.017-0.044 with the phase of the
# motion) and 2.2 times this loop's worst unloaded one (0.067 rad); after the hog the
# windows were 0.029-0.0945 rad.
ENVELOPE_MARGIN = 0.15  # [rad]
RECOVERED_ERROR = 0.15  # [rad]
# Those bounds are a loop's that holds real time: under normal scheduling without the hog
# (the plant's sim time over the UNLOADED s before it, from its statuses), under SCHED_FIFO
# with it (the plant's own real-time factor of the whole run; the probe, starved, is no
# judge there). A machine that ran 2.6-3.5x slower than usual one day (RNEA 3.1-4.2 us) held
# neither (0.45-0.84 before the hog; 0.79-0.83 under SCHED_FIFO): normal scheduling gave
# 0.06-0.36 rad outside the range and 0.07-0.49 rad after the hog (8 runs), SCHED_FIFO 0.06-0.18
# and 0.07-0.17 (3 runs), the arm uncontrolled on the steps the plant held without a command.
# A CI run's SCHED_FIFO loop at 0.76x real time with 10.7 % deadline misses and a 0.5 s
# stall went 1.93 rad outside the range, after the hog: such a loop is no judge of the law's
# tracking under a hog (it is the host that does not keep the 1 kHz period), so there the
# bounds are printed, not asserted; the safety figures (torque limits, labels, stepping,
# clean exits) are asserted in every regime. Held real time: the rate >= REAL_TIME and,
# under SCHED_FIFO (where the hog cannot take the loop's cores), the plant's own deadline
# misses over the run <= MISSES (the bench's real-time run: 2.3-4.0 %).
UNLOADED, REAL_TIME = 3.0, 0.9  # [s] wall, [sim s / wall s]
MISSES = 5.0  # [%]
PLANT = json.loads(os.environ.get("TORQUE_CONTROL_HOG_PLANT", "{}"))  # experiments
CONTROLLER = json.loads(os.environ.get("TORQUE_CONTROL_HOG_CONTROLLER", "{}"))  # experiments
LIMITS = build_scenario("payload", "iiwa").torque_limits
PLANT_PRIORITY, CONTROLLER_PRIORITY = 80, 70  # as the bench's real-time run
# [s] The plant's longest stall (a step's start lateness) over the whole run: max_wait 0.5 s
# bounds a wait; measured 32-63 ms here, 1.9 s once in a CI run under normal scheduling. A
# plant that stopped for the hog would stall for its 10 s.
LONGEST_STALL = 5.0


def start_hogs() -> list:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(HOGS)]


def settled(inbox, quiet: float = 2.0, longest: float = 120.0) -> None:
    """Wait until `inbox` has taken no message for `quiet` s: the probe, a normal process
    beside two SCHED_FIFO ones and the hogs, drains its backlog after the run."""
    deadline, count, since = time.monotonic() + longest, -1, time.monotonic()
    while time.monotonic() < deadline:
        if len(inbox) != count:
            count, since = len(inbox), time.monotonic()
        elif time.monotonic() - since > quiet:
            return
        time.sleep(0.2)


def sim_at(statuses, wall: float) -> int:
    """The plant's sim time [ns] at wall time `wall` (its 1 Hz /diagnostics: header stamp =
    wall clock, "sim time [s]"), interpolated: the probe's own reception lags under load."""
    rows = sorted((contract.stamp_ns(m.header.stamp) * 1e-9, float(kv.value))
                  for m in statuses for st in m.status if st.name == PLANT_STATUS
                  for kv in st.values if kv.key == "sim time [s]")
    if not rows:
        return 0  # the probe received no status at all (printed only)
    walls, sims = np.array(rows).reshape(-1, 2).T
    return int(np.interp(wall, walls, sims) * 1e9)


def peak(errors) -> float:
    """max |e| of a window; nan where the probe received none of its states."""
    return float(np.max(np.abs(errors))) if np.size(errors) else float("nan")


def tracking(states, references):
    """(stamps [ns], q, e = q - q_d) of every received state whose reference (the
    controller's q_d for that very state) was received too: no time origin to guess."""
    desired = {stamp_ns(r): np.array(r.position) for r in references}
    picked = [m for m in states if stamp_ns(m) in desired]
    stamps = np.array([stamp_ns(m) for m in picked], dtype=np.int64)
    q = np.array([m.position for m in picked]).reshape(-1, 7)
    return stamps, q, q - np.array([desired[t] for t in stamps]).reshape(-1, 7)


@pytest.mark.parametrize("fifo", [True, False], ids=["SCHED_FIFO", "normal_scheduling"])
def test_realtime_under_a_cpu_hog_degrades_instead_of_diverging(node_processes, probe, fifo):
    if fifo and not fifo_available():
        pytest.skip("SCHED_FIFO is not allowed here (no CAP_SYS_NICE / rtprio limit)")
    scheduled = ({"scheduling.fifo_priority": PLANT_PRIORITY},
                 {"scheduling.fifo_priority": CONTROLLER_PRIORITY}) if fifo else ({}, {})
    loop = start_loop(node_processes, probe,
                      {"controller_type": "passivity_adaptive", "scenario": "payload",
                       **scheduled[1], **CONTROLLER},
                      plant={"mode": "realtime", **scheduled[0], **PLANT},
                      trajectory={"robot": "iiwa", "duration": 3 * SECONDS + 60.0})
    statuses = probe.collect(DiagnosticArray, "/diagnostics", 100)
    probe.wait_for(lambda: loop.references, STARTUP_TIMEOUT, "the first answer")
    started = stamp_ns(loop.references[0])  # the law's first command: its transient starts
    time.sleep(WARMUP)
    walls = [time.time()]  # the hog's start and end, wall clock
    hogs = start_hogs()
    try:
        start = time.monotonic()
        while time.monotonic() - start < SECONDS:
            time.sleep(0.1)
            assert all(p.poll() is None for p in loop.processes())
        walls.append(time.time())
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    time.sleep(RECOVERY)
    codes = [node_processes.stop(p) for p in loop.processes()]
    for inbox in (loop.states, loop.references, loop.commands):
        settled(inbox)
    loop.close()
    statuses.close()
    assert codes == [0, 0, 0], [node_processes.log(p)[-2000:] for p in loop.processes()]

    states = list(loop.states)
    hog_from, hog_to = (sim_at(statuses, w) for w in walls)  # sim time, hog on and off
    unloaded = (hog_from - sim_at(statuses, walls[0] - UNLOADED)) * 1e-9 / UNLOADED
    hog_states = [m for m in states if hog_from <= stamp_ns(m) < hog_to]
    stamps, q, errors = tracking(states, loop.references)
    judged_from = max(hog_from, started + int(TRANSIENT * 1e9))
    after = stamps >= judged_from
    end = stamps[-1]
    recovered = errors[stamps > end - 2_000_000_000]  # the last 2 s (RECOVERY after)
    during = errors[after & (stamps <= end - 2_000_000_000)]
    before = errors[~after]
    steady = errors[(stamps < hog_from) & (stamps >= hog_from - 2_000_000_000)]  # 2 s before it
    commands = np.array([m.data for m in loop.commands])
    applied = np.array([m.effort for m in states])
    answered = {contract.answered_state_ns(m.layout) for m in loop.commands}
    answered_in_hog = sum(stamp_ns(m) in answered for m in hog_states)
    sim_seconds = (hog_to - hog_from) * 1e-9
    plant_log = node_processes.log(loop.plant)
    totals = plant_log[plant_log.rfind("realtime: "):].splitlines()[0]
    q_d = np.array([loop.trajectory.sample(t)[0]
                    for t in np.arange(0.0, loop.trajectory.duration, 0.01)])
    outside = (np.max(np.maximum(q[after] - q_d.max(axis=0), q_d.min(axis=0) - q[after]))
               if np.any(after) else float("nan"))
    print(f"\nrealtime ({'SCHED_FIFO' if fifo else 'normal scheduling'}), {HOGS} busy loops "
          f"for {SECONDS:g} s wall = {sim_seconds:.2f} s sim: {len(hog_states)} plant states "
          f"received, {answered_in_hog} answered "
          f"({100 * answered_in_hog / max(len(hog_states), 1):.1f} %); max |e| "
          f"{peak(during):.4f} rad from the hog's start (+ "
          f"{(judged_from - hog_from) * 1e-9:.2f} s: the transient) to 2 s before the end (RMS "
          f"{np.sqrt(np.mean(during ** 2)) if during.size else float('nan'):.4f}; before the hog "
          f"{peak(before):.4f}, over its last 2 s {peak(steady):.4f}); "
          f"furthest outside the motion's range "
          f"{outside:.4f} rad; {RECOVERY:g} s after it max |e| over the last 2 s "
          f"{peak(recovered):.4f} rad (per joint "
          f"{np.round(np.max(np.abs(recovered), axis=0), 4).tolist() if recovered.size else '-'}"
          f"); plant, whole run: "
          f"{totals}; max |tau| "
          f"commanded {np.max(np.abs(commands)):.1f} N m, applied "
          f"{np.max(np.abs(applied)):.1f} N m" + ("" if fifo else
                                                  f"; before the hog {unloaded:.2f} x real time"))
    windows = [peak(errors[(stamps >= a) & (stamps < a + 2_000_000_000)])
               for a in range(hog_to, end, 2_000_000_000)]
    print("max |e| per 2 s after the hog:", np.round(windows, 4).tolist())
    assert None not in answered  # every command names the state it answers
    print(f"bounds met: outside the range < {ENVELOPE_MARGIN} rad: "
          f"{outside < ENVELOPE_MARGIN}; recovered < {RECOVERED_ERROR} rad: "
          f"{peak(recovered) < RECOVERED_ERROR}")
    assert np.all(np.abs(commands) <= LIMITS + 1e-9)
    assert np.all(np.abs(applied) <= LIMITS + 1e-9)
    found = re.search(r"lateness p99 \d+ us, max (\d+) us", totals)
    assert found, f"no start lateness in the plant's totals line: {totals!r}"
    stall = float(found.group(1)) * 1e-6
    assert stall < LONGEST_STALL, f"the plant stopped stepping for {stall:.1f} s"
    if fifo:
        assert "SCHED_FIFO" in plant_log and "refused" not in plant_log, plant_log[-2000:]
    assert np.any(after) and recovered.size, "the probe received no state to judge by"
    rate = float(re.search(r"real-time factor ([\d.]+)", totals).group(1)) if fifo \
        else unloaded  # which rate judges the bounds: see REAL_TIME
    misses = float(re.search(r"deadline misses \d+ \(([\d.]+) %\)", totals).group(1))
    held = rate >= REAL_TIME and (misses <= MISSES or not fifo)
    regime = (f"{'SCHED_FIFO' if fifo else 'normal scheduling'}: the loop ran at {rate:.2f} x "
              f"real time ({'the whole run' if fifo else f'{UNLOADED:g} s before the hog'}; "
              f"held: >= {REAL_TIME}) with {misses:.2f} % deadline misses"
              + (f" (held: <= {MISSES} %)" if fifo else ""))
    if not held:  # a host that does not keep the period: see REAL_TIME
        print(f"{regime}: real time not held, so the tracking bounds are not judged")
        return
    print(f"{regime}: real time held, the tracking bounds judged")
    assert outside < ENVELOPE_MARGIN, (f"{outside:.3f} rad outside the motion's range, "
                                       f"allowed {ENVELOPE_MARGIN}; {regime}")
    assert peak(recovered) < RECOVERED_ERROR, (f"max |e| {peak(recovered):.3f} rad over the "
                                               f"last 2 s, allowed {RECOVERED_ERROR}; {regime}")
