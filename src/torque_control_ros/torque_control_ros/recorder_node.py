"""`recorder`: writes the run's topics, unchanged (CDR), into a rosbag2-compatible MCAP file.

Topics of known type are subscribed at start (so nothing is lost while the graph is being
discovered); others once a publisher shows their type. The channel is declared at the first
message, with the QoS the publishers offer. The parameters of the described nodes are read
through their parameter services as soon as they are up; later changes are on
`/parameter_events`. SIGINT/SIGTERM finalize the file; after SIGKILL the written chunks stay
readable (see `mcap_io`).
"""

from __future__ import annotations

import datetime
import importlib
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import run_info
from .mcap_io import McapRunWriter

# name -> type; a type of None is learnt from the graph.
DEFAULT_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/controller/commands": "std_msgs/msg/Float64MultiArray",
    "/controller/reference": "sensor_msgs/msg/JointState",
    "/controller/tracking_error": None,
    "/controller/parameter_estimates": None,
    "/controller/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
}
DEFAULT_DESCRIBED_NODES = ["controller", "plant", "trajectory"]
_DEPTH = 1000  # a burst of 1 s at 1 kHz waits in the reader's history instead of being lost


def default_output() -> str:
    return os.path.join("runs", datetime.datetime.now(datetime.timezone.utc)
                        .strftime("%Y%m%dT%H%M%SZ") + ".mcap")


def _message_class(msg_type: str):
    package, kind, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _qos_dict(qos: QoSProfile) -> dict:
    def duration(d):
        ns = d.nanoseconds
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {"history": qos.history.short_key, "depth": qos.depth,
            "reliability": qos.reliability.short_key, "durability": qos.durability.short_key,
            "deadline": duration(qos.deadline), "lifespan": duration(qos.lifespan),
            "liveliness": qos.liveliness.short_key,
            "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions}


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        output = self.declare_parameter("output", "").value or default_output()
        topics = self.declare_parameter("topics", [""]).value
        self.described = list(self.declare_parameter("describe_nodes",
                                                     DEFAULT_DESCRIBED_NODES).value)
        compression = self.declare_parameter("compression", "zstd").value
        self.wanted = _topic_types(topics if topics != [""] else None)
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        self.writer = McapRunWriter(output, compression=compression)
        self.writer.add_metadata(run_info.VERSIONS, run_info.versions())
        self.writer.add_metadata(run_info.RUN, {"recorded_by": "recorder node"})
        self.output = output
        self.received = 0
        self._subscriptions_by_topic = {}
        self._param_clients = {name: AsyncParameterClient(self, name) for name in self.described}
        self._pending_params = set()
        for topic, msg_type in self.wanted.items():
            if msg_type:
                self._subscribe(topic, msg_type, QoSProfile(depth=_DEPTH))
        self.create_timer(0.05, self._discover)
        self.get_logger().info(f"recording {len(self.wanted)} topics into {output}")

    # --- topics ----------------------------------------------------------------------
    def _subscribe(self, topic: str, msg_type: str, qos: QoSProfile) -> None:
        def on_message(data: bytes, topic=topic, msg_type=msg_type) -> None:
            if topic not in self.writer.topics:
                self._declare(topic, msg_type)
            self.writer.write_cdr(topic, data, self.get_clock().now().nanoseconds)
            self.received += 1

        self._subscriptions_by_topic[topic] = self.create_subscription(
            _message_class(msg_type), topic, on_message, qos, raw=True)

    def _declare(self, topic: str, msg_type: str) -> None:
        publishers = [p for p in self.get_publishers_info_by_topic(topic)
                      if p.topic_type == msg_type]
        self.writer.add_topic(topic, msg_type, [_qos_dict(p.qos_profile) for p in publishers],
                              str(publishers[0].topic_type_hash) if publishers else "")

    def _discover(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for topic, msg_type in self.wanted.items():
            if topic in self._subscriptions_by_topic or topic not in graph:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, graph[topic][0], _adapted_qos(publishers))
        self._describe_nodes()

    # --- parameters of the described nodes -----------------------------------------
    def _describe_nodes(self) -> None:
        for name, client in list(self._param_clients.items()):
            if name in self._pending_params or not client.services_are_ready():
                continue
            self._pending_params.add(name)
            client.list_parameters(callback=lambda f, name=name: self._got_names(name, f))

    def _got_names(self, name: str, future) -> None:
        names = list(future.result().result.names)
        self._param_clients[name].get_parameters(
            names, callback=lambda f: self._got_values(name, names, f))

    def _got_values(self, name: str, names: list[str], future) -> None:
        values = {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}
        stamp = self.get_clock().now().nanoseconds
        self.writer.add_metadata(run_info.PARAMETERS + "/" + name.lstrip("/"),
                                 run_info.parameters_record(values, stamp))
        robot = values.get("robot") or values.get("robot_description")
        if isinstance(robot, str) and robot:
            self._write_robot(robot)
        del self._param_clients[name]
        self.get_logger().info(f"parameters of {name}: {len(values)} recorded")

    def _write_robot(self, source: str) -> None:
        if run_info.ROBOT_DESCRIPTION in self.writer.metadata_names:
            return
        if source.lstrip().startswith("<"):
            urdf, source = source, "robot_description parameter"
        else:
            from torque_control.robots import resolve_robot

            with open(resolve_robot(source)[0], encoding="utf-8") as f:
                urdf = f.read()
        self.writer.add_metadata(run_info.ROBOT_DESCRIPTION, run_info.robot_record(source, urdf))

    def close(self) -> None:
        self.writer.close()
        # The context may be shut down already (signal): no rosout, plain stderr.
        print(f"recorder: wrote {self.received} messages to {self.output}", file=sys.stderr)


def _topic_types(entries) -> dict:
    """`name` or `name:pkg/msg/Type` entries -> {name: type or None}."""
    if entries is None:
        return dict(DEFAULT_TOPICS)
    out = {}
    for entry in entries:
        name, _, msg_type = entry.partition(":")
        out[name] = msg_type or DEFAULT_TOPICS.get(name)
    return out


def _adapted_qos(publishers) -> QoSProfile:
    """Like rosbag2: reliable / transient local only when every publisher offers it."""
    offers = [p.qos_profile for p in publishers]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def main(args=None) -> None:
    rclpy.init(args=args)  # its signal handlers turn SIGINT and SIGTERM into a shutdown
    node = Recorder()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
