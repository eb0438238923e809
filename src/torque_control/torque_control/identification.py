"""Identification of payload, link inertias and joint friction from recorded motion
(ROS-free; docs/identify.md).

1. Samples: recorded q, v, tau; q, v and tau low-passed by the same zero-phase Butterworth
   filter (scipy.signal.butter + filtfilt: no lag, so tau and a stay aligned); each command
   held over its step, a = (v_k+1 - v_k) / dt with q, v at the step's midpoint; the filter's
   edges dropped, then every `every`-th sample kept.
2. Rows: tau - Y pi_known = [Y_U, Y_f] x, x the identified parameters: `payload` (10 of one
   body rigidly fixed to the last joint's body: the columns of that body), `links` (10 per
   body), `friction` (b, f_c per joint: `friction`); the rest at the URDF's values.
3. Weighted least squares on the base parameters of those columns (`base_parameters`,
   structural): ordinary LS, then rows weighted by 1 / sigma_j (sigma_j each joint's residual
   RMS; Gautier 1997).
4. Physically consistent fit: each identified body in log-Cholesky coordinates
   (`inertia_param`; Rucker and Wensing 2022), friction >= 0, minimising
   ||R (B x - x_b)||^2 + lambda sum_k s_k^2 (x_k - x_URDF,k)^2 (scipy.optimize.least_squares):
   R the weighted base regressor's triangular factor (the data term), s_k the weighted
   column norms (lambda is relative to the data), the URDF (a payload: zero) the prior.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal
from threadpoolctl import threadpool_limits

from . import inertia_param
from .base_parameters import BaseParameters
from .errors import TorqueControlError
from .friction import SMOOTHING_VELOCITY, friction_regressor

MODES = ("payload", "links", "friction")
# [Hz] of the zero-phase low-pass; 5 Hz biased b, f_c by 2-4 % on the friction scenario
# (tanh(v / v_s) turns within ~0.1 s at a reversal), 20 Hz by < 0.6 %
DEFAULT_CUTOFF = 20.0
FILTER_ORDER = 4            # Butterworth, applied forward and backward (order 8 in effect)
DEFAULT_EVERY = 10          # keep every 10th filtered sample (100 Hz from a 1 kHz plant)
DEFAULT_REGULARISATION = 1e-6
# The state a step's mean acceleration is paired with: its start (a simulator stepping by
# semi-implicit Euler, as PyBullet does) or its midpoint (a continuous arm)
PAIRINGS = ("start", "midpoint")
MIN_RELATIVE_SINGULAR = 1e-9  # of the weighted, column-normalised base regressor


@dataclass
class Samples:
    q: np.ndarray    # (K, n)
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    description: str  # the filter, stated


def filtered_samples(t, q, v, tau, cutoff: float = DEFAULT_CUTOFF,
                     every: int = DEFAULT_EVERY, pairing: str = "midpoint") -> Samples:
    """Step 1 of the module docstring on one recording (t (K,) [s], q, v, tau (K, n)).
    `pairing`: the state a step's mean acceleration goes with (PAIRINGS). Raises
    TorqueControlError: fewer samples than the filter needs, a cutoff not below the Nyquist
    frequency, non-increasing times, an unknown pairing."""
    if pairing not in PAIRINGS:
        raise TorqueControlError(f"identification: pairing: unknown {pairing!r}; use one of "
                                 f"{', '.join(PAIRINGS)}")
    t = np.asarray(t, dtype=float)
    if t.size < 20 * FILTER_ORDER or np.any(np.diff(t) <= 0.0):
        raise TorqueControlError(f"identification: {t.size} samples with increasing times "
                                 f"needed, at least {20 * FILTER_ORDER}")
    dt = float(np.median(np.diff(t)))
    nyquist = 0.5 / dt
    if not (0.0 < cutoff < nyquist):
        raise TorqueControlError(f"identification: filter cutoff must be in (0, {nyquist:g}) "
                                 f"Hz for samples every {dt:g} s, got {cutoff}")
    b, a = scipy.signal.butter(FILTER_ORDER, cutoff / nyquist)
    q_f, v_f, tau_f = (scipy.signal.filtfilt(b, a, np.asarray(x, float), axis=0)
                       for x in (q, v, tau))
    # The command tau_k is held over [t_k, t_k+1] (a zero-order hold, as the plant and
    # ros2_control apply it): it pairs with that step's mean acceleration, at its midpoint on
    # a continuous arm, at its start on the simulator (semi-implicit Euler: v_k+1 = v_k +
    # dt a(q_k, v_k, tau_k)), where the midpoint put 2.5e-4 kg m^2 of inertia into the
    # iiwa's point-mass payload (docs/identify.md)
    acc = np.diff(v_f, axis=0) / np.diff(t)[:, None]
    if pairing == "start":
        q_f, v_f = q_f[:-1], v_f[:-1]
    else:
        q_f, v_f = 0.5 * (q_f[1:] + q_f[:-1]), 0.5 * (v_f[1:] + v_f[:-1])
    tau_f = tau_f[:-1]
    edge = max(int(np.ceil(2.0 / (cutoff * dt))), 1)  # two cutoff periods at each end
    keep = slice(edge, t.size - 1 - edge, max(int(every), 1))
    if t.size <= 2 * edge + 2:
        raise TorqueControlError(f"identification: {t.size * dt:.3g} s of samples is shorter "
                                 f"than the filter's edges ({2 * edge * dt:.3g} s)")
    text = (f"Butterworth low-pass order {FILTER_ORDER}, cutoff {cutoff:g} Hz, zero-phase "
            f"(scipy.signal.filtfilt) on q, v and tau; tau_k held over each step: a = "
            f"(v_k+1 - v_k) / dt with q, v at the step's {pairing}; "
            f"{edge * dt:.3g} s dropped at each end; every {max(int(every), 1)}th sample")
    return Samples(q_f[keep], v_f[keep], acc[keep], tau_f[keep], text)


@dataclass
class Fit:
    modes: tuple
    pi: np.ndarray             # (10 bodies,) the model's parameters after the fit
    payload: np.ndarray | None  # (10,) the payload body in the last joint's frame
    viscous: np.ndarray        # (n,) [N m s/rad]
    coulomb: np.ndarray        # (n,) [N m]
    smoothing: float           # v_s [rad/s] of the Coulomb columns
    base_rank: int
    condition: float           # of the weighted, column-normalised base regressor
    sigma: np.ndarray          # (n,) residual RMS per joint of the ordinary LS [N m]
    least_squares: np.ndarray  # the weighted LS base estimate (before the consistent fit)

    def predict(self, model, samples: Samples) -> np.ndarray:
        """tau = Y pi + tau_f(v) with the identified values (K, n)."""
        out = np.array([model.regressor(q, v, a) @ self.pi for q, v, a in
                        zip(samples.q, samples.v, samples.a)])
        return out + self.viscous * samples.v + self.coulomb * np.tanh(samples.v /
                                                                        self.smoothing)

    def payload_summary(self) -> dict | None:
        """mass [kg], com [m] and inertia about the com [kg m^2] in the last joint's frame."""
        if self.payload is None:
            return None
        m, h = float(self.payload[0]), self.payload[1:4]
        c = h / m
        inertia = inertia_matrix(self.payload) - m * (c @ c * np.eye(3) - np.outer(c, c))
        return {"mass": m, "com": c, "inertia": inertia}


