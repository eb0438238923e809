"""Replay of many recordings on the engine (`ray_engine`): a verdict per file and a JUnit
XML report (the schema CI systems read: one testsuite, a testcase per file; a torque
mismatch is a <failure>, a file that does not replay an <error>)."""

from __future__ import annotations

import os
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from torque_control.errors import TorqueControlError

from . import offline_replay
from .cli_args import load_checked, reading

OK, MISMATCH, ERROR = "ok", "mismatch", "error"


@dataclass(frozen=True)
class FileVerdict:
    path: str
    status: str           # OK, MISMATCH or ERROR
    line: str             # the replay's verdict line, or why the file does not replay
    steps: int = 0
    max_deviation: float = float("nan")  # [N m]
    seconds: float = 0.0


def recordings(paths: list[str]) -> list[str]:
    """The files given, a folder standing for its *.mcap files (sorted); none is refused."""
    out = []
    for path in paths:
        if os.path.isdir(path):
            found = sorted(os.path.join(path, f) for f in os.listdir(path)
                           if f.endswith(".mcap"))
            if not found:
                raise TorqueControlError(f"replay: {path}: a folder without *.mcap files")
            out.extend(found)
        else:
            out.append(path)
    return list(dict.fromkeys(out))


def replay_file(item) -> FileVerdict:
    """One file's verdict (never raises for the file's own faults)."""
    path, tolerance = item
    start = time.perf_counter()
    try:
        with reading(path):
            recording = load_checked(path, offline_replay.load)
            steps = recording.iter_steps(beside=False) if recording.exact_changes else None
            result = offline_replay.replay(recording, {}, None, tolerance, keep=False,
                                           steps=steps)
        ok, line = result.verdict(tolerance)
        return FileVerdict(path, OK if ok else MISMATCH, line, int(recording.stats.steps),
                           float(result.deviation.max()), time.perf_counter() - start)
    except Exception as exc:  # a file that does not replay is its verdict, not the end
        lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
        why = lines[0] if lines else type(exc).__name__
        return FileVerdict(path, ERROR, f"replay: not replayed: {why}",
                           seconds=time.perf_counter() - start)


def junit(verdicts: list[FileVerdict], path: str) -> None:
    """Write the JUnit XML report (written to a temporary name, then renamed)."""
    suite = ET.Element("testsuite", name="torque-control replay", tests=str(len(verdicts)),
                       failures=str(sum(v.status == MISMATCH for v in verdicts)),
                       errors=str(sum(v.status == ERROR for v in verdicts)),
                       time=f"{sum(v.seconds for v in verdicts):.3f}")
    for v in verdicts:
        case = ET.SubElement(suite, "testcase", classname="replay", name=v.path,
                             time=f"{v.seconds:.3f}")
        if v.status != OK:
            ET.SubElement(case, "failure" if v.status == MISMATCH else "error",
                          message=v.line).text = v.line
        else:
            ET.SubElement(case, "system-out").text = f"{v.steps} steps; {v.line}"
    tree = ET.ElementTree(ET.Element("testsuites"))
    tree.getroot().append(suite)
    partial = path + ".partial"
    tree.write(partial, encoding="utf-8", xml_declaration=True)
    os.replace(partial, path)
