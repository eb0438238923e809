"""Bare rclpy ping-pong between two processes with the closed loop's message types.

`pong` answers every `sensor_msgs/JointState` on /bench/ping with a
`std_msgs/Float64MultiArray` on /bench/pong; `ping` sends the next state when the answer
arrives and prints the round-trip statistics as JSON. This is the transport ceiling the
lockstep closed loop (plant <-> controller) is compared with.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from rclpy.task import Future
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from torque_control_ros import node_runtime

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
N_JOINTS = 7


class Pong(Node):
    def __init__(self):
        super().__init__("bench_pong")
        self.out = Float64MultiArray(data=[0.0] * N_JOINTS)
        self.pub = self.create_publisher(Float64MultiArray, "/bench/pong", QOS)
        self.create_subscription(JointState, "/bench/ping", self.on_ping, QOS)

    def on_ping(self, msg: JointState) -> None:
        self.out.data = msg.position
        self.pub.publish(self.out)


class Ping(Node):
    def __init__(self, count: int, warmup: int):
        super().__init__("bench_ping")
        self.count, self.warmup = count, warmup
        self.msg = JointState(name=[f"j{i}" for i in range(N_JOINTS)],
                              position=[0.0] * N_JOINTS, velocity=[0.0] * N_JOINTS,
                              effort=[0.0] * N_JOINTS)
        self.rtt = np.zeros(count + warmup)
        self.i = 0
        self.finished = Future()
        self.pub = self.create_publisher(JointState, "/bench/ping", QOS)
        self.create_subscription(Float64MultiArray, "/bench/pong", self.on_pong, QOS)
        self.sent = None
        self.create_timer(0.1, self.kick)

    def kick(self) -> None:
        # Start once the ping is matched; resend while no answer came back (the pong's
        # publisher may match our subscription later than we matched theirs).
        stalled = self.sent is None or time.perf_counter() - self.sent > 0.1
        if stalled and self.i < self.warmup and self.pub.get_subscription_count():
            self.send()

    def send(self) -> None:
        self.sent = time.perf_counter()
        self.pub.publish(self.msg)

    def on_pong(self, msg: Float64MultiArray) -> None:
        self.rtt[self.i] = time.perf_counter() - self.sent
        self.i += 1
        if self.i == self.warmup:
            self.t0 = time.perf_counter()
        if self.i == len(self.rtt):
            self.wall = time.perf_counter() - self.t0
            self.finished.set_result(True)
            return
        self.send()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=["ping", "pong"])
    parser.add_argument("--count", type=int, default=5000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--executor", choices=["single_threaded", "events"],
                        default="single_threaded")
    args = parser.parse_args(argv)

    def make_node():
        node = Pong() if args.role == "pong" else Ping(args.count, args.warmup)
        node.executor_name = args.executor
        return node

    def ping(node, executor) -> int:
        # spin_once turns, as the nodes do: EventsExecutor.spin() and
        # spin_until_future_complete() stalled here.
        while not node.finished.done():
            executor.spin_once(timeout_sec=0.1)
        rtt_us = node.rtt[args.warmup:] * 1e6
        print(json.dumps({"round_trips_per_s": args.count / node.wall,
                          "rtt_p50_us": float(np.percentile(rtt_us, 50)),
                          "rtt_p99_us": float(np.percentile(rtt_us, 99))}))
        return 0

    # The pong spins until SIGINT; the ping until its round trips are done.
    return node_runtime.run(make_node, [], ping if args.role == "ping" else None)

if __name__ == "__main__":
    sys.exit(main())
