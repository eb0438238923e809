"""Figures for docs/reliability.md (realtime under load): the realtime loop, ROS-free, with
plant and controller starved by a hog, to see which plant policy survives it.

A model of the ROS loop, not the loop: wall time in 1 ms ticks; the plant and the
controller each run only in "on" stretches of a random on/off trace (exponential, mean
3 ms on / 4 ms off, independent; about 43 % of the CPU each) from 5 s to 15 s of wall time.
A plant tick that runs takes the latest command that reached it, then its steps due (one,
or with catch-up the missed ones at once, at most `catch_up`) and publishes every state; a
controller tick that runs answers the newest state. A step applies the command while the
state it answers is at most `max_age` older than the state the tick started from; else, with
`stale` "hold", the plant's hold (`torque_control.hold`) takes the step, with "wait" the
tick takes no step (sim time waits; after `max_wait` without an answer it holds).
iiwa, payload, passivity_adaptive with its designed gains (the controller node's defaults),
clipped to the torque limits. Starvation: mean 3 ms on / 4 ms off (about 43 % of the CPU
each) and 10 ms on / 30 ms off (25 %, the longer outages of a more loaded machine).

    python scripts/starved_loop_figures.py [seeds]
"""

from __future__ import annotations

import sys

import numpy as np
from torque_control.hold import Hold
from torque_control_sim.experiment import prepare_run
from torque_control_sim.scenarios import build_scenario

HOG = (5.0, 15.0)  # [s] wall
DURATION = 25.0    # [s] wall
MAX_WAIT = 0.5  # [s] wall, the plant's default `max_wait`
POLICIES = [{"catch_up": 20, "max_age": 0.02, "stale": "hold"},
            *({"catch_up": 1, "max_age": age, "stale": "hold"} for age in (0.005, 0.03)),
            *({"catch_up": 1, "max_age": age, "stale": "wait"} for age in (0.002, 0.005, 0.03))]
STARVATION = [(3.0, 4.0), (10.0, 30.0)]  # [ms] mean on, mean off


def on_off(rng, ticks: int, on_ms: float = 3.0, off_ms: float = 4.0) -> np.ndarray:
    out, i, on = np.ones(ticks, bool), int(HOG[0] * 1e3), True
    while i < int(HOG[1] * 1e3):
        length = max(1, int(rng.exponential(on_ms if on else off_ms)))
        out[i:min(i + length, int(HOG[1] * 1e3))] = on
        i, on = i + length, not on
    return out


def run(catch_up: int, max_age: float, stale: str, seed: int,
        starvation: tuple[float, float] = STARVATION[0]) -> dict:
    scenario = build_scenario("payload", "iiwa")
    setup = prepare_run("passivity_adaptive", scenario, DURATION)
    law, plant, trajectory = setup.law, setup.plant, setup.trajectory
    ticks = int(DURATION / plant.dt)
    rng = np.random.default_rng(seed)
    plant_runs, controller_runs = (on_off(rng, ticks, *starvation) for _ in range(2))
    hold = Hold(scenario.nominal, torque_limits=scenario.torque_limits)
    limits = scenario.torque_limits
    plant.reset(*trajectory.sample(0.0)[:2])
    newest = plant.state()
    command = in_flight = None  # (tau, stamp of the state it answers)
    due = holds = waits = 0
    command_tick = -ticks  # when the latest command reached the plant
    answered_t = -1.0
    held = False
    rows = []  # (t, q, q_d) of every answered state
    for tick in range(ticks):
        due += 1
        if plant_runs[tick]:
            if in_flight is not None:
                command, in_flight, command_tick = in_flight, None, tick
            tick_t = plant.state()[0]
            fresh = command is not None and tick_t - command[1] <= max_age + 1e-12
            timed_out = (tick - command_tick) * plant.dt > MAX_WAIT
            if not fresh and stale == "wait" and not timed_out:
                waits += 1  # no step: sim time waits for the answer
            else:
                for _ in range(min(due, catch_up)):
                    _, q, v = plant.state()
                    if fresh:
                        tau, held = command[0], False
                    else:
                        if not held:
                            hold.start(q)
                        tau, held, holds = hold.torque(q, v), True, holds + 1
                    plant.step(tau)
                newest = plant.state()
            due = 0
        t, q, v = newest
        if controller_runs[tick] and t > answered_t:
            q_d, v_d, a_d = trajectory.sample(t)
            in_flight = (np.clip(law.compute(t, q, v, q_d, v_d, a_d), -limits, limits), t)
            answered_t = t
            rows.append((t, q.copy(), q_d))
    plant.close()
    t = np.array([r[0] for r in rows])
    q, q_d = (np.array([r[i] for r in rows]) for i in (1, 2))
    path = np.array([trajectory.sample(s)[0] for s in np.arange(0.0, trajectory.duration, 0.01)])
    after = t >= HOG[0]
    outside = np.maximum(q[after] - path.max(axis=0), path.min(axis=0) - q[after]).max()
    e = np.abs(q - q_d)
    return {"outside [rad]": outside, "max |e| hog + 2 s [rad]": e[after & (t < HOG[1] + 2)].max(),
            "max |e| last 2 s [rad]": e[t >= t[-1] - 2.0].max(), "holds": holds, "waits": waits,
            "sim time [s]": t[-1]}


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    for starvation in STARVATION:
        for policy in POLICIES:
            results = [run(seed=s, starvation=starvation, **policy) for s in range(seeds)]
            cells = ", ".join(f"{key} {min(r[key] for r in results):.3g}-"
                              f"{max(r[key] for r in results):.3g}" for key in results[0])
            print(f"on/off {starvation[0]:g}/{starvation[1]:g} ms, catch_up {policy['catch_up']}"
                  f", max_age {policy['max_age']} s, {policy['stale']}, {seeds} seeds: {cells}")


if __name__ == "__main__":
    main()
