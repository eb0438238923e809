"""One law on one scenario: the gains it is designed with, the trajectory, the plant, the loop.

The gains are `torque_control.design.default_gains` of the scenario's nominal model, its
stated uncertainty (payload mass range, inertia scale range), the standard motion and the
loop period: the same design the controller node declares as its defaults.
The desired motion is `standard_sinusoid` sampled at the plant's period (`to_points(dt)`),
the trajectory the ROS controller receives.
"""

from __future__ import annotations

from dataclasses import dataclass

from torque_control import design, gains
from torque_control.laws import law_class
from torque_control.trajectories import SampledTrajectory, standard_sinusoid

from .harness import SimResult, simulate
from .scenarios import Scenario


@dataclass
class Run:
    """Everything `simulate` needs, kept together for reporting and recording."""

    scenario: Scenario
    law: object
    plant: object
    trajectory: SampledTrajectory
    duration: float
    torque_qp: object = None

    def simulate(self, progress=None) -> SimResult:
        return simulate(self.law, self.plant, self.trajectory, self.duration, self.torque_qp,
                        progress=progress)

    def close(self) -> None:
        self.plant.close()


def design_gains(name: str, scenario: Scenario, trajectory, dt: float = 1e-3,
                 **changes) -> gains.Gains:
    """The gains of law `name` for the scenario and a loop period dt [s]
    (`design.default_gains`), with `changes` (e.g. robust_term="boundary_layer") on top."""
    g = design.default_gains(scenario.nominal, name, scenario.uncertainty, trajectory, dt)
    return g.replace(**changes) if changes else g


def prepare_run(name: str, scenario: Scenario, duration: float, torque_qp: str | None = None,
                qp_solver: str = "dual", dt: float = 1e-3, **changes) -> Run:
    """Law `name` with its designed gains (and `changes` to them) on the scenario's plant
    along the standard motion; `torque_qp`: None or the QP weighting ("identity",
    "mass_inverse") after the law."""
    trajectory = standard_sinusoid(scenario.nominal, duration).to_points(dt)
    trajectory.check_limits(scenario.nominal.limits, joint_names=scenario.nominal.joint_names)
    law = law_class(name)(scenario.nominal, design_gains(name, scenario, trajectory, dt,
                                                              **changes))
    qp = None
    if torque_qp is not None:
        from torque_control.torque_qp import TorqueQP

        qp = TorqueQP(scenario.nominal, torque_qp, qp_solver, -scenario.torque_limits,
                      scenario.torque_limits)
    return Run(scenario, law, scenario.make_plant(dt), trajectory, duration, qp)
