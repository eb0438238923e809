"""The controller's parameters over the standard services: descriptors generated from the gain
specs, a YAML params file, atomic sets, and invalid sets rejected with the core's reason while
every value stays as it was."""


import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParameters, SetParametersAtomically)
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_testing import EVERY_MESSAGE, STARTUP_TIMEOUT, status_fields
from torque_control.design import default_values
from torque_control.laws import gains_class, law_names
from torque_control.model import RobotModel

KP = [450.0, 450.0, 350.0, 350.0, 100.0, 100.0, 50.0]
START = {"controller_type": "computed_torque", "computed_torque.kp": KP}

INVALID = {
    "negative scalar gain": ({"computed_torque.kv": -1.0}, "computed_torque.kv"),
    "negative gain in an array": ({"computed_torque.kp": KP[:6] + [-1.0]},
                                  "computed_torque.kp: must be > 0"),
    "wrong array length": ({"computed_torque.kv": [1.0, 2.0, 3.0]},
                           "computed_torque.kv: expected a scalar or 7 values"),
    "not a number": ({"computed_torque.kp": "stiff"}, "must be a number"),
    "unknown controller": ({"controller_type": "magic"}, "unknown controller 'magic'"),
    "eps <= 0": ({"robust_inverse_dynamics.eps": 0.0}, "robust_inverse_dynamics.eps: must be > 0"),
    "alpha >= 1 (a structural check)": ({"robust_inverse_dynamics.alpha": 1.5},
                                        "alpha: must be < 1"),
    "read-only": ({"robot": "panda"}, "read-only"),
    "zero state timeout": ({"state_timeout": 0.0}, "state_timeout"),
    "unknown QP solver": ({"torque_qp.solver": "simplex"}, "torque_qp.solver: unknown"),
    "unknown robust term": ({"passivity_robust.robust_term": "sliding"},
                            "passivity_robust.robust_term: must be one of implicit"),
}
# Only an atomic set is all or nothing (set_parameters applies each parameter on its own).
INVALID_TOGETHER = ({"controller_type": "passivity", "passivity.kp": [-5.0] * 7},
                    "passivity.kp: must be > 0")


@pytest.fixture(scope="module")
def controller(node_processes, probe):
    proc = node_processes.start("controller", params=START)
    probe.wait_for(lambda: "controller" in probe.node.get_node_names(), STARTUP_TIMEOUT,
                   "the controller node")
    yield proc
    assert node_processes.stop(proc) == 0, node_processes.log(proc)


def get(probe, names):
    answer = probe.call(GetParameters, "/controller/get_parameters",
                        GetParameters.Request(names=names))
    assert len(answer.values) == len(names), "GetParameters failed as a whole"
    return {n: parameter_value_to_python(v) for n, v in zip(names, answer.values)}


def all_names(probe):
    return list(probe.call(ListParameters, "/controller/list_parameters",
                           ListParameters.Request()).result.names)


def set_parameters(probe, values: dict, atomically: bool):
    params = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    if atomically:
        return [probe.call(SetParametersAtomically, "/controller/set_parameters_atomically",
                           SetParametersAtomically.Request(parameters=params)).result]
    return probe.call(SetParameters, "/controller/set_parameters",
                      SetParameters.Request(parameters=params)).results


def test_descriptors_come_from_the_gain_specs(controller, probe):
    names = all_names(probe)
    expected = {f"{law}.{s.name}": s for law in law_names()
                for s in gains_class(law).field_specs()}
    gain_names = [n for n in names if n.split(".")[0] in law_names()]
    assert sorted(gain_names) == sorted(expected)
    described = probe.call(DescribeParameters, "/controller/describe_parameters",
                           DescribeParameters.Request(names=gain_names)).descriptors
    for d in described:
        spec = expected[d.name]
        assert spec.description in d.description
        if spec.choices:  # a name: a string parameter, its choices in the description
            assert all(c in d.description for c in spec.choices)
            assert not d.dynamic_typing and not d.floating_point_range
            continue
        assert d.read_only == spec.read_only and d.dynamic_typing == spec.per_joint
        op = ">=" if spec.lower_inclusive else ">"
        rule = f"{op} {float(spec.lower)!r} and <= {float(spec.upper)!r}"
        assert d.additional_constraints == rule
        # rclpy would check a range first, with its own message: the rule is the callback's
        assert not d.floating_point_range, d.name
    (law,) = probe.call(DescribeParameters, "/controller/describe_parameters",
                        DescribeParameters.Request(names=["controller_type"])).descriptors
    assert all(name in law.description for name in law_names())


