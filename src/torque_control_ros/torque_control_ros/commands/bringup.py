"""`torque-control bringup`: the simulated run as separate node processes, without `ros2 launch`.

Starts the recorder (unless `--no-record`; into runs/<UTC timestamp>.mcap), the controller,
the trajectory and the plant, each with `--ros-args --params-file CONFIG` (a standard ROS 2
params file: `node_name: ros__parameters: ...`; every node reads its own section). Prints a
progress line about once per second (sim time from /clock, tracking error from
/controller/tracking_error). At `--duration` seconds of sim time, on Ctrl-C or SIGTERM, or
when a node dies, it stops the nodes (SIGINT, then SIGTERM, then SIGKILL after a timeout):
the plant first, the recorder last. Exit code 0 only if every node ran to the end and exited with 0.
The children run in their own process groups with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
from torque_control.errors import TorqueControlError

from torque_control_runs import contract, params_file
from torque_control_runs.cli_args import number, output_file

from ..param_check import ALLOW_UNKNOWN

from ..node_runtime import StopFlag

NODES = ("controller", "trajectory", "plant")  # start order
RECORDER = "recorder"
STOP_TIMEOUT = 10.0     # [s] per signal before the next, harder one
RECORDER_DRAIN = 1.0    # [s] for the recorder to take the samples still in flight (the
# writers keep 1 s of them; the controller may warn meanwhile that states stopped)
STALL_TIMEOUT = 60.0    # [s] wall without sim time advancing: the run is stuck
STARTUP_TIMEOUT = 30.0  # [s] wall for the recorder, or the controller, to appear
# [s] wall: a node that exits this soon after its start (or before sim time runs) failed at
# start (its configuration); bringup stops at once, with the node's last stderr line, exit 2
START_WINDOW = 20.0
COMMANDS = contract.COMMAND_TOPIC
# [s] after the graph shows them: the other participants' discovery of each other, so that
# the recorder has the controller's topics matched before the first step
DISCOVERY_SETTLE = 0.5
PROGRESS_PERIOD = 1.0   # [s] wall


def add_arguments(parser) -> None:
    parser.add_argument("--config", default="config/sim.yaml", metavar="YAML",
                        help="ROS 2 params file of the nodes (default: %(default)s)")
    parser.add_argument("--duration", type=number(0.0, 7 * 24 * 3600.0, False, "s"), metavar="S",
                        help="stop after this much sim time [s] (default: run until Ctrl-C)")
    parser.add_argument("--no-record", action="store_true",
                        help="do not start the recorder")
    parser.add_argument("--output", metavar="RUN.mcap",
                        help="recording file (default: runs/<UTC timestamp>.mcap)")
    parser.add_argument("--allow-unknown", action="store_true",
                        help="warn about unknown node or parameter names in the config "
                             "instead of refusing it")


def run(args) -> int:
    config = os.path.abspath(args.config)
    _check_config(config, args.allow_unknown)
    if args.output and not args.no_record:
        output_file(args.output, "--output")
    allow = ("-p", f"{ALLOW_UNKNOWN}:=true") if args.allow_unknown else ()
    from ament_index_python.packages import get_package_prefix

    lib = os.path.join(get_package_prefix("torque_control_ros"), "lib", "torque_control_ros")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this process and children
    stop = StopFlag.install()
    probe = _Probe()
    children: dict[str, subprocess.Popen] = {}
    at_start = False
    try:
        recorder = os.path.join(lib, RECORDER)
        if not args.no_record and os.path.exists(recorder):
            output = args.output or contract.default_recording_path()
            children[RECORDER] = _start(recorder, config, "-p", f"output:={output}", *allow)
            print(f"bringup: recording into {output}", flush=True)
            # The others start once it is up, so that it records the run from its start.
            probe.spin_until(lambda: RECORDER in probe.node_names() or stop.raised
                             or _exited(children), STARTUP_TIMEOUT)
        for name in NODES:
            if _exited(children):
                break
            if name == "plant":  # last: the loop starts once the others see each other
                probe.spin_until(lambda: stop.raised or _exited(children) or probe.sees(
                    COMMANDS, RECORDER in children), STARTUP_TIMEOUT)
                probe.spin_until(lambda: stop.raised or _exited(children), DISCOVERY_SETTLE)
                if _exited(children):
                    break
            extra = ("-p", "wait_for_subscribers:=2") if name == "plant" and \
                RECORDER in children else ()  # the controller and the recorder
            children[name] = _start(os.path.join(lib, name), config, *extra, *allow)
        print("bringup: started " + ", ".join(f"{n} (pid {p.pid})"
                                              for n, p in children.items()), flush=True)
        died = _exited(children) or _watch(probe, children, args.duration, stop)
        at_start = died in children and (not probe.clock_seen or time.monotonic()
                                          - children[died].started_at < START_WINDOW)
    finally:
        # after a start failure the others may still be importing: SIGTERM ends such a
        # process quietly (SIGINT would raise KeyboardInterrupt, a traceback); a running
        # node takes either as its stop
        codes = _stop_all(children, signal.SIGTERM if at_start else signal.SIGINT)
        probe.close()
    if at_start:  # the node's own reason (its last stderr line), at once
        proc = children[died]
        proc.forwarder.join(timeout=2.0)  # its last lines
        print(f"torque-control bringup: error: {died} exited at start with {codes[died]}: "
              f"{proc.last_line or 'no message'}", file=sys.stderr, flush=True)
        return 2
    for name, code in codes.items():
        if code != 0:
            print(f"bringup: {name} exited with {code}", flush=True)
    if died:
        print(f"bringup: {died} died during the run", flush=True)
    return 1 if died or any(codes.values()) else 0


def _check_config(path: str, allow_unknown: bool) -> None:
    """A params file whose sections name the nodes bringup starts (or wildcards); the
    parameter names each node checks itself at start (`param_check`)."""
    sections = params_file.read(path)
    problems = params_file.unknown_nodes(path, sections, (*NODES, RECORDER))
    if problems and not allow_unknown:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise TorqueControlError(f"{problems[0]}{more}; --allow-unknown ignores it")
    for line in problems:
        print(f"bringup: warning: {line} (ignored: --allow-unknown)", file=sys.stderr,
              flush=True)


def _start(executable: str, config: str, *extra: str) -> subprocess.Popen:
    """The node with its stderr passed through; `last_line`: its last non-empty line."""
    proc = subprocess.Popen([executable, "--ros-args", "--params-file", config, *extra],
                            env=dict(os.environ), start_new_session=True,
                            stderr=subprocess.PIPE, text=True, errors="replace")
    proc.last_line, proc.started_at = None, time.monotonic()

    def forward() -> None:
        for line in proc.stderr:
            sys.stderr.write(line)
            sys.stderr.flush()
            if line.strip():
                proc.last_line = line.strip()
    proc.forwarder = threading.Thread(target=forward, daemon=True)
    proc.forwarder.start()
    return proc


def _exited(children: dict) -> str | None:
    """The first node (in start order) that has exited, or None."""
    return next((n for n, p in children.items() if p.poll() is not None), None)


class _Probe:
    """bringup's own node: the graph, sim time (/clock), the latest tracking error."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray

        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("bringup")
        self.t, self.error, self.since = 0.0, None, time.monotonic()
        self.clock_seen = False  # before the first /clock a node that exits failed at start
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Clock, contract.CLOCK_TOPIC, self._on_clock, qos)
        self.node.create_subscription(Float64MultiArray, contract.ERROR_TOPIC,
                                      self._on_error, qos)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_clock(self, msg) -> None:
        self.t, self.since = contract.stamp_ns(msg.clock) * 1e-9, time.monotonic()
        self.clock_seen = True

    def _on_error(self, msg) -> None:
        self.error = np.asarray(msg.data)

    def node_names(self) -> list[str]:
        return self.node.get_node_names()

    def sees(self, topic: str, recorded: bool) -> bool:
        """The controller publishes `topic` (and the recorder subscribes to it)."""
        if not any(p.node_name == "controller"
                   for p in self.node.get_publishers_info_by_topic(topic)):
            return False
        return not recorded or any(s.node_name == RECORDER
                                   for s in self.node.get_subscriptions_info_by_topic(topic))

    def spin_once(self) -> None:
        self.executor.spin_once(timeout_sec=0.05)

    def spin_until(self, done, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self.spin_once()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def _watch(probe: _Probe, children: dict, duration: float | None, stop) -> str | None:
    """Until the end of the run; return the name of a node that died, if one did."""
    next_print = time.monotonic() + PROGRESS_PERIOD
    probe.since = time.monotonic()
    while not stop.raised:
        probe.spin_once()
        for name, proc in children.items():
            if proc.poll() is not None:
                return name
        if time.monotonic() >= next_print:
            next_print += PROGRESS_PERIOD
            print(_progress(probe), flush=True)
        if duration is not None and probe.t >= duration:
            print(f"bringup: reached {duration:g} s of sim time", flush=True)
            return None
        if time.monotonic() - probe.since > STALL_TIMEOUT:
            print(f"bringup: sim time stuck at {probe.t:.3f} s for {STALL_TIMEOUT:g} s",
                  flush=True)
            return "the loop"
    print("bringup: stopping", flush=True)
    return None


def _progress(probe: _Probe) -> str:
    if probe.error is None:
        return f"bringup: t = {probe.t:7.3f} s  (no tracking error yet)"
    e = probe.error[:probe.error.size // 2]  # e, then ed
    return (f"bringup: t = {probe.t:7.3f} s  |e| = {np.linalg.norm(e):.3e} rad  "
            f"max |e_i| = {np.max(np.abs(e)):.3e} rad")


def _stop_all(children: dict, first=signal.SIGINT) -> dict:
    """SIGINT the plant (the loop stops), then, after the recorder has drained the last
    samples, the other nodes, then the recorder; escalate to SIGTERM and SIGKILL after
    STOP_TIMEOUT each; return name -> exit code."""
    groups = [[n for n in children if n == "plant"],
              [n for n in children if n not in ("plant", RECORDER)],
              [n for n in children if n == RECORDER]]
    codes = {}
    for group in groups:
        for sig in dict.fromkeys((first, signal.SIGTERM, signal.SIGKILL)):
            running = [n for n in group if children[n].poll() is None]
            for name in running:
                children[name].send_signal(sig)
            deadline = time.monotonic() + STOP_TIMEOUT
            for name in running:
                try:
                    children[name].wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    print(f"bringup: {name} ignored {signal.Signals(sig).name}", flush=True)
        codes.update({n: children[n].wait() for n in group})
        if group is groups[0] and RECORDER in children and children[RECORDER].poll() is None:
            time.sleep(RECORDER_DRAIN)  # while the loop's last samples are still held
    return codes