def inertia_matrix(body: np.ndarray) -> np.ndarray:
    """I (3, 3) about the joint frame of one body's 10 parameters (pinocchio's order)."""
    ixx, ixy, iyy, ixz, iyz, izz = body[4:10]
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def nominal_prediction(model, samples: Samples) -> np.ndarray:
    """tau = M a + C v + g with the model's own (URDF) parameters, no friction."""
    return np.array([model.inverse_dynamics(q, v, a)
                     for q, v, a in zip(samples.q, samples.v, samples.a)])


def _check_modes(modes) -> tuple:
    modes = tuple(dict.fromkeys(modes))
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        raise TorqueControlError(f"identify: unknown {', '.join(map(repr, unknown)) or 'nothing'}"
                                 f"; choose one or more of {', '.join(MODES)}")
    if "payload" in modes and "links" in modes:
        raise TorqueControlError("identify: payload and links together are not separable (the "
                                 "payload is part of the last link's body); choose one")
    return modes


def identify(model, recordings: list[Samples], modes=("payload", "friction"),
             smoothing: float = SMOOTHING_VELOCITY,
             regularisation: float = DEFAULT_REGULARISATION) -> Fit:
    """Steps 2-4 of the module docstring on `recordings` (their rows stacked). Raises
    TorqueControlError: an unknown or inseparable mode, recordings that do not excite the
    identified parameters (no motion: rank deficient)."""
    # one BLAS thread: the fit's matrices are small, and on a loaded 2-core machine
    # OpenBLAS's threads made a 127 x 70 SVD 20x slower (links: 66 s)
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(model, recordings, _check_modes(modes), smoothing, regularisation)


