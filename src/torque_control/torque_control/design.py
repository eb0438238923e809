"""Default gains designed from the model at hand: what `sim`, `scenarios`, the fixtures and
the controller node all run with. Nothing here knows a robot.

- Kp, Kv from a bandwidth w and damping ratio zeta: acceleration level (inverse dynamics
  laws) Kp = w^2, Kv = 2 zeta w per joint; torque level (PD + gravity, passivity laws)
  Kp = m_ref w^2, Kv = 2 zeta w m_ref with m_ref each joint's reference inertia, the
  geometric mean of the smallest and largest M_ii(q) over the joint range
  (`bounds.reference_inertia`; kg m^2 for a revolute joint, kg for a prismatic one).
- Robust inverse dynamics: rho, alpha, M^ from the sampled bounds of the stated uncertainty
  (`bounds.inverse_dynamics_bounds`), Q_M = max_t ||a_d||, velocities sampled up to
  1.5 max_t |v_d| per joint; the boundary layer (when chosen) eps >= (1 + alpha) rho ||P22|| dt.
- Passivity robust: rho = ||pi - pi_0|| at the farthest corner of the parameter box; the
  boundary layer (when chosen) eps = 5 rho dt max lambda_max(M^-1 Y Y^T) over the joint
  space (`_max_regressor_gain`): a fifth of the per-step stability limit.
- Adaptive laws: the projection box of the stated uncertainty (each body's parameters within
  [1 - f, 1 + f] of the nominal, the payload at the last body), and per body
  Gamma^-1 = gamma S^2 with S the box's half width of each kind of parameter (mass, m c,
  inertia): the update runs in the box's normalized units theta = S^-1 pi, so one rate
  gamma fits every body and every arm; gamma puts the adaptation's fastest mode at
  ADAPTATION_BANDWIDTH w for the excitation of the reference motion (each law's
  `adaptation_rate`). Both adaptive laws add the normalized prediction-error term
  (`laws._adaptive.PredictionError`) with beta = PREDICTION_RATE and nu the mean of
  tr(Y Gamma^-1 Y^T) along the motion.

`Uncertainty` is what the controller is told about the truth; none stated: the exact model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import bounds
from .errors import TorqueControlError
from .gains import AccelerationPDGains, Gains, TorquePDGains, pd_from_frequency

BANDWIDTH = 20.0       # w [rad/s]
DAMPING = 1.0          # zeta
VELOCITY_MARGIN = 1.5  # sampled |v| range for the bounds, times the trajectory's max |v_d|
MIN_PARAMETER_RANGE = 0.1  # adaptive box: each body's parameters within +-10 % at least
PAYLOAD_RADIUS_FACTOR = 2.0  # adaptive box: payload centre within 2 x the stated distance
ADAPTATION_BANDWIDTH = 0.5  # adaptation frequency, times w (each law's `adaptation_rate`)
PASSIVITY_LAYER_MARGIN = 5.0  # eps of passivity robust's layer, times its stability limit
PREDICTION_RATE = 100.0  # beta [1/s] of the adaptive laws' prediction-error term (beta dt < 2)
PERIOD = 1e-3          # [s] the loop period the defaults are designed for
MAX_PAYLOAD_DISTANCE = 10.0  # [m] a stated payload centre further out is a typo, not an arm


@dataclass(frozen=True)
class Uncertainty:
    """What the controller may assume about the truth: payload mass in [lo, hi] kg at
    `payload_com` [m] in the last joint's frame, every link's mass and inertia scaled by a
    factor in [lo, hi]."""

    payload_mass: tuple = (0.0, 0.0)
    payload_com: tuple = (0.0, 0.0, 0.05)
    inertia_scale: tuple = (1.0, 1.0)

    def validate(self) -> "Uncertainty":
        """Raise TorqueControlError naming the first implausible field; return self."""
        shapes = {"payload_mass": 2, "payload_com": 3, "inertia_scale": 2}
        for name, size in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (size,) or not np.all(np.isfinite(value)):
                raise TorqueControlError(f"{name}: expected {size} finite values, got "
                                         f"{np.ravel(value).tolist()}")
        (m_lo, m_hi), (s_lo, s_hi) = self.payload_mass, self.inertia_scale
        if not 0.0 <= m_lo <= m_hi:
            raise TorqueControlError(f"payload_mass: expected 0 <= lo <= hi [kg], got "
                                     f"{list(self.payload_mass)}")
        if not 0.0 < s_lo <= 1.0 <= s_hi:
            raise TorqueControlError(f"inertia_scale: expected 0 < lo <= 1 <= hi, got "
                                     f"{list(self.inertia_scale)}")
        if np.linalg.norm(self.payload_com) > MAX_PAYLOAD_DISTANCE:
            raise TorqueControlError(f"payload_com: more than {MAX_PAYLOAD_DISTANCE:g} m from "
                                     f"the last joint, got {list(self.payload_com)}")
        return self

    @property
    def relative_range(self) -> float:
        return float(max(abs(1.0 - self.inertia_scale[0]), abs(self.inertia_scale[1] - 1.0)))


def default_gains(model, law: str, uncertainty: Uncertainty | None = None, trajectory=None,
                  dt: float = PERIOD, bandwidth: float = BANDWIDTH,
                  damping: float = DAMPING) -> Gains:
    """The gains of law `law` designed for `model` (see the module docstring).

    `trajectory`: the motion the bounds and the adaptation rate are designed for (default
    the standard sinusoid of the model); `dt` the loop period [s]."""
    from .laws import gains_class  # the registry imports the laws, which import this module
    from .laws._adaptive import AdaptationGains
    from .laws.passivity_robust import PassivityRobustGains
    from .laws.robust_inverse_dynamics import (RobustInverseDynamicsGains,
                                               robust_lyapunov_matrix)

    cls = gains_class(law)
    unc = uncertainty or Uncertainty()
    n = model.n
    fields = {}
    if issubclass(cls, TorquePDGains):
        fields["kp"], fields["kv"] = pd_from_frequency(np.full(n, bandwidth), damping,
                                                       bounds.reference_inertia(model))
    elif issubclass(cls, AccelerationPDGains):
        fields["kp"], fields["kv"] = pd_from_frequency(np.full(n, bandwidth), damping)
    if issubclass(cls, RobustInverseDynamicsGains):
        _, v_d, a_d = _samples(model, trajectory, dt)
        g = cls.from_uncertainty(model, float(np.max(np.linalg.norm(a_d, axis=1))),
                                 unc.payload_mass, unc.payload_com, unc.inertia_scale,
                                 velocity_limit=VELOCITY_MARGIN * np.max(np.abs(v_d), axis=0),
                                 period=dt, **fields)
        P = robust_lyapunov_matrix(g.vector("kp", n), g.vector("kv", n))
        p22 = np.linalg.norm(P[n:, n:], 2)
        return g.replace(eps=max(g.eps, (1.0 + g.alpha) * g.rho * p22 * dt))
    if issubclass(cls, PassivityRobustGains):
        g = cls.from_uncertainty(model, unc.relative_range, max(unc.payload_mass),
                                 float(np.linalg.norm(unc.payload_com)), period=dt, **fields)
        return g.replace(eps=max(g.eps_floor, PASSIVITY_LAYER_MARGIN * g.rho * dt
                                 * _max_regressor_gain(model, trajectory, dt)))
    if issubclass(cls, AdaptationGains):
        fields.update(adaptation_gains(model, cls, unc, trajectory, dt, fields))
    return cls(**fields)


def adaptation_gains(model, cls, unc: Uncertainty, trajectory, dt, pd_fields) -> dict:
    """Box and per-body Gamma of an adaptive law (see the module docstring)."""
    box = dict(parameter_range=max(MIN_PARAMETER_RANGE, unc.relative_range),
               payload_mass_max=float(max(unc.payload_mass)),
               payload_radius=PAYLOAD_RADIUS_FACTOR * float(np.linalg.norm(unc.payload_com)))
    lower, upper = bounds.parameter_box(model.pi, *box.values())
    half = 0.5 * (upper - lower).reshape(-1, bounds.PARAMETERS_PER_BODY)
    scale = {"gamma_mass": half[:, bounds._MASS].max(axis=1),
             "gamma_first_moment": half[:, bounds._FIRST_MOMENT].max(axis=1),
             "gamma_inertia": half[:, bounds._INERTIA_DIAG + bounds._INERTIA_OFF].max(axis=1)}
    floor = 1e-9 * max(float(s.max()) for s in scale.values())
    scale = {k: np.maximum(s, floor) for k, s in scale.items()}
    gamma = cls.adaptation_rate(model, scale, _samples(model, trajectory, dt), pd_fields)
    out = dict(box)
    out.update({k: tuple(float(x) for x in 1.0 / (gamma * s ** 2)) for k, s in scale.items()})
    # Prediction-error term: nu = the mean of tr(Y Gamma^-1 Y^T) along the motion, so the
    # normalization halves the step at typical excitation and bounds it where it is large.
    from .laws._adaptive import _mean_excitation, per_parameter

    S = per_parameter(*(scale[k] for k in ("gamma_mass", "gamma_first_moment",
                                           "gamma_inertia")))
    K = _mean_excitation(model, S, _samples(model, trajectory, dt))
    out["prediction_normalization"] = float(gamma * np.trace(K))
    out["prediction_rate"] = PREDICTION_RATE
    return out


def _max_regressor_gain(model, trajectory, dt, samples: int = 300) -> float:
    """max of lambda_max(M^-1 Y Y^T), Y = Y(q, v, v, a) [1/(kg m^2) (N m / unit of pi)^2],
    over q in the joint limits, |v| up to 1.5 max_t |v_d| and |a| up to max_t |a_d| per joint
    (not only along the motion: a run that strays meets the rest). Inside passivity
    robust's boundary layer (rho/eps) Y Y^T is a gain on r, stable per step while
    dt (rho/eps) lambda_max(M^-1 Y Y^T) < 2."""
    _, v_d, a_d = _samples(model, trajectory, dt)
    qs, vs = bounds.sample_joint_space(model, samples, 1,
                                       VELOCITY_MARGIN * np.max(np.abs(v_d), axis=0))
    accs = np.random.default_rng(2).uniform(-1.0, 1.0, qs.shape) * np.max(np.abs(a_d), axis=0)
    worst = 0.0
    for q, v, a in zip(qs, vs, accs):
        F = np.linalg.solve(np.linalg.cholesky(model.mass_matrix(q)), model.regressor(q, v, a))
        worst = max(worst, float(np.linalg.eigvalsh(F @ F.T)[-1]))
    return worst


def default_values(model, uncertainty: Uncertainty | None = None, trajectory=None,
                   dt: float = PERIOD) -> dict:
    """{"<law>.<gain>": value} of every law's designed gains, as parameter values (lists
    for per-joint tuples): the controller's defaults."""
    from .laws import law_names

    values = {}
    for law in law_names():
        for name, value in default_gains(model, law, uncertainty, trajectory, dt).as_dict() \
                .items():
            values[f"{law}.{name}"] = _plain(value)
    return values


def _plain(value):
    """A gain as a parameter value: Python floats (a list for per-joint), strings as is."""
    if isinstance(value, str):
        return value
    if isinstance(value, (tuple, list, np.ndarray)):
        return [float(x) for x in value]
    return float(value)


def _samples(model, trajectory, dt):
    """(q_d, v_d, a_d) arrays of the design motion on a grid of dt (at most 2000 samples
    for the bounds' Q_M and velocity range)."""
    if trajectory is None:
        from .trajectories import standard_sinusoid

        trajectory = standard_sinusoid(model)
    if hasattr(trajectory, "positions"):
        return trajectory.positions, trajectory.velocities, trajectory.accelerations
    times = np.linspace(0.0, trajectory.duration, 2001)
    q, v, a = (np.array(x) for x in zip(*(trajectory.sample(t) for t in times)))
    return q, v, a
