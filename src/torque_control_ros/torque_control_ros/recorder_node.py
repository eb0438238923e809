"""`recorder`: writes the run's topics, unchanged (CDR), into a rosbag2-compatible MCAP file.

Topics of known type are subscribed at start (so nothing is lost while the graph is being
discovered); others once a publisher shows their type. The channel is declared at the first
message, with the QoS the publishers offer. The parameters of the described nodes are read
through their parameter services as soon as they are up (each one read is then named on the
latched `contract.DESCRIBED_TOPIC`); later changes are on `/parameter_events`. SIGINT/SIGTERM
first drain what is still in flight (until the streams are quiet for `DRAIN_QUIET`), then
finalize the file; after SIGKILL the written chunks stay readable (see
`torque_control_runs.mcap_writer`). Subscriptions are reliable with a history of `DEPTH`
samples, so a recorder that falls behind is caught up by DDS, not dropped. Each message keeps
its publisher's sequence number and source time (MCAP `sequence`, `publish_time`): the offline
replay pairs the controller's streams by them and locates any message that is missing. A full
disk ends the recording with one line (exit code `EXIT_DISK_FULL`); what was written stays
readable. A missing message definition is one line at start, with where it was looked for.

Parameters: `output` (default runs/<UTC timestamp>.mcap), `topics` (`name` or
`name:pkg/msg/Type`; default DEFAULT_TOPICS), `describe_nodes` (whose parameters describe
the run), `compression` (zstd or lz4), `log_time`: `stamps` (default; the run's time as its
stamps tell it, sim time in a simulated run, see `torque_control_runs.stamp_clock` and
docs/recordings.md) or `system` (the system clock at receipt, rosbag2's default).
A topic whose type is not installed is not recorded; /tf among them (no tf2_msgs) is derived
from /robot_description and /joint_states instead (`torque_control_runs.derived_tf`, 50 Hz).
"""

from __future__ import annotations

import errno
import importlib
import os
import sys
import time

from rclpy.clock import ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from torque_control.errors import TorqueControlError
from torque_control_runs import contract, run_info
from torque_control_runs.derived_tf import DerivedTf
from torque_control_runs.mcap_writer import McapRunWriter
from torque_control_runs.msg_definitions import message_definition
from torque_control_runs.stamp_clock import StampClock, cdr_event_node

from . import node_runtime

# name -> type (`contract.RECORDED_TOPICS`); a topic given without a type that is not listed
# there is subscribed once a publisher shows its type.
DEFAULT_TOPICS = contract.RECORDED_TOPICS
DEFAULT_DESCRIBED_NODES = ["controller", "plant", "trajectory"]
# 10 s at 1 kHz wait in the reader's history instead of being lost (Fast DDS's own cap of
# 5000 is lifted by node_runtime.use_reader_profile)
DEPTH = 10000
# After a stop: the streams are done once no message came for DRAIN_QUIET and their
# publishers are gone (they wait for this recorder's acknowledgements before they exit, up
# to node_runtime.FLUSH_TIMEOUT: a sample the recorder missed is sent again meanwhile).
DRAIN_QUIET = 0.3  # [s]
DRAIN_LIMIT = 6.0  # [s] longest drain after a stop (publishers that keep running)
EXIT_DISK_FULL = 3
_BATCH_WAIT = 0.005  # [s] after a first message, then take what came meanwhile in one go
_DRAIN_ROUNDS = 200  # most rounds of taking one message per topic in one callback
_STAY = 0.1  # [s] longest stay in one callback while the streams flow


def _message_class(msg_type: str):
    package, kind, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


DERIVABLE = frozenset({contract.TF_TOPIC, contract.TF_STATIC_TOPIC})  # see `DerivedTf`


def _installed(msg_type: str) -> bool:
    try:
        _message_class(msg_type)
    except (ImportError, AttributeError, ValueError):
        return False
    return True


