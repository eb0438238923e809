"""Excitation trajectories for identification: a finite Fourier series per joint whose base
regressor is as well conditioned as the limits allow (Swevers, Ganseman, Tukel, De Schutter,
Van Brussel, IEEE T-RA 13(5), 1997; docs/identify.md).

    q_i(t) = c_i + sum_{l=1..L} a_il / (w l) sin(w l t) - b_il / (w l) cos(w l t),  w = 2 pi / T
    v_i(t) = sum_l a_il cos(w l t) + b_il sin(w l t)
    a_i(t) = sum_l w l (b_il cos(w l t) - a_il sin(w l t))

At rest at t = 0 (and so at every multiple of the period T): sum_l a_il = 0 (v = 0) and
sum_l l b_il = 0 (a = 0), which fix a_i1 and b_i1; c_i puts q(0) at the start pose. The free
coefficients minimise log cond(W_1), W_1 the base regressor (`base_parameters`, with the
friction columns) stacked over one period, subject to, on the same grid and checked again
on a fine one: |q - m| <= margin r (m, r: middle and half of the position range), |v| <=
margin v_max, |M a + C v + g| <= margin tau_max (scipy.optimize.minimize, SLSQP).
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

from .base_parameters import BaseParameters
from .errors import TorqueControlError
from .friction import SMOOTHING_VELOCITY, regressor_with_friction
from .trajectories import Trajectory, standard_sinusoid

DEFAULT_MARGIN = 0.7       # of each limit the excitation may use (nominal model)
DEFAULT_HARMONICS = 5
DEFAULT_PERIOD = 10.0      # [s]
GRID_PER_HARMONIC = 8      # optimisation grid points per period of the highest harmonic
CHECK_SAMPLES = 2001       # the fine grid over one period the result is checked on
_STEP = 1e-6               # finite-difference step of the gradients


class FourierExcitation(Trajectory):
    """The series of the module docstring: `a`, `b` (n, L) [rad/s], start pose `q_start`,
    `period` T [s], repeated `periods` times (duration = periods T; at rest at q_start after).
    Raises TorqueControlError: shapes that disagree, a period or a count not > 0, a series
    not at rest at t = 0."""

    def __init__(self, q_start, a, b, period: float, periods: int = 1):
        self.q_start = np.asarray(q_start, dtype=float).reshape(-1)
        self.a, self.b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        self.n = self.q_start.size
        if self.a.ndim != 2 or self.a.shape != self.b.shape or self.a.shape[0] != self.n:
            raise TorqueControlError(f"excitation: a and b must be ({self.n}, harmonics) arrays, "
                                     f"got {self.a.shape} and {self.b.shape}")
        if not (np.isfinite(period) and period > 0.0):
            raise TorqueControlError(f"excitation period must be > 0 s, got {period}")
        if not (int(periods) == periods and periods >= 1):
            raise TorqueControlError(f"excitation periods must be an integer >= 1, got {periods}")
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.b))):
            raise TorqueControlError("excitation coefficients must be finite")
        self.period, self.periods = float(period), int(periods)
        self.duration = self.period * self.periods
        self.omega = 2.0 * np.pi / self.period
        self._l = np.arange(1, self.a.shape[1] + 1, dtype=float)
        self.offset = self.q_start + (self.b / (self.omega * self._l)).sum(axis=1)
        _, v0, a0 = self._series(0.0)
        scale = np.max(np.abs(self.a)) + np.max(np.abs(self.b)) + 1e-300
        if np.max(np.abs(v0)) > 1e-9 * scale or np.max(np.abs(a0)) > 1e-9 * scale * self.omega:
            raise TorqueControlError("excitation: the series is not at rest at t = 0 "
                                     "(sum_l a_il and sum_l l b_il must be 0)")

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def _series(self, t: float):
        wl = self.omega * self._l
        s, c = np.sin(wl * t), np.cos(wl * t)
        q = self.offset + (self.a / wl * s - self.b / wl * c).sum(axis=1)
        v = (self.a * c + self.b * s).sum(axis=1)
        return q, v, (wl * (self.b * c - self.a * s)).sum(axis=1)

    def sample(self, t: float):
        if t >= self.duration or t <= 0.0:
            return self.q_start.copy(), np.zeros(self.n), np.zeros(self.n)
        return self._series(t)

    def as_dict(self) -> dict:
        """The file form (`torque-control excitation --out X.yaml`)."""
        return {"type": "fourier_excitation", "period": self.period, "periods": self.periods,
                "q_start": self.q_start.tolist(), "a": self.a.tolist(), "b": self.b.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "FourierExcitation":
        """Read `as_dict`'s form. Raises TorqueControlError naming a missing or bad field."""
        if not isinstance(d, dict) or d.get("type") != "fourier_excitation":
            raise TorqueControlError("excitation file: expected a mapping with type: "
                                     "fourier_excitation")
        missing = [k for k in ("period", "q_start", "a", "b") if k not in d]
        if missing:
            raise TorqueControlError(f"excitation file: missing {', '.join(missing)}")
        try:
            return cls(d["q_start"], d["a"], d["b"], float(d["period"]), d.get("periods", 1))
        except (TypeError, ValueError) as exc:
            raise TorqueControlError(f"excitation file: {exc}") from None


