"""The math knows no ROS: the core packages (and the ROS-free runs package) import, and
compute, with rclpy unimportable."""

import subprocess
import sys
import textwrap

# A meta-path finder that refuses rclpy and every *_msgs package, in a fresh interpreter.
PROBE = textwrap.dedent("""
    import importlib, pkgutil, sys

    class NoRos:
        def find_spec(self, name, path=None, target=None):
            top = name.split(".")[0]
            if top == "rclpy" or top.endswith("_msgs") or top.endswith("_interfaces"):
                raise ImportError(f"ROS import refused: {name}")
            return None

    sys.meta_path.insert(0, NoRos())
    for package in ("torque_control", "torque_control_sim", "torque_control_runs"):
        root = importlib.import_module(package)
        for info in pkgutil.walk_packages(root.__path__, package + "."):
            importlib.import_module(info.name)
    from torque_control.laws import law_names, make_law
    from torque_control.model import RobotModel
    import numpy as np
    model = RobotModel.from_urdf("iiwa")
    q = model.neutral()
    for name in law_names():
        tau = make_law(name, model).compute(0.0, q, 0 * q, q, 0 * q, 0 * q)
        assert np.all(np.isfinite(tau)), name
    leaked = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy")
    assert not leaked, leaked
    print("ok", len(law_names()))
""")


def test_core_imports_and_computes_without_ros():
    result = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.startswith("ok")


def test_probe_really_refuses_ros():
    """The guard itself works: importing rclpy through it fails."""
    probe = PROBE.split("for package")[0] + "import rclpy\n"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode != 0
    assert "ROS import refused: rclpy" in result.stderr


# The ROS-free subcommands of the `torque-control` entry point, run with ROS refused.
CLI_PROBE = PROBE.split("for package")[0] + textwrap.dedent("""
    import os, sys
    from torque_control_ros.cli import main
    out = sys.argv[1]
    run = os.path.join(out, "run.mcap")
    assert main(["sim", "--controller", "pd_gravity", "--duration", "0.05", "--record", run]) == 0
    assert main(["replay", run]) == 0
    assert main(["report", run, "--out", os.path.join(out, "report")]) == 0
    assert main(["scenarios", "--out", out, "--duration", "0.01"]) == 0
    leaked = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy")
    assert not leaked, leaked
    print("ok")
""")


def test_ros_free_commands_run_without_ros(tmp_path):
    result = subprocess.run([sys.executable, "-c", CLI_PROBE, str(tmp_path)], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.splitlines()[-1] == "ok"
    assert (tmp_path / "scenarios.md").exists() and (tmp_path / "report").is_dir()
