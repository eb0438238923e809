"""The recording benchmarks (docs/benchmarks.md sections 4, 5 and 7): the recorder's CPU per
message and its losses at 1 kHz on every default per-step topic, the replay's speed and the
report's time on the real-time run's recording, and the peak memory of replay and report on
a 1 h recording (synthetic, written by the ROS-free writer: `long_run`).

The recorder runs as its own process (the node executable) against `python -m
torque_control_ros.bench.recording publish SECONDS`, which publishes what the controller and
the plant publish per step (state, command, reference, tracking error, 70 estimates) and
diagnostics at 1 Hz, serialized once per step (`cdr_encode`), at 1 kHz; the recorder's CPU
time is read from /proc over the publishing only (its start-up is not counted).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

RECORDER_TARGET_US = 20.0     # [us] CPU per message
REPLAY_TARGET = 20.0          # [x real time]
REPORT_TARGET_S = 10.0        # [s] wall, a 60 s run
MEMORY_LIMIT_MB = 300.0       # the 60 s figure of issue 10 (test/replay/test_memory.py)
N_JOINTS, N_ESTIMATES = 7, 70
FLOOR_SECONDS = 20.0          # [s] of the bare reader's run (its CPU per message is steady)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process [s] (/proc/<pid>/stat)."""
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def lost_messages(path: str) -> dict:
    """Per single-publisher topic of a recording: the messages its publisher numbered (DDS
    sequence numbers) from the first one recorded to the last, minus those written: what
    the recorder lost while it was subscribed (what was published before it matched is
    not its loss). /parameter_events and /diagnostics (several publishers), latched topics
    and /tf are not counted."""
    from torque_control_runs.contract import DIAGNOSTICS_TOPIC, EVENTS_TOPIC, LATCHED_TOPICS
    from torque_control_runs.mcap_reader import McapRun

    first, last, written = {}, {}, {}
    for m in McapRun(path, stream=True).iter_messages():
        if m.topic in (EVENTS_TOPIC, DIAGNOSTICS_TOPIC) or m.topic in LATCHED_TOPICS or \
                m.topic.startswith("/tf"):
            continue
        written[m.topic] = written.get(m.topic, 0) + 1
        first[m.topic] = min(first.get(m.topic, m.sequence), m.sequence)
        last[m.topic] = max(last.get(m.topic, 0), m.sequence)
    return {t: {"published": last[t] - first[t] + 1, "written": written[t],
                "lost": last[t] - first[t] + 1 - written[t]} for t in sorted(written)}


