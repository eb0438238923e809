"""Subcommands of `torque-control`, one module each."""
