"""`tune`'s best_gains.yaml is a params file the controller node loads unchanged: started with
it, the node comes up active with the promoted law and gains as its parameters."""

from __future__ import annotations

from lifecycle_msgs.srv import GetState
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from ros_testing import STARTUP_TIMEOUT
from torque_control_runs import tune_search
from torque_control_runs.commands.tune import best_params_yaml

SPEC = dict(laws=["computed_torque"], scenarios=["nominal", "payload"], durations=[0.2],
            tune={"gains": {"computed_torque.kp": {"low": 10.0, "high": 20000.0, "log": True},
                            "computed_torque.kv": {"low": 1.0, "high": 2000.0, "log": True}}})
BEST = {"computed_torque.kp": 1234.5678901234567, "computed_torque.kv": 71.25,
        "objective": 0.001}


def test_the_controller_node_loads_best_gains_unchanged(node_processes, probe, tmp_path):
    path = tmp_path / "best_gains.yaml"
    path.write_text(best_params_yaml(tune_search.parse(SPEC), BEST))
    proc = node_processes.start("controller", None, None, "--ros-args", "--params-file",
                                str(path))
    try:
        client = AsyncParameterClient(probe.node, "controller")
        assert client.wait_for_services(STARTUP_TIMEOUT), node_processes.log(proc)[-3000:]
        names = ["controller_type", "robot", "torque_qp.enabled", "computed_torque.kp",
                 "computed_torque.kv"]
        future = client.get_parameters(names)
        probe.wait_for(future.done, 10.0, "the parameters")
        got = dict(zip(names, (parameter_value_to_python(v) for v in future.result().values)))
        assert got["controller_type"] == "computed_torque" and got["robot"] == "iiwa"
        assert got["torque_qp.enabled"] is False
        for name in ("computed_torque.kp", "computed_torque.kv"):
            value = got[name]
            values = list(value) if isinstance(value, (list, tuple)) else [value]
            assert values and all(x == BEST[name] for x in values), (name, value)
        state = probe.call(GetState, "/controller/get_state", GetState.Request())
        assert state.current_state.label == "active", node_processes.log(proc)[-3000:]
    finally:
        assert node_processes.stop(proc) == 0, node_processes.log(proc)[-3000:]
