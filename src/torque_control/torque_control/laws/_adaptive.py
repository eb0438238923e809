"""What the two adaptive laws share: Gamma, the projection box and the Euler update of pi^."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import bounds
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


class ParameterEstimate:
    """pi^ integrated by explicit Euler between calls, then projected onto the box.

    The box (bounds.parameter_box) contains every model of the stated uncertainty, and
    clipping is the projection in the Gamma metric (Gamma diagonal), so it never increases
    pi~^T Gamma pi~; it keeps the masses within [(1 - f) m_0, (1 + f) m_0 + payload_mass_max].
    The box alone does not keep every body physically consistent: the last body's first
    moment may reach +-payload_mass_max payload_radius while its inertia stays near I_0.

    With `physically_consistent` each body is then kept physically consistent, its inertia
    about the centre of mass positive semidefinite:

        I_c = I - S(h) / m >= 0,   S(h) = |h|^2 1 - h h^T,   h = m c,

    by raising I where it is not: I <- I_c+ + S(h)/m, I_c+ with its negative eigenvalues set
    to 0 (m and h kept), then the box clip again (the estimate always ends in the box).
    (I about the joint frame, the order of `RobotModel.parameters`). An earlier version moved
    h back towards the nominal h_0 instead: a 3 kg payload on the 6-joint arm's 0.4 kg last
    body needs h_z = 0.17 kg m against I_xx ~ 1e-3 kg m^2, so h stayed near h_0 while I
    grew and the wrist fell to its stop (2.6 rad). Neither is the Gamma-metric projection,
    so this may raise pi~^T Gamma pi~ when it acts (only when pi^ leaves the physical set).
    """

    def __init__(self, pi_0: np.ndarray, physically_consistent: bool = False):
        self.pi_0 = pi_0.copy()
        self.pi_hat = pi_0.copy()
        self.rate = np.zeros_like(pi_0)
        self.physically_consistent = physically_consistent
        self._h_0 = pi_0.reshape(-1, 10)[:, 1:4].copy()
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

    def get_state(self) -> dict:
        """pi^, its rate and the time of the last call (Gamma and the box: the gains)."""
        return copied_attributes(self, ("pi_hat", "rate", "_t_prev"))

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def advance(self, t: float) -> float:
        """pi^ += dt * (rate of the previous call); returns dt (0 on the first call)."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        self.pi_hat += dt * self.rate
        self._project()
        return dt

    def seed(self, pi_hat: np.ndarray) -> None:
        """Set the estimate (e.g. from another law at a switch), projected as in `advance`."""
        self.pi_hat[:] = pi_hat
        self._project()

    def restart(self, pi_hat: np.ndarray, t: float | None = None) -> None:
        """Continue from an estimate known at time t (a replay after a gap in the recording):
        the next `advance(t)` keeps it, as the estimate's own update would have left it.
        Without t, the next `advance` keeps it too and still sees the step's real dt."""
        self.pi_hat[:] = pi_hat
        self.rate[:] = 0.0
        if t is not None:
            self._t_prev = t

    def _project(self) -> None:
        np.clip(self.pi_hat, self.lower, self.upper, out=self.pi_hat)
        if self.physically_consistent:
            keep_physically_consistent(self.pi_hat.reshape(-1, 10), self._h_0)
            np.clip(self.pi_hat, self.lower, self.upper, out=self.pi_hat)  # stays in the box

    def lyapunov_term(self, pi: np.ndarray) -> float:
        """pi~^T Gamma pi~ with pi~ = pi^ - pi."""
        err = self.pi_hat - pi
        return float(err @ (self.gamma * err))


_INERTIA_INDEX = np.array([[4, 5, 7], [5, 6, 8], [7, 8, 9]])  # pinocchio's Ixx Ixy Iyy Ixz Iyz Izz
_ENTRY_ROWS, _ENTRY_COLS = np.array([0, 0, 1, 0, 1, 2]), np.array([0, 1, 1, 2, 2, 2])


def _scaled_central_inertia(m, h, inertia) -> np.ndarray:
    """m I_c = m I - S(h), (..., 3, 3): positive semidefinite exactly when I_c is (m > 0)."""
    hh = np.einsum("...i,...i->...", h, h)[..., None, None]
    return m[..., None, None] * inertia - hh * np.eye(3) + h[..., :, None] * h[..., None, :]


def keep_physically_consistent(bodies: np.ndarray, h_0: np.ndarray) -> None:
    """Make each inconsistent body consistent by raising its inertia: I_c = I - S(h)/m gets
    its negative eigenvalues set to 0, I <- I_c+ + S(h)/m (m and h are kept; see
    `ParameterEstimate`). `bodies` (n, 10) is modified in place; h_0 is unused (kept for the
    callers)."""
    m, h, inertia = bodies[:, 0], bodies[:, 1:4], bodies[:, _INERTIA_INDEX]
    central = _scaled_central_inertia(m, h, inertia)
    bad = (np.linalg.eigvalsh(central)[:, 0] < 0.0) & (m > 0.0)
    for b in np.flatnonzero(bad):
        lam, U = np.linalg.eigh(central[b] / m[b])
        fixed = (U * np.maximum(lam, 0.0)) @ U.T + (inertia[b] - central[b] / m[b])
        bodies[b, 4:] = fixed[_ENTRY_ROWS, _ENTRY_COLS]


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
