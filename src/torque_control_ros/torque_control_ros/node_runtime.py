"""What every node process shares: one main loop (`run`), one persistent executor, clean
exit on Ctrl-C/SIGTERM, the QoS profiles of `torque_control_runs.contract`, Fast DDS's
reader profile (`use_reader_profile`).

The Jazzy pattern: rclpy.init(); spin in try/except (KeyboardInterrupt,
ExternalShutdownException); finally node.destroy_node(), rclpy.try_shutdown().

SIGINT and SIGTERM only raise a stop flag; the spin loop checks it between callbacks (and at
least every `STOP_POLL` s while idle), so a signal never lands inside a callback half way
through a publish, and the process ends with 0 and no traceback. (rclpy's own handler
shuts the context down at once, which makes a running callback's next publish fail.)
A second signal while the node stops (a terminal's Ctrl-C and launch's forwarded one) only
raises the flag again: the drain and the close run to the end, and the exit code stays.
A configuration error (`TorqueControlError`, or a parameter of the wrong type) is printed
on one line and exits with 2.

On the way out nothing published is lost: a node's `quiesce()`, if it has one (the realtime
plant), stops what publishes on its own thread; its `drain(executor)`, if it has one (the
recorder), takes what is still in flight, and every reliable publisher waits (at most
`FLUSH_TIMEOUT`) until its readers have acknowledged every sample before the node is
destroyed (a process that exits at once takes its unsent samples with it).
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from torque_control.errors import TorqueControlError
from torque_control_runs import contract

from . import param_check

EXECUTORS = {"events": EventsExecutor, "single_threaded": SingleThreadedExecutor}
# Lockstep loop of the three nodes on the iiwa (2 shared cores, load 4-7), sim steps per wall
# second: events 657-1094 (pd_gravity), 870-924 (passivity_adaptive); single_threaded
# 530-555 and 422-515. The events executor is the faster one.
DEFAULT_EXECUTOR = "events"
STOP_POLL = 0.1  # [s] longest wait between two checks of the stop flag
# [s] all publishers together, for their readers' acknowledgements: longer than Fast DDS's
# 3 s heartbeat period, after which a reader that missed a sample asks for it again
FLUSH_TIMEOUT = 5.0

_QOS_POLICIES = {"reliability": QoSReliabilityPolicy, "durability": QoSDurabilityPolicy}


def qos_profile(plain: dict) -> QoSProfile:
    """rclpy's QoSProfile of a contract QoS ({"reliability": "reliable", "depth": 10, ...})."""
    return QoSProfile(**{k: _QOS_POLICIES[k][v.upper()] if k in _QOS_POLICIES else v
                         for k, v in plain.items()})


PUBLISH_QOS = qos_profile(contract.PUBLISH_QOS)
SUBSCRIBE_QOS = qos_profile(contract.SUBSCRIBE_QOS)
LATCHED_QOS = qos_profile(contract.LATCHED_QOS)
APPLIED_QOS = qos_profile(contract.APPLIED_QOS)


def matched_with(node, publisher, required: str) -> bool:
    """The start handshake: the graph shows `required` (a node name) subscribed to the
    publisher's topic, and the publisher is matched with every subscription the graph shows
    there (DDS matching, not only discovery: what it publishes from now on reaches them)."""
    subscriptions = node.get_subscriptions_info_by_topic(publisher.topic_name)
    if required and not any(s.node_name == required for s in subscriptions):
        return False
    return publisher.get_subscription_count() >= max(len(subscriptions), 1)


def declare_executor(node) -> str:
    names = ", ".join(EXECUTORS)
    name = node.declare_parameter("executor", DEFAULT_EXECUTOR, ParameterDescriptor(
        description=f"rclpy executor of the process: {names}", read_only=True)).value
    if name not in EXECUTORS:
        raise TorqueControlError(f"executor: unknown {name!r}; use one of {names}")
    return name


class StopFlag:
    """Set by SIGINT and SIGTERM (`install`); with `interrupt`, the signal also raises
    KeyboardInterrupt (a scripted run that waits inside its own loops)."""

    raised = False

    def __init__(self, interrupt: bool = False):
        self.interrupt = interrupt

    def __call__(self, signum, frame) -> None:
        self.raised = True
        if self.interrupt:
            raise KeyboardInterrupt

    @classmethod
    def install(cls, interrupt: bool = False) -> "StopFlag":
        stop = cls(interrupt)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, stop)
        return stop


