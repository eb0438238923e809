#!/usr/bin/env bash
# `make demo` (run with scripts/env.sh sourced): every control law on every scenario without
# ROS, then (appended by the ROS part) the same loop through the ROS nodes.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

echo "demo: every law on every scenario (PyBullet, 1 kHz, no ROS); table and plot in reports/"
torque-control scenarios --out reports --duration "${DEMO_DURATION:-5}"
echo "demo: wrote reports/scenarios.md and reports/scenarios.png"

echo "demo: the same loop through the ROS nodes (plant, trajectory, controller, recorder)"
torque-control bringup --config config/sim.yaml --duration "${DEMO_ROS_DURATION:-10}"

echo "demo: report of the ROS run (plots and summary; the report also replays the run)"
run="$(ls -t runs/*.mcap | head -n 1)"
torque-control report "$run" --out reports/ros_run > /dev/null
echo "demo: report of $run in reports/ros_run/summary.md (PNG plots next to it)"