def _coefficients(x: np.ndarray, n: int, harmonics: int):
    """(a, b) from the free coefficients x (a_il, b_il for l >= 2), at rest at t = 0."""
    free = x.reshape(2, n, harmonics - 1)
    order = np.arange(2, harmonics + 1, dtype=float)
    a = np.hstack([-free[0].sum(axis=1, keepdims=True), free[0]])
    b = np.hstack([-(free[1] * order).sum(axis=1, keepdims=True), free[1]])
    return a, b


class _Problem:
    """Objective and constraints of one optimisation, both from one pass over the grid."""

    def __init__(self, model, base, q_start, period, harmonics, margin, torque_limits,
                 smoothing):
        self.model, self.base, self.q_start = model, base, q_start
        self.period, self.harmonics, self.smoothing = period, harmonics, smoothing
        lim = model.limits
        self.middle, self.half = 0.5 * (lim.lower + lim.upper), 0.5 * (lim.upper - lim.lower)
        self.bounds = (margin * self.half, margin * lim.velocity, margin * torque_limits)
        self.grid = np.linspace(0.0, period, GRID_PER_HARMONIC * harmonics, endpoint=False)
        self._value = self._gradient = (None, None)

    def trajectory(self, x) -> FourierExcitation:
        return FourierExcitation(self.q_start, *_coefficients(x, self.model.n, self.harmonics),
                                 self.period)

    def evaluate(self, x, times=None, objective: bool = True):
        """(log cond W_1 or None, constraint values >= 0 where the limits hold, each over
        its bound)."""
        traj = self.trajectory(x)
        rows, slack = [], []
        pos, vel, tau = self.bounds
        for t in self.grid if times is None else times:
            q, v, a = traj._series(t)
            if objective:
                rows.append(regressor_with_friction(self.model, q, v, a, self.smoothing))
            torque = self.model.inverse_dynamics(q, v, a)
            slack.append(np.concatenate([pos - np.abs(q - self.middle), vel - np.abs(v),
                                         tau - np.abs(torque)]))
        # every grid point a constraint (the least per joint alone converged worse on the
        # iiwa: cond 82 vs 44); the result is checked on the fine grid afterwards
        slack = (np.array(slack) / np.concatenate(self.bounds)).reshape(-1)
        if not objective:
            return None, slack
        s = np.linalg.svd(self.base.columns(np.vstack(rows)), compute_uv=False)
        return (np.log(s[0] / s[-1]) if s[-1] > 0.0 else 1e3), slack

    def value(self, x):
        """evaluate(x), kept for the constraint's call at the same x."""
        key = x.tobytes()
        if self._value[0] != key:
            self._value = (key, self.evaluate(x))
        return self._value[1]

    def gradient(self, x):
        """Forward differences of both objective and constraints: one pass per coordinate."""
        key = x.tobytes()
        if self._gradient[0] != key:
            f, g = self.value(x)
            df, dg = np.empty(x.size), np.empty((g.size, x.size))
            for i in range(x.size):
                xi = x.copy()
                xi[i] += _STEP
                fi, gi = self.evaluate(xi)
                df[i], dg[:, i] = (fi - f) / _STEP, (gi - g) / _STEP
            self._gradient = (key, (df, dg))
        return self._gradient[1]

    def fits(self, x, times) -> bool:
        return bool(np.all(self.evaluate(x, times, objective=False)[1] >= 0.0))


