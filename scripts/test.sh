#!/usr/bin/env bash
# `make test`: the whole suite in two passes. The tests that start no ROS process run on both
# cores (pytest-xdist); then the ROS ones, one at a time: how they keep time is what they test.
# Arguments go to both passes (e.g. -k NAME); a pass they leave no test in is skipped.
set -uo pipefail
python -m pytest test -m "not ros" -n 2 --durations=10 "$@"
fast=$?
python -m pytest test -m ros --durations=25 "$@"
ros=$?
# pytest's 5: no test selected in that pass
if [ "$fast" -eq 5 ] && [ "$ros" -eq 5 ]; then exit 5; fi
for code in "$fast" "$ros"; do
  if [ "$code" -ne 0 ] && [ "$code" -ne 5 ]; then exit "$code"; fi
done
