"""Test process: changes a controller parameter in the middle of a live run.

Counts the controller's `~/reference` messages; after AFTER of them sets NAME to VALUE (YAML)
through the controller's parameter service, then exits once TOTAL references have come and
prints `references <count>`.
Usage: python change_gain.py NAME VALUE AFTER TOTAL
"""

import sys

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState


def main() -> None:
    name, value, after, total = sys.argv[1], yaml.safe_load(sys.argv[2]), int(sys.argv[3]), \
        int(sys.argv[4])
    rclpy.init()
    node = rclpy.create_node("change_gain")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    seen = [0]
    node.create_subscription(JointState, "/controller/reference",
                             lambda _: seen.__setitem__(0, seen[0] + 1), 1000)
    client = AsyncParameterClient(node, "controller")
    try:
        while seen[0] < after:
            executor.spin_once(timeout_sec=0.05)
        future = client.set_parameters([Parameter(name, value=value)])
        executor.spin_until_future_complete(future, timeout_sec=30.0)
        result = future.result().results[0]
        assert result.successful, result.reason
        print(f"changed {name} at reference {seen[0]}", flush=True)
        while seen[0] < total:
            executor.spin_once(timeout_sec=0.05)
        print(f"references {seen[0]}", flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
