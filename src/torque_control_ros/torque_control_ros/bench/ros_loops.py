"""The ROS benchmarks: lockstep loop rate vs the bare ping-pong, real-time deadline misses,
recorder throughput, replay speed and the nodes' peak memory.

Each runs the real node executables (plant, controller, trajectory, recorder) as separate
processes on a private ROS_DOMAIN_ID; an observer node in this process reads the plant's
and the controller's own figures from `/diagnostics` (it does not subscribe `/joint_states`:
one more reader is one more write on the plant's critical path).
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time

import numpy as np

from .transport import executable, peak_rss_mib, pingpong, ros_env, stop

HEAVY_LAW = "passivity_adaptive"  # the most expensive law without the QP (see section 1)
QP = ("mass_inverse", "primal")


def _config() -> str:
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory("torque_control_ros"), "config", "sim.yaml")


def _params(**values) -> list[str]:
    """The run of config/sim.yaml (iiwa, payload, passivity_adaptive), with overrides."""
    out = ["--ros-args", "--params-file", _config()]
    for key, value in values.items():
        if isinstance(value, bool):
            value = str(value).lower()
        out += ["-p", f"{key}:={value}"]
    return out


class Nodes:
    """The node processes of one run; stopped with SIGINT (then killed) on exit."""

    def __init__(self, domain_id: int, mode: str, law: str = HEAVY_LAW, qp: bool = True,
                 record: str | None = None, executor: str = "events",
                 priorities: tuple[int, int] | None = None):
        env = ros_env(domain_id)
        self.logs = tempfile.TemporaryDirectory()
        common = dict(executor=executor)
        fifo = [{"scheduling.fifo_priority": p} for p in (priorities or (0, 0))]
        specs = {
            "plant": _params(mode=mode, **common, **fifo[0]),
            "controller": _params(controller_type=law, **{"torque_qp.enabled": qp,
                                  "torque_qp.weighting": QP[0], "torque_qp.solver": QP[1]},
                                  **common, **fifo[1]),
            "trajectory": _params(**common),
        }
        if record:
            specs["recorder"] = _params(output=record)
        self.procs = {}
        for name, args in specs.items():
            log = open(os.path.join(self.logs.name, name + ".log"), "w")
            self.procs[name] = subprocess.Popen([executable(name)] + args, env=env, stdout=log,
                                                stderr=subprocess.STDOUT)

    def peak_rss(self) -> dict:
        return {name: peak_rss_mib(p.pid) for name, p in self.procs.items() if p.poll() is None}

    def stop(self) -> dict:
        codes = {}
        for name in ("trajectory", "controller", "plant", "recorder"):
            if name in self.procs:
                stop(self.procs[name], timeout=15.0)
                codes[name] = self.procs[name].returncode
        return codes

    def log(self, name: str) -> str:
        with open(os.path.join(self.logs.name, name + ".log")) as f:
            return f.read()[-2000:]


def _observe(domain_id: int, seconds: float, warmup: float, started, wait_for: float = 90.0):
    """The plant's and the controller's /diagnostics (1 Hz) over `seconds` after `warmup`,
    from when `started(plant values)` holds: [(wall time, node, values)], the last one
    before the window first. Off the critical path: /joint_states is not subscribed (an
    extra reader would be one more write in every plant step)."""
    os.environ.update(ros_env(domain_id))
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from torque_control_ros.controller_status import STATUS_NAME as CONTROLLER
    from torque_control_ros.plant_status import STATUS_NAME as PLANT

    names = {PLANT: "plant", CONTROLLER: "controller"}
    rclpy.init()
    node = rclpy.create_node("bench_observer")
    samples, start = [], [None]

    def on_status(msg):
        now = time.perf_counter()
        for status in msg.status:
            if status.name in names:
                values = {kv.key: kv.value for kv in status.values}
                samples.append((now, names[status.name], values))
                if start[0] is None and names[status.name] == "plant" and started(values):
                    start[0] = now + warmup

    node.create_subscription(DiagnosticArray, "/diagnostics", on_status, 100)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.perf_counter() + wait_for
        while start[0] is None and time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if start[0] is None:
            raise RuntimeError("the plant did not start within the start-up time")
        while time.perf_counter() < start[0] + seconds + 1.5:  # the status after the end
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    t0, t1 = start[0], start[0] + seconds
    before = [s for s in samples if s[0] < t0]
    inside = [s for s in samples if t0 <= s[0] <= t1 + 1.0]
    return [s for s in before if s[1] == "plant"][-1:] + inside


def _observed_run(nodes: Nodes, domain_id: int, seconds: float, started):
    """(status samples, peak RSS per node, exit codes) of one run of `nodes`."""
    try:
        samples = _observe(domain_id, seconds, 2.0, started)
        rss = nodes.peak_rss()
    finally:
        codes = nodes.stop()
    return samples, rss, codes


def _of(samples, node):
    return [(t, v) for t, name, v in samples if name == node]


def _delta(rows, key):
    """(value change, wall time between) of a total from the first to the last row."""
    return float(rows[-1][1][key]) - float(rows[0][1][key]), rows[-1][0] - rows[0][0]


def _mean_of(rows, key):
    values = [float(v[key]) for _, v in rows if key in v]
    return float(np.mean(values)) if values else float("nan")


def closed_loop(domain_id: int, executor: str, seconds: float = 10.0) -> dict:
    samples, rss, codes = _observed_run(
        Nodes(domain_id, "lockstep", executor=executor), domain_id, seconds,
        lambda v: int(v.get("lockstep steps (total)", 0)) > 0)
    plant, controller = _of(samples, "plant"), _of(samples, "controller")
    steps, wall = _delta(plant, "lockstep steps (total)")
    sim, _ = _delta(plant, "sim time [s]")
    return {"steps_per_s": steps / wall, "real_time_factor": sim / wall,
            "plant_critical_us": _mean_of(plant[1:], "critical path mean [us] (period)"),
            "controller_critical_us": _mean_of(controller, "critical path mean [us] (period)"),
            "plant_critical_cpu_us": _mean_of(plant[1:],
                                              "critical path CPU mean [us] (period)"),
            "controller_critical_cpu_us": _mean_of(controller,
                                                   "critical path CPU mean [us] (period)"),
            "rss_mib": rss, "exit_codes": codes}


# SCHED_FIFO priorities of the real-time run where the OS allows it (the plant's above the
# controller's; both above every normal process, the recorder and the bench included)
PLANT_PRIORITY, CONTROLLER_PRIORITY = 80, 70
FLOOR_SECONDS = 15.0  # the timer floor's run, before the real-time one


def realtime(domain_id: int, seconds: float, record_path: str, fifo: bool) -> dict:
    nodes = Nodes(domain_id, "realtime", record=record_path,
                  priorities=(PLANT_PRIORITY, CONTROLLER_PRIORITY) if fifo else None)
    samples, rss, codes = _observed_run(nodes, domain_id, seconds,
                                        lambda v: int(v.get("applied (total)", 0)) > 0)
    plant = _of(samples, "plant")
    last = plant[-1][1]
    misses, wall = _delta(plant, "deadline misses (total)")
    steps, _ = _delta(plant, "steps on the schedule (total)")
    skipped, _ = _delta(plant, "steps skipped by a schedule restart (total)")
    applied, _ = _delta(plant, "applied (total)")
    waited, _ = _delta(plant, "waited (total)")  # for an answer (`stale_command` wait)
    periods = [v for _, v in plant[1:]]
    return {"window_s": wall, "steps": int(steps), "expected_steps": int(round(wall / 1e-3)),
            "miss_percent": 100.0 * misses / max(steps + skipped, 1), "misses": int(misses),
            "applied_percent": 100.0 * applied / max(steps, 1), "waited": int(waited),
            "lateness_p99_us_run": float(last["start lateness p99 [us] (total)"]),
            "lateness_max_us_run": float(last["start lateness max [us] (total)"]),
            "lateness_p99_us_worst_second": max(
                float(v["start lateness p99 [us] (period)"]) for v in periods),
            "scheduling": {"plant": last["scheduling"], "controller": next(
                (v["scheduling"] for _, v in reversed(_of(samples, "controller"))), "?")},
            "rss_mib": rss, "exit_codes": codes}


def run(sections, args, progress=print) -> dict:
    from torque_control_ros.scheduling import fifo_available

    domain = 60 + os.getpid() % 30
    out = {}
    if "closed_loop" in sections:
        rows = []
        for executor in ("events", "single_threaded"):
            progress(f"bench: ping-pong ({executor} executor)")
            base = pingpong(executor, 5000, domain)
            progress(f"bench: lockstep loop ({executor} executor)")
            loop = closed_loop(domain, executor)
            ratio = loop["steps_per_s"] / base["round_trips_per_s"]
            # the floor of one step: a bare round trip plus both nodes' critical paths
            floor_us = (1e6 / base["round_trips_per_s"] + loop["controller_critical_us"]
                        + loop["plant_critical_us"])
            rows.append([executor, f"{base['round_trips_per_s']:.0f}",
                         f"{loop['steps_per_s']:.0f}", f"{ratio:.2f}",
                         "yes" if ratio >= 0.7 else "**no**",
                         f"{1e6 / loop['steps_per_s']:.0f}",
                         f"{1e6 / base['round_trips_per_s']:.0f}",
                         f"{loop['controller_critical_us']:.0f} "
                         f"({loop['controller_critical_cpu_us']:.0f})",
                         f"{loop['plant_critical_us']:.0f} ({loop['plant_critical_cpu_us']:.0f})",
                         f"{floor_us:.0f}",
                         f"{1e6 / floor_us / base['round_trips_per_s']:.2f}",
                         f"{loop['real_time_factor']:.2f}"])
            out.setdefault("raw", {})[executor] = {"pingpong": base, "loop": loop}
        out["closed_loop"] = {
            "title": "2. Closed-loop rate in lockstep",
            "text": [f"Plant (lockstep) + controller (`{HEAVY_LAW}` with the "
                     f"`{QP[0]}` QP, {QP[1]}) + trajectory, 3 processes, vs a bare rclpy "
                     "JointState -> Float64MultiArray ping-pong between two processes with "
                     "the same executor (the limit). Target: ratio >= 0.7. Measured by the "
                     "nodes themselves (their /diagnostics; nothing else subscribes "
                     "/joint_states). A step cannot be shorter than its floor: one bare round "
                     "trip plus the controller's critical path (state in -> command "
                     "published) plus the plant's (command in -> next state published); "
                     "\"best ratio\" is the ratio at that floor (wall times; in brackets the "
                     "CPU time of the node's thread in them: the rest is waiting for a core).",
                     ""],
            "header": ["executor", "ping-pong [round trips/s]", "loop [steps/s]", "ratio",
                       "ratio >= 0.7", "step [us]", "round trip [us]",
                       "controller critical path [us] (CPU)", "plant critical path [us] (CPU)",
                       "floor [us]", "best ratio", "real-time factor (1 kHz)"],
            "rows": rows}
    if {"realtime", "recorder", "replay"} & set(sections):
        seconds = args.realtime_seconds
        path = os.path.join(tempfile.mkdtemp(), "bench.mcap")
        fifo = fifo_available()
        from . import timer_floor

        progress("bench: the machine's timer floor (a bare thread sleeping to 1 ms deadlines)")
        floor = timer_floor.run(FLOOR_SECONDS, PLANT_PRIORITY if fifo else 0)
        progress(f"bench: real-time run at 1 kHz for {seconds:.0f} s, recorded"
                 + (" (plant and controller SCHED_FIFO)" if fifo else ""))
        rt = realtime(domain, seconds, path, fifo)
        rt["timer_floor"] = floor
        met = "met" if rt["miss_percent"] < 1.0 else "**not met**"
        out["realtime"] = {
            "title": "3. Real-time mode at 1 kHz",
            "text": [f"{rt['window_s']:.0f} s (after a 2 s warm-up) with controller, "
                     "trajectory and recorder running; measured by the plant itself against "
                     "its own 1 ms period (/diagnostics; the bench subscribes nothing else). "
                     f"Scheduling: plant {rt['scheduling']['plant']}, controller "
                     f"{rt['scheduling']['controller']}" + ("" if fifo else
                                                            " (SCHED_FIFO refused here)") +
                     f". Steps {rt['steps']} of {rt['expected_steps']} due; deadline misses "
                     f"{rt['miss_percent']:.2f} % ({rt['misses']}; target < 1 %: {met}; a "
                     "miss: the state published after the next step was due); start "
                     f"lateness p99 {rt['lateness_p99_us_run']:.0f} us (whole run; worst "
                     f"second {rt['lateness_p99_us_worst_second']:.0f} us), max "
                     f"{rt['lateness_max_us_run']:.0f} us, vs the period 1000 us; steps with "
                     f"a fresh command {rt['applied_percent']:.1f} %; waits for a late "
                     f"answer {rt['waited']} (each one misses a step or more). The limit, "
                     f"the machine's timer floor (`bench.timer_floor`, {FLOOR_SECONDS:.0f} s "
                     "just before, nothing else running): a bare thread "
                     f"({floor['policy']}) sleeping to 1 ms deadlines as the plant does, "
                     f"busy {floor['work_us']:.0f} us after each wake-up (about a plant "
                     "step), woke too late to finish before the next step on "
                     f"{floor['too_late_percent']:.2f} % of {floor['periods']} periods "
                     f"(wake-up lateness p50 {floor['late_p50_us']:.0f} us, p99 "
                     f"{floor['late_p99_us']:.0f} us, max {floor['late_max_us']:.0f} us).",
                     ""]}
        from . import recording

        out.update(recording.sections(domain, path, seconds, args, progress))
        out["memory"] = {"title": "6. Peak memory (RSS) per node",
                         "header": ["node", "peak RSS [MiB]"],
                         "rows": [[k, f"{v:.0f}"] for k, v in sorted(rt["rss_mib"].items())]}
        out["raw_realtime"] = rt
    return out