def optimise_excitation(model, period: float = DEFAULT_PERIOD, periods: int = 1,
                        harmonics: int = DEFAULT_HARMONICS, margin: float = DEFAULT_MARGIN,
                        torque_limits=None, q_start=None, seed: int = 0,
                        max_iterations: int = 60, smoothing: float = SMOOTHING_VELOCITY
                        ) -> tuple[FourierExcitation, float]:
    """(excitation, cond W_1 over one period) for `model` (its URDF limits; `torque_limits`
    [N m] replace the effort limits), starting at `q_start` (default: the standard motion's
    centre, `trajectories.standard_sinusoid`). Seeded random start, scaled into the limits,
    then SLSQP; the result is checked on CHECK_SAMPLES points per period and scaled down
    toward q_start until it fits. Raises TorqueControlError: harmonics < 2, margin not in
    (0, 1], q_start outside the margin, or no motion fits."""
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices (identification)
        return _optimise(model, period, periods, harmonics, margin, torque_limits, q_start,
                         seed, max_iterations, smoothing)


def _optimise(model, period, periods, harmonics, margin, torque_limits, q_start, seed,
              max_iterations, smoothing):
    if not (int(harmonics) == harmonics and 2 <= harmonics <= 20):
        raise TorqueControlError(f"excitation harmonics must be an integer in [2, 20], got "
                                 f"{harmonics}")
    if not (0.0 < margin <= 1.0):
        raise TorqueControlError(f"excitation margin must be in (0, 1], got {margin}")
    limits = model.limits.effort if torque_limits is None else np.asarray(torque_limits, float)
    q_start = standard_sinusoid(model).q0 if q_start is None else np.asarray(q_start, float)
    base = BaseParameters.structural(model, friction=True, smoothing=smoothing)
    problem = _Problem(model, base, q_start, float(period), int(harmonics), margin, limits,
                       smoothing)
    fine = np.linspace(0.0, period, CHECK_SAMPLES)
    if not problem.fits(np.zeros(2 * model.n * (harmonics - 1)), [0.0]):
        raise TorqueControlError("excitation: the start pose is outside the margin of the "
                                 "position or torque limits")
    rng = np.random.default_rng(seed)
    x0 = _scaled_into(problem, rng.standard_normal(2 * model.n * (harmonics - 1)), fine)
    result = scipy.optimize.minimize(
        lambda x: problem.value(x)[0], x0, jac=lambda x: problem.gradient(x)[0],
        method="SLSQP", options={"maxiter": int(max_iterations), "ftol": 1e-4},
        constraints=[{"type": "ineq", "fun": lambda x: problem.value(x)[1],
                      "jac": lambda x: problem.gradient(x)[1]}])
    x = result.x if np.all(np.isfinite(result.x)) else x0
    x = _scaled_into(problem, x, fine)
    best = problem.trajectory(x)
    return (FourierExcitation(q_start, best.a, best.b, period, periods),
            float(np.exp(problem.evaluate(x)[0])))


def _scaled_into(problem, x, times, steps: int = 40):
    """x itself if it fits on `times`, else the largest s x (s in (0, 1), bisection) that does."""
    if problem.fits(x, times):
        return x
    low, high = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if problem.fits(mid * x, times) else (low, mid)
    if low == 0.0:
        raise TorqueControlError("excitation: no motion about the start pose fits the limits")
    return low * x
