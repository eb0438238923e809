"""Test process: publishes the recorder's default 1 kHz topics with numbered stamps.

Waits until the recorder subscribes to every topic, then publishes COUNT steps at RATE Hz
(joint state, command, reference, tracking error, parameter estimates per step; diagnostics
every 100 steps), and prints `published <topic> <count>` lines.
Usage: python burst_publisher.py COUNT [RATE]
"""

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from torque_control_ros import node_runtime

N_JOINTS = 7
TOPICS = {
    "/joint_states": JointState,
    "/controller/commands": Float64MultiArray,
    "/controller/reference": JointState,
    "/controller/tracking_error": Float64MultiArray,
    "/controller/parameter_estimates": Float64MultiArray,
    "/diagnostics": DiagnosticArray,
}


def main() -> None:
    count = int(sys.argv[1])
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 1000.0
    rclpy.init()
    node = rclpy.create_node("burst_publisher")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    # The nodes' publisher QoS: reliable, a history that covers a reader's stall of ~1 s.
    pubs = {t: node.create_publisher(cls, t, node_runtime.PUBLISH_QOS)
            for t, cls in TOPICS.items()}
    published = dict.fromkeys(TOPICS, 0)
    try:
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # let the subscriptions' matching settle on both sides
        start = time.monotonic()
        for k in range(count):
            state = JointState(name=[f"j{i}" for i in range(N_JOINTS)],
                               position=[0.001 * k] * N_JOINTS, velocity=[0.0] * N_JOINTS,
                               effort=[0.0] * N_JOINTS)
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            vector = Float64MultiArray(data=[float(k)] * N_JOINTS)
            for topic in ("/joint_states", "/controller/reference"):
                pubs[topic].publish(state)
            for topic in ("/controller/commands", "/controller/tracking_error",
                          "/controller/parameter_estimates"):
                pubs[topic].publish(vector)
            for topic in list(TOPICS)[:5]:
                published[topic] += 1
            if k % 100 == 0:
                pubs["/diagnostics"].publish(DiagnosticArray())
                published["/diagnostics"] += 1
            delay = start + (k + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        node_runtime.flush(node)  # as the nodes: every sample acknowledged before exit
        for topic, n in published.items():
            print(f"published {topic} {n}", flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
