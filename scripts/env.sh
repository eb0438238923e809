# Sourced by every entry point (make, CI, tests, docker): venv, workspace overlay, DDS
# discovery on this host unless the user says otherwise (SUBNET: a controller and a robot on
# two hosts). The tests set LOCALHOST themselves (test/conftest.py).
# shellcheck shell=bash
_tc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
if [ -x "$_tc_root/.venv/bin/python" ]; then
  export VIRTUAL_ENV="$_tc_root/.venv"
  export PATH="$VIRTUAL_ENV/bin:$PATH"
  if [ "${ROS_DISTRO:-}" != "jazzy" ]; then
    # The PyPI ROS wheels install their ament index into the venv prefix.
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  fi
fi
if [ -f "$_tc_root/install/local_setup.bash" ]; then
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$_tc_root/install" source "$_tc_root/install/local_setup.bash"
  # The torque-control command line sits with the node executables (where `ros2 run` looks).
  export PATH="$_tc_root/install/torque_control_ros/lib/torque_control_ros:$PATH"
fi
unset _tc_root
