"""Test process: changes controller parameters at given points of a live run.

Counts the controller's `~/reference` messages; when AFTER of them have come it sets NAME to
VALUE (YAML) through the controller's parameter service, for each (AFTER NAME VALUE) triple in
order, then exits once TOTAL references have come and prints `references <count>`.
Usage: python change_parameters.py [--node=NAME] AFTER NAME VALUE [AFTER NAME VALUE ...] TOTAL
(--node: the node whose parameters change, default the controller)
"""

import sys

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState


def main() -> None:
    args = sys.argv[1:]
    target = args.pop(0).split("=", 1)[1] if args[0].startswith("--node=") else "controller"
    *triples, total = args
    changes = [(int(triples[i]), triples[i + 1], yaml.safe_load(triples[i + 2]))
               for i in range(0, len(triples), 3)]
    rclpy.init()
    node = rclpy.create_node("change_parameters")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    seen = [0]
    node.create_subscription(JointState, "/controller/reference",
                             lambda _: seen.__setitem__(0, seen[0] + 1), 1000)
    client = AsyncParameterClient(node, target)
    try:
        for after, name, value in changes:
            while seen[0] < after:
                executor.spin_once(timeout_sec=0.05)
            future = client.set_parameters([Parameter(name, value=value)])
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            result = future.result().results[0]
            assert result.successful, result.reason
            print(f"changed {name} to {value} at reference {seen[0]}", flush=True)
        while seen[0] < int(total):
            executor.spin_once(timeout_sec=0.05)
        print(f"references {seen[0]}", flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
