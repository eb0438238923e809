"""ROS-free benchmark parts: control-step compute time and the markdown report."""
