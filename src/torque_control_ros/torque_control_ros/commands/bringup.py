"""`torque-control bringup`: the simulated run as separate node processes, without `ros2 launch`.

Starts the recorder (unless `--no-record`; into runs/<UTC timestamp>.mcap), the controller,
the trajectory and the plant at once, each with `--ros-args --params-file CONFIG` (a standard
ROS 2 params file: `node_name: ros__parameters: ...`; every node reads its own section). The
order does not matter: the start handshake is the nodes' own (with a recorder, plant and
controller and trajectory get `wait_for_recorder:=true`: the first step waits until the
recorder is matched),
as under `ros2 launch torque_control_ros sim.launch.py`. Prints a progress line about once
per second (sim time from /clock, tracking error from /controller/tracking_error), and one
at the end of a `--duration` run (a run shorter than a second's wall had none). At
`--duration` seconds of sim time, on Ctrl-C or SIGTERM, or when a node dies, it stops the
nodes all at once (SIGINT, then SIGTERM, then SIGKILL after a timeout), as launch does: the
recorder drains what is in flight, the others wait for its acknowledgements. A recorder that
ends on a full disk ends the recording only: the run goes on, and bringup reports it at the
end (exit code 1). Exit code 0 only if every node ran to the end and exited with 0.
The children run in their own process groups with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unless the user's environment sets it (a controller and a robot on two hosts).
`--time-scaling` and `--time-scaling-margin` are the trajectory node's `time_scaling` and
`time_scaling.torque_margin` (over the config's).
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
from torque_control.time_scaling import TIME_SCALINGS

from torque_control_runs import contract, params_file
from torque_control_runs.cli_args import choice, number, output_file

from ..param_check import ALLOW_UNKNOWN

from ..node_runtime import StopFlag

NODES = ("controller", "trajectory", "plant")
RECORDER = contract.RECORDER
EXIT_DISK_FULL = 3      # the recorder's exit code when the disk is full (recorder_node)
STOP_TIMEOUT = 10.0     # [s] per signal before the next, harder one
STALL_TIMEOUT = 60.0    # [s] wall without sim time advancing: the run is stuck
# [s] wall: a node that exits this soon after its start (or before sim time runs) failed at
# start (its configuration); bringup stops at once, with the node's last stderr line, exit 2
START_WINDOW = 20.0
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
    parser.add_argument("--time-scaling", metavar="NAME", type=choice("time scaling",
                                                                      TIME_SCALINGS),
                        help="the trajectory node's time_scaling: none, or limits (retimed "
                             "within the margin x its torque_limits; default: the config's)")
    parser.add_argument("--time-scaling-margin", metavar="M",
                        type=number(0.0, 1.0, lower_inclusive=False),
                        help="the trajectory node's time_scaling.torque_margin, in (0, 1]")


def run(args) -> int:
    config = os.path.abspath(args.config)
    _check_config(config, args.allow_unknown)
    if args.output and not args.no_record:
        output_file(args.output, "--output")
    allow = ("-p", f"{ALLOW_UNKNOWN}:=true") if args.allow_unknown else ()
    from ament_index_python.packages import get_package_prefix

    lib = os.path.join(get_package_prefix("torque_control_ros"), "lib", "torque_control_ros")
    # this process and its children: on this host unless the user chose otherwise
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stop = StopFlag.install()
    probe = _Probe()
    children: dict[str, subprocess.Popen] = {}
    at_start = False
    try:
        recorder = os.path.join(lib, RECORDER)
        record = not args.no_record and os.path.exists(recorder)
        if record:
            output = args.output or contract.default_recording_path()
            children[RECORDER] = _start(recorder, config, "-p", f"output:={output}", *allow)
            print(f"bringup: recording into {output}", flush=True)
        handshake = ("-p", "wait_for_recorder:=true") if record else ()
        for name in NODES:
            extra = _time_scaling(args) if name == "trajectory" else ()
            children[name] = _start(os.path.join(lib, name), config, *handshake, *allow,
                                    *extra)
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
    recording_cut = codes.get(RECORDER) == EXIT_DISK_FULL
    if at_start:  # the node's own reason (its last stderr error line), at once
        proc = children[died]
        proc.forwarder.join(timeout=2.0)  # its last lines
        print(f"torque-control bringup: error: {died} exited at start with {codes[died]}: "
              f"{proc.last_line or 'no message'}", file=sys.stderr, flush=True)
        return 2
    for name, code in codes.items():
        if code != 0 and not (name == RECORDER and recording_cut):
            print(f"bringup: {name} exited with {code}", flush=True)
    if died:
        print(f"bringup: {died} died during the run", flush=True)
    if recording_cut:
        print(f"bringup: the recording ended early: the disk was full (the file is readable "
              f"up to the cut: {output})", flush=True)
        return 1
    return 1 if died or any(codes.values()) else 0


def _time_scaling(args) -> tuple[str, ...]:
    """The trajectory node's `-p` overrides of --time-scaling, --time-scaling-margin."""
    out = ("-p", f"time_scaling:={args.time_scaling}") if args.time_scaling else ()
    if args.time_scaling_margin is not None:
        out += ("-p", f"time_scaling.torque_margin:={args.time_scaling_margin!r}")
    return out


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
    """The node with its stderr passed through; `last_line`: its last [ERROR] line, else its
    last non-empty one (a line logged while it exits must not hide the reason)."""
    proc = subprocess.Popen([executable, "--ros-args", "--params-file", config, *extra],
                            env=dict(os.environ), start_new_session=True,
                            stderr=subprocess.PIPE, text=True, errors="replace")
    proc.last_line, proc.started_at = None, time.monotonic()

    def forward() -> None:
        for line in proc.stderr:
            sys.stderr.write(line)
            sys.stderr.flush()
            text = line.strip()
            if text and (text.startswith("[ERROR]")
                         or not (proc.last_line or "").startswith("[ERROR]")):
                proc.last_line = text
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

    def spin_once(self) -> None:
        self.executor.spin_once(timeout_sec=0.05)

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
            code = proc.poll()
            if code is not None and not (name == RECORDER and code == EXIT_DISK_FULL):
                return name
            if code is not None and name == RECORDER and not getattr(proc, "reported", False):
                proc.reported = True
                print("bringup: the recorder stopped: disk full; the run goes on", flush=True)
        if time.monotonic() >= next_print:
            next_print += PROGRESS_PERIOD
            print(_progress(probe), flush=True)
        if duration is not None and probe.t >= duration:  # the last line: where it ended
            print(_progress(probe), flush=True)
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
    """`first` (SIGINT) to every node at once (as launch does on Ctrl-C; the recorder
    drains, the others flush to it); escalate to SIGTERM and SIGKILL after STOP_TIMEOUT
    each; return name -> exit code."""
    for sig in dict.fromkeys((first, signal.SIGTERM, signal.SIGKILL)):
        running = [n for n in children if children[n].poll() is None]
        for name in running:
            children[name].send_signal(sig)
        deadline = time.monotonic() + STOP_TIMEOUT
        for name in running:
            try:
                children[name].wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"bringup: {name} ignored {signal.Signals(sig).name}", flush=True)
    return {n: children[n].wait() for n in children}