def test_gain_defaults_are_designed_from_the_model(controller, probe):
    """One value per joint, the model's design (`design.default_values`, nominal scenario)."""
    designed = default_values(RobotModel.from_urdf("iiwa"))
    names = ["passivity.kp", "pd_gravity.kv", "passivity_adaptive.gamma_mass",
             "robust_inverse_dynamics.robust_term"]
    values = get(probe, names)
    for name in names:
        want = designed[name]
        assert (list(values[name]) if isinstance(want, list) else values[name]) == want
    assert len(values["passivity.kp"]) == 7


def test_the_params_file_is_applied(controller, probe):
    values = get(probe, list(START))
    assert values["controller_type"] == "computed_torque"
    assert list(values["computed_torque.kp"]) == KP


@pytest.mark.parametrize("atomically", [False, True], ids=["set", "atomically"])
@pytest.mark.parametrize("case", list(INVALID))
def test_invalid_sets_are_rejected_with_the_reason_and_change_nothing(controller, probe,
                                                                      case, atomically):
    rejected_and_unchanged(probe, *INVALID[case], atomically)


def test_an_atomic_set_with_one_invalid_value_changes_nothing(controller, probe):
    rejected_and_unchanged(probe, *INVALID_TOGETHER, atomically=True)


def rejected_and_unchanged(probe, changes: dict, reason: str, atomically: bool):
    names = all_names(probe)
    before = get(probe, names)
    results = set_parameters(probe, changes, atomically)
    assert not all(r.successful for r in results)
    reasons = " | ".join(r.reason for r in results if not r.successful)
    assert reason in reasons
    assert get(probe, names) == before


def test_a_valid_atomic_set_takes_effect(controller, probe):
    diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
    kp = [300.0] * 4 + [3.0, 3.0, 0.3]  # the wrist's 1e-3 kg m^2 holds no 300 N m/rad at 1 kHz
    (result,) = set_parameters(probe, {"controller_type": "passivity", "passivity.kp": kp},
                               atomically=True)
    assert result.successful, result.reason
    values = get(probe, ["controller_type", "passivity.kp"])
    assert values == {"controller_type": "passivity", "passivity.kp": kp}

    def law_in_status():
        for msg in diagnostics:
            for status in msg.status:
                fields = status_fields(status)
                if fields.get("law") == "passivity":
                    return True
        return False

    probe.wait_for(law_in_status, 5.0, "the status to name the new law")
    diagnostics.close()
    (restore,) = set_parameters(probe, START, atomically=True)
    assert restore.successful, restore.reason


def test_diagnostics_name_the_robust_design(controller, probe):
    """Which M^, which alpha and which robust term the active law runs with."""
    diagnostics = probe.collect(DiagnosticArray, "/diagnostics", EVERY_MESSAGE)
    (result,) = set_parameters(probe, {"controller_type": "robust_inverse_dynamics",
                                       "robust_inverse_dynamics.robust_term": "boundary_layer"},
                               atomically=True)
    assert result.successful, result.reason

    def robust_fields():
        for msg in diagnostics:
            for status in msg.status:
                fields = status_fields(status)
                if fields.get("law") == "robust_inverse_dynamics":
                    return fields
        return None

    probe.wait_for(lambda: robust_fields() is not None, 5.0, "the robust law's status")
    fields = robust_fields()
    diagnostics.close()
    assert fields["M^"] == "M^(q) nominal" and float(fields["alpha"]) < 1e-9  # exact model
    assert fields["robust term"] == "boundary_layer"
    (restore,) = set_parameters(probe, {**START, "robust_inverse_dynamics.robust_term":
                                        "implicit"}, atomically=True)
    assert restore.successful, restore.reason
