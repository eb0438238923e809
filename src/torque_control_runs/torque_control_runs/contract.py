"""The contract between the nodes and the recordings (ROS-free): topic names, message types,
QoS (plain values; `torque_control_ros.node_runtime.qos_profile` builds rclpy's QoSProfile
from them), time stamps as integer nanoseconds, where a recording goes by default.

The nodes publish, the recorder records, the replays read and the sim recording writes these
names; `sim --record` writes the offered QoS of `OFFERED_QOS` (rosbag2's record of rclpy's
default publisher).
"""

from __future__ import annotations

import datetime
import os

# --- topics ---------------------------------------------------------------------------
CONTROLLER = "controller"  # the controller node's name; its topics are ~/<name>
COMMANDS, REFERENCE, TRACKING_ERROR = "commands", "reference", "tracking_error"
PARAMETER_ESTIMATES, JOINT_TRAJECTORY = "parameter_estimates", "joint_trajectory"
# The controller's record of each parameter change it applied: a ParameterEvent stamped with
# the state whose command was the first computed with it (the replay places changes by it).
APPLIED_PARAMETERS = "applied_parameters"
RECORDER = "recorder"  # the recorder node's name (the start handshake waits for it)
# Latched std_msgs/String by the recorder: the nodes whose parameters the recording holds, one
# fully qualified name a line (a controller with `wait_for_recorder` waits to be among them).
DESCRIBED_TOPIC = f"/{RECORDER}/described_nodes"


def controller_topic(name: str, controller: str = CONTROLLER) -> str:
    """`/<controller>/<name>`: a controller topic's absolute name."""
    return f"/{controller.strip('/')}/{name}"


STATE_TOPIC = "/joint_states"
# A command names the state it answers: its layout's one dimension (the joints, size n) is
# labelled "state_ns:<the state's stamp [ns]>" (a forward effort controller reads only the
# data). The plant applies a command only for the state it answers or within its
# `command_max_age`; a command without the label is taken as answering the latest state.
COMMAND_STATE_LABEL = "state_ns:"


def command_label(state_ns: int) -> str:
    return f"{COMMAND_STATE_LABEL}{state_ns}"


def answered_state_ns(layout) -> int | None:
    """The stamp [ns] of the state a command answers (its layout's label), or None."""
    for dim in layout.dim:  # the last one, of size 1, after the joints'
        if dim.label.startswith(COMMAND_STATE_LABEL):
            try:
                return int(dim.label[len(COMMAND_STATE_LABEL):])
            except ValueError:
                return None
    return None


CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
EVENTS_TOPIC = "/parameter_events"
COMMAND_TOPIC = controller_topic(COMMANDS)
REFERENCE_TOPIC = controller_topic(REFERENCE)
ERROR_TOPIC = controller_topic(TRACKING_ERROR)
ESTIMATES_TOPIC = controller_topic(PARAMETER_ESTIMATES)
TRAJECTORY_TOPIC = controller_topic(JOINT_TRAJECTORY)
APPLIED_TOPIC = controller_topic(APPLIED_PARAMETERS)
# What robot_state_publisher publishes: the URDF (latched) and the link transforms
# (`robot_frames`); Foxglove's 3D panel draws the arm from them.
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC, TF_STATIC_TOPIC = "/tf", "/tf_static"

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT_ARRAY = "std_msgs/msg/Float64MultiArray"
JOINT_TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
PARAMETER_EVENT = "rcl_interfaces/msg/ParameterEvent"
STRING = "std_msgs/msg/String"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