def _qos_dict(qos: QoSProfile) -> dict:
    def duration(d):
        sec, nsec = contract.split_ns(d.nanoseconds)
        return {"sec": sec, "nsec": nsec}

    return {"history": qos.history.short_key, "depth": qos.depth,
            "reliability": qos.reliability.short_key, "durability": qos.durability.short_key,
            "deadline": duration(qos.deadline), "lifespan": duration(qos.lifespan),
            "liveliness": qos.liveliness.short_key,
            "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions}


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        # Measured: the SingleThreadedExecutor takes ~80 us per raw message here, the
        # EventsExecutor more than twice that.
        self.executor_name = "single_threaded"
        output = self.declare_parameter("output", "").value or contract.default_recording_path()
        topics = self.declare_parameter("topics", list(DEFAULT_TOPICS)).value
        self.described = list(self.declare_parameter("describe_nodes",
                                                     DEFAULT_DESCRIBED_NODES).value)
        compression = self.declare_parameter("compression", "zstd").value
        log_time = self.declare_parameter("log_time", "stamps").value
        if log_time not in ("stamps", "system"):
            raise TorqueControlError(f"log_time: unknown {log_time!r}; use stamps or system")
        self.wanted = _topic_types(topics)
        # /tf and /tf_static of an uninstalled tf2_msgs: derived from the states (below);
        # any other type must be there: its definition checked now, one line if not
        missing = {t for t, msg_type in self.wanted.items() if msg_type and t in DERIVABLE
                   and not _installed(msg_type)}
        self.wanted = {t: m for t, m in self.wanted.items() if t not in missing}
        for msg_type in set(filter(None, self.wanted.values())):
            message_definition(msg_type)  # a missing one: one line now, not at its message
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        self.writer = McapRunWriter(output, compression=compression)
        self.writer.add_metadata(run_info.VERSIONS, run_info.versions())
        self.writer.add_metadata(run_info.RUN, {"recorded_by": "recorder node",
                                                "log_time": log_time})
        self.output = output
        self.received = 0
        self.disk_full = None  # the line saying where the recording ended, once it did
        self._subscriptions_by_topic = {}
        self._raw_subscriptions = []  # (topic, type, subscription), drained together
        self._clock = self.get_clock()
        self._own_name = self.get_fully_qualified_name()
        self._param_clients = {}  # node -> (list, get) clients while being described
        self._recorded_nodes = []  # whose parameters the file holds, said on DESCRIBED_TOPIC
        self._described_pub = self.create_publisher(String, contract.DESCRIBED_TOPIC,
                                                    node_runtime.LATCHED_QOS)
        self._asked = set()
        self._hooks = {}  # topic -> f(data) run on each message taken, before it is written
        self._stamps = StampClock() if log_time == "stamps" else None
        if self._stamps is not None and contract.STATE_TOPIC in self.wanted:
            self._hooks[contract.STATE_TOPIC] = self._stamps.take  # a state at its own stamp
        elif self._stamps is not None:  # no states recorded: /clock tells the time
            self._subscribe(contract.CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", QoSProfile(
                depth=DEPTH), record=False)
        self._now = self._clock_ns()
        if contract.TF_TOPIC in missing and contract.STATE_TOPIC in self.wanted:
            derived = DerivedTf(self.writer)
            self._chain(contract.ROBOT_DESCRIPTION_TOPIC,
                        lambda data: derived.on_description(data, self._now()))
            self._chain(contract.STATE_TOPIC, lambda data: derived.on_state(data, self._now()))
        for topic, msg_type in self.wanted.items():
            if msg_type:
                self._subscribe(topic, msg_type, QoSProfile(
                    depth=DEPTH, durability=DurabilityPolicy.TRANSIENT_LOCAL
                    if topic in contract.LATCHED_TOPICS else DurabilityPolicy.VOLATILE))
        self._discovery = self.create_timer(0.05, self._discover)
        self.get_logger().info(f"recording {len(self.wanted)} topics into {output}")

    # --- topics ----------------------------------------------------------------------
    def _chain(self, topic: str, hook) -> None:
        first = self._hooks.get(topic)
        self._hooks[topic] = hook if first is None else (
            lambda data: (first(data), hook(data)))

    def _subscribe(self, topic: str, msg_type: str, qos: QoSProfile, record: bool = True
                   ) -> None:
        recorded = topic if record else None  # None: read for its time only (/clock)

        def on_message(data: bytes, info: dict) -> None:
            self._now = self._clock_ns()
            self._write(recorded, msg_type, data, info)
            # While the streams flow, stay here: let the next messages come in, take them in
            # one go, again (a trip through the executor's wait set costs more than the
            # messages of a batch); back to the executor once they pause, or after _STAY
            # (its timers and the stop flag)
            deadline = time.monotonic() + _STAY
            while True:
                time.sleep(_BATCH_WAIT)
                if not self._drain() or time.monotonic() > deadline:
                    return

        subscription = self.create_subscription(
            _message_class(msg_type), topic, on_message, qos, raw=True)
        if record:
            self._subscriptions_by_topic[topic] = subscription
        self._raw_subscriptions.append((topic if record else None, msg_type, subscription))

    def _write(self, topic: str | None, msg_type: str, data: bytes, info: dict) -> None:
        if topic is None:  # /clock: only the time of what follows
            self._stamps.take(data)
            return
        if self.disk_full:
            return
        if topic == contract.EVENTS_TOPIC and cdr_event_node(data) == self._own_name:
            return  # this recorder's own parameters (declared at its start) are not the run's
        hook = self._hooks.get(topic)
        try:  # the derived /tf writes too: whichever write fills the chunk meets the full disk
            if hook is not None:  # the stamp clock first, then the derived /tf
                hook(data)
            if topic not in self.writer.topics:
                self._declare(topic, msg_type)
            self.writer.write_cdr(topic, data, self._now(), info.get("source_timestamp"),
                                  info.get("publication_sequence_number"))
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
                raise
            self._end_on_full_disk(exc)
            return
        self.received += 1

    def _end_on_full_disk(self, exc: OSError) -> None:
        """Stop recording: the finished chunks stay in the file (readable, replayable up to
        the cut); the node stops and says so in one line."""
        self.disk_full = (f"recorder: {exc.strerror} after {self.received} messages: the "
                          f"recording {self.output} ends there")
        for _, _, subscription in self._raw_subscriptions:
            self.destroy_subscription(subscription)
        self._raw_subscriptions.clear()
        raise DiskFull(self.disk_full)

    def _clock_ns(self):
        """The log time source: the stamps' time (`log_time` stamps); else the node's clock,
        when it is the system clock (no sim time) time.time_ns, the same time without building
        an rclpy Time per message."""
        if self._stamps is not None:
            return self._stamps.now
        clock = self._clock
        if clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active:
            return time.time_ns
        return lambda: clock.now().nanoseconds

    def _drain(self) -> int:
        """Take what else waits in the subscriptions' queues, one message per topic a
        round, without a trip through the executor's wait set (measured: ~80 us of wait-set
        work per message against a few us to take and write one); a topic found empty is
        not tried again in the same drain (most topics are quiet most of the time). Bounded,
        so the timers still run under a sustained stream."""
        busy, taken_total = list(self._raw_subscriptions), 0
        for _ in range(_DRAIN_ROUNDS):
            empty = []
            for entry in busy:
                topic, msg_type, subscription = entry
                try:
                    with subscription.handle:
                        taken = subscription.handle.take_message(subscription.msg_type, True)
                except InvalidHandle:
                    taken = None
                if taken is None:  # not asked again in this drain: the next one takes it
                    empty.append(entry)
                else:
                    self._write(topic, msg_type, taken[0], taken[1])
                    taken_total += 1
            if len(empty) == len(busy):
                return taken_total
            if empty:
                busy = [entry for entry in busy if entry not in empty]
        return taken_total

    def _declare(self, topic: str, msg_type: str) -> None:
        publishers = [p for p in self.get_publishers_info_by_topic(topic)
                      if p.topic_type == msg_type]
        self.writer.add_topic(topic, msg_type, [_qos_dict(p.qos_profile) for p in publishers],
                              str(publishers[0].topic_type_hash) if publishers else "")

    def _discover(self) -> None:
        if len(self._subscriptions_by_topic) == len(self.wanted) and not (
                self.described or self._param_clients):
            self._discovery.cancel()  # everything found: no more graph queries, no wakes
            return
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
        """Read the parameters of each described node once it is up (two service clients,
        created when the node appears and destroyed after: an idle client costs a slot in
        every wait of the executor)."""
        present = {(ns.rstrip("/") + "/" + name) for name, ns in
                   self.get_node_names_and_namespaces()}
        for name in [n for n in self.described if "/" + n.lstrip("/") in present]:
            self.described.remove(name)
            remote = "/" + name.lstrip("/")
            self._param_clients[remote] = (
                self.create_client(ListParameters, remote + "/list_parameters"),
                self.create_client(GetParameters, remote + "/get_parameters"))
        for remote, clients in self._param_clients.items():
            if remote not in self._asked and all(c.service_is_ready() for c in clients):
                self._asked.add(remote)
                clients[0].call_async(ListParameters.Request()).add_done_callback(
                    lambda f, remote=remote: self._got_names(remote, f))

    def _got_names(self, remote: str, future) -> None:
        names = list(future.result().result.names)
        if not names:  # seen from a node still starting: every node has use_sim_time
            self._asked.discard(remote)
            return
        self._param_clients[remote][1].call_async(GetParameters.Request(names=names)) \
            .add_done_callback(lambda f: self._got_values(remote, names, f))

    def _got_values(self, remote: str, names: list[str], future) -> None:
        values = {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}
        if self.disk_full:
            return
        events = self.writer.topics.get(contract.EVENTS_TOPIC)
        try:
            self.writer.add_metadata(run_info.PARAMETERS + remote.lstrip("/"),
                                     run_info.parameters_record(values, self._now(),
                                                                events.count if events else 0))
            robot = values.get("robot_description") or values.get("robot")
            if isinstance(robot, str) and robot:
                self._write_robot(robot)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
                raise
            self._end_on_full_disk(exc)
        for client in self._param_clients.pop(remote):
            self.destroy_client(client)
        self.get_logger().info(f"parameters of {remote}: {len(values)} recorded")
        if not self.disk_full:
            self._recorded_nodes.append(remote)
            self._described_pub.publish(String(data="\n".join(self._recorded_nodes)))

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

    def drain(self, executor) -> None:
        """After a stop: take what is still in flight until the streams are quiet (the
        publishers wait for this recorder's acknowledgements before they exit)."""
        deadline = time.monotonic() + DRAIN_LIMIT
        seen, quiet_since = self.received, time.monotonic()
        while not self.disk_full and time.monotonic() < deadline:
            try:
                executor.spin_once(timeout_sec=0.05)
            except DiskFull:
                break
            if self.received != seen:
                seen, quiet_since = self.received, time.monotonic()
            elif (time.monotonic() - quiet_since >= DRAIN_QUIET
                  and not self._publishers_left()):
                break

    def _publishers_left(self) -> bool:
        """A recorded stream's publisher is still there (/parameter_events: every node has
        one, this one too)."""
        for topic, _, subscription in self._raw_subscriptions:
            if topic != contract.EVENTS_TOPIC and subscription.get_publisher_count():
                return True
        return False

    def close(self) -> None:
        # The context may be shut down already (signal): no rosout, plain stderr.
        if self.disk_full:
            self.writer.abandon()
            return
        self.writer.close()
        print(f"recorder: wrote {self.received} messages to {self.output}", file=sys.stderr)


class DiskFull(Exception):
    """The disk is full: the recording ends (`Recorder._end_on_full_disk`)."""


def _topic_types(entries) -> dict:
    """`name` or `name:pkg/msg/Type` entries -> {name: type or None}."""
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
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def main(args=None) -> int:
    code = node_runtime.run(Recorder, args, stop_on=DiskFull)
    return EXIT_DISK_FULL if code == node_runtime.STOPPED_BY_NODE else code
