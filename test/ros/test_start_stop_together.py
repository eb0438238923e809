"""Launch == bringup: the four nodes started in the same instant (one Popen after another, no
waits, as `ros2 launch` does) and stopped in the same instant (SIGINT, or SIGTERM, to all),
20 times in a row, and again under a CPU burner on every core (LOADED_RUNS times; set
TORQUE_CONTROL_LOADED_RUNS=20 for issue 10's full figure): every recording holds the run from
its first step, loses or mispairs nothing, and replays to 1e-9 N m."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from torque_control.errors import TorqueControlError
from torque_control_runs import offline_replay
from torque_control_runs.contract import STATE_TOPIC
from torque_control_runs.mcap_reader import McapRun

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
INSTALL_LIB = os.path.join(ROOT, "install", "torque_control_ros", "lib", "torque_control_ros")

CONFIG = os.path.join(ROOT, "config", "sim.yaml")
RUNS = 20
LOADED_RUNS = int(os.environ.get("TORQUE_CONTROL_LOADED_RUNS", "5"))
SIM_SECONDS = 0.5     # [s] of sim time per run: short, the start and the stop are the test
START_TIMEOUT = 90.0  # [s] wall: four processes starting at once on a loaded machine
BURN = "while True: pass"


@pytest.fixture
def cpu_load():
    """One busy loop per core for the duration of the test (issue 10: 'under load')."""
    burners = [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(os.cpu_count())]
    yield len(burners)
    for proc in burners:
        proc.kill()
        proc.wait()


def _commands(output: str) -> list[list[str]]:
    def node(name, *extra):
        return [os.path.join(INSTALL_LIB, name), "--ros-args", "--params-file", CONFIG,
                *extra]
    return [node("recorder", "-p", f"output:={output}"),
            node("controller", "-p", "wait_for_recorder:=true"),
            node("trajectory", "-p", "wait_for_recorder:=true"),
            node("plant", "-p", "wait_for_recorder:=true")]


def run_together(probe, clock, output: str, log_dir: str, stop_signal) -> dict:
    """Start, run SIM_SECONDS of sim time, stop: all four at once. Returns exit codes."""
    logs = [open(os.path.join(log_dir, f"{os.path.basename(output)}.{i}.log"), "w")
            for i in range(4)]
    procs = [subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())
             for cmd, log in zip(_commands(output), logs)]  # the same instant: no waits
    try:
        clock.clear()
        probe.wait_for(lambda: clock and clock[-1] >= SIM_SECONDS, START_TIMEOUT,
                       f"{SIM_SECONDS} s of sim time")
        for proc in procs:  # the same instant, as launch does on Ctrl-C
            proc.send_signal(stop_signal)
        codes = [proc.wait(timeout=60) for proc in procs]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs:
            log.close()
    return dict(zip(("recorder", "controller", "trajectory", "plant"), codes))


def check_recording(path: str) -> dict:
    """Replay the file (streamed) and say what it holds."""
    recording = offline_replay.load(path)
    try:
        result = offline_replay.replay(recording, keep=False)
    except TorqueControlError as exc:  # say what the file holds, with the nodes' logs
        logs = "".join(open(f"{path}.{i}.log").read() for i in range(4))
        raise AssertionError(f"{exc}\ncounts {McapRun(path).counts()}\n{logs}") from None
    stats = recording.stats
    steps = stats.steps
    states = McapRun(path).topic(STATE_TOPIC)
    first_state = min(m.decode().header.stamp.nanosec + m.decode().header.stamp.sec * 10**9
                      for m in states)
    return {"steps": steps, "deviation": float(np.max(result.deviation)),
            "losses": [loss.line() for loss in stats.losses], "trailing": stats.trailing,
            "first_state_ns": first_state, "truncated": recording.truncated,
            "segments": len(result.segments), "compared": result.compared}


@pytest.fixture
def clock(probe):
    inbox = []
    sub = probe.node.create_subscription(
        Clock, "/clock", lambda m: inbox.append(m.clock.sec + m.clock.nanosec * 1e-9),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    yield inbox
    probe.node.destroy_subscription(sub)


def run_many(probe, clock, tmp_path, runs: int, load: int) -> None:
    figures = []
    start = time.monotonic()
    for k in range(runs):
        path = str(tmp_path / f"run{k:02d}.mcap")
        codes = run_together(probe, clock, path, str(tmp_path), signal.SIGINT)
        figures.append((codes, check_recording(path)))
    took = time.monotonic() - start
    print(f"\n{runs} runs with {load} CPU burners in {took:.0f} s")
    for k, (codes, f) in enumerate(figures):
        print(f"run {k:2d}: {f['steps']} steps, max deviation {f['deviation']:.3e} N m, "
              f"losses {len(f['losses'])}, trailing {f['trailing']}, first state "
              f"{f['first_state_ns']} ns, codes {list(codes.values())}")
    for k, (codes, f) in enumerate(figures):
        assert all(c == 0 for c in codes.values()), (k, codes)
        assert not f["truncated"], k
        assert f["first_state_ns"] == 0, (k, f)  # the run from its first step
        assert f["steps"] >= SIM_SECONDS * 1000 * 0.95, (k, f)
        assert f["losses"] == [] and f["trailing"] == 0, (k, f)
        assert f["compared"] == f["steps"] and f["segments"] == 1, (k, f)
        assert f["deviation"] <= offline_replay.DEFAULT_TOLERANCE, (k, f)


def test_started_and_stopped_together_20_times_every_file_replays(probe, clock, tmp_path):
    run_many(probe, clock, tmp_path, RUNS, 0)


def test_under_a_cpu_burner_on_every_core_every_file_replays(probe, clock, cpu_load,
                                                             tmp_path):
    run_many(probe, clock, tmp_path, LOADED_RUNS, cpu_load)


def test_started_together_and_stopped_by_sigterm_replays(probe, clock, tmp_path):
    path = str(tmp_path / "sigterm.mcap")
    codes = run_together(probe, clock, path, str(tmp_path), signal.SIGTERM)
    assert all(c == 0 for c in codes.values()), codes
    f = check_recording(path)
    assert f["first_state_ns"] == 0 and f["losses"] == [] and f["trailing"] == 0, f
    assert f["deviation"] <= offline_replay.DEFAULT_TOLERANCE, f
