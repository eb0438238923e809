"""What robot_state_publisher publishes, for the simulated arm: the plant node runs it.

/robot_description (std_msgs/String, latched) always; where tf2_msgs is installed (system ROS)
also /tf_static (latched, once) and /tf at 50 Hz of sim time (`torque_control_runs.
robot_frames`: the same transforms and stamps the recorder derives where tf2_msgs is missing).
The plant runs it because it stands for the robot: against a real arm, the robot's own
robot_state_publisher publishes these, and a controller that published /tf too would give
tf two publishers of the same frames. The TFMessages are published as CDR bytes encoded by
`robot_frames.tf_cdr` (no Python message objects per /tf).
"""

from __future__ import annotations

from rclpy.qos import QoSProfile
from std_msgs.msg import String
from torque_control_runs import contract, robot_frames

from . import node_runtime

TF_QOS = QoSProfile(depth=100)  # tf2_ros' dynamic broadcaster: reliable, volatile, 100


def _tf_message_class():
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


class RobotStatePublisher:
    def __init__(self, node, model):
        self.description_pub = node.create_publisher(
            String, contract.ROBOT_DESCRIPTION_TOPIC, node_runtime.LATCHED_QOS)
        self.description_pub.publish(String(data=robot_frames.description_urdf(model)))
        self.frames = None
        tf_message = _tf_message_class()
        if tf_message is None:
            return  # the recorder derives /tf from /joint_states
        self.frames = robot_frames.RobotFrames(model)
        self.decimator = robot_frames.TfDecimator()
        self.static_pub = node.create_publisher(tf_message, contract.TF_STATIC_TOPIC,
                                                node_runtime.LATCHED_QOS)
        self.tf_pub = node.create_publisher(tf_message, contract.TF_TOPIC, TF_QOS)
        self.static_pub.publish(self.frames.static_cdr(0))

    def publish(self, stamp_ns: int, q) -> None:
        """/tf of q (the model's joint order) when this stamp is due."""
        if self.frames is not None and self.decimator.due(stamp_ns):
            self.tf_pub.publish(self.frames.moving_cdr(stamp_ns, q))
