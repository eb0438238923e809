"""One law on one scenario: the gains it is designed with, the trajectory, the plant, the loop.

The gains are `torque_control.design.default_gains` of the scenario's nominal model, its
stated uncertainty (payload mass range, inertia scale range), the standard motion and the
loop period: the same design the controller node declares as its defaults.
The desired motion is `standard_sinusoid` sampled at the plant's period (`to_points(dt)`),
the trajectory the ROS controller receives; with `time_scaling="limits"` that path retimed
within margin x the scenario's torque limits (`torque_control.time_scaling.retime`).
"""

from __future__ import annotations

from dataclasses import dataclass

from torque_control import design, gains
from torque_control.errors import TorqueControlError
from torque_control.laws import law_class
from torque_control.time_scaling import DEFAULT_TORQUE_MARGIN, TIME_SCALINGS, Retimed, retime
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
    retimed: Retimed | None = None  # with time scaling: the stretch, the retimed duration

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
                qp_solver: str = "dual", dt: float = 1e-3, time_scaling: str = "none",
                torque_margin: float = DEFAULT_TORQUE_MARGIN, motion=None, friction=None,
                noise=None, **changes) -> Run:
    """Law `name` with its designed gains (and `changes` to them) on the scenario's plant
    along the standard motion over `duration` [s] of its own time (`time_scaling`: "none", or
    "limits": retimed within `torque_margin` x the scenario's torque limits; the run still
    lasts `duration` [s]); `torque_qp`: None or the QP weighting after the law
    (`torque_qp.WEIGHTINGS`; "default": the law's own). Raises TorqueControlError: an
    unknown time scaling, a path `retime` refuses. `motion`: a trajectory instead of the
    standard motion (e.g. `torque_control.excitation.FourierExcitation`). `friction`: the
    law's friction model (`torque_control.friction.JointFriction`; None: none); `noise`: the
    plant's `effects.MeasurementNoise` (None: none)."""
    if time_scaling not in TIME_SCALINGS:
        raise TorqueControlError(f"time scaling: unknown {time_scaling!r}; use one of "
                                 f"{', '.join(TIME_SCALINGS)}")
    path = standard_sinusoid(scenario.nominal, duration) if motion is None else motion
    retimed = None
    if time_scaling == "limits":
        retimed = retime(path, scenario.nominal, scenario.torque_limits, torque_margin, dt=dt)
        trajectory = retimed.trajectory
    else:
        trajectory = path.to_points(dt)
    trajectory.check_limits(scenario.nominal.limits, joint_names=scenario.nominal.joint_names)
    law = law_class(name)(scenario.nominal, design_gains(name, scenario, trajectory, dt,
                                                              **changes), friction)
    qp = None
    if torque_qp is not None:
        from torque_control.torque_qp import TorqueQP, resolve_weighting

        qp = TorqueQP(scenario.nominal, resolve_weighting(torque_qp, law), qp_solver,
                      -scenario.torque_limits, scenario.torque_limits,
                      gradient=law.lyapunov_torque_gradient)
    return Run(scenario, law, scenario.make_plant(dt, noise=noise), trajectory, duration, qp,
               retimed)
