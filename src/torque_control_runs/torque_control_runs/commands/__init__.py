"""The ROS-free subcommands of `torque-control` (see `torque_control_runs.cli`)."""