def _identify(model, recordings, modes, smoothing, regularisation) -> Fit:
    n, bodies = model.n, model.n
    rows_y, rows_f, rows_tau = [], [], []
    for s in recordings:
        for q, v, a, tau in zip(s.q, s.v, s.a, s.tau):
            rows_y.append(model.regressor(q, v, a))
            rows_f.append(friction_regressor(v, smoothing))
            rows_tau.append(tau)
    Y, Yf, tau = np.vstack(rows_y), np.vstack(rows_f), np.concatenate(rows_tau)
    body_columns = {"payload": np.arange(10 * (bodies - 1), 10 * bodies),
                    "links": np.arange(10 * bodies)}
    columns = [body_columns[m] for m in modes if m in body_columns]
    U = np.concatenate(columns) if columns else np.zeros(0, dtype=int)
    fitted_bodies = 0 if not columns else (1 if "payload" in modes else bodies)
    with_friction = "friction" in modes
    W = np.hstack([Y[:, U]] + ([Yf] if with_friction else []))
    prior_bodies = (np.zeros(10) if "payload" in modes else model.pi.copy()) \
        if fitted_bodies else np.zeros(0)
    prior = np.concatenate([prior_bodies, np.zeros(2 * n if with_friction else 0)])
    known = model.pi.copy()
    if "links" in modes:
        known[:] = 0.0
    y = tau - Y @ known
    structural = _structural(model, U, with_friction, smoothing)
    W1 = structural.columns(W)
    x_b, sigma = _weighted_least_squares(W1, y, n)
    weights = np.tile(1.0 / sigma, W1.shape[0] // n)
    Ww1, yw = W1 * weights[:, None], y * weights
    norms = np.linalg.norm(Ww1, axis=0)
    singular = np.linalg.svd(Ww1 / np.where(norms > 0, norms, 1.0), compute_uv=False)
    if not np.all(norms > 0) or singular[-1] < MIN_RELATIVE_SINGULAR * singular[0]:
        raise TorqueControlError(
            f"identify: the recordings do not excite the identified parameters ({modes}): "
            f"rank {int(np.sum(singular > MIN_RELATIVE_SINGULAR * singular[0]))} of "
            f"{structural.rank} (no motion, or too little)")
    x_b = np.linalg.lstsq(Ww1, yw, rcond=None)[0]
    x = _consistent(structural, Ww1, yw, W * weights[:, None], x_b, prior, fitted_bodies,
                    with_friction, n, regularisation)
    pi = model.pi.copy()
    payload = None
    if fitted_bodies:
        body_x = x[:10 * fitted_bodies]
        if "payload" in modes:
            payload = body_x.copy()
            pi[10 * (bodies - 1):] += payload
        else:
            pi = body_x.copy()
    friction = x[10 * fitted_bodies:] if with_friction else np.zeros(2 * n)
    return Fit(modes, pi, payload, friction[:n].copy(), friction[n:].copy(), smoothing,
               structural.rank, float(singular[0] / singular[-1]), sigma, x_b)


def _structural(model, U, with_friction, smoothing) -> BaseParameters:
    """The base of the identified columns, from random states (the arm's, not the data's)."""
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(200):
        q = rng.uniform(model.limits.lower, model.limits.upper)
        v, a = rng.uniform(-1.0, 1.0, (2, model.n))
        rows.append(np.hstack([model.regressor(q, v, a)[:, U]] +
                              ([friction_regressor(v, smoothing)] if with_friction else [])))
    return BaseParameters.from_regressor(np.vstack(rows))


def _weighted_least_squares(W1, y, n):
    """Ordinary LS, then sigma_j: each joint's residual RMS (> 0)."""
    x = np.linalg.lstsq(W1, y, rcond=None)[0]
    residual = (y - W1 @ x).reshape(-1, n)
    sigma = np.sqrt(np.mean(residual ** 2, axis=0))
    return x, np.maximum(sigma, 1e-9 * max(float(np.max(sigma)), 1e-12))


def _consistent(base, Ww1, yw, Ww, x_b, prior, fitted_bodies, with_friction, n, lam):
    """Step 4: the consistent x nearest the data (the LS fit x_b), regularised to `prior`."""
    _, R = np.linalg.qr(Ww1)
    B = base.matrix()
    scale = np.sqrt(lam) * np.linalg.norm(Ww, axis=0)
    target = R @ x_b
    # start: the LS estimate (least change from the prior), each body made consistent
    x0 = prior + np.linalg.pinv(B) @ (x_b - B @ prior)
    theta0 = _consistent_start(x0[:10 * fitted_bodies].reshape(-1, 10), prior)
    f0 = np.maximum(x0[10 * fitted_bodies:], 0.0)

    def unpack(z):
        bodies = inertia_param.parameters_of_theta(z[:10 * fitted_bodies].reshape(-1, 10))
        return np.concatenate([bodies.reshape(-1), z[10 * fitted_bodies:]])

    def residual(z):
        with np.errstate(over="ignore", invalid="ignore"):
            x = unpack(z)
            out = np.concatenate([R @ (B @ x) - target, scale * (x - prior)])
        return out if np.all(np.isfinite(out)) else np.full(out.size, 1e150)  # a wild step

    data_rows = np.vstack([R @ B, np.diag(scale)])

    def jacobian(z):  # d x / d z: per body d pi / d theta (10 x 10), friction itself
        dx = np.eye(z.size)
        if fitted_bodies:
            blocks = inertia_param.jacobian(z[:10 * fitted_bodies].reshape(-1, 10))
            dx[:10 * fitted_bodies, :10 * fitted_bodies] = scipy.linalg.block_diag(*blocks)
        return data_rows @ dx

    z0 = np.concatenate([theta0.reshape(-1), f0])
    lower = np.concatenate([np.full(theta0.size, -np.inf), np.zeros(f0.size)])
    result = scipy.optimize.least_squares(residual, z0, jac=jacobian, bounds=(lower, np.inf),
                                          xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=200)
    return unpack(result.x)


def _consistent_start(bodies: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """theta of each body with J's eigenvalues raised to >= 1e-6 of its largest (or of the
    prior's, for a payload near zero)."""
    J = inertia_param.pseudo_inertia(bodies)
    w, V = np.linalg.eigh(J)
    floor = 1e-6 * np.maximum(w.max(axis=1, keepdims=True), 1e-6)
    J = V @ (np.maximum(w, floor)[..., None] * np.swapaxes(V, 1, 2))
    return inertia_param.theta_of_factor(np.linalg.cholesky(0.5 * (J + np.swapaxes(J, 1, 2))))
