"""A bad robot is one line on stderr and exit code 2, not a traceback."""

import subprocess

import pytest


@pytest.mark.parametrize("robot_text, expected", [
    (None, "URDF file not found"),
    ("<robot name='x'><link name='a'></robot>", "malformed URDF"),
])
def test_bad_robot_is_one_line(tmp_path, robot_text, expected):
    path = tmp_path / "robot.urdf"
    if robot_text is not None:
        path.write_text(robot_text)
    result = subprocess.run(["torque-control", "sim", "--controller", "pd_gravity", "--robot",
                             str(path), "--duration", "0.01"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and expected in errors[0], result.stderr
    assert "Traceback" not in result.stderr