# What a run records, in this order (the recorder's default `topics`): name -> type.
RECORDED_TOPICS = {
    STATE_TOPIC: JOINT_STATE,
    COMMAND_TOPIC: FLOAT_ARRAY,
    REFERENCE_TOPIC: JOINT_STATE,
    ERROR_TOPIC: FLOAT_ARRAY,
    ESTIMATES_TOPIC: FLOAT_ARRAY,
    TRAJECTORY_TOPIC: JOINT_TRAJECTORY_TYPE,
    DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    EVENTS_TOPIC: PARAMETER_EVENT,
    APPLIED_TOPIC: PARAMETER_EVENT,
    ROBOT_DESCRIPTION_TOPIC: STRING,
    TF_STATIC_TOPIC: TF_MESSAGE,
    TF_TOPIC: TF_MESSAGE,
}
# Latched (transient local, like the trajectory node's): a late subscriber still gets it.
LATCHED_TOPICS = frozenset({TRAJECTORY_TOPIC, APPLIED_TOPIC, ROBOT_DESCRIPTION_TOPIC,
                            TF_STATIC_TOPIC})
# The controller's topics published once per answered state: the recorder must be matched
# on them before the first state is answered (`wait_for_recorder`).
PER_STEP_TOPICS = (COMMAND_TOPIC, REFERENCE_TOPIC, ERROR_TOPIC, ESTIMATES_TOPIC)

# --- QoS ------------------------------------------------------------------------------
# State and command streams: reliable, so that lockstep never loses a step. Writers keep 5 s
# of samples (1 kHz) for a slow reliable reader such as a recorder: a sample the transport
# dropped is sent again when the reader asks, on Fast DDS's 3 s heartbeat, from what the
# writer still has (with 1 s of history a reader held for 4 s lost 55-184 of 8000 samples a
# topic in 1 run of 3; with 5 s none in 5). Readers keep a few.
PUBLISH_QOS = {"reliability": "reliable", "depth": 5000}
SUBSCRIBE_QOS = {"reliability": "reliable", "depth": 10}
# A trajectory is latched like a joint_trajectory_controller client does: late joiners get it.
LATCHED_QOS = {"reliability": "reliable", "depth": 1, "durability": "transient_local"}
# The applied parameter changes: every one of a run kept for a late recorder.
APPLIED_QOS = {"reliability": "reliable", "depth": 1000, "durability": "transient_local"}

DURATION_INFINITE = {"sec": 9223372036, "nsec": 854775807}
# What rclpy's default publisher offers (reliable, volatile, keep last 10), as rosbag2 writes
# an offered profile into a recording.
OFFERED_QOS = {"history": "keep_last", "depth": 10, "reliability": "reliable",
               "durability": "volatile", "deadline": DURATION_INFINITE,
               "lifespan": DURATION_INFINITE, "liveliness": "automatic",
               "liveliness_lease_duration": DURATION_INFINITE,
               "avoid_ros_namespace_conventions": False}

# --- time -----------------------------------------------------------------------------
# Log time convention (docs/recordings.md): a recording's log times are the run's ROS time,
# the time base of its header stamps: sim time (the plant's /clock, the /joint_states stamps,
# from 0 on the 1970 epoch) for a simulated run, the system clock for a real arm.
NS = 1_000_000_000  # nanoseconds per second


def stamp_ns(stamp) -> int:
    """builtin_interfaces Time or Duration (or anything with sec, nanosec) -> [ns]."""
    return stamp.sec * NS + stamp.nanosec


def seconds_to_ns(t: float) -> int:
    """t [s] -> [ns], rounded to the nanosecond."""
    return int(round(t * NS))


def split_ns(ns: int) -> tuple[int, int]:
    """[ns] -> (sec, nanosec) of a builtin_interfaces Time."""
    return divmod(ns, NS)


def stamp_from_seconds(t: float) -> dict:
    """builtin_interfaces/Time of t [s] as a plain dict (rounded to the nanosecond)."""
    sec, nanosec = split_ns(seconds_to_ns(t))
    return {"sec": sec, "nanosec": nanosec}


# --- files ----------------------------------------------------------------------------
def default_recording_path() -> str:
    """runs/<UTC timestamp>.mcap: where the recorder and bringup write when not told."""
    return os.path.join("runs", datetime.datetime.now(datetime.timezone.utc)
                        .strftime("%Y%m%dT%H%M%SZ") + ".mcap")
