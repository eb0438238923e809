"""What the two adaptive laws share: Gamma, the projection box and the Euler update of pi^
(in log-Cholesky coordinates: every body physically consistent by construction)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import bounds, inertia_param
from ..gains import Gains, gain_field
from .base import copied_attributes, put_attributes


def per_parameter(mass, first_moment, inertia) -> np.ndarray:
    """(10 per body,) from per-body values of the three kinds (m; m c; inertia entries)."""
    return np.concatenate([np.repeat([m, c, i], [1, 3, 6])
                           for m, c, i in zip(mass, first_moment, inertia)])


@dataclass(frozen=True)
class AdaptationGains(Gains):
    """Gamma = diag per body and kind of parameter (their units differ); rate = Gamma^-1.
    `design.default_gains` sets Gamma^-1 = gamma S^2 per body (S the box's half widths)."""

    gamma_mass: float | tuple = gain_field(1.0, "Gamma entry of each body's mass; rate 1/Gamma")
    gamma_first_moment: float | tuple = gain_field(1.0, "Gamma entry of each body's m c")
    gamma_inertia: float | tuple = gain_field(1.0, "Gamma entry of each body's inertia entries")
    parameter_range: float = gain_field(0.1, "projection box: each body's parameters within"
                                        " [1 - f, 1 + f] times the nominal", upper=0.99,
                                        lower_inclusive=True, per_joint=False)
    payload_mass_max: float = gain_field(0.0, "projection box: payload at the flange up to"
                                         " this mass [kg]", lower_inclusive=True,
                                         per_joint=False)
    payload_radius: float = gain_field(0.0, "projection box: payload centre of mass within"
                                       " this distance of the last joint frame [m]",
                                       lower_inclusive=True, per_joint=False)
    prediction_rate: float = gain_field(0.0, "beta of the prediction-error term [1/s] (0: "
                                        "off)", lower_inclusive=True, per_joint=False,
                                        upper=1000.0)
    prediction_normalization: float = gain_field(
        1.0, "nu of the prediction-error term, in units of tr(Y Gamma^-1 Y^T)",
        per_joint=False)

    @classmethod
    def adaptation_rate(cls, model, scale: dict, samples, pd_fields: dict) -> float:
        """gamma of Gamma^-1 = gamma S^2 (Slotine-Li update pi^_dot = Gamma^-1 Y^T r).

        In normalized units theta = S^-1 pi the loop M r_dot + (C + Kv) r = -Y S theta~,
        theta~_dot = gamma (Y S)^T r is a spring of stiffness gamma (Y S)(Y S)^T on the
        integral of r: gamma puts the fastest mode of M^-1/2 K M^-1/2 at the adaptation
        frequency (ADAPTATION_BANDWIDTH w), K the mean of (Y S)(Y S)^T along the motion."""
        from .. import design

        S = per_parameter(scale["gamma_mass"], scale["gamma_first_moment"],
                          scale["gamma_inertia"])
        K = _mean_excitation(model, S, samples)
        m = bounds.reference_inertia(model)
        lam = np.linalg.eigvalsh(K / np.sqrt(np.outer(m, m)))[-1]
        w_a = design.ADAPTATION_BANDWIDTH * design.BANDWIDTH
        return float(w_a ** 2 / lam)


def _mean_excitation(model, S, samples, count: int = 50) -> np.ndarray:
    """Mean of (Y S)(Y S)^T over `count` points of the motion, Y = Y(q_d, v_d, a_d)."""
    q, v, a = samples
    idx = np.linspace(0, len(q) - 1, count).astype(int)
    K = np.zeros((model.n, model.n))
    for k in idx:
        YS = model.regressor(q[k], v[k], a[k]) * S
        K += YS @ YS.T
    return K / len(idx)


# The step keeps each pivot L_ii of a body's J = L L^T >= MARGIN times the nominal body's:
# J's Schur complements >= MARGIN^2 of the nominal's, so the box clip of the step's O(d^2)
# remainder (rounding-sized next to them) cannot make the body inconsistent.
MARGIN = 1e-3


class ParameterEstimate:
    """pi^ integrated by explicit Euler between calls in log-Cholesky coordinates, so every
    body stays physically consistent by construction (docs/math.md section 9), and in the box.

    Each body's pi^_b = pi(theta_b) (`torque_control.inertia_param`: theta_b the log-Cholesky
    coordinates of its pseudo-inertia J = L L^T, positive definite for every theta). The laws
    give the designed rate pi^_dot (`rate`, e.g. Gamma^-1 Y^T r); theta follows the chain rule

        theta_dot = (d pi / d theta)^-1 pi^_dot,   i.e.   theta_dot = Gamma_theta J_pi^T g,
        Gamma_theta = (J_pi^T Gamma J_pi)^-1,  J_pi = d pi / d theta,  g = Gamma pi^_dot,

    the gradient law on theta whose metric makes pi^_dot exactly the designed Gamma^-1 g: the
    Lyapunov function pi~^T Gamma pi~ and its derivative are those of the law on pi. One Euler
    step: the step dt pi^_dot is first limited to the box's faces (each component stops on
    its face: the projection of the box onto the step, lower - pi^ <= d <= upper - pi^), then
    taken in theta (`inertia_param.step`: pi + d + O(|d|^2), J > 0 whatever d; where the
    designed flow would leave the consistent set, J's pivots L_ii shrink geometrically
    towards its boundary, clamped at MARGIN times the nominal's), and the O(|d|^2)
    remainder clipped to the box. The Cholesky factor of the result is the next
    step's L and the certificate that it is consistent; a body whose clipped result is not
    (it can only be one at the boundary of the consistent set) keeps its previous value.
    No eigenvalue problem per step. The box (bounds.parameter_box) contains every model of
    the stated uncertainty; the masses stay within [(1 - f) m_0, (1 + f) m_0 + payload_mass_max].

    A seeded estimate (`seed`, `restart`: from another law, a replay, the last good one) that
    is not consistent is clipped to the box, made consistent once by raising its inertia
    (`make_consistent`), clipped again; a body still not consistent takes its nominal value.
    """

    def __init__(self, pi_0: np.ndarray):
        self.pi_0 = pi_0.copy()
        self.pi_hat = pi_0.copy()
        self.rate = np.zeros_like(pi_0)
        self._floor = MARGIN * inertia_param.diagonal(inertia_param.factor(pi_0.reshape(-1, 10)))
        self.reset()

    def configure(self, gains: AdaptationGains, n: int) -> None:
        """Take Gamma and the box from the gains; the estimate is kept (projected)."""
        per_body = [gains.vector(name, n) for name in
                    ("gamma_mass", "gamma_first_moment", "gamma_inertia")]
        self.gamma = per_parameter(*per_body)
        self.gamma_inv = 1.0 / self.gamma
        self.lower, self.upper = bounds.parameter_box(
            self.pi_0, gains.parameter_range, gains.payload_mass_max, gains.payload_radius)
        self.seed(self.pi_hat)

    def reset(self) -> None:
        self.pi_hat[:] = self.pi_0
        self.rate[:] = 0.0
        self._t_prev = None
        self._factor_of(self.pi_hat)

    def get_state(self) -> dict:
        """pi^, its rate, the time of the last call and pi^'s Cholesky factors (Gamma and the
        box: the gains)."""
        return copied_attributes(self, ("pi_hat", "rate", "_t_prev", "_L", "_L_inv",
                                        "_pi_of_L"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def advance(self, t: float) -> float:
        """pi^ += dt * (rate of the previous call) as above; returns dt (0 on the first call)."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        if not np.array_equal(self.pi_hat, self._pi_of_L):  # written from outside
            self.seed(self.pi_hat.copy())
        step = dt * self.rate
        total = float(step.sum())
        if total - total != 0.0:  # NaN or inf somewhere (one reduction, not isfinite + all)
            self.pi_hat += step  # non-finite, as the rate: the caller's guard sees it
        elif dt != 0.0:
            self._step(step)
        return dt

    def _step(self, step: np.ndarray) -> None:
        d = np.clip(step, self.lower - self.pi_hat, self.upper - self.pi_hat)
        L = inertia_param.step(self._L, self._L_inv, d.reshape(-1, 10), self._floor)
        new = inertia_param.parameters(L @ np.swapaxes(L, 1, 2)).ravel()
        np.clip(new, self.lower, self.upper, out=new)
        self._take(new, self.pi_hat)

    def _take(self, new: np.ndarray, fallback: np.ndarray) -> None:
        """pi^ = new where its bodies are consistent, else `fallback`'s bodies (consistent)."""
        total = float(new.sum())
        try:
            if total - total != 0.0:
                raise np.linalg.LinAlgError("non-finite")
            L = inertia_param.factor(new.reshape(-1, 10))  # the certificate and next factor
        except np.linalg.LinAlgError:
            new, fallback = new.reshape(-1, 10), fallback.reshape(-1, 10)
            for b in range(len(new)):
                if not _consistent(new[b]):
                    new[b] = fallback[b]
            new = new.ravel()
            L = inertia_param.factor(new.reshape(-1, 10))
        self.pi_hat[:] = new
        self._set_factor(L)

    def _set_factor(self, L: np.ndarray) -> None:
        self._L, self._L_inv = L, np.linalg.inv(L)
        self._pi_of_L = self.pi_hat.copy()

    def _factor_of(self, pi: np.ndarray) -> None:
        self._set_factor(inertia_param.factor(pi.reshape(-1, 10)))

    def seed(self, pi_hat: np.ndarray) -> None:
        """Set the estimate (e.g. from another law at a switch), made consistent and
        projected onto the box (see the class docstring)."""
        new = np.array(pi_hat, dtype=float)
        box = getattr(self, "lower", None) is not None
        if box:
            np.clip(new, self.lower, self.upper, out=new)
        make_consistent(new.reshape(-1, 10))
        if box:
            np.clip(new, self.lower, self.upper, out=new)
        self._take(new, np.clip(self.pi_0, self.lower, self.upper) if box else self.pi_0)

    def restart(self, pi_hat: np.ndarray, t: float | None = None) -> None:
        """Continue from an estimate known at time t (a replay after a gap in the recording):
        the next `advance(t)` keeps it, as the estimate's own update would have left it.
        Without t, the next `advance` keeps it too and still sees the step's real dt."""
        self.seed(pi_hat)
        self.rate[:] = 0.0
        if t is not None:
            self._t_prev = t

    def lyapunov_term(self, pi: np.ndarray) -> float:
        """pi~^T Gamma pi~ with pi~ = pi^ - pi."""
        err = self.pi_hat - pi
        return float(err @ (self.gamma * err))


def _consistent(body: np.ndarray) -> bool:
    """One body's (10,) parameters: finite, with a Cholesky factor of J."""
    if not np.all(np.isfinite(body)):
        return False
    try:
        inertia_param.factor(body[None])
    except np.linalg.LinAlgError:
        return False
    return True


def make_consistent(bodies: np.ndarray, floor: float = 1e-9) -> None:
    """Raise the inertia of each body whose pseudo-inertia J is not positive definite, in
    place ((bodies, 10)): with m > 0, J > 0 exactly when Sigma_c = Sigma - h h^T / m > 0
    (Schur complement; Sigma_c is the centre-of-mass part of J); its eigenvalues are raised to
    floor * (1 + tr Sigma_c), m and h kept, I = tr(Sigma) 1 - Sigma (raised by a positive
    semidefinite matrix). Bodies with m <= 0 or non-finite values are left to the caller."""
    J = inertia_param.pseudo_inertia(bodies)
    m, h = bodies[:, 0], bodies[:, 1:4]
    ok = np.isfinite(bodies).all(axis=1) & (m > 0.0)
    for b in np.flatnonzero(ok):
        central = J[b, :3, :3] - np.outer(h[b], h[b]) / m[b]
        lam, U = np.linalg.eigh(central)
        low = floor * (1.0 + max(float(np.sum(lam)), 0.0))
        if lam[0] >= low:
            continue
        J[b, :3, :3] = (U * np.maximum(lam, low)) @ U.T + np.outer(h[b], h[b]) / m[b]
        bodies[b] = inertia_param.parameters(J[b:b + 1])[0]


class PredictionError:
    """The normalized prediction-error gradient both adaptive laws add (composite update):

        pi^_dot += -beta Gamma^-1 Y_p^T eps_p / (nu + tr(Y_p Gamma^-1 Y_p^T)),
        eps_p = Y_p pi^ - tau_p,  Y_p = Y(q_-, v_-, (v - v_-)/dt),

    (q_-, v_-) the previous state and tau_p the torque commanded there. PyBullet's
    semi-implicit Euler makes (v - v_-)/dt exactly the acceleration tau_p caused, so eps_p =
    Y_p pi~ (on hardware both sides would be filtered alike). The step is stable for
    beta dt < 2 whatever the size of Y_p (the normalization), and V gains
    -beta eps_p^T eps_p / (nu + ...) <= 0: the torque error drives pi^ directly, not only the
    tracking error the feedback keeps small."""

    def __init__(self, model):
        self.model = model
        self.reset()

    def reset(self) -> None:
        self._prev = None
        self.norm = 0.0  # ||eps_p|| of the last step [N m]

    def get_state(self) -> dict:
        return copied_attributes(self, ("_prev", "norm"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def rate(self, q, v, dt, estimate: "ParameterEstimate", gains) -> np.ndarray | None:
        """The term's contribution to pi^_dot (None on the first step or when off)."""
        if self._prev is None or not dt > 0.0 or gains.prediction_rate == 0.0:
            return None
        q_p, v_p, tau_p = self._prev
        Y = self.model.regressor(q_p, v_p, (v - v_p) / dt)
        eps = Y @ estimate.pi_hat - tau_p
        self.norm = float(np.linalg.norm(eps))
        norm = gains.prediction_normalization + float(np.sum(Y * Y * estimate.gamma_inv))
        return (-gains.prediction_rate / norm) * (estimate.gamma_inv * (Y.T @ eps))

    def remember(self, q, v, tau) -> None:
        self._prev = (q.copy(), v.copy(), np.array(tau, dtype=float))


class WithParameterEstimate:
    """`pi_hat` of an adaptive law (its `estimate`): read, or seeded from another law's."""

    estimate: ParameterEstimate

    @property
    def pi_hat(self) -> np.ndarray:
        return self.estimate.pi_hat

    @pi_hat.setter
    def pi_hat(self, value: np.ndarray) -> None:
        self.estimate.seed(value)
