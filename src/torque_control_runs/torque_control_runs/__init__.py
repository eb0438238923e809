"""ROS-free runs: recording format, MCAP reader/writer, offline replay, reports, sim recording."""
