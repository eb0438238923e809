"""Desired motions q_d(t), v_d(t), a_d(t): `Sinusoid`, `SampledTrajectory` (quintic Hermite,
what a JointTrajectory carries; `point_to_point`, `hold`, `from_points`)."""

from __future__ import annotations

import bisect

import numpy as np

from .errors import TorqueControlError

_LIMIT_CHECK_SAMPLES = 4001  # grid over [0, duration] on which limits are checked


class Trajectory:
    """Base: subclasses set `n`, `duration` [s] and implement `sample`."""

    n: int
    duration: float

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, v_d, a_d) at time t [s]."""
        raise NotImplementedError

    def check_limits(self, limits, max_acceleration=None, joint_names=None) -> None:
        """Raise TorqueControlError naming the first joint whose q_d [rad], v_d [rad/s] or a_d
        (`max_acceleration` [rad/s^2], scalar or per joint) leaves the limits, on a fine grid."""
        times = np.linspace(0.0, self.duration, _LIMIT_CHECK_SAMPLES)
        q, v, a = (np.array(x) for x in zip(*(self.sample(t) for t in times)))
        names = joint_names or [f"joint {i + 1}" for i in range(self.n)]
        checks = [("q_d", q, "lower position limit", np.asarray(limits.lower), -1.0),
                  ("q_d", q, "upper position limit", np.asarray(limits.upper), 1.0),
                  ("|v_d|", np.abs(v), "velocity limit", np.asarray(limits.velocity), 1.0)]
        if max_acceleration is not None:
            checks.append(("|a_d|", np.abs(a), "acceleration limit",
                           np.broadcast_to(np.asarray(max_acceleration, float), (self.n,)), 1.0))
        for what, values, limit_name, bound, sign in checks:
            excess = sign * (values - bound)  # > 0 where the limit is violated
            k, j = np.unravel_index(np.argmax(excess), excess.shape)
            if excess[k, j] > 1e-12:
                raise TorqueControlError(
                    f"trajectory violates the {limit_name} of {names[j]}: {what} = "
                    f"{values[k, j]:.4g} vs {bound[j]:.4g} at t = {times[k]:.3f} s")

    def to_points(self, dt: float) -> "SampledTrajectory":
        """Points every dt [s] from 0 to duration (end included), analytic q, v, a."""
        if not dt > 0.0:
            raise TorqueControlError(f"sampling period must be > 0 s, got {dt}")
        k = int(np.floor(self.duration / dt + 1e-9))
        times = np.arange(k + 1) * dt
        if self.duration - times[-1] > 1e-9:
            times = np.append(times, self.duration)
        q, v, a = (np.array(x) for x in zip(*(self.sample(t) for t in times)))
        return SampledTrajectory(times, q, v, a)


class Sinusoid(Trajectory):
    """q_d = q0 + A sin(w t + phase), v_d = A w cos(.), a_d = -A w^2 sin(.), w = 2 pi f;
    `duration` [s] is the span `to_points` and `check_limits` cover."""

    def __init__(self, q0, amplitude, frequency, phase=0.0, duration: float = 10.0):
        self.q0 = _vector("q0", q0)
        self.n = self.q0.size
        self.amplitude = _vector("amplitude", amplitude, self.n)
        self.omega = 2.0 * np.pi * _vector("frequency", frequency, self.n)
        self.phase = _vector("phase", phase, self.n)
        self.duration = _positive_duration(duration)

    def sample(self, t: float):
        angle = self.omega * t + self.phase
        s, c = np.sin(angle), np.cos(angle)
        return (self.q0 + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega ** 2 * s)


class SampledTrajectory(Trajectory):
    """Points (times [s], q, v, a: (N, n) arrays), N >= 1; per joint the quintic matching q, v,
    a at both ends of each segment; outside [t_0, t_N-1] the nearest end at rest."""

    def __init__(self, times, positions, velocities=None, accelerations=None):
        self.times = _array("times", times, 1)
        self.positions = _array("positions", positions, 2)
        shape = self.positions.shape
        self.velocities = (np.zeros(shape) if velocities is None
                           else _array("velocities", velocities, 2))
        self.accelerations = (np.zeros(shape) if accelerations is None
                              else _array("accelerations", accelerations, 2))
        if shape[0] != self.times.size or shape[0] == 0:
            raise TorqueControlError(f"trajectory has {self.times.size} times but {shape[0]} "
                                     "positions (need the same number, at least one)")
        for name in ("velocities", "accelerations"):
            if getattr(self, name).shape != shape:
                raise TorqueControlError(f"trajectory {name} have shape "
                                         f"{getattr(self, name).shape}, positions {shape}")
        if np.any(np.diff(self.times) <= 0.0):
            k = int(np.argmax(np.diff(self.times) <= 0.0))
            raise TorqueControlError(f"trajectory times must increase: t[{k + 1}] = "
                                     f"{self.times[k + 1]} after t[{k}] = {self.times[k]}")
        self.n = shape[1]
        self.duration = float(self.times[-1])
        self._times = self.times.tolist()  # bisect on a list is faster than on an array
        self._coeffs = _quintic_coefficients(self.times, self.positions, self.velocities,
                                             self.accelerations)
        self._zero = np.zeros(self.n)

    def sample(self, t: float):
        """Quintic Hermite: q = sum_i c_i tau^i, tau = t - t_k; v and a its derivatives."""
        times = self._times
        if t >= times[-1] or t < times[0]:
            end = -1 if t >= times[-1] else 0
            if t == times[end]:
                return (self.positions[end].copy(), self.velocities[end].copy(),
                        self.accelerations[end].copy())
            return self.positions[end].copy(), self._zero.copy(), self._zero.copy()
        k = bisect.bisect_right(times, t) - 1
        x = t - times[k]
        x2, x3 = x * x, x * x * x
        # Rows: d^j/dtau^j of [1, tau, ..., tau^5] for j = 0, 1, 2 (one product: fast; a
        # flat tuple is read faster than nested lists, `dot` is the same BLAS product as
        # `@` with less dispatch, rows by index are faster than unpacking the array).
        basis = np.array((1.0, x, x2, x3, x2 * x2, x3 * x2,
                          0.0, 1.0, 2 * x, 3 * x2, 4 * x3, 5 * x2 * x2,
                          0.0, 0.0, 2.0, 6 * x, 12 * x2, 20 * x3)).reshape(3, 6)
        out = basis.dot(self._coeffs[k])
        return out[0], out[1], out[2]


DEFAULT_MAX_POINTS = 1_000_000  # a received trajectory's size limit (`max_trajectory_points`)


def check_point_count(count: int, max_points: int = DEFAULT_MAX_POINTS) -> None:
    """Raise TorqueControlError for more than `max_points` points (before reading them)."""
    if count > max_points:
        raise TorqueControlError(f"trajectory has {count} points, more than "
                                 f"max_trajectory_points {max_points}")


def from_points(point_joints, times, positions, velocities, accelerations, joint_names,
                limits, max_points: int = DEFAULT_MAX_POINTS) -> SampledTrajectory:
    """A `JointTrajectory`'s points (times [s]; q, v, a per joint name, v and a possibly empty:
    at rest; or (N, width) arrays) as a `SampledTrajectory` in `joint_names` order.

    Raises:
        TorqueControlError: no points, more than `max_points`, a negative time_from_start,
            unknown, missing or repeated joints, ragged points, non-increasing times,
            non-finite values, positions or velocities outside `limits` (`JointLimits`)."""
    if not len(times):
        raise TorqueControlError("trajectory has no points")
    check_point_count(len(times), max_points)
    times = np.asarray(times, dtype=float)
    if np.any(times < 0.0):
        k = int(np.argmax(times < 0.0))
        raise TorqueControlError(f"trajectory point {k} has a negative time_from_start "
                                 f"({times[k]:g} s)")
    index = joint_index(joint_names, list(point_joints), "trajectory")
    width = len(point_joints)
    columns = {}
    for field, rows in (("positions", positions), ("velocities", velocities),
                        ("accelerations", accelerations)):
        if isinstance(rows, np.ndarray) and rows.ndim == 2:
            if field != "positions" and rows.shape[1] == 0:
                continue
            if rows.shape[1] != width:
                raise TorqueControlError(f"trajectory {field}: every point needs {width} "
                                         f"values (one per joint name), got sizes "
                                         f"[{rows.shape[1]}]")
            columns[field] = rows[:, index]
            continue
        sizes = {len(row) for row in rows}
        if field != "positions" and sizes == {0}:
            continue  # omitted: at rest at every point
        if sizes != {width}:
            raise TorqueControlError(f"trajectory {field}: every point needs {width} values "
                                     f"(one per joint name), got sizes {sorted(sizes)}")
        table = rows if isinstance(rows, np.ndarray) else np.array([list(row) for row in rows])
        columns[field] = table[:, index]
    trajectory = SampledTrajectory(times, columns["positions"], columns.get("velocities"),
                                   columns.get("accelerations"))
    _check_points_within(trajectory, joint_names, limits)
    return trajectory


def _check_points_within(trajectory: SampledTrajectory, joint_names, limits) -> None:
    q, v = trajectory.positions, np.abs(trajectory.velocities)
    for what, bad in (("below the lower position limit", q < limits.lower),
                      ("above the upper position limit", q > limits.upper),
                      ("above the velocity limit", v > limits.velocity)):
        if np.any(bad):
            k, j = np.argwhere(bad)[0]
            raise TorqueControlError(f"trajectory point {k} of {joint_names[j]} is {what} "
                                     f"(t = {trajectory.times[k]:.3f} s)")


def joint_index(wanted, names: list[str], what: str) -> np.ndarray:
    """Index of each of `wanted` in `names` (a trajectory names exactly those, a JointState may
    name more). Raises TorqueControlError on a repeated, missing or (trajectory) unknown name."""
    if len(set(names)) != len(names):
        raise TorqueControlError(f"{what} repeats a joint name: {names}")
    unknown = sorted(set(names) - set(wanted)) if what == "trajectory" else []
    missing = [j for j in wanted if j not in names]
    if unknown or missing:
        raise TorqueControlError(f"{what} joints do not match the controlled joints: "
                                 f"unknown {unknown}, missing {missing}")
    return np.array([names.index(j) for j in wanted], dtype=int)


def point_to_point(times, waypoints, velocities=None, accelerations=None) -> SampledTrajectory:
    """Quintic through waypoints (N, n) at times (N,) [s], at rest unless v / a are given."""
    return SampledTrajectory(times, waypoints, velocities, accelerations)


def hold(q, duration: float = 1.0) -> SampledTrajectory:
    """Stay at q [rad] for duration [s]: v_d = a_d = 0."""
    q = _vector("q", q)
    return SampledTrajectory([0.0, _positive_duration(duration)], [q, q])


# The exact model's torque along the standard motion stays within this fraction of the
# torque limits (the rest is the feedback's and a payload's).
MOTION_TORQUE_FRACTION = 0.6
_SIZING_GRID = np.arange(0.0, 10.0, 0.05)  # [s] where the motion's torque is checked
_SIZING_STEPS = 12  # bisection steps on the motion's scale s (1/4096)


def standard_sinusoid(model, duration: float = 10.0) -> Sinusoid:
    """The reference motion: f_i = 0.2 + 0.05 i Hz about mid-range, 30 % of the half range,
    |v_d| <= 40 % of the limit, scaled towards rest within MOTION_TORQUE_FRACTION of the torque
    limits (docs/math.md section 11)."""
    centre, amplitude, frequency = _standard_shape(model)
    scale = motion_scale(model)
    if scale < 1.0:  # (at 1 the very centre, not rest + (centre - rest) rounded)
        rest = np.clip(0.0, model.limits.lower, model.limits.upper)
        centre, amplitude = rest + scale * (centre - rest), scale * amplitude
    return Sinusoid(centre, amplitude, frequency, 0.0, duration)


def _standard_shape(model):
    lim = model.limits
    centre = 0.5 * (lim.lower + lim.upper)
    frequency = 0.2 + 0.05 * np.arange(model.n)
    amplitude = np.minimum(0.3 * 0.5 * (lim.upper - lim.lower),
                           0.4 * lim.velocity / (2.0 * np.pi * frequency))
    return centre, amplitude, frequency


def motion_scale(model) -> float:
    """s of `standard_sinusoid` in (0, 1] by bisection (docs/math.md section 11)."""
    centre, amplitude, frequency = _standard_shape(model)
    rest = np.clip(0.0, model.limits.lower, model.limits.upper)
    allowed = MOTION_TORQUE_FRACTION * model.limits.effort
    omega = 2.0 * np.pi * frequency

    def fits(s: float) -> bool:
        for t in _SIZING_GRID:
            sin, cos = np.sin(omega * t), np.cos(omega * t)
            q = rest + s * (centre - rest) + s * amplitude * sin
            v, a = s * amplitude * omega * cos, -s * amplitude * omega ** 2 * sin
            if np.any(np.abs(model.inverse_dynamics(q, v, a)) > allowed):
                return False
        return True

    if fits(1.0):
        return 1.0
    low, high = 0.0, 1.0
    for _ in range(_SIZING_STEPS):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if fits(mid) else (low, mid)
    return max(low, 1.0 / 2 ** _SIZING_STEPS)


_COEFFICIENT_BLOCK = 8192  # segments per block: bounded temporaries, no long numpy call


def _quintic_coefficients(t, q, v, a) -> np.ndarray:
    """(N-1, 6, n) segment coefficients, in blocks (docs/benchmarks_analysis.md section 6)."""
    segments = t.size - 1
    out = np.empty((segments, 6, q.shape[1]))
    for lo in range(0, segments, _COEFFICIENT_BLOCK):
        hi = min(lo + _COEFFICIENT_BLOCK, segments)
        h = np.diff(t[lo:hi + 1])[:, None]
        dq = q[lo + 1:hi + 1] - q[lo:hi]
        v0, v1, a0, a1 = v[lo:hi], v[lo + 1:hi + 1], a[lo:hi], a[lo + 1:hi + 1]
        block = out[lo:hi]
        block[:, 0], block[:, 1], block[:, 2] = q[lo:hi], v0, 0.5 * a0
        block[:, 3] = (10 * dq - (6 * v0 + 4 * v1) * h - (1.5 * a0 - 0.5 * a1) * h ** 2) / h ** 3
        block[:, 4] = (-15 * dq + (8 * v0 + 7 * v1) * h + (1.5 * a0 - a1) * h ** 2) / h ** 4
        block[:, 5] = (6 * dq - 3 * (v0 + v1) * h - 0.5 * (a0 - a1) * h ** 2) / h ** 5
    return out


def _array(name: str, values, ndim: int) -> np.ndarray:
    try:
        out = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise TorqueControlError(f"trajectory {name} must be numbers") from None
    if out.ndim != ndim:
        raise TorqueControlError(f"trajectory {name} must be a {ndim}-d array, got shape "
                                 f"{out.shape}")
    if not np.all(np.isfinite(out)):
        raise TorqueControlError(f"trajectory {name} must be finite")
    return out


def _vector(name: str, values, n: int | None = None) -> np.ndarray:
    out = np.atleast_1d(_array(name, values, np.ndim(values)))
    if n is not None:
        if out.size not in (1, n) or out.ndim != 1:
            raise TorqueControlError(f"{name} must be a scalar or {n} values, got {out.shape}")
        out = np.broadcast_to(out, (n,)).copy()
    elif out.ndim != 1:
        raise TorqueControlError(f"{name} must be a vector, got shape {out.shape}")
    return out


def _positive_duration(duration) -> float:
    if not (np.isfinite(duration) and duration > 0.0):
        raise TorqueControlError(f"trajectory duration must be > 0 s, got {duration}")
    return float(duration)
