"""replay and report stream the file: a 60 s run (sim --record, 60 000 steps at 1 kHz) is
replayed and reported with a peak RSS under 300 MB each, measured in a subprocess."""

import shutil
import subprocess
import sys

import pytest

LIMIT_MB = 300
DURATION = 60.0  # [s] sim time
# The peak RSS of one command, in a process of its own (RUSAGE_CHILDREN after it ended).
MEASURE = ("import resource, subprocess, sys; "
           "code = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode; "
           "print(code, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss // 1024)")


def peak_mb(*cmd) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", MEASURE, *cmd], capture_output=True,
                         text=True, timeout=600, check=True).stdout.split()
    return int(out[0]), int(out[1])


@pytest.fixture(scope="module")
def run_60s(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("long") / "sim60.mcap")
    subprocess.run([shutil.which("torque-control"), "sim", "--controller",
                    "passivity_adaptive", "--scenario", "payload", "--duration", str(DURATION),
                    "--record", path], check=True, capture_output=True, timeout=600)
    return path


@pytest.mark.parametrize("command", ["replay", "report"])
def test_a_60_s_run_stays_under_300_mb(run_60s, tmp_path, command):
    extra = ["--out", str(tmp_path / "report")] if command == "report" else []
    code, mb = peak_mb(shutil.which("torque-control"), command, run_60s, *extra)
    print(f"\n{command} of a {DURATION:g} s run: peak RSS {mb} MB")
    assert code == 0
    assert mb < LIMIT_MB, f"{command}: peak RSS {mb} MB"
