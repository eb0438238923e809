"""Torque-feasible time scaling (docs/math.md section 10): the same geometric path, retimed by
TOPP-RA (`toppra`) so that the model's inverse dynamics along it stays within the torque bounds.

The path is the desired motion itself, parametrised by its own time s [s]: q(s), q'(s) = v_d(s),
q''(s) = a_d(s). A retiming s(t) gives v = q' sd, a = q'' sd^2 + q' sdd and
tau = M(q) a + C(q, v) v + g(q) = A(s) sdd + B(s) sd^2 + g(q(s)), linear in (sdd, sd^2): the
constraints TOPP-RA takes. `retime` bounds
- |tau_j| <= margin tau_max_j (`JointTorqueConstraint` on `RobotModel.inverse_dynamics`),
- |v_j| <= the velocity limit (`JointVelocityConstraint`), optionally |a_j| <= a_max_j
  (`JointAccelerationConstraint`),
- sd <= 1: never faster than the original motion, so the stretch (new duration over old) is
  >= 1, and a motion feasible at full speed comes back unchanged (stretch 1).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from fractions import Fraction
from math import gcd

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint as constraint
from toppra.interpolator import AbstractGeometricPath

from .errors import TorqueControlError
from .trajectories import SampledTrajectory, Sinusoid, Trajectory

DEFAULT_TORQUE_MARGIN = 0.8  # of torque_limits: the rest is left to the feedback
TIME_SCALINGS = ("none", "limits")
GRID_STEP = 0.01  # [s] of path time between TOPP-RA's gridpoints
_END_SPEED_STEPS = 12  # bisection steps on the boundary path speed (resolution 1/4096)
_MAX_PERIOD_DENOMINATOR = 1000  # frequencies as fractions p/q, q <= this, to find a period

# toppra logs a warning for every infeasible trial of the boundary speed's bisection
logging.getLogger("toppra").setLevel(logging.ERROR)


@dataclass
class Retimed:
    """What `retime` returns: the retimed motion and how it maps to the path."""

    trajectory: SampledTrajectory  # the retimed motion, points every dt
    original_duration: float       # [s] of the path
    duration: float                # [s] of the retimed motion
    period: float | None           # [s] of path time retimed once and repeated, or None
    margin: float
    _grid: np.ndarray              # one retimed span: path times s_k ...
    _speed: np.ndarray             # ... path speeds sd_k at them ...
    _accel: np.ndarray             # ... constant sdd on [s_k, s_k+1] ...
    _times: np.ndarray             # ... and retimed times t_k of s_k

    @property
    def stretch(self) -> float:
        """New duration over old, >= 1."""
        return self.duration / self.original_duration

    @property
    def retimed_period(self) -> float | None:
        """[s] of one retimed period (None: not periodic)."""
        return float(self._times[-1]) if self.period is not None else None

    def summary(self) -> str:
        """The one line the node logs and `sim` prints."""
        return (f"time scaling: stretch {self.stretch:.3g} ({self.original_duration:.1f} s -> "
                f"{self.duration:.1f} s), torque margin {self.margin:g}")

    def path_time(self, t: float) -> float:
        """s(t): the path time [s] the retimed motion is at, at its time t [s]."""
        return _path_state(self, t)[0]

    def path_state(self, t: float) -> tuple[float, float, float]:
        """(s, sd, sdd) at its time t [s] (clamped to [0, duration])."""
        return _path_state(self, t)

    def time_at(self, s: float) -> float:
        """The inverse of `path_time`: its time [s] at path time s (clamped to the path)."""
        s = min(max(float(s), 0.0), self.original_duration)
        span = self._grid[-1]
        periods = int(np.floor(s / span + 1e-12)) if self.period is not None else 0
        periods = min(periods, int(np.floor(self.original_duration / span + 1e-9)))
        rest = s - periods * span
        start = periods * self._times[-1]
        return float(min(start + (_span_time(self, rest) if rest > 1e-12 else 0.0),
                         self.duration))


def retime(trajectory: Trajectory, model, torque_limits=None,
           margin: float = DEFAULT_TORQUE_MARGIN, acceleration_limits=None,
           dt: float = 1e-3, grid_step: float = GRID_STEP) -> Retimed:
    """Retime `trajectory` over [0, duration] along its own path (module docstring), sampled
    every dt [s] (quintic Hermite in between, as any `SampledTrajectory`).

    A `Sinusoid` whose frequencies have a common period T <= duration is retimed over one
    period, which is repeated: the retimed period starts and ends at the same path speed with
    sdd = 0 on its first and last grid step, so q, v and a are continuous where periods join.
    Otherwise the whole span is retimed once. Both ends run at the largest path speed in
    (0, 1] that some feasible timing can start and end with (found by bisection), at rest
    only when none can.

    Arguments: `model` a RobotModel (`inverse_dynamics`, `gravity`, `limits.velocity`);
    `torque_limits` [N m] per joint (default the model's effort limits); `margin` in (0, 1];
    `acceleration_limits` [rad/s^2] per joint or None (unbounded); `grid_step` [s] of path time.

    Raises:
        TorqueControlError: a margin outside (0, 1], limits of the wrong size or not > 0, dt
            not > 0, a path infeasible even at rest (one line: the joint, the path time, q,
            the gravity torque vs the bound), or no timing found.
    """
    margin = _margin(margin)
    if not dt > 0.0:
        raise TorqueControlError(f"time scaling: sampling period must be > 0 s, got {dt}")
    n = trajectory.n
    limits = _positive("torque_limits", model.limits.effort if torque_limits is None
                       else torque_limits, n)
    bound = margin * limits
    period = common_period(trajectory)
    span = period if period is not None else trajectory.duration
    grid = np.linspace(0.0, span, max(int(np.ceil(span / grid_step)), 2) + 1)
    path = _Path(trajectory, span)
    _check_static(path, grid, model, bound, margin, limits)
    constraints = [
        _TorqueConstraint(
            model.inverse_dynamics, np.column_stack([-bound, bound]), np.zeros(n),
            discretization_scheme=constraint.DiscretizationType.Interpolation),
        constraint.JointVelocityConstraint(np.asarray(model.limits.velocity, float))]
    if acceleration_limits is not None:
        alim = _positive("acceleration_limits", acceleration_limits, n)
        constraints.append(constraint.JointAccelerationConstraint(np.column_stack([-alim, alim])))
    solved = _solve(constraints, path, grid, periodic=period is not None)
    if solved is None:
        raise TorqueControlError(f"time scaling: TOPP-RA found no timing within margin "
                                 f"{margin:g} x torque limits over {span:g} s of path")
    speed, accel = solved
    times = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(grid) / (speed[:-1] + speed[1:]))])
    out = Retimed(None, trajectory.duration, 0.0, period, margin, grid, speed, accel, times)
    out.duration = _retimed_duration(out, trajectory.duration)
    out.trajectory = _sample(out, path, dt)
    return out


def common_period(trajectory: Trajectory) -> float | None:
    """T [s] = 1/gcd of a `Sinusoid`'s frequencies (joints without amplitude ignored) when
    they are fractions p/q with q <= 1000 and T <= its duration; else None."""
    if not isinstance(trajectory, Sinusoid):
        return None
    moving = trajectory.amplitude != 0.0
    freqs = np.abs(trajectory.omega[moving]) / (2.0 * np.pi)
    if freqs.size == 0 or np.any(freqs == 0.0):
        return None
    fractions = [Fraction(float(f)).limit_denominator(_MAX_PERIOD_DENOMINATOR) for f in freqs]
    if any(abs(float(x) - f) > 1e-9 * f for x, f in zip(fractions, freqs)):
        return None
    numerator, denominator = 0, 1
    for x in fractions:
        numerator = gcd(numerator, x.numerator)
        denominator = denominator * x.denominator // gcd(denominator, x.denominator)
    period = denominator / numerator
    return period if period <= trajectory.duration + 1e-9 else None


class _Path(AbstractGeometricPath):
    """The desired motion over [0, span] of its time as toppra's geometric path: order 0, 1, 2
    are q_d, v_d, a_d (exact, no spline fit)."""

    def __init__(self, trajectory: Trajectory, span: float):
        self.trajectory, self.span = trajectory, float(span)

    def __call__(self, path_positions, order: int = 0):
        s = np.asarray(path_positions, dtype=float)
        rows = np.array([self.trajectory.sample(float(x))[order] for x in np.atleast_1d(s)])
        return rows[0] if s.ndim == 0 else rows

    @property
    def dof(self) -> int:
        return self.trajectory.n

    @property
    def path_interval(self):
        return np.array([0.0, self.span])

    @property
    def waypoints(self):
        return None


class _SpeedCap(constraint.LinearConstraint):
    """sd^2 <= 1 at every gridpoint (never faster than the path's own timing); with `pinned`,
    sd = pinned at the first two and the last two gridpoints: sdd = 0 on the first and last
    grid step (a periodic retiming's join; pinned through sd, which TOPP-RA's forward pass
    honours, unlike a bound on sdd)."""

    def __init__(self, pinned: float | None = None):
        super().__init__()
        self.pinned = pinned

    def compute_constraint_params(self, path, gridpoints):
        xbound = np.tile([0.0, 1.0], (gridpoints.size, 1))
        if self.pinned is not None:
            xbound[[0, 1, -2, -1]] = self.pinned ** 2
        return None, None, None, None, None, None, xbound


class _TorqueConstraint(constraint.JointTorqueConstraint):
    """toppra's, with its coefficients computed once per grid (the boundary speed's bisection
    builds the problem again for every trial)."""

    def compute_constraint_params(self, path, gridpoints):
        key = (id(path), gridpoints.size, float(gridpoints[-1]))
        if getattr(self, "_key", None) != key:
            self._key, self._params = key, super().compute_constraint_params(path, gridpoints)
        return self._params


def _solve(constraints, path, grid, periodic: bool):
    """(sd at the gridpoints, sdd per step) of TOPP-RA with the fastest ends in (0, 1]
    (periodic: one speed for both ends, sdd = 0 next to them; failing that at rest), or
    None when no timing is found."""

    def start_range(end_speed: float, pinned: float | None):
        algorithm = toppra.algorithm.TOPPRA(constraints + [_SpeedCap(pinned)], path,
                                            gridpoints=grid, solver_wrapper="seidel")
        sets = algorithm.compute_controllable_sets(end_speed, end_speed)
        return algorithm, (None if np.isnan(sets).any() else sets[0])

    def feasible(speed: float) -> bool:
        x0 = start_range(speed, speed if periodic else None)[1]
        return x0 is not None and (not periodic or x0[0] - 1e-9 <= speed ** 2 <= x0[1] + 1e-9)

    low, high = 0.0, 1.0
    if feasible(1.0):
        low = 1.0
    else:
        for _ in range(_END_SPEED_STEPS):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if feasible(mid) else (low, mid)
    end = low
    algorithm, x0 = start_range(end, end if periodic and end > 0.0 else None)
    if x0 is None:
        return None
    start = end if periodic else float(np.sqrt(max(min(x0[1], 1.0), 0.0)))
    accel, speed, _ = algorithm.compute_parameterization(start, end)
    if speed is None or np.isnan(speed).any() or np.any(speed[1:-1] <= 0.0):
        return None
    return np.clip(speed, 0.0, None), accel


def _retimed_duration(out: Retimed, path_duration: float) -> float:
    span = out._grid[-1]
    periods = int(np.floor(path_duration / span + 1e-9))
    rest = path_duration - periods * span
    return periods * out._times[-1] + (_span_time(out, rest) if rest > 1e-9 else 0.0)


def _span_time(out: Retimed, s: float) -> float:
    """Retimed time of path time s within one span: solve s_k + sd_k x + sdd_k x^2/2 = s."""
    k = min(int(np.searchsorted(out._grid, s, side="right")) - 1, out._grid.size - 2)
    ds, sd, u = s - out._grid[k], out._speed[k], out._accel[k]
    if abs(u) < 1e-12:
        return out._times[k] + ds / sd
    return out._times[k] + (np.sqrt(max(sd * sd + 2.0 * u * ds, 0.0)) - sd) / u


def _path_state(out: Retimed, t: float) -> tuple[float, float, float]:
    """(s, sd, sdd) at retimed time t (periodic spans repeated)."""
    span, span_time = out._grid[-1], out._times[-1]
    t = min(max(t, 0.0), out.duration)
    periods = int(np.floor(t / span_time)) if out.period is not None else 0
    local = t - periods * span_time
    k = min(int(np.searchsorted(out._times, local, side="right")) - 1, out._grid.size - 2)
    x, sd, u = local - out._times[k], out._speed[k], out._accel[k]
    s = out._grid[k] + sd * x + 0.5 * u * x * x
    return periods * span + min(s, span), sd + u * x, u


def _sample(out: Retimed, path: _Path, dt: float) -> SampledTrajectory:
    times = np.arange(int(np.floor(out.duration / dt + 1e-6)) + 1) * dt
    if out.duration - times[-1] > 1e-3 * dt:
        times = np.append(times, out.duration)
    times[-1] = out.duration  # (a duration within 1e-3 dt of a sample: that sample moves)
    q, v, a = (np.empty((times.size, path.dof)) for _ in range(3))
    for i, t in enumerate(times):
        s, sd, sdd = _path_state(out, t)
        q_s, dq_s, ddq_s = path.trajectory.sample(s)
        q[i], v[i], a[i] = q_s, dq_s * sd, ddq_s * sd * sd + dq_s * sdd
    return SampledTrajectory(times, q, v, a)


def _check_static(path: _Path, grid, model, bound, margin: float, limits) -> None:
    """Infeasible at any speed where gravity alone exceeds the bound (sd = sdd = 0)."""
    for s, q in zip(grid, path(grid, 0)):
        g = model.gravity(q)
        j = int(np.argmax(np.abs(g) - bound))
        if abs(g[j]) > bound[j]:
            name = model.joint_names[j]
            raise TorqueControlError(
                f"time scaling: no timing keeps {name} within {margin:g} x its torque limit: "
                f"gravity alone needs {abs(g[j]):.4g} N m > {bound[j]:.4g} N m "
                f"(limit {limits[j]:.4g}) at path time {s:.3f} s, q = "
                f"[{', '.join(f'{x:.3f}' for x in q)}] rad")


def _margin(margin) -> float:
    try:
        value = float(margin)
    except (TypeError, ValueError):
        value = float("nan")
    if not (0.0 < value <= 1.0) or isinstance(margin, bool):
        raise TorqueControlError(f"time_scaling.torque_margin: must be in (0, 1], got {margin!r}")
    return value


def _positive(name: str, values, n: int) -> np.ndarray:
    out = np.broadcast_to(np.asarray(values, dtype=float), (n,)) if np.ndim(values) == 0 \
        else np.asarray(values, dtype=float)
    if out.shape != (n,) or not np.all(np.isfinite(out)) or np.any(out <= 0.0):
        raise TorqueControlError(f"time scaling {name} must be {n} finite values > 0, got "
                                 f"{np.asarray(values).tolist()}")
    return out.copy()
