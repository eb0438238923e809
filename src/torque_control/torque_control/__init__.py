"""ROS-free core of torque_control: model, laws, torque QP, trajectories, metrics."""
