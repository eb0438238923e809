"""`torque-control replay` of many files: per-file verdicts, the JUnit report, exit 0 only if
every file replays; on Ray (one in-process session for the module) as in this process."""

from __future__ import annotations

import os
import re
import shutil
import xml.etree.ElementTree as ET

import pytest
from torque_control_runs import cli, ray_engine

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        "fixtures")
EXACT = ("computed_torque", "passivity", "pd_gravity")  # replay to 0.0 N m


@pytest.fixture(scope="module")
def ray_session():
    ray_engine.start(workers=2)
    yield
    ray_engine.stop()


def _corpus(tmp_path, names) -> str:
    folder = tmp_path / "runs"
    folder.mkdir()
    for name in names:
        shutil.copy(os.path.join(FIXTURES, f"{name}.mcap"), folder)
    return str(folder)


def _verdicts(out: str) -> dict:
    """{file name: status} of the verdict lines `PATH: STATUS: LINE`."""
    found = (re.match(r"^(\S+\.mcap): (ok|mismatch|error): ", x) for x in out.splitlines())
    return {os.path.basename(m[1]): m[2] for m in found if m}


def test_every_file_replays_on_ray_exit_0_and_junit(ray_session, tmp_path, capsys):
    folder = _corpus(tmp_path, EXACT)
    report = tmp_path / "replay.xml"
    assert cli.main(["replay", folder, "--junit", str(report)]) == 0
    out = capsys.readouterr().out
    assert _verdicts(out) == {f"{n}.mcap": "ok" for n in EXACT}
    assert "3 of 3 files replay" in out
    suite = ET.parse(report).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "0", "0")
    assert sorted(os.path.basename(c.get("name")) for c in suite.iter("testcase")) == \
        sorted(f"{n}.mcap" for n in EXACT)


def test_a_mismatch_and_a_broken_file_are_their_verdicts_and_exit_1(ray_session, tmp_path,
                                                                   capsys):
    folder = _corpus(tmp_path, ("computed_torque", "passivity_adaptive"))
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    report = tmp_path / "replay.xml"
    # tolerance 0: passivity_adaptive replays to ~1e-13 N m, computed_torque exactly
    argv = ["replay", folder, str(garbage), "--tolerance", "0", "--junit", str(report)]
    assert cli.main(argv) == 1
    on_ray = _verdicts(capsys.readouterr().out)
    assert on_ray == {"computed_torque.mcap": "ok", "passivity_adaptive.mcap": "mismatch",
                      "garbage.mcap": "error"}
    suite = ET.parse(report).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "1", "1")
    failure = next(c for c in suite.iter("testcase") if c.find("failure") is not None)
    assert "MISMATCH" in failure.find("failure").get("message")
    assert cli.main([*argv, "--serial"]) == 1
    assert _verdicts(capsys.readouterr().out) == on_ray


@pytest.mark.parametrize("extra, words", [
    (["--set", "kp=50"], "a what-if replays one file"),
    (["--junit", "/no/such/dir/out.xml"], "--junit"),
])
def test_bad_many_file_options_are_refused(tmp_path, capsys, extra, words):
    folder = _corpus(tmp_path, ("pd_gravity", "passivity"))
    assert cli.main(["replay", folder, "--serial", *extra]) == 2
    assert words in capsys.readouterr().err


def test_a_folder_without_recordings_is_refused(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert cli.main(["replay", str(tmp_path / "empty"), "--serial"]) == 2
    assert "a folder without *.mcap files" in capsys.readouterr().err
