"""What every node process shares: one persistent executor, clean exit on Ctrl-C/SIGTERM.

SIGINT and SIGTERM only raise a stop flag; the spin loop checks it between callbacks (and at
least every `STOP_POLL` s while idle), so a signal never lands inside a callback half way
through a publish, and the process ends with 0 and no traceback. (rclpy's own handler
shuts the context down at once, which makes a running callback's next publish fail.)
A configuration error (`TorqueControlError`, or a parameter of the wrong type) is printed
on one line and exits with 2.
"""

from __future__ import annotations

import signal
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from torque_control.errors import TorqueControlError

EXECUTORS = {"events": EventsExecutor, "single_threaded": SingleThreadedExecutor}
# Lockstep loop of the three nodes on the iiwa (2 shared cores, load 4-7), sim steps per wall
# second: events 657-1094 (pd_gravity), 870-924 (passivity_adaptive); single_threaded
# 530-555 and 422-515. The events executor is the faster one.
DEFAULT_EXECUTOR = "events"
STOP_POLL = 0.1  # [s] longest wait between two checks of the stop flag

# State and command streams: reliable, so that lockstep never loses a step. Writers keep a
# second of samples (1 kHz) for a slow reliable reader such as a recorder (with a short
# history they would drop the samples it has not acknowledged yet); readers keep a few.
PUBLISH_QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
SUBSCRIBE_QOS = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
# A trajectory is latched like a joint_trajectory_controller client does: late joiners get it.
LATCHED_QOS = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


def declare_executor(node) -> str:
    names = ", ".join(EXECUTORS)
    name = node.declare_parameter("executor", DEFAULT_EXECUTOR, ParameterDescriptor(
        description=f"rclpy executor of the process: {names}", read_only=True)).value
    if name not in EXECUTORS:
        raise TorqueControlError(f"executor: unknown {name!r}; use one of {names}")
    return name


class _StopFlag:
    raised = False

    def __call__(self, signum, frame) -> None:
        self.raised = True


def run(node_factory, args=None) -> int:
    """Create the node, spin it on its executor until a signal, return the exit code."""
    stop = _StopFlag()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = node_factory()
        executor = EXECUTORS[node.executor_name]()
        executor.add_node(node)
        while not stop.raised:  # the persistent executor, one callback (or timeout) a turn
            executor.spin_once(timeout_sec=STOP_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (TorqueControlError, ParameterException) as exc:
        print(f"[ERROR] {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
