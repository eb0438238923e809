"""The ROS benchmarks: lockstep loop rate vs the bare ping-pong, real-time deadline misses,
recorder throughput, replay speed and the nodes' peak memory.

Each runs the real node executables (plant, controller, trajectory, recorder) as separate
processes on a private ROS_DOMAIN_ID; an observer node in this process counts and times
`/joint_states`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time

import numpy as np

from .transport import peak_rss_mib, pingpong, ros_env, stop

HEAVY_LAW = "passivity_adaptive"  # the most expensive law without the QP (see section 1)
QP = ("mass_inverse", "primal")


def _exe(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise RuntimeError(f"executable {name!r} not on PATH: source scripts/env.sh")
    return path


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
                 record: str | None = None, executor: str = "events"):
        env = ros_env(domain_id)
        self.logs = tempfile.TemporaryDirectory()
        common = dict(executor=executor)
        specs = {
            "plant": _params(mode=mode, **common),
            "controller": _params(controller_type=law, **{"torque_qp.enabled": qp,
                                  "torque_qp.weighting": QP[0], "torque_qp.solver": QP[1]},
                                  **common),
            "trajectory": _params(**common),
        }
        if record:
            specs["recorder"] = _params(output=record)
        self.procs = {}
        for name, args in specs.items():
            log = open(os.path.join(self.logs.name, name + ".log"), "w")
            self.procs[name] = subprocess.Popen([_exe(name)] + args, env=env, stdout=log,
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


def _observe(domain_id: int, seconds: float, warmup: float, wait_for: float = 60.0):
    """Arrival wall times and sim stamps of /joint_states over `seconds` after `warmup`."""
    os.environ.update(ros_env(domain_id))
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from torque_control_runs.contract import STATE_TOPIC, stamp_ns

    from torque_control_ros.node_runtime import SUBSCRIBE_QOS

    rclpy.init()
    node = rclpy.create_node("bench_observer")
    arrivals, stamps = [], []

    def on_state(msg):
        arrivals.append(time.perf_counter())
        stamps.append(stamp_ns(msg.header.stamp) * 1e-9)

    node.create_subscription(JointState, STATE_TOPIC, on_state, SUBSCRIBE_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.perf_counter() + wait_for
        while not arrivals and time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not arrivals:
            raise RuntimeError("no /joint_states within the start-up time")
        start = arrivals[-1] + warmup
        while time.perf_counter() < start + seconds:
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    a, s = np.array(arrivals), np.array(stamps)
    keep = (a >= start) & (a < start + seconds)
    return a[keep], s[keep]


def _observed_run(nodes: Nodes, domain_id: int, seconds: float):
    """(arrivals, stamps, peak RSS per node, exit codes) of one run of `nodes`."""
    try:
        arrivals, stamps = _observe(domain_id, seconds, warmup=2.0)
        rss = nodes.peak_rss()
    finally:
        codes = nodes.stop()
    return arrivals, stamps, rss, codes


def closed_loop(domain_id: int, executor: str, seconds: float = 10.0) -> dict:
    arrivals, stamps, rss, codes = _observed_run(
        Nodes(domain_id, "lockstep", executor=executor), domain_id, seconds)
    steps = len(arrivals)
    return {"steps_per_s": steps / seconds, "real_time_factor": (stamps[-1] - stamps[0]) /
            (arrivals[-1] - arrivals[0]) if steps > 1 else 0.0, "rss_mib": rss,
            "exit_codes": codes}


def realtime(domain_id: int, seconds: float, record_path: str) -> dict:
    arrivals, stamps, rss, codes = _observed_run(
        Nodes(domain_id, "realtime", record=record_path), domain_id, seconds)
    period = np.diff(arrivals)
    dt = float(np.median(np.diff(stamps)))
    # A step misses its deadline when its state arrives more than one period late against
    # the wall-clock schedule started at the first observed state.
    schedule = arrivals[0] + (stamps - stamps[0])
    late = arrivals - schedule
    return {"dt": dt, "states": len(arrivals), "expected_states": int(round(seconds / dt)),
            "miss_percent": 100.0 * float(np.mean(np.diff(late) > dt)) if len(late) > 1 else 100.0,
            "jitter_p99_us": float(np.percentile(np.abs(period - dt), 99) * 1e6),
            "rss_mib": rss, "exit_codes": codes}


def run(sections, args, progress=print) -> dict:
    domain = 60 + os.getpid() % 30
    out = {}
    if "closed_loop" in sections:
        rows = []
        for executor in ("events", "single_threaded"):
            progress(f"bench: ping-pong ({executor} executor)")
            base = pingpong(executor, 5000, domain)
            progress(f"bench: lockstep loop ({executor} executor)")
            loop = closed_loop(domain, executor)
            rows.append([executor, f"{base['round_trips_per_s']:.0f}",
                         f"{loop['steps_per_s']:.0f}",
                         f"{loop['steps_per_s'] / base['round_trips_per_s']:.2f}",
                         f"{loop['real_time_factor']:.2f}"])
            out.setdefault("raw", {})[executor] = {"pingpong": base, "loop": loop}
        out["closed_loop"] = {
            "title": "2. Closed-loop rate in lockstep",
            "text": [f"Plant (lockstep) + controller (`{HEAVY_LAW}` with the "
                     f"`{QP[0]}` QP, {QP[1]}) + trajectory, 3 processes, vs a bare rclpy "
                     "JointState -> Float64MultiArray ping-pong between two processes. "
                     "Targets: ratio >= 0.7, >= 1000 steps/s.", ""],
            "header": ["executor", "ping-pong [round trips/s]", "loop [steps/s]", "ratio",
                       "real-time factor (1 kHz)"], "rows": rows}
    if {"realtime", "recorder", "replay"} & set(sections):
        seconds = args.realtime_seconds
        path = os.path.join(tempfile.mkdtemp(), "bench.mcap")
        progress(f"bench: real-time run at 1 kHz for {seconds:.0f} s, recorded")
        rt = realtime(domain, seconds, path)
        out["realtime"] = {
            "title": "3. Real-time mode at 1 kHz",
            "text": [f"{seconds:.0f} s with controller, trajectory and recorder running. "
                     f"States received {rt['states']} of {rt['expected_states']}; deadline "
                     f"misses {rt['miss_percent']:.2f} % (target < 1 %); period jitter p99 "
                     f"{rt['jitter_p99_us']:.0f} us.", ""]}
        from . import recording

        out.update(recording.sections(domain, path, seconds, args, progress))
        out["memory"] = {"title": "6. Peak memory (RSS) per node",
                         "header": ["node", "peak RSS [MiB]"],
                         "rows": [[k, f"{v:.0f}"] for k, v in sorted(rt["rss_mib"].items())]}
        out["raw_realtime"] = rt
    return out

