"""The one engine of sweeps, tuning and corpus replay: Ray, in-process or on a cluster.

`start(address, workers)`: with no address (and no RAY_ADDRESS) Ray starts on this machine
with `workers` CPUs (default: all cores), no dashboard; with one it joins that running
cluster. A Ray session already started in this process (a test's) is used as it is.
`map_unordered(fn, items, retries)` runs `fn(item)` as Ray tasks, one CPU each, and yields
`(item, value, None)` as each ends (at most 4 tasks per CPU in flight), or `(item, None,
reason)` when its worker died more than `retries` times (Ray re-runs a task whose worker
process died; an exception raised by `fn` is not retried, it is the caller's to turn into a
result). `serial=True` runs the same loop in this process, without Ray (the reference the
parallel runs are compared with).
"""

from __future__ import annotations

import os
import sys
import time

ADDRESS_ENV = "RAY_ADDRESS"
NICENESS_ENV = "RAY_worker_niceness"  # read by the raylet that `ray.init`/`ray start` starts
DEFAULT_RETRIES = 3


def start(address: str | None = None, workers: int | None = None) -> str:
    """Ray started or joined; returns a line saying which."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report from a CLI run
    # Ray runs its workers at nice 15 by default: on a machine with other work they then
    # get a sliver of a core (measured: runs 3-4x slower than serial); the runs are the job
    os.environ.setdefault(NICENESS_ENV, "0")
    import ray

    if ray.is_initialized():
        return "ray: the session already running in this process"
    address = address or os.environ.get(ADDRESS_ENV)
    if address:
        ray.init(address=address, log_to_driver=False)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        return f"ray: cluster at {address}, {cpus} CPUs"
    cpus = workers or os.cpu_count() or 1
    # "local": a new instance of our own, even where `ray start` runs a cluster on this host
    ray.init(address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    return f"ray: started in-process with {cpus} workers"


def stop() -> None:
    import ray

    ray.shutdown()


def map_unordered(fn, items: list, retries: int = DEFAULT_RETRIES, serial: bool = False):
    """See the module docstring."""
    if serial:
        for item in items:
            yield item, fn(item), None
        return
    import ray
    from ray.exceptions import RayError

    task = ray.remote(num_cpus=1, max_retries=retries)(fn)
    # a bounded window of tasks in flight: a sweep of a million runs holds a few refs
    window = max(8, 4 * int(ray.cluster_resources().get("CPU", 1)))
    todo, pending, end = iter(items), {}, object()
    while True:
        while len(pending) < window:
            item = next(todo, end)
            if item is end:
                break
            pending[task.remote(item)] = item
        if not pending:
            return
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            item = pending.pop(ref)
            try:
                yield item, ray.get(ref), None
            except RayError as exc:  # the worker died `retries` + 1 times
                lines = [x for x in str(exc).splitlines() if x.strip()]
                yield item, None, f"{type(exc).__name__} after {retries} retries: " \
                                  f"{lines[0].strip() if lines else ''}"


class Progress:
    """done/total, failures and ETA on stderr: one updated line on a terminal, else a line
    at most every `every` seconds and the last one."""

    def __init__(self, what: str, total: int, every: float = 5.0, stream=None):
        self.what, self.total, self.every = what, total, every
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self.start = self.last = time.monotonic()
        self.tty = self.stream.isatty()

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        now = time.monotonic()
        if self.tty or now - self.last >= self.every or self.done == self.total:
            self.last = now
            end = "\n" if not self.tty or self.done == self.total else ""
            print(("\r" if self.tty else "") + self.line(now), end=end, file=self.stream,
                  flush=True)

    def line(self, now: float) -> str:
        elapsed = now - self.start
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        return (f"{self.what}: {self.done}/{self.total} done, {self.failed} failed, "
                f"{elapsed:.0f} s, ETA {eta:.0f} s")
