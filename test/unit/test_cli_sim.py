"""The ROS-free commands `sim` and `scenarios`, run as a user runs them (subprocess)."""

import json
import os
import subprocess
import sys

from torque_control.laws import law_names
from torque_control_sim.scenarios import scenario_names

KEYS = {"rms_error", "max_error", "max_abs_torque", "limit_violations", "final_rms_error",
        "saturation_time", "rms_error_per_joint"}


def _cli(*args, timeout=120):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", "torque_control_ros.cli", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_sim_json_has_the_metrics():
    out = _cli("sim", "--controller", "computed_torque", "--scenario", "nominal",
               "--duration", "0.3", "--json")
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    assert KEYS <= set(metrics)
    assert metrics["controller"] == "computed_torque"
    assert 0.0 < metrics["rms_error"] < 1e-3  # exact model: only the one-step delay
    assert metrics["limit_violations"] == 0
    assert len(metrics["rms_error_per_joint"]) == 7


def test_sim_table_and_torque_qp():
    out = _cli("sim", "--controller", "pd_gravity", "--scenario", "saturation", "--robot",
               "iiwa", "--duration", "0.2", "--torque-qp", "identity", "--qp-solver", "primal")
    assert out.returncode == 0, out.stderr
    assert ("pd_gravity on saturation (iiwa, 0.2 s, torque QP identity; standard motion at 1 "
            "of its size, payload 0 kg)") in out.stdout
    assert "rms_error" in out.stdout and "qp_fallbacks" in out.stdout


def _one_line_error(out, *expected):
    assert out.returncode != 0
    error = [line for line in out.stderr.splitlines() if "error:" in line]
    assert len(error) == 1 and "Traceback" not in out.stderr, out.stderr
    for word in expected:
        assert word in error[0]


def test_bad_names_exit_with_the_valid_list():
    _one_line_error(_cli("sim", "--controller", "nope", "--duration", "0.1"), "'nope'",
                    *law_names())
    _one_line_error(_cli("sim", "--controller", "pd_gravity", "--scenario", "windy"),
                    "'windy'", *scenario_names())
    _one_line_error(_cli("sim", "--controller", "pd_gravity", "--robot", "/no/such.urdf"),
                    "/no/such.urdf")


def test_scenarios_writes_table_and_plot(tmp_path):
    out = _cli("scenarios", "--out", str(tmp_path), "--duration", "0.05", timeout=300)
    assert out.returncode == 0, out.stderr
    table = (tmp_path / "scenarios.md").read_text()
    assert out.stdout == table
    for name in law_names():
        assert f"| {name} |" in table
    extra = ("saturation + QP", "saturation + default QP", "saturation + TS",
             "saturation + TS + default QP")
    assert "| law | " + " | ".join([*scenario_names(), *extra]) + " |" in table
    assert "saturation + TS: stretch " in table
    progress = [line for line in out.stderr.splitlines() if line.startswith("[")]
    assert len(progress) == len(law_names()) * (len(scenario_names()) + len(extra))
    assert (tmp_path / "scenarios.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sim_takes_an_absolute_payload():
    out = _cli("sim", "--controller", "computed_torque", "--scenario", "payload",
               "--payload-mass", "1.5", "--duration", "0.2", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["payload_mass"] == 1.5
