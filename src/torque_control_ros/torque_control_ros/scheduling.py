"""Optional real-time scheduling of a node process: SCHED_FIFO and CPU affinity.

Parameters (read only, of the plant and the controller):
- `scheduling.fifo_priority`: 0 (default) normal scheduling; 1-99 SCHED_FIFO at that
  priority (`os.sched_setscheduler`, Linux; root or CAP_SYS_NICE / an rtprio limit).
- `scheduling.cpus`: CPU ids as `taskset -c` takes them ("1", "0,1", "0-3"; or an integer,
  or a list of integers); "" (default) every CPU.
They are applied in `node_runtime.run` BEFORE `rclpy.init` (`apply_from_args`, from the
same command line: `-p name:=value` and the node's sections of its `--params-file`s), so
every thread rcl and the DDS middleware start later inherits them (threads an import
started before, such as a BLAS library's idle workers, keep normal scheduling: they may
spin while they wait, which a SCHED_FIFO thread must never do). Where the OS refuses,
the process says so on one line and goes on with normal scheduling (a run on a machine
without the privilege still runs; /diagnostics and the log say what it got).

A SCHED_FIFO thread that never blocks would starve the machine: every wait of these nodes
is a blocking one (the executor waits on DDS with a timeout, the plant's realtime steps on
a timer), and the kernel keeps 5 % of each second for normal tasks
(/proc/sys/kernel/sched_rt_runtime_us).
"""

from __future__ import annotations

import os
import sys

import yaml
from torque_control.errors import TorqueControlError
from torque_control_runs import params_file

from .param_check import ros_arguments
from .params import describe

PRIORITY = "scheduling.fifo_priority"
CPUS = "scheduling.cpus"
MAX_PRIORITY = 99


class Applied:
    """What `apply_from_args` asked for and got (one per process)."""

    asked_priority = 0
    asked_cpus = ""
    policy = "normal"     # "SCHED_FIFO <priority>" once applied
    cpus: tuple = ()      # the affinity after it
    refused = ""          # the OS's reason, or ""


def parse_cpus(text) -> set[int]:
    """'0,2-3' -> {0, 2, 3}; 1 -> {1}; [0, 1] -> {0, 1}; '' -> set() (every CPU)."""
    if isinstance(text, bool):
        raise TorqueControlError(f"{CPUS}: expected CPU ids, got {text!r}")
    if isinstance(text, (list, tuple)):
        text = ",".join(str(c) for c in text)
    cpus = set()
    for part in filter(None, (p.strip() for p in str(text).split(","))):
        first, _, last = part.partition("-")
        try:
            lo, hi = int(first), int(last or first)
        except ValueError:
            raise TorqueControlError(f"{CPUS}: expected CPU ids like '1' or '0,1' or '0-1', "
                                     f"got {text!r}") from None
        if lo < 0 or hi < lo:
            raise TorqueControlError(f"{CPUS}: bad CPU range {part!r} in {text!r}")
        cpus.update(range(lo, hi + 1))
    return cpus


def _value(text):
    try:
        return yaml.safe_load(text) if isinstance(text, str) else text
    except yaml.YAMLError:
        return text


def given(node_name: str, argv) -> dict:
    """{PRIORITY: .., CPUS: ..} as the command line gives them to `node_name` (the params
    files' `/**` and own sections in order, then `-p`)."""
    files, params = ros_arguments(argv)
    out = {}
    for path in files:
        try:
            sections = params_file.read(path)
        except params_file.ParamsFileError:
            continue  # the node's own start reports the file
        for section in ["/**"] + params_file.sections_of(sections, "/" + node_name):
            out.update({k: v for k, v in sections.get(section, {}).items()
                        if k in (PRIORITY, CPUS)})
    for name in (PRIORITY, CPUS):
        for key in (name, f"{node_name}:{name}"):
            if key in params:
                out[name] = _value(params[key])
    return out


def apply_from_args(node_name: str, argv) -> Applied:
    """Set this process's CPU affinity and policy from its parameters (before rclpy.init).
    A bad value raises TorqueControlError (exit 2); an OS refusal is one line on stderr."""
    values = given(node_name, argv)
    priority = values.get(PRIORITY, 0)
    cpus_text = values.get(CPUS, "")
    if isinstance(priority, bool) or not isinstance(priority, int) or not (
            0 <= priority <= MAX_PRIORITY):
        raise TorqueControlError(f"{PRIORITY}: expected an integer in [0, {MAX_PRIORITY}], "
                                 f"got {priority!r}")
    cpus = parse_cpus("" if cpus_text is None else cpus_text)
    Applied.asked_priority, Applied.asked_cpus = priority, ",".join(map(str, sorted(cpus)))
    problems = []
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
        except (OSError, AttributeError) as exc:
            problems.append(f"CPU affinity {sorted(cpus)} refused ({_why(exc)})")
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            Applied.policy = f"SCHED_FIFO {priority}"
        except (OSError, AttributeError) as exc:
            problems.append(f"SCHED_FIFO priority {priority} refused ({_why(exc)})")
    try:
        Applied.cpus = tuple(sorted(os.sched_getaffinity(0)))
    except AttributeError:
        Applied.cpus = ()
    if problems:
        Applied.refused = "; ".join(problems)
        print(f"[WARN] {node_name}: {Applied.refused}: running with normal scheduling",
              file=sys.stderr, flush=True)
    return Applied


def _why(exc: Exception) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def declare(node) -> str:
    """Declare the two parameters (what `apply_from_args` read) and log what the process
    got; returns that as one phrase (for /diagnostics)."""
    node.declare_parameter(PRIORITY, 0, describe(
        "0: normal scheduling; 1-99: SCHED_FIFO at this priority, set before rclpy.init "
        "(refused by the OS: one warning, normal scheduling)", read_only=True))
    node.declare_parameter(CPUS, "", describe(
        "CPU affinity as taskset -c takes it ('1', '0,1'; an integer or a list of them "
        "too); '': every CPU", read_only=True, dynamic_typing=True))
    got = summary()
    if Applied.asked_priority or Applied.asked_cpus:
        log = node.get_logger().warning if Applied.refused else node.get_logger().info
        log(f"scheduling: {got}")
    return got


def summary() -> str:
    cpus = ",".join(map(str, Applied.cpus)) or "all"
    refused = f" ({Applied.refused})" if Applied.refused else ""
    return f"{Applied.policy} on CPUs {cpus}{refused}"


def fifo_available() -> bool:
    """Whether this process could switch itself to SCHED_FIFO (tests, benchmarks): tried on
    a short-lived child, so this process keeps its policy."""
    import subprocess

    probe = ("import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))")
    try:
        return subprocess.run([sys.executable, "-c", probe], capture_output=True,
                              timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
