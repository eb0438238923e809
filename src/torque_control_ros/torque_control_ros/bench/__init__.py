"""Benchmarks of `torque-control bench`: each figure beside the limit it is compared with."""
