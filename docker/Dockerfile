# System ROS 2 Jazzy (Ubuntu 24.04) with the workspace built: `ros2 run`, `ros2 launch` and
# `ros2 bag` work unchanged. Uses the same setup script and requirements files as `make`:
# with ROS_DISTRO=jazzy sourced, scripts/setup.sh takes rclpy and the messages from
# /opt/ros/jazzy and installs only requirements/base.txt and requirements/test.txt.
#   docker build -f docker/Dockerfile -t torque_control .
#   docker run --rm -it torque_control ros2 launch torque_control_ros sim.launch.py
FROM ros:jazzy-ros-base

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-venv python3-pip make ros-jazzy-rosbag2-storage-mcap ros-jazzy-launch-ros \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
COPY . /ws
SHELL ["/bin/bash", "-c"]
RUN source /opt/ros/jazzy/setup.bash && bash scripts/setup.sh

# Discovery on this host by default; `docker build --build-arg ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`
# or `docker run -e ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` reaches a robot on another host
# (scripts/env.sh keeps it; the tests set LOCALHOST themselves).
ARG ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE}
RUN printf '%s\n' 'source /opt/ros/jazzy/setup.bash' 'source /ws/scripts/env.sh' >> /root/.bashrc
ENTRYPOINT ["/bin/bash", "-c", "source /opt/ros/jazzy/setup.bash && source /ws/scripts/env.sh && exec \"$@\"", "--"]
CMD ["make", "test"]
