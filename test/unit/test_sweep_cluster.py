"""A 2-node Ray cluster on loopback (`ray start --head` and a second `ray start --address`,
1 CPU each, started and stopped here: `ray_local_cluster`) gives the same table, metric for
metric, as the serial run with the same seeds."""

from __future__ import annotations

import pytest
from torque_control_runs import ray_engine, sweep_spec
from torque_control_runs.ray_local_cluster import local_cluster
from torque_control_runs.sweep import run_sweep
from torque_control_runs.sweep_run import METRIC_COLUMNS
from torque_control_runs.sweep_table import read

SPEC = dict(laws=["computed_torque", "passivity"], scenarios=["nominal", "payload"],
            seeds=[0, 1], durations=[0.3])
COMPARED = (*(c for c in METRIC_COLUMNS if c != "compute_time_per_step"), "status", "error")


@pytest.fixture
def cluster():
    import ray

    if ray.is_initialized():
        ray.shutdown()
    with local_cluster(2) as address:
        ray_engine.start(address)
        try:
            yield address
        finally:
            ray.shutdown()


def test_two_node_cluster_table_equals_the_serial_one(cluster, tmp_path):
    import ray

    assert ray.cluster_resources()["CPU"] == 2 and len(ray.nodes()) == 2
    configs = sweep_spec.runs(SPEC)
    run_sweep(configs, str(tmp_path / "serial.csv"), serial=True)
    outcome = run_sweep(configs, str(tmp_path / "cluster.csv"))
    assert outcome.ran == len(configs) == 8
    serial = {r["run_id"]: [r[c] for c in COMPARED] for r in read(tmp_path / "serial.csv")}
    on_cluster = {r["run_id"]: [r[c] for c in COMPARED] for r in read(tmp_path / "cluster.csv")}
    assert on_cluster == serial
