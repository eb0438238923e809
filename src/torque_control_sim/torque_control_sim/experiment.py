"""One law on one scenario: the gains it is designed with, the trajectory, the plant, the loop.

Gains start from each law's defaults (tuned on the iiwa) and are designed for the scenario:
- torque-level Kp, Kv (laws whose gains are `TorquePDGains`) scale with the robot's
  reference inertia, Kp = Kp_iiwa m_ref / m_ref,iiwa (`bounds.reference_inertia`), so the
  loop dynamics are the same on every robot;
- the robust laws' rho (and alpha) come from the bounds tool for the scenario's stated
  uncertainty (payload mass range, inertia scale range), with Q_M = max_t ||a_d|| and the
  velocities sampled up to 1.5 max_t |v_d| per joint; robust inverse dynamics' boundary
  layer is widened to eps >= (1 + alpha) rho ||P22|| dt: inside it dy = (rho/eps) w changes
  w by up to (1 + alpha) (rho/eps) ||P22|| dt w per step, stable below 2, so this keeps the
  sampled loop at half its stability limit;
- the adaptive laws' projection box is widened to contain the scenario's uncertainty.
The desired motion is `standard_sinusoid` sampled at the plant's period (`to_points(dt)`),
the trajectory the ROS controller receives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torque_control import bounds, gains
from torque_control.laws import gains_class, law_class
from torque_control.laws._adaptive import AdaptationGains
from torque_control.laws.passivity_robust import PassivityRobustGains
from torque_control.laws.robust_inverse_dynamics import RobustInverseDynamicsGains
from torque_control.lyapunov import lyapunov_matrix
from torque_control.trajectories import SampledTrajectory, standard_sinusoid

from .harness import SimResult, simulate
from .scenarios import Scenario

VELOCITY_MARGIN = 1.5  # sampled |v| range for the bounds, times the trajectory's max |v_d|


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


def design_gains(name: str, scenario: Scenario, trajectory, dt: float = 1e-3) -> gains.Gains:
    """The gains of law `name` for the scenario and a loop period dt [s] (see the module
    docstring)."""
    cls = gains_class(name)
    model, unc = scenario.nominal, scenario.uncertainty
    if issubclass(cls, RobustInverseDynamicsGains):
        q_d, v_d, a_d = _samples(trajectory)
        g = cls.from_uncertainty(model, float(np.max(np.linalg.norm(a_d, axis=1))),
                                 unc.payload_mass, unc.payload_com, unc.inertia_scale,
                                 velocity_limit=VELOCITY_MARGIN * np.max(np.abs(v_d), axis=0))
        P = lyapunov_matrix(g.vector("kp", model.n), g.vector("kv", model.n))
        p22 = np.linalg.norm(P[model.n:, model.n:], 2)
        g = g.replace(eps=max(g.eps, (1.0 + g.alpha) * g.rho * p22 * dt))
    elif issubclass(cls, PassivityRobustGains):
        g = cls.from_uncertainty(model, _relative_range(unc), max(unc.payload_mass),
                                 float(np.linalg.norm(unc.payload_com)))
    else:
        g = cls()
    if issubclass(cls, AdaptationGains):
        g = g.replace(parameter_range=max(g.parameter_range, _relative_range(unc)),
                      payload_mass_max=max(g.payload_mass_max, max(unc.payload_mass)),
                      payload_radius=max(g.payload_radius,
                                         float(np.linalg.norm(unc.payload_com))))
    if issubclass(cls, gains.TorquePDGains):
        ratio = bounds.reference_inertia(model) / np.asarray(gains.IIWA_REFERENCE_INERTIA)
        g = g.replace(kp=g.vector("kp", model.n) * ratio, kv=g.vector("kv", model.n) * ratio)
    return g


def prepare_run(name: str, scenario: Scenario, duration: float, torque_qp: str | None = None,
                qp_solver: str = "dual", dt: float = 1e-3) -> Run:
    """Law `name` with its designed gains on the scenario's plant along the standard motion;
    `torque_qp`: None or the QP weighting ("identity", "mass_inverse") after the law."""
    trajectory = standard_sinusoid(scenario.nominal, duration).to_points(dt)
    trajectory.check_limits(scenario.nominal.limits, joint_names=scenario.nominal.joint_names)
    law = law_class(name)(scenario.nominal, design_gains(name, scenario, trajectory, dt))
    qp = None
    if torque_qp is not None:
        from torque_control.torque_qp import TorqueQP

        qp = TorqueQP(scenario.nominal, torque_qp, qp_solver, -scenario.torque_limits,
                      scenario.torque_limits)
    return Run(scenario, law, scenario.make_plant(dt), trajectory, duration, qp)


def _relative_range(unc) -> float:
    return float(max(abs(1.0 - unc.inertia_scale[0]), abs(unc.inertia_scale[1] - 1.0)))


def _samples(trajectory: SampledTrajectory):
    return trajectory.positions, trajectory.velocities, trajectory.accelerations
