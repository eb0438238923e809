"""Ready means ready (issue 20, item 6): the controller says "active" only once everything
it needs is subscribed, its trajectory intake child's `~/joint_trajectory` included. Before,
that subscription came 0.32 s after the line on an idle machine and over 1.5 s later under
load, so a trajectory sent when the node said active was lost.

The probe's publisher is volatile (a sample sent before a reader matched is gone for good)
and exists before the controller starts, so the intake is discovered as soon as it
subscribes; the trajectory goes out the moment the line is in the log, once, and must be
accepted."""

from builtin_interfaces.msg import Duration
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from ros_testing import STARTUP_TIMEOUT
from torque_control.model import RobotModel
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

ACTIVE = "active: commanding from the next joint state"
VOLATILE = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def a_trajectory(joint_names) -> JointTrajectory:
    msg = JointTrajectory(joint_names=list(joint_names))
    for t in (0.0, 1.0):
        msg.points.append(JointTrajectoryPoint(
            positions=[0.1 * t] * len(joint_names), velocities=[0.0] * len(joint_names),
            time_from_start=Duration(sec=int(t))))
    return msg


def test_a_trajectory_sent_when_the_node_says_active_is_accepted(node_processes, probe):
    model = RobotModel.from_urdf("iiwa")
    publisher = probe.node.create_publisher(JointTrajectory, "/controller/joint_trajectory",
                                            VOLATILE)
    controller = node_processes.start("controller", params={"controller_type": "pd_gravity"})
    probe.wait_for(lambda: ACTIVE in node_processes.log(controller) or controller.poll(),
                   STARTUP_TIMEOUT, "the controller's active line")
    publisher.publish(a_trajectory(model.joint_names))  # at once, and only once
    log = node_processes.log(controller)
    assert controller.poll() is None, log
    assert "trajectory accepted" not in log  # (nothing else sent it)
    probe.wait_for(lambda: "trajectory accepted: 2 points over 1 s"
                   in node_processes.log(controller), STARTUP_TIMEOUT,
                   "the trajectory sent at the active line to be accepted")
    assert node_processes.stop(controller) == 0
