"""rclpy adapters over the ROS-free core, and the torque-control command line."""
