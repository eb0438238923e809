"""The executables sit where `ros2 run` looks, the package is in the ament index, the nodes
start from there, a controller started after the trajectory node still gets the (latched)
trajectory, SIGINT / SIGTERM end a running loop cleanly (exit 0, no traceback), and a bad
configuration ends a node with 2 and a one-line reason."""

import os
import signal

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from ros_testing import LATCHED, STARTUP_TIMEOUT, start_loop
from trajectory_msgs.msg import JointTrajectory

EXECUTABLES = ("plant", "trajectory", "controller")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PREFIX = os.path.join(ROOT, "install", "torque_control_ros")
INSTALL_LIB = os.path.join(PREFIX, "lib", "torque_control_ros")  # where `ros2 run` looks


def test_executables_and_ament_index():
    assert os.path.samefile(get_package_prefix("torque_control_ros"), PREFIX)
    assert os.path.isfile(os.path.join(PREFIX, "share", "ament_index", "resource_index",
                                       "packages", "torque_control_ros"))
    for name in EXECUTABLES:
        path = os.path.join(INSTALL_LIB, name)
        assert os.path.isfile(path) and os.access(path, os.X_OK), path
    share = get_package_share_directory("torque_control_ros")
    for data in ("launch/sim.launch.py", "config/sim.yaml", "package.xml"):
        assert os.path.isfile(os.path.join(share, data)), data


def test_a_late_controller_still_gets_the_trajectory(node_processes, probe):
    sent = probe.collect(JointTrajectory, "/controller/joint_trajectory", LATCHED)
    trajectory = node_processes.start("trajectory", params={"motion": "hold"})
    probe.wait_for(lambda: sent, STARTUP_TIMEOUT, "the trajectory")
    controller = node_processes.start("controller", params={})
    probe.wait_for(lambda: "trajectory accepted" in node_processes.log(controller),
                   STARTUP_TIMEOUT, "the controller to accept it")
    for proc in (controller, trajectory):
        assert node_processes.stop(proc) == 0, node_processes.log(proc)
    sent.close()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_running_loop_stops_cleanly_on(node_processes, probe, sig):
    loop = start_loop(node_processes, probe, {"controller_type": "computed_torque"})
    probe.wait_for(lambda: len(loop.commands) > 200, STARTUP_TIMEOUT, "the loop running")
    for proc in loop.processes():
        proc.send_signal(sig)
    for proc in loop.processes():
        log = node_processes.log(proc)
        assert proc.wait(timeout=20) == 0, log
        assert "Traceback" not in log and "Exception" not in log, log
    loop.close()


BAD_CONFIG = {
    "plant": ({"dt": 1}, "dt: must be >= 1e-05 and <= 0.1, got 1.0"),  # an int is its double
    "plant (not a number)": ({"dt": "fast"}, "expecting type 'DOUBLE'"),
    "trajectory": ({"sinusoid.amplitude": [3.0]}, "violates the lower position limit"),
    "controller": ({"computed_torque.kp": [1.0, 2.0]},
                   "computed_torque.kp: expected a scalar or 7 values"),
}


@pytest.mark.parametrize("name", list(BAD_CONFIG))
def test_a_bad_configuration_exits_with_2_and_one_line(node_processes, name):
    params, reason = BAD_CONFIG[name]
    proc = node_processes.start(name.split()[0], params=params)
    assert proc.wait(timeout=60) == 2
    log = node_processes.log(proc)
    assert reason in log and "Traceback" not in log, log
