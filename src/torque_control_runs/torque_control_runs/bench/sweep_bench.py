"""The engine's figures (docs/sweeps.md, "Measured"): 64 sweep runs serial in this
process vs on Ray with 2 workers, in the same bench run; a shell loop of `torque-control sim`
(one process per run) on a subset; the engine's overhead per task against a 10 s run; the
peak memory of a worker; the speedup of two plain processes over one on a CPU-bound loop,
before and after (the machine's own parallelism then, which bounds any engine's); optionally
a 2-node Ray cluster on loopback (`ray start --head` and a second `ray start --address`,
1 CPU each) whose table must equal the serial one.

    python -m torque_control_runs.bench.sweep_bench [--runs 64] [--shell 8] [--cluster]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

from torque_control_runs import ray_engine, sweep_spec
from torque_control_runs.sweep import run_sweep
from torque_control_runs.sweep_run import METRIC_COLUMNS, execute
from torque_control_runs.sweep_table import read

RUN_SECONDS = 2.0


def spec(runs: int) -> dict:
    """`runs` distinct computed-torque runs of RUN_SECONDS (a kp grid on two scenarios)."""
    kp = [100.0 + 10.0 * i for i in range(runs // 2)]
    return dict(laws=["computed_torque"], scenarios=["nominal", "payload"],
                durations=[RUN_SECONDS], gains=dict(values={"computed_torque.kp": kp}))


def _noop(x):
    return x


def _peak_rss(config) -> tuple[int, float]:
    """A run in a worker, then the worker's peak resident memory [KiB]."""
    execute(config)
    return os.getpid(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _same(a: str, b: str) -> bool:
    keep = [c for c in METRIC_COLUMNS if c != "compute_time_per_step"] + ["status", "error"]
    rows_a = {r["run_id"]: [r[c] for c in keep] for r in read(a)}
    rows_b = {r["run_id"]: [r[c] for c in keep] for r in read(b)}
    return rows_a == rows_b


def _spin(_) -> float:
    """A CPU-bound loop's wall time [s]."""
    t0, x = time.perf_counter(), 0
    for i in range(4_000_000):
        x += i * i
    return time.perf_counter() - t0


def machine_parallelism() -> dict:
    """The control: what two plain processes gain over one on this machine right now (the
    other work on it bounds what any engine can gain)."""
    import multiprocessing

    t0 = time.perf_counter()
    for i in range(4):
        _spin(i)
    serial = time.perf_counter() - t0
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, range(2))  # started before timing
        t0 = time.perf_counter()
        pool.map(_spin, range(4))
        parallel = time.perf_counter() - t0
    return dict(plain_2_process_speedup=serial / parallel)


def throughput(configs, work: str) -> dict:
    t0 = time.perf_counter()
    run_sweep(configs, os.path.join(work, "serial.csv"), serial=True)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    ray_engine.start(workers=2)
    started = time.perf_counter() - t0
    list(ray_engine.map_unordered(_noop, list(range(4))))  # the pool up before timing
    t0 = time.perf_counter()
    run_sweep(configs, os.path.join(work, "ray.csv"))
    parallel = time.perf_counter() - t0
    run_walls = sum(float(r["wall_time"]) for r in read(os.path.join(work, "ray.csv")))
    return dict(runs=len(configs), serial_s=serial, ray_2_workers_s=parallel,
                speedup=serial / parallel, ray_start_s=started,
                same_table=_same(os.path.join(work, "serial.csv"),
                                 os.path.join(work, "ray.csv")),
                engine_overhead_per_task_s=(2 * parallel - run_walls) / len(configs))


def overhead(configs) -> dict:
    """A no-op task's round trip (submit, run, get) on the warm pool vs a 10 s run."""
    import ray

    noop = ray.remote(num_cpus=1)(_noop)
    ray.get(noop.remote(0))
    t0 = time.perf_counter()
    count = 50
    for i in range(count):
        ray.get(noop.remote(i))
    per_task = (time.perf_counter() - t0) / count
    ten = sweep_spec.RunConfig(**{**configs[0].as_dict(), "duration": 10.0, "gains": ()})
    row = execute(ten)
    peaks = ray.get([ray.remote(num_cpus=1)(_peak_rss).remote(c) for c in configs[:4]])
    return dict(noop_round_trip_s=per_task, ten_second_run_s=row["wall_time"],
                overhead_fraction=per_task / row["wall_time"],
                worker_peak_rss_mib=max(p for _, p in peaks) / 1024)


