"""ROS-free PyBullet plant, scenarios and closed-loop harness."""
