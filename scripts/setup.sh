#!/usr/bin/env bash
# One setup for `make`, CI and docker/Dockerfile: venv, pinned requirements, colcon build.
# Idempotent: the install step is skipped while the requirements files are unchanged,
# and colcon only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv}

if [ "${ROS_DISTRO:-}" = "jazzy" ]; then
  # System ROS 2 Jazzy is sourced: use its rclpy and messages, install only the rest.
  reqs="requirements/base.txt requirements/test.txt"
  venv_flags="--system-site-packages"
else
  reqs="requirements/ros.txt requirements/base.txt requirements/test.txt"
  venv_flags=""
fi

[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv $venv_flags "$VENV"
stamp="$VENV/.requirements.$(cat $reqs | sha256sum | cut -c1-16)"
if [ ! -f "$stamp" ]; then
  echo "setup: installing pinned requirements into $VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip==24.3.1
  args=(); for r in $reqs; do args+=(-r "$r"); done
  "$VENV/bin/python" -m pip install --quiet "${args[@]}"
  rm -f "$VENV"/.requirements.*; touch "$stamp"
else
  echo "setup: requirements already installed ($stamp)"
fi

set +u; source scripts/env.sh; set -u
echo "setup: colcon build"
colcon build --base-paths src --symlink-install --event-handlers console_stderr- >/dev/null \
  || { echo "setup: colcon build failed, see log/latest_build"; exit 1; }
