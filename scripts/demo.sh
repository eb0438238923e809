#!/usr/bin/env bash
# `make demo` (run with scripts/env.sh sourced): every control law on every scenario without
# ROS, then (appended by the ROS part) the same loop through the ROS nodes.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

echo "demo: every law on every scenario (PyBullet, 1 kHz, no ROS); table and plot in reports/"
torque-control scenarios --out reports --duration "${DEMO_DURATION:-5}"
echo "demo: wrote reports/scenarios.md and reports/scenarios.png"

echo "demo: the same loop through the ROS nodes (plant, trajectory, controller, recorder)"
torque-control bringup --config config/sim.yaml --duration "${DEMO_ROS_DURATION:-10}"