def flush(node, timeout: float = FLUSH_TIMEOUT) -> bool:
    """Wait until every sample the node's reliable publishers sent is acknowledged by their
    readers (a reader that goes away counts as done); False if `timeout` [s] ran out."""
    deadline = time.monotonic() + timeout
    done = True
    for publisher in list(node.publishers):
        left = max(0.0, deadline - time.monotonic())
        try:
            done &= publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: BLE001 - a publisher whose context is gone: nothing to wait
            continue
    return done


# Fast DDS caps a reader's history at 5000 samples (its default resource limits), whatever
# depth the QoS asks for: with depth 100000, a reader 8 s behind a 1 kHz stream lost 4225 of
# 15000 samples; with this default reader profile, none.
READER_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_reader_profile() -> None:
    """Before rclpy.init: the shipped default reader profile (config/fastdds_readers.xml),
    unless the user gave Fast DDS a profile file of their own (then theirs applies)."""
    if any(os.environ.get(name) for name in READER_PROFILE_VARIABLES):
        return
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = get_package_share_directory("torque_control_ros")
    except PackageNotFoundError:  # not installed (imported from a source tree)
        return
    path = os.path.join(share, "config", "fastdds_readers.xml")
    if os.path.isfile(path):
        os.environ[READER_PROFILE_VARIABLES[0]] = path


class Throttle:
    """At most one `due()` per `period` [s]: the guard of a log line on a per-step path.
    rclpy's own `throttle_duration_sec` looks up the caller's frame and source on every
    call, logged or not: 220-380 us each here, on a 1 ms step that is already late."""

    def __init__(self, period: float):
        self.period, self.last = period, -float("inf")

    def due(self) -> bool:
        now = time.monotonic()
        if now - self.last < self.period:
            return False
        self.last = now
        return True


STOPPED_BY_NODE = 3  # `run`'s code when the node ended itself with a `stop_on` exception


def run(node_factory, args=None, work=None, stop_on: type[Exception] | None = None,
        scheduled: str | None = None) -> int:
    """Create the node, spin it on its executor (`node.executor_name`) until a signal, or
    run `work(node, executor) -> exit code`; clean up and return the exit code (0 after a
    signal, 130 when it cut `work` short; 2 on a configuration error; STOPPED_BY_NODE when a
    callback raised `stop_on`, whose message is printed on one line). The node's `close()`,
    if it has one, runs before it is destroyed. With `scheduled` (the node's name) its
    `scheduling.*` parameters are applied before rclpy.init (`scheduling`)."""
    stop = StopFlag.install(interrupt=work is not None)
    argv = sys.argv if args is None else args
    if scheduled:
        from . import scheduling  # before rclpy.init: DDS threads inherit the policy

        try:
            scheduling.apply_from_args(scheduled, argv)
        except TorqueControlError as exc:
            print(f"[ERROR] {exc}", file=sys.stderr)
            return 2
    use_reader_profile()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # e.g. a params file rcl cannot parse
        print(f"[ERROR] {str(exc).splitlines()[0] if str(exc) else 'rcl init failed'}",
              file=sys.stderr)
        return 2
    node, executor, code = None, None, 0
    try:
        node = node_factory()
        param_check.check_overrides(node, argv)  # a typo in its params file: exit 2
        executor = EXECUTORS[node.executor_name]()
        executor.add_node(node)
        # What start-up built lives as long as the process: out of the collector's reach, so
        # a full collection does not walk it (a pause of milliseconds inside a loop step)
        gc.collect()
        gc.freeze()
        if work is not None:
            code = work(node, executor)
        while work is None and not stop.raised:  # one callback (or timeout) a turn
            executor.spin_once(timeout_sec=STOP_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130 if work is not None else 0
    except (TorqueControlError, ParameterException) as exc:
        print(f"[ERROR] {exc}", file=sys.stderr)
        code = 2
    except Exception as exc:
        if stop_on is None or not isinstance(exc, stop_on):
            raise
        print(f"[ERROR] {exc}", file=sys.stderr, flush=True)
        code = STOPPED_BY_NODE
    finally:
        StopFlag.install()  # a second signal (launch forwards Ctrl-C) cannot cut the close
        if node is not None:
            getattr(node, "quiesce", lambda: None)()
            if code == 0 and executor is not None and hasattr(node, "drain"):
                node.drain(executor)
            flush(node)
            getattr(node, "close", lambda: None)()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig in (signal.SIGINT, signal.SIGTERM):  # the process ends with `code`: a late
            signal.signal(sig, signal.SIG_IGN)        # signal (Python's exit resets handlers)
    return code
