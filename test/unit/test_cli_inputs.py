"""A clumsy user at the `torque-control` prompt: every bad input is one line on stderr and
exit code 2, never a traceback (issue 10, item 7). Real files, real processes."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest
from mcap.reader import make_reader

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXTURE = os.path.join(ROOT, "test", "fixtures", "pd_gravity.mcap")
SIM = ["sim", "--controller", "pd_gravity", "--duration", "0.01"]

CONTINUOUS_URDF = """<robot name="two"><link name="base"/>
<link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<link name="l2"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
<joint name="wheel" type="continuous"><parent link="l1"/><child link="l2"/>
<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit effort="20" velocity="3"/></joint>
</robot>"""
NO_JOINTS_URDF = """<robot name="rock"><link name="base"><inertial><mass value="1"/>
<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"""


def chunk_offsets(path: str) -> list[int]:
    with open(path, "rb") as f:
        return [c.chunk_start_offset for c in make_reader(f).get_summary().chunk_indexes]


def damaged(src: str, dst, start: int, length: int) -> str:
    data = bytearray(open(src, "rb").read())
    for i in range(start, start + length):
        data[i] ^= 0x5A
    dst.write_bytes(bytes(data))
    return str(dst)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    d = tmp_path_factory.mktemp("inputs")
    (d / "notes.txt").write_text("not a recording\n")
    (d / "random.bin").write_bytes(bytes(range(256)) * 40)
    (d / "empty.mcap").write_bytes(b"")
    (d / "a_directory").mkdir()
    (d / "existing.txt").write_text("x")
    (d / "no_joints.urdf").write_text(NO_JOINTS_URDF)
    good = str(d / "good.mcap")
    shutil.copy(FIXTURE, good)
    chunks = chunk_offsets(good)
    half = open(good, "rb").read()
    (d / "half.mcap").write_bytes(half[:8 + 1000])  # magic, then a cut inside the header
    return {"dir": str(d), "good": good,
            # inside the second chunk's compressed records: its CRC fails
            "crc": damaged(good, d / "crc.mcap", chunks[1] + 200, 200),
            # over the first chunk's header and the start of its zstd frame
            "zstd": damaged(good, d / "zstd.mcap", chunks[0] + 100, 20),
            **{name.split(".")[0]: str(d / name) for name in (
                "notes.txt", "random.bin", "empty.mcap", "a_directory", "existing.txt",
                "no_joints.urdf", "half.mcap")}}


# (arguments with {placeholders} from `files`, what the one line says)
CASES = {
    "replay a text file": (["replay", "{notes}"], "not an MCAP file (no MCAP magic"),
    "replay random bytes": (["replay", "{random}"], "not an MCAP file (no MCAP magic"),
    "replay an empty file": (["replay", "{empty}"], "not an MCAP file (empty)"),
    "replay a corrupted chunk (CRC)": (["replay", "{crc}"], "CRCValidationError"),
    "replay a corrupted chunk (zstd)": (["replay", "{zstd}"], "ZstdError"),
    "replay a file cut in its header": (["replay", "{half}"], "half.mcap"),
    "replay a missing file": (["replay", "{dir}/missing.mcap"], "no such file"),
    "replay a directory": (["replay", "{a_directory}"], "a folder without *.mcap files"),
    "replay --tolerance nan": (["replay", "{good}", "--tolerance", "nan"],
                               "argument --tolerance: expected a finite number in [0,"),
    "replay --tolerance -1": (["replay", "{good}", "--tolerance", "-1"],
                              "argument --tolerance: expected a finite number"),
    "replay --tolerance inf": (["replay", "{good}", "--tolerance", "inf"],
                               "argument --tolerance"),
    "replay --tolerance abc": (["replay", "{good}", "--tolerance", "abc"],
                               "argument --tolerance"),
    "replay --controller typo": (["replay", "{good}", "--controller", "pd_gravty"],
                                 "unknown controller 'pd_gravty' (did you mean 'pd_gravity'?)"
                                 "; valid names: adaptive_inverse_dynamics"),
    "replay --set a value that is not YAML": (["replay", "{good}", "--set", "kp=[1,"],
                                              "--set: a value is not YAML"),
    "replay --set kp=nan": (["replay", "{good}", "--set", "kp=nan"], "must be finite, got nan"),
    "replay --set kp=1e300": (["replay", "{good}", "--set", "kp=1e300"],
                              "would make the loop at T = 0.001 s unstable"),
    "replay --set without =": (["replay", "{good}", "--set", "kp"], "expected key=value"),
    "replay --set an unknown gain": (["replay", "{good}", "--set", "kpp=1"],
                                     "pd_gravity has no gain 'kpp'"),
    "replay --set an unknown parameter": (["replay", "{good}", "--set", "torque_qp.enable=1"],
                                          "--set torque_qp.enable: unknown parameter (did you "
                                          "mean 'torque_qp.enabled'?)"),
    "replay --set a gain of an unknown law": (["replay", "{good}", "--set", "pd.kp=1"],
                                              "--set pd.kp: unknown parameter"),
    "replay --set a setting read at configure": (["replay", "{good}", "--set", "robot=panda"],
                                                  "--set robot: read at configure, not a live "
                                                  "setting"),
    "report a text file": (["report", "{notes}"], "not an MCAP file"),
    "report random bytes": (["report", "{random}"], "not an MCAP file"),
    "report a corrupted chunk (CRC)": (["report", "{crc}", "--out", "{dir}/r1"],
                                       "CRCValidationError"),
    "report a corrupted chunk (zstd)": (["report", "{zstd}", "--out", "{dir}/r2"],
                                        "ZstdError"),
    "report a missing file": (["report", "{dir}/missing.mcap"], "no such file"),
    "report a directory": (["report", "{a_directory}"], "is a directory"),
    "report --out onto a file": (["report", "{good}", "--out", "{existing}"],
                                 "--out {existing}: exists and is not a directory"),
    "report --out into a missing directory": (
        ["report", "{good}", "--out", "{dir}/no/such/dir"], "does not exist"),
    "report --out into /proc": (["report", "{good}", "--out", "/proc/torque_report"],
                                "--out /proc/torque_report: cannot create the directory"),
    "sim --seed -5": ([*SIM, "--seed", "-5"], "argument --seed: expected an integer in [0,"),
    "sim --seed 2**40": ([*SIM, "--seed", str(2**40)], "argument --seed"),
    "sim --seed 1.5": ([*SIM, "--seed", "1.5"], "argument --seed"),
    "sim --duration 0": ([*SIM, "--duration", "0"], "argument --duration: expected a finite "
                         "number in [0.001, 86400] s, got 0"),
    "sim --duration 1e-9 (below one plant step)": ([*SIM, "--duration", "1e-9"],
                                                   "argument --duration"),
    "sim --duration -1": ([*SIM, "--duration", "-1"], "argument --duration"),
    "sim --duration nan": ([*SIM, "--duration", "nan"], "got nan"),
    "sim --duration inf": ([*SIM, "--duration", "inf"], "got inf"),
    "sim --duration 1e9": ([*SIM, "--duration", "1e9"], "argument --duration"),
    "sim unknown controller": (["sim", "--controller", "pid"],
                               "unknown controller 'pid'; valid names: "),
    "sim no controller": (["sim"], "the following arguments are required: --controller"),
    "sim unknown scenario": ([*SIM, "--scenario", "payloda"],
                             "unknown scenario 'payloda' (did you mean 'payload'?); valid "
                             "names: nominal, payload"),
    "sim unknown part of a combined scenario": (
        [*SIM, "--scenario", "payload+frictoin"],
        "unknown scenario 'frictoin' (did you mean 'friction'?); valid names: nominal"),
    "sim a combined scenario twice the same": ([*SIM, "--scenario", "payload+payload"],
                                               "combine distinct scenarios other than nominal"),
    "sim position noise of a metre": ([*SIM, "--measurement-noise", "1", "0"],
                                      "position noise: the standard deviation must be >= 0 "
                                      "and <= 0.1, got 1.0"),
    "sim negative velocity noise": ([*SIM, "--measurement-noise", "0", "-1"],
                                    "argument --measurement-noise: expected a finite number"),
    "sim unknown robot": ([*SIM, "--robot", "iwa"],
                          "URDF file not found: iwa (or a robot name: iiwa, panda)"),
    "sim robot is a directory": ([*SIM, "--robot", "{a_directory}"], "URDF file not found"),
    "sim unknown torque QP weighting": ([*SIM, "--torque-qp", "mass"],
                                        "unknown weighting 'mass'"),
    "sim unknown QP solver": ([*SIM, "--qp-solver", "osqp"], "unknown QP solver 'osqp'"),
    "sim a URDF that is not text": ([*SIM, "--robot", "{random}"], "not a text file"),
    "sim a URDF without joints": ([*SIM, "--robot", "{no_joints}"],
                                  "no revolute or prismatic joint to control"),
    "sim --payload-mass 0": ([*SIM, "--scenario", "payload", "--payload-mass", "0"],
                             "argument --payload-mass: expected a finite number in (0, 1000]"),
    "sim --payload-mass on nominal": ([*SIM, "--payload-mass", "1"],
                                      "a payload mass applies to the payload scenario only"),
    "sim --joints with an empty name": ([*SIM, "--joints", "a,,b"],
                                        "expected distinct joint names separated by commas"),
    "sim --joints naming a joint twice": ([*SIM, "--joints", "a,a"],
                                          "expected distinct joint names separated by commas"),
    "sim --joints naming no joint of the arm": ([*SIM, "--joints", "wrist"],
                                                "unknown joint(s) ['wrist']"),
    "sim --record into a missing directory": ([*SIM, "--record", "{dir}/nope/run.mcap"],
                                              "directory {dir}/nope does not exist"),
    "sim --record onto a directory": ([*SIM, "--record", "{a_directory}"],
                                      "is a directory, expected a file name"),
    "scenarios --duration 0": (["scenarios", "--duration", "0"], "argument --duration"),
    "scenarios --duration 1e-9": (["scenarios", "--duration", "1e-9"], "argument --duration"),
    "scenarios --seed -1": (["scenarios", "--seed", "-1"], "argument --seed"),
    "scenarios --time-scaling-margin 0": (["scenarios", "--time-scaling-margin", "0"],
                                          "argument --time-scaling-margin"),
    "scenarios --out onto a file": (["scenarios", "--out", "{existing}"],
                                    "exists and is not a directory"),
    "an unknown command": (["simulate"], "invalid choice: 'simulate'"),
    "an unknown option": ([*SIM, "--sed", "1"], "unrecognized arguments: --sed 1"),
    "bringup --duration nan": (["bringup", "--duration", "nan"], "argument --duration"),
    "bringup --duration -1": (["bringup", "--duration", "-1"], "argument --duration"),
    "bringup a missing config": (["bringup", "--config", "{dir}/missing.yaml"],
                                 "cannot read params file"),
    "bringup a config that is no params file": (["bringup", "--config", "{notes}"],
                                                "expected a ROS 2 params file"),
    "bringup --output into a missing directory": (
        ["bringup", "--output", "{dir}/nope/run.mcap"], "directory {dir}/nope does not exist"),
    "bench --steps 0": (["bench", "--steps", "0"], "argument --steps"),
    "bench --realtime-seconds nan": (["bench", "--realtime-seconds", "nan"],
                                     "argument --realtime-seconds"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_input_is_one_line_and_exit_2(files, case):
    template, expected = CASES[case]
    args = [a.format(**files) for a in template]
    result = subprocess.run(["torque-control", *args], capture_output=True, text=True,
                            timeout=300, cwd=ROOT)
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert result.returncode == 2, (case, result.returncode, result.stderr)
    assert len(lines) == 1, (case, result.stderr)
    assert "Traceback" not in result.stderr and "unexpected" not in lines[0], lines[0]
    assert lines[0].startswith("torque-control"), lines[0]
    assert expected.format(**files) in lines[0], (case, lines[0])


def test_a_good_recording_still_replays(files):
    """The checks refuse only what is bad: the fixture replays to 1e-9 (exit 0)."""
    result = subprocess.run(["torque-control", "replay", files["good"]], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
