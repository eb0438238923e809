"""The plant's scheduling parameters, applied before rclpy.init, and its own schedule on
/diagnostics: SCHED_FIFO and a CPU where the OS allows them (every thread of the process,
DDS's included, inherits them), one warning line and normal scheduling where it refuses
(here: a CPU the machine does not have), and the realtime figures (deadline misses,
lateness) the plant measures itself."""

import os

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_testing import STARTUP_TIMEOUT, status_fields
from torque_control_ros.plant_status import STATUS_NAME
from torque_control_ros.scheduling import fifo_available


def plant_status(inbox) -> dict:
    for msg in reversed(inbox):
        for status in msg.status:
            if status.name == STATUS_NAME:
                return status_fields(status)
    return {}


def threads_policy(pid: int) -> dict:
    """{thread name: set of scheduling policies (field 41 of /proc/<pid>/task/<tid>/stat)}
    of the process's main thread ("main") and its DDS threads ("dds": Fast DDS names them
    dds.*); threads an import started before the node's main (BLAS workers) are not ours."""
    out = {"main": set(), "dds": set()}
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/comm") as f:
            name = f.read().strip()
        with open(f"/proc/{pid}/task/{tid}/stat") as f:
            policy = int(f.read().rsplit(")", 1)[1].split()[38])
        if int(tid) == pid:
            out["main"].add(policy)
        elif name.startswith("dds."):
            out["dds"].add(policy)
    return out


def run_plant(node_processes, probe, params):
    statuses = probe.collect(DiagnosticArray, "/diagnostics", 100)
    proc = node_processes.start("plant", params={"mode": "realtime", **params})
    probe.wait_for(lambda: "deadline misses (total)" in plant_status(statuses),
                   STARTUP_TIMEOUT, "the plant's status")
    policies = threads_policy(proc.pid)
    assert node_processes.stop(proc) == 0, node_processes.log(proc)
    statuses.close()
    return plant_status(statuses), policies, node_processes.log(proc)


@pytest.mark.skipif(not fifo_available(), reason="the OS refuses SCHED_FIFO here")
def test_fifo_and_affinity_reach_every_thread(node_processes, probe):
    status, policies, log = run_plant(node_processes, probe, {
        "scheduling.fifo_priority": 10, "scheduling.cpus": "0"})
    assert status["scheduling"] == "SCHED_FIFO 10 on CPUs 0", status
    assert "scheduling: SCHED_FIFO 10 on CPUs 0" in log
    assert policies == {"main": {1}, "dds": {1}}, policies  # SCHED_FIFO, DDS's threads too
    assert int(status["steps on the schedule (total)"]) > 0
    for key in ("deadline misses [%] (total)", "start lateness p99 [us] (total)"):
        assert float(status[key]) >= 0.0


def test_a_refused_setting_is_one_line_and_normal_scheduling(node_processes, probe):
    status, policies, log = run_plant(node_processes, probe, {"scheduling.cpus": "4095"})
    refused = [line for line in log.splitlines() if "refused" in line and "[WARN]" in line]
    assert refused and "CPU affinity [4095] refused" in refused[0], log
    assert "running with normal scheduling" in refused[0]
    assert status["scheduling"].startswith("normal on CPUs"), status
    assert policies == {"main": {0}, "dds": {0}}, policies  # SCHED_OTHER
    assert "Traceback" not in log
