"""Fixtures of test/replay (defined in replay_processes.py, a module of its own name)."""

from replay_processes import processes, ros_env  # noqa: F401