def shell_loop(configs, count: int) -> dict:
    """`torque-control sim` once per run, one process each, as a shell loop would."""
    t0 = time.perf_counter()
    for c in configs[:count]:
        kp = dict(c.gains)["computed_torque.kp"]
        subprocess.run([sys.executable, "-m", "torque_control_runs.cli", "sim", "--controller",
                        c.law, "--scenario", c.scenario, "--duration", str(c.duration),
                        "--set", f"computed_torque.kp={kp}", "--json"],
                       check=True, capture_output=True)
    return dict(shell_runs=count, shell_s_per_run=(time.perf_counter() - t0) / count)


def cluster(configs, work: str) -> dict:
    """A head and a worker node on loopback, 1 CPU each; the sweep through --address."""
    from torque_control_runs.ray_local_cluster import local_cluster

    out = os.path.join(work, "cluster")
    os.mkdir(out)
    t0 = time.perf_counter()
    with local_cluster(2) as address:
        started = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "torque_control_runs.cli", "sweep",
                        os.path.join(work, "spec.json"), "--out", out, "--address", address],
                       check=True, capture_output=True)
        took = time.perf_counter() - t0
    return dict(cluster_start_s=started, cluster_sweep_s=took,
                cluster_same_table=_same(os.path.join(work, "serial.csv"),
                                         os.path.join(out, "sweep.csv")))


def measure(runs: int = 64, shell: int = 8, with_cluster: bool = True) -> dict:
    """Every figure of the module docstring, in one pass."""
    the_spec = spec(runs)
    configs = sweep_spec.runs(the_spec)
    work = tempfile.mkdtemp(prefix="sweep_bench_")
    with open(os.path.join(work, "spec.json"), "w") as f:
        json.dump(the_spec, f)  # JSON is YAML
    figures = dict(load_average=os.getloadavg()[0], cores=os.cpu_count())
    try:
        figures.update(machine_parallelism())
        figures.update(throughput(configs, work))
        figures["plain_2_process_speedup_after"] = \
            machine_parallelism()["plain_2_process_speedup"]
        figures.update(overhead(configs))
        ray_engine.stop()
        if shell:
            figures.update(shell_loop(configs, shell))
            figures["shell_loop_runs_s"] = figures["shell_s_per_run"] * len(configs)
        if with_cluster:
            figures.update(cluster(configs, work))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return figures


def section(f: dict) -> dict:
    """The figures as a `bench.markdown` section."""
    rows = [["load average at the start", f"{f['load_average']:.1f}", ""],
            [f"{f['runs']} runs serial, one process", f"{f['serial_s']:.1f} s", ""],
            [f"{f['runs']} runs on Ray, 2 workers", f"{f['ray_2_workers_s']:.1f} s", ""],
            ["speedup, 2 workers over serial", f"{f['speedup']:.2f}x", ">= 1.8x"],
            ["two plain processes over one (CPU loop), before / after",
             f"{f['plain_2_process_speedup']:.2f}x / "
             f"{f['plain_2_process_speedup_after']:.2f}x", "the machine's bound"],
            ["engine round trip / a 10 s run", f"{100 * f['overhead_fraction']:.2f} %",
             "<= 5 %"],
            ["engine overhead per task in the sweep",
             f"{1e3 * f['engine_overhead_per_task_s']:.0f} ms", ""],
            ["peak memory of a worker", f"{f['worker_peak_rss_mib']:.0f} MiB", ""],
            ["Ray table = serial table", "yes" if f["same_table"] else "**no**", "yes"]]
    if "shell_s_per_run" in f:
        rows.append(["`torque-control sim` shell loop, per run",
                     f"{f['shell_s_per_run']:.2f} s", ""])
    if "cluster_same_table" in f:
        rows.append(["2-node loopback cluster table = serial table",
                     "yes" if f["cluster_same_table"] else "**no**", "yes"])
    return dict(title="6. Sweeps on Ray (docs/sweeps.md)",
                text=[f"{f['runs']} computed-torque runs of {RUN_SECONDS:g} s "
                      "(`torque_control_runs.bench.sweep_bench`).", ""],
                header=["figure", "measured", "target"], rows=rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--shell", type=int, default=8)
    parser.add_argument("--cluster", action="store_true")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args(argv)
    figures = measure(args.runs, args.shell, args.cluster)
    text = json.dumps(figures, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
