"""Issue 23 item 4: the adaptive laws converge on arms generated with other link masses and
lengths, not only on the arms they were tuned on: arm3 with every mass x0.3 and x3, every
length x0.5 and x1.6, both x2 (efforts scaled with mass x length^2), under the payload, 10 s:
final-20 % RMS < E0/10 (E0: computed torque on the same run)."""

import dataclasses

import pytest

from torque_control.model import RobotModel
from torque_control_sim.experiment import prepare_run
from torque_control_sim.generated_arms import GENERATED_ARMS, write_arm
from torque_control_sim.scenarios import build_scenario

DURATION = 10.0
VARIANTS = {"mass x0.3": (0.3, 1.0), "mass x3": (3.0, 1.0), "length x0.5": (1.0, 0.5),
            "length x1.6": (1.0, 1.6), "both x2": (2.0, 1.4)}


@pytest.fixture(scope="module", params=list(VARIANTS))
def variant(request, tmp_path_factory):
    mass, length = VARIANTS[request.param]
    joints = [dataclasses.replace(j, mass=j.mass * mass, length=j.length * length,
                                  effort=j.effort * mass * length ** 2)
              for j in GENERATED_ARMS["arm3"]]
    path = write_arm(str(tmp_path_factory.mktemp("arms")), "arm3_variant", joints)
    scenario = build_scenario("payload", RobotModel.from_urdf(path))
    return request.param, scenario, _metrics("computed_torque", scenario).rms_error


def _metrics(law, scenario):
    run = prepare_run(law, scenario, DURATION)
    try:
        return run.simulate().metrics
    finally:
        run.close()


@pytest.mark.parametrize("law", ["adaptive_inverse_dynamics", "passivity_adaptive"])
def test_the_adaptive_laws_converge_on_other_masses_and_lengths(variant, law):
    name, scenario, e0 = variant
    final = _metrics(law, scenario).final_rms_error
    assert final < e0 / 10.0, (name, law, final, e0)
