# The controller driving a ros2_control robot (KUKA iiwa joints): it reads joint_state_broadcaster's
# /joint_states (position and velocity by joint name: extra, uncontrolled joints in any order are
# fine) and writes the torques to a forward_command_controller/ForwardCommandController with
# `interface_name: effort` (or, before ros2_controllers deprecated it, an
# effort_controllers/JointGroupEffortController: the same topic and message), whose
# /effort_controller/commands (std_msgs/Float64MultiArray) take one effort per joint in THAT
# controller's `joints` order: `command_joints` below must be that list (here deliberately not
# the URDF's order, to show that it need not be).
#
#   ros2 run torque_control_ros controller --ros-args --params-file config/ros2_control_example.yaml
#   ros2 lifecycle get /controller          # active (autostart); deactivate/activate at will
#
# The motion comes on /controller/joint_trajectory (trajectory_msgs/JointTrajectory, e.g. from
# `ros2 run torque_control_ros trajectory`); with header stamp 0 it starts at the next JointState,
# else at that stamp on joint_state_broadcaster's clock (the controller_manager's).
controller:
  ros__parameters:
    robot: iiwa                       # or robot_description: <the URDF XML> (or a URDF path)
    autostart: true                   # false: configure/activate through the lifecycle services
    state_topic: /joint_states        # joint_state_broadcaster's (with use_local_topics: ~/joint_states)
    command_topic: /effort_controller/commands
    command_joints:                   # = effort_controller.joints, in its order
      - lbr_iiwa_joint_7
      - lbr_iiwa_joint_6
      - lbr_iiwa_joint_5
      - lbr_iiwa_joint_4
      - lbr_iiwa_joint_3
      - lbr_iiwa_joint_2
      - lbr_iiwa_joint_1
    controller_type: passivity_adaptive
    # torque_limits: [...]            # [N m] your drives' limits (default: the URDF's effort limits)
    state_timeout: 0.25               # [s] wall: no JointState for this long -> stop commanding

# The ros2_control side, for reference (the controller_manager's params file of the robot's
# bringup, not read by this package):
#
# controller_manager:
#   ros__parameters:
#     update_rate: 1000  # [Hz]
#     joint_state_broadcaster:
#       type: joint_state_broadcaster/JointStateBroadcaster
#     effort_controller:
#       type: forward_command_controller/ForwardCommandController
#       # or: effort_controllers/JointGroupEffortController (deprecated in newer ros2_controllers;
#       # its command interface is always effort, so it takes no interface_name)
#
# joint_state_broadcaster:
#   ros__parameters: {}  # every joint of the robot's ros2_control tag, with position, velocity
#                        # and effort (a missing interface is published as NaN)
#
# effort_controller:
#   ros__parameters:
#     joints:
#       - lbr_iiwa_joint_7
#       - lbr_iiwa_joint_6
#       - lbr_iiwa_joint_5
#       - lbr_iiwa_joint_4
#       - lbr_iiwa_joint_3
#       - lbr_iiwa_joint_2
#       - lbr_iiwa_joint_1
#     interface_name: effort  # ForwardCommandController: the command interface of every joint
#
#   ros2 control load_controller --set-state active joint_state_broadcaster
#   ros2 control load_controller --set-state active effort_controller