# --- the recorder at 1 kHz ----------------------------------------------------------------
def _topic_types() -> dict:
    """The per-step topics `publish` sends (and `take` reads), with their message types."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from torque_control_runs.contract import (COMMAND_TOPIC, DIAGNOSTICS_TOPIC, ERROR_TOPIC,
                                              ESTIMATES_TOPIC, REFERENCE_TOPIC, STATE_TOPIC)

    return {STATE_TOPIC: JointState, COMMAND_TOPIC: Float64MultiArray,
            REFERENCE_TOPIC: JointState, ERROR_TOPIC: Float64MultiArray,
            ESTIMATES_TOPIC: Float64MultiArray, DIAGNOSTICS_TOPIC: DiagnosticArray}


def publish(seconds: float, rate: float = 1000.0) -> None:
    """The per-step topics at `rate` for `seconds` once the recorder subscribes to them all;
    prints `published <topic> <count>` lines (what the recorder must have written)."""
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import serialize_message
    from torque_control_runs import cdr_encode
    from torque_control_runs.contract import (COMMAND_TOPIC, DIAGNOSTICS_TOPIC, ERROR_TOPIC,
                                              ESTIMATES_TOPIC, REFERENCE_TOPIC, STATE_TOPIC,
                                              command_label, split_ns)

    from torque_control_ros.node_runtime import PUBLISH_QOS

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    types = _topic_types()
    pubs = {t: node.create_publisher(cls, t, PUBLISH_QOS) for t, cls in types.items()}
    published = dict.fromkeys(types, 0)
    names = [f"joint_{i}" for i in range(N_JOINTS)]
    diagnostics = bytes(serialize_message(DiagnosticArray()))
    try:
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(1.0)  # matching settles on both sides
        print("publishing", flush=True)
        start, steps = time.monotonic(), int(round(seconds * rate))
        for k in range(steps):
            ns = k * 1_000_000
            sec, nanosec = split_ns(ns)
            header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": ""}
            q = np.full(N_JOINTS, 1e-3 * (k % 1000))
            state = {"header": header, "name": names, "position": q, "velocity": q,
                     "effort": q}
            out = {STATE_TOPIC: cdr_encode.joint_state(state),
                   REFERENCE_TOPIC: cdr_encode.joint_state(state),
                   COMMAND_TOPIC: cdr_encode.float64_multi_array(
                       {"layout": {"dim": [{"label": command_label(ns), "size": N_JOINTS,
                                            "stride": N_JOINTS}]}, "data": q}),
                   ERROR_TOPIC: cdr_encode.float64_multi_array({"data": np.tile(q, 2)}),
                   ESTIMATES_TOPIC: cdr_encode.float64_multi_array(
                       {"data": np.tile(q, N_ESTIMATES // N_JOINTS)})}
            if k % 1000 == 0:
                out[DIAGNOSTICS_TOPIC] = diagnostics
            for topic, data in out.items():
                pubs[topic].publish(data)
                published[topic] += 1
            delay = start + (k + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        for publisher in pubs.values():  # every sample acknowledged before the exit
            publisher.wait_for_all_acked()
        for topic, n in published.items():
            print(f"published {topic} {n}", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def take() -> None:
    """The recorder's floor: a bare rclpy reader of `publish`'s topics with the recorder's
    QoS and reader profile, taking each message raw (no executor, nothing written) every
    5 ms until the publisher is gone."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from torque_control_runs.contract import STATE_TOPIC

    from torque_control_ros import node_runtime
    from torque_control_ros.recorder_node import DEPTH

    node_runtime.use_reader_profile()
    rclpy.init()
    node = rclpy.create_node("bench_taker")
    qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    subs = [node.create_subscription(cls, t, lambda _: None, qos, raw=True)
            for t, cls in _topic_types().items()]
    taken, checked = 0, time.monotonic()
    try:
        while True:
            time.sleep(0.005)
            for sub in subs:
                with sub.handle:
                    while sub.handle.take_message(sub.msg_type, True) is not None:
                        taken += 1
            if time.monotonic() - checked > 0.5:  # (a graph query: not every round)
                checked = time.monotonic()
                if taken and node.count_publishers(STATE_TOPIC) == 0:
                    break
        print(f"taken {taken}", flush=True)
    except KeyboardInterrupt:  # stopped by the bench before its publisher was gone
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _against_publisher(domain_id: int, seconds: float, reader: list, log) -> dict:
    """Run `reader` (argv) and `publish` for `seconds`: the reader's CPU over the publishing
    (from /proc; its start-up not counted) and what was published per topic."""
    from .transport import ros_env, stop

    env = ros_env(domain_id)
    reader = subprocess.Popen(reader, env=env, stdout=log, stderr=subprocess.STDOUT)
    publisher = subprocess.Popen([sys.executable, "-m", __name__, "publish", str(seconds)],
                                 env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert publisher.stdout.readline().strip() == "publishing"
        cpu0 = cpu_seconds(reader.pid)
        out, _ = publisher.communicate(timeout=seconds + 120)
        cpu1 = cpu_seconds(reader.pid)
    finally:
        if publisher.poll() is None:
            publisher.kill()
        stop(reader, timeout=30.0)
    published = {line.split()[1]: int(line.split()[2]) for line in out.splitlines()
                 if line.startswith("published ")}
    total = sum(published.values())
    return {"seconds": seconds, "messages": total, "cpu_s": cpu1 - cpu0,
            "cpu_us_per_message": 1e6 * (cpu1 - cpu0) / max(total, 1),
            "published": published, "exit_code": reader.returncode}


def recorder_run(domain_id: int, seconds: float) -> dict:
    """The recorder node against `publish`: CPU per message over the publishing, published
    vs written per topic."""
    from .transport import executable

    folder = tempfile.mkdtemp()
    path = os.path.join(folder, "recorder.mcap")
    with open(os.path.join(folder, "recorder.log"), "w") as log:
        out = _against_publisher(domain_id, seconds, [executable("recorder"), "--ros-args", "-p",
                                                      f"output:={path}"], log)
    from torque_control_runs.mcap_reader import McapRun

    run = McapRun(path, stream=True)
    written = run.counts()
    lost = {t: n - written.get(t, 0) for t, n in out.pop("published").items()}
    shutil.rmtree(folder, ignore_errors=True)
    out.update(lost=sum(lost.values()), lost_per_topic=lost,
               recorder_exit_code=out.pop("exit_code"), truncated=run.truncated)
    return out


def take_floor(domain_id: int, seconds: float) -> dict:
    """`take` against `publish`: the CPU per message of taking the stream alone."""
    out = _against_publisher(domain_id, seconds, [sys.executable, "-m", __name__, "take"],
                             subprocess.DEVNULL)
    out.pop("published")
    return out


# --- replay and report --------------------------------------------------------------------
# One command in a process of its own, measured from a fresh parent (RUSAGE_CHILDREN holds
# the largest child's peak: the parent must have no other children)
_MEASURE = ("import json, resource, subprocess, sys, time; t = time.perf_counter(); "
            "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, "
            "stderr=subprocess.PIPE, text=True); w = time.perf_counter() - t; "
            "u = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(json.dumps({'wall_s': w, 'cpu_s': u.ru_utime + u.ru_stime, "
            "'peak_rss_mb': u.ru_maxrss / 1024, 'exit_code': r.returncode, "
            "'stderr': r.stderr[-500:]}))")


def timed(*cmd) -> dict:
    """Wall time, CPU time and peak RSS of one command in a process of its own."""
    out = subprocess.run([sys.executable, "-c", _MEASURE, *cmd], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def replay_and_report(path: str, sim_seconds: float) -> dict:
    from .transport import executable

    replay = timed(executable("torque-control"), "replay", path)
    report = timed(executable("torque-control"), "report", path, "--out",
                   tempfile.mkdtemp(prefix="bench_report_"))
    return {"sim_seconds": sim_seconds, "replay": replay, "report": report,
            "replay_times_real_time": sim_seconds / replay["wall_s"],
            "replay_times_real_time_cpu": sim_seconds / max(replay["cpu_s"], 1e-9)}


def long_run(seconds: float, law: str = "pd_gravity") -> dict:
    """Peak RSS of replay and report on a `seconds` long recording (`synthetic.write`)."""
    from torque_control_runs.synthetic import write

    folder = tempfile.mkdtemp(prefix="bench_long_")
    path = os.path.join(folder, "long.mcap")
    t0 = time.perf_counter()
    write(path, seconds, law)
    written = time.perf_counter() - t0
    out = replay_and_report(path, seconds)
    out.update(law=law, write_s=written, file_mb=os.path.getsize(path) / 2**20)
    shutil.rmtree(folder, ignore_errors=True)
    return out


def decode_seconds(path: str) -> float:
    """CPU time [s] of one pass over a recording's steps without the controller (the
    replay's floor: read, decompress, decode, pair)."""
    from torque_control_runs import offline_replay

    start = time.process_time()
    for _ in offline_replay.load(path).iter_steps():
        pass
    return time.process_time() - start


def _duration(seconds: float) -> str:
    return f"{seconds / 3600:g} h" if seconds >= 3600 else f"{seconds:g} s"


def _met(ok: bool) -> str:
    return "yes" if ok else "**no**"


def sections(domain_id: int, realtime_path: str, realtime_seconds: float, args,
             progress=print) -> dict:
    """Sections 4 (recorder) and 5 (replay, report, memory) of docs/benchmarks.md."""
    out = {}
    sections = set(args.only)
    if "recorder" in sections:
        seconds = getattr(args, "recorder_seconds", 60.0)
        progress(f"bench: recorder at 1 kHz for {seconds:.0f} s")
        rec = recorder_run(domain_id, seconds)
        floor = take_floor(domain_id, min(seconds, FLOOR_SECONDS))
        in_run = lost_messages(realtime_path) if os.path.exists(realtime_path) else {}
        lost_in_run = sum(t["lost"] for t in in_run.values())
        size = os.path.getsize(realtime_path) / realtime_seconds if in_run else float("nan")
        out["recorder"] = {
            "title": "4. Recorder at 1 kHz, every default per-step topic",
            "text": [f"The recorder node against a publisher of the controller's and the "
                     f"plant's per-step topics (state, command, reference, tracking error, "
                     f"{N_ESTIMATES} estimates; diagnostics at 1 Hz) for {seconds:.0f} s: "
                     f"{rec['messages']} messages; recorder CPU {rec['cpu_s']:.1f} s over the "
                     "publishing (read from /proc; its start-up not counted). In the real-time "
                     f"run of section 3: {sum(t['written'] for t in in_run.values())} messages "
                     f"written, {lost_in_run} lost (per topic: the publisher's DDS sequence "
                     "numbers from the first recorded to the last vs written), "
                     f"{size / 1024:.0f} KiB per second of run. The limit: a bare rclpy "
                     "reader of the same stream (the recorder's QoS and reader profile), "
                     "taking every message raw and writing nothing, for "
                     f"{floor['seconds']:.0f} s: {floor['cpu_us_per_message']:.1f} us CPU per "
                     "message.", ""],
            "header": ["figure", "measured", "target", "met"],
            "rows": [["CPU per message [us] (taking alone)",
                      f"{rec['cpu_us_per_message']:.1f} ({floor['cpu_us_per_message']:.1f})",
                      f"<= {RECORDER_TARGET_US:g}",
                      _met(rec["cpu_us_per_message"] <= RECORDER_TARGET_US)],
                     ["lost (published - written), 1 kHz run", str(rec["lost"]), "0",
                      _met(rec["lost"] == 0)],
                     ["lost in the real-time run", str(lost_in_run), "0",
                      _met(lost_in_run == 0)]],
            "raw": {"bench": rec, "take_floor": floor, "realtime_run": in_run}}
    if "replay" in sections:
        rows, raw = [], {}
        progress("bench: replay and report of the real-time run")
        live = replay_and_report(realtime_path, realtime_seconds)
        live["decode_cpu_s"] = decode_seconds(realtime_path)
        folder = tempfile.mkdtemp(prefix="bench_replay_")
        sixty = os.path.join(folder, "synthetic60.mcap")
        from torque_control_runs.synthetic import write

        progress("bench: replay and report of a 60 s run (synthetic, passivity_adaptive)")
        write(sixty, 60.0, "passivity_adaptive")
        synthetic = replay_and_report(sixty, 60.0)
        synthetic["decode_cpu_s"] = decode_seconds(sixty)
        shutil.rmtree(folder, ignore_errors=True)
        for name, r in (("real-time run (QP on)", live), ("60 s synthetic", synthetic)):
            rows.append([f"replay, {name} [x real time]",
                         f"{r['replay_times_real_time']:.1f} (CPU: "
                         f"{r['replay_times_real_time_cpu']:.1f}; reading alone "
                         f"{r['sim_seconds'] / max(r['decode_cpu_s'], 1e-9):.0f})",
                         f">= {REPLAY_TARGET:g}",
                         _met(r["replay_times_real_time"] >= REPLAY_TARGET)])
            rows.append([f"report, {name} [s]", f"{r['report']['wall_s']:.1f} (CPU "
                         f"{r['report']['cpu_s']:.1f})", f"< {REPORT_TARGET_S:g}",
                         _met(r["report"]["wall_s"] < REPORT_TARGET_S)])
        raw.update(realtime_run=live, synthetic_60s=synthetic)
        long_seconds = getattr(args, "long_seconds", 3600.0)
        if long_seconds > 0:
            progress(f"bench: peak memory of replay and report on a {long_seconds:.0f} s run")
            long = long_run(long_seconds)
            raw["long"] = long
            for command in ("replay", "report"):
                rows.append([f"{command} peak RSS, {_duration(long_seconds)} run [MB]",
                             f"{long[command]['peak_rss_mb']:.0f}",
                             f"flat (< {MEMORY_LIMIT_MB:g})",
                             _met(long[command]["peak_rss_mb"] < MEMORY_LIMIT_MB)])
        out["replay"] = {
            "title": "5. Replay, report, memory",
            "text": ["`torque-control replay` and `report` of the real-time run's recording, "
                     "and of a 60 s passivity_adaptive recording written by the ROS-free "
                     "writer (`torque_control_runs.synthetic`: the controller answering "
                     "states along the standard motion; no QP). Wall time (the machine is "
                     "shared), CPU time, and the CPU time of reading the steps alone (the "
                     "replay's floor without the controller). Peak RSS of the commands on a "
                     "long synthetic pd_gravity recording (issue 10 item 8).", ""],
            "header": ["figure", "measured", "target", "met"], "rows": rows, "raw": raw}
    return out


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "publish":
        publish(float(sys.argv[2]))
    elif sys.argv[1:] == ["take"]:
        take()
    else:
        print("usage: python -m torque_control_ros.bench.recording publish SECONDS | take",
              file=sys.stderr)
        sys.exit(2)
