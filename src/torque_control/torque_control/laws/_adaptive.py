"""The adaptive laws' run-time estimate pi^ (docs/math.md sections 3, 6, 9)."""

from __future__ import annotations

import numpy as np

from .. import bounds, inertia_param
from . import _consistency
from ._adaptation_gains import AdaptationGains, per_parameter
from ._consistency import direction
from ._friction_estimate import FrictionEstimate
from ._prediction_error import PredictionError
from .base import copied_attributes, put_attributes


# The consistency margin: each body's Sigma_c (the centre-of-mass part of its pseudo-inertia)
# is kept >= FLOOR times the trace of the nominal body's.
FLOOR = 1e-6
# The repair lifts to just above the certificate's threshold, so that its result passes the
# certificate despite rounding (a step of 1e-3 f_b ~ 1e-12 kg m^2 at the edge).
_REPAIR_ABOVE = 1.001
# Where the box undoes a repair the body goes back towards its nominal value to this fraction
# of the largest consistent step: 1e-6 of the nominal's room is left (7 orders above
# rounding), and the estimate moves by 1e-6 of its distance where the retraction starts.
_RETRACT = 1.0 - 1e-6


class ParameterEstimate:
    """pi^ by explicit Euler between calls, clipped to the box (bounds.parameter_box) and, if
    physically_consistent, every body certified (Sigma_c >= f_b 1, f_b = FLOOR tr Sigma_c of the
    nominal), repaired or retracted (docs/math.md section 9); seeded values likewise, a non-finite
    body taking its nominal value."""

    def __init__(self, pi_0: np.ndarray, physically_consistent: bool = True):
        self.physically_consistent = physically_consistent
        self.pi_0 = pi_0.copy()
        self.pi_hat = pi_0.copy()
        self.rate = np.zeros_like(pi_0)
        self.tracking = np.zeros_like(pi_0)  # the tracking gradient's part of `rate`
        self._no_tracking = np.zeros_like(pi_0)
        self.floor = FLOOR * _central_trace(pi_0.reshape(-1, 10))
        self._lift = _REPAIR_ABOVE * self.floor
        self._floors, self._lifts = self.floor.tolist(), self._lift.tolist()
        self._margin = np.zeros((len(self.floor), 4, 4))
        self._margin[:, 1:, 1:] = self.floor[:, None, None] * np.eye(3)
        self._center = None  # the retraction's nominal bodies and factors (`configure`)
        self.repairs = 0  # bodies the certificate refused, in total
        self.frozen = 0  # steps whose tracking gradient was dropped, in total
        self.reset()

    def configure(self, gains: AdaptationGains, n: int) -> None:
        """Take Gamma and the box from the gains; the estimate is kept (projected)."""
        per_body = [gains.vector(name, n) for name in
                    ("gamma_mass", "gamma_first_moment", "gamma_inertia")]
        self.gamma = per_parameter(*per_body)
        self.gamma_inv = 1.0 / self.gamma
        self.gamma_inv_sqrt = np.sqrt(self.gamma_inv)
        self.lower, self.upper = bounds.parameter_box(
            self.pi_0, gains.parameter_range, gains.payload_mass_max, gains.payload_radius)
        self._lower_bodies = self.lower.reshape(-1, 10).tolist()  # (the scalar repair's)
        self._upper_bodies = self.upper.reshape(-1, 10).tolist()
        if self.physically_consistent:
            self._center = _Center(np.clip(self.pi_0, self.lower, self.upper), self._margin)
        self.seed(self.pi_hat)

    def reset(self) -> None:
        self.pi_hat[:] = self.pi_0
        self.stop_rate()
        self._t_prev = None

    def stop_rate(self) -> None:
        """No update at the next `advance` (rate and its tracking part zero)."""
        self.rate[:] = 0.0
        self.tracking[:] = 0.0

    def get_state(self) -> dict:
        """pi^, its rate and the time of the last call (Gamma and the box: the gains)."""
        return copied_attributes(self, ("pi_hat", "rate", "tracking", "_t_prev", "repairs",
                                         "frozen"))

    def set_rate(self, tracking: np.ndarray, prediction: np.ndarray | None) -> None:
        """pi^_dot for the next `advance`: tracking gradient + prediction-error term (None: off)."""
        self.tracking = tracking
        self.rate = tracking if prediction is None else tracking + prediction

    def drop_tracking(self) -> None:
        """Freeze the tracking gradient of the last step (its command was not applied)."""
        self.rate = self.rate - self.tracking
        self.tracking = self._no_tracking  # (never written in place: set_rate rebinds)
        self.frozen += 1

    def set_state(self, state: dict) -> None:
        put_attributes(self, state)

    def advance(self, t: float) -> float:
        """pi^ += dt * rate, then box and certificate; returns dt (0 on the first call)."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        step = dt * self.rate
        total = float(step.sum())
        if total - total != 0.0:  # NaN or inf somewhere (one reduction, not isfinite + all)
            self.pi_hat += step  # non-finite, as the rate: the caller's guard sees it
        elif dt != 0.0:
            self.pi_hat += step
            self._project()
        return dt

    def certified(self, pi: np.ndarray) -> bool:
        """Every body of pi consistent with the margin (one batched Cholesky call)."""
        return not self._refused(pi)

    def _refused(self, pi: np.ndarray) -> list[int]:
        """The bodies of pi the certificate refuses (one batched Cholesky call)."""
        return _consistency.refused(inertia_param.mass_first(pi.reshape(-1, 10))
                                    - self._margin)

    def _project(self) -> None:
        """Box, certificate, repair, box, retraction (docs/math.md section 9)."""
        pi = self.pi_hat
        self._clip(pi)
        if not self.physically_consistent:
            return
        refused = self._refused(pi)
        if refused and not self._repair_bodies(refused):
            self._repair_batched()

    def _repair_bodies(self, refused: list[int]) -> bool:
        """The usual refused bodies in scalar arithmetic (bit-identical to `_repair_batched`);
        False, pi^ untouched, where one needs the general path."""
        bodies = self.pi_hat.reshape(-1, 10)
        J = inertia_param.pseudo_inertia(bodies)
        moved = {}
        for b in refused:
            body = _consistency.repair(bodies[b].tolist(), J[b, :3, :3].tolist(),
                                       self._floors[b], self._lifts[b])
            if body is None:
                return False
            moved[b] = _consistency.clip(body, self._lower_bodies[b], self._upper_bodies[b])
        self.repairs += len(moved)
        self._retract(bodies, moved)
        return True

    def _repair_batched(self) -> None:
        """The general repair (any refused bodies, m <= 0, two low eigenvalues), batched numpy."""
        pi = self.pi_hat
        bodies = pi.reshape(-1, 10)
        self.repairs += make_consistent(bodies, self.floor, self._lift)
        self._clip(pi)
        refused = self._refused(pi)  # the box undid a repair, or m <= 0 / not finite
        if refused:
            self._retract(bodies, {b: bodies[b].tolist() for b in refused})

    def _clip(self, pi: np.ndarray) -> None:
        """pi into the box, in place (two ufuncs: np.clip's wrapper costs 3x that)."""
        np.maximum(pi, self.lower, out=pi)
        np.minimum(pi, self.upper, out=pi)

    def _retract(self, bodies: np.ndarray, moved: dict) -> None:
        """Write `moved` (index -> body in the box) into `bodies`, retracted where refused: h
        towards h_c, else the whole body towards its nominal (docs/math.md section 9)."""
        center = self._center
        radial = []
        for b, body in moved.items():
            kept = _consistency.held(body, center.first_moments[b], self._floors[b], _RETRACT)
            bodies[b] = body if kept is None else kept
            if kept is None:
                radial.append(b)
        if radial:
            self._retract_radially(bodies, radial)

    def _retract_radially(self, bodies: np.ndarray, idx: list) -> None:
        center = self._center
        c = center.bodies[idx]
        moved = bodies[idx]
        bad = ~np.isfinite(moved).all(axis=1)
        moved[bad] = c[bad]
        L_inv = center.factor_inverses[idx]
        B = inertia_param.mass_first(moved) - center.mass_first[idx]
        worst = _consistency.kernels()[2](-(L_inv @ B @ np.swapaxes(L_inv, 1, 2)))[:, -1]
        s = [_RETRACT * min(1.0, 1.0 / w) if w > 0.0 else _RETRACT for w in worst.tolist()]
        bodies[idx] = c + np.array(s)[:, None] * (moved - c)

    def seed(self, pi_hat: np.ndarray) -> None:
        """Set the estimate (e.g. another law's at a switch) through box, certificate and repair."""
        self.pi_hat[:] = pi_hat
        if getattr(self, "lower", None) is None:
            return
        bodies = self.pi_hat.reshape(-1, 10)
        bad = ~np.isfinite(bodies).all(axis=1)
        bodies[bad] = self.pi_0.reshape(-1, 10)[bad]
        self._project()

    def restart(self, pi_hat: np.ndarray, t: float | None = None) -> None:
        """Continue from an estimate known at time t (a replay after a gap): the next `advance`
        keeps it; without t it still sees the step's real dt."""
        self.seed(pi_hat)
        self.stop_rate()
        if t is not None:
            self._t_prev = t

    def lyapunov_term(self, pi: np.ndarray) -> float:
        """pi~^T Gamma pi~ with pi~ = pi^ - pi."""
        err = self.pi_hat - pi
        return float(err @ (self.gamma * err))


def _central_trace(bodies: np.ndarray) -> np.ndarray:
    """tr Sigma_c = 1/2 tr I_c per body (bodies, 10) with m > 0."""
    m, h = bodies[:, 0], bodies[:, 1:4]
    sigma = inertia_param.pseudo_inertia(bodies)[:, :3, :3]
    return np.trace(sigma, axis1=1, axis2=2) - np.einsum("bi,bi->b", h, h) / m


class _Center:
    """Retraction centres: the nominal bodies in the box, their certificates' factor inverses."""

    def __init__(self, center: np.ndarray, margin: np.ndarray):
        self.bodies = center.reshape(-1, 10)
        self.first_moments = [tuple(h) for h in self.bodies[:, 1:4].tolist()]
        self.mass_first = inertia_param.mass_first(self.bodies)
        # raises np.linalg.LinAlgError for a nominal body without room (not consistent)
        self.factor_inverses = np.linalg.inv(np.linalg.cholesky(self.mass_first - margin))


def make_consistent(bodies: np.ndarray, floor, lift=None) -> int:
    """Lift Sigma_c's eigenvalues <= floor to `lift` (default floor), m and h kept, in place
    (docs/math.md section 9); m <= 0 or non-finite bodies left. Returns the bodies changed."""
    n = len(bodies)
    floor = np.full(n, floor, dtype=float) if np.ndim(floor) == 0 else floor
    lift = floor if lift is None else np.full(n, lift, dtype=float) if np.ndim(lift) == 0 \
        else lift
    total = float(bodies.sum())
    if total - total != 0.0 or not bodies[:, 0].min() > 0.0:  # (one reduction each)
        usable = np.isfinite(bodies).all(axis=1) & (bodies[:, 0] > 0.0)
        bodies_u = bodies[usable]
        changed = make_consistent(bodies_u, floor[usable], lift[usable])
        bodies[usable] = bodies_u
        return changed
    m, h = bodies[:, 0], bodies[:, 1:4]
    J = inertia_param.pseudo_inertia(bodies)
    hh = h[:, :, None] * h[:, None, :] / m[:, None, None]
    sigma_c = J[:, :3, :3] - hh
    lam = np.linalg.eigvalsh(sigma_c)
    refused = lam[:, 0] <= floor
    if not refused.any():
        return 0
    slow, refused_idx = [], np.flatnonzero(refused).tolist()
    for b in refused_idx:
        u = None if lam[b, 1] <= floor[b] else direction(sigma_c[b].tolist(), lam[b, 0])
        if u is None:
            slow.append(b)
        else:  # Sigma_c + d u u^T, i.e. I + d (1 - u u^T): the one eigenvalue lifted
            ux, uy, uz = u
            d = float(lift[b] - lam[b, 0])
            bodies[b, 4:10] += d * np.array([1.0 - ux * ux, -ux * uy, 1.0 - uy * uy,
                                             -ux * uz, -uy * uz, 1.0 - uz * uz])
    if slow:  # two eigenvalues to lift, or near-equal ones: the eigenvectors from eigh
        lam_s, U = np.linalg.eigh(sigma_c[slow])
        lam_s = np.maximum(lam_s, lift[slow, None])
        J[slow, :3, :3] = np.einsum("bij,bj,bkj->bik", U, lam_s, U) + hh[slow]
        bodies[slow] = inertia_param.parameters(J[slow])
    return int(refused.sum())


class WithParameterEstimate:
    """`pi_hat` of an adaptive law (read, or seeded), its friction estimate and
    `observe_applied`."""

    estimate: ParameterEstimate
    prediction: PredictionError
    friction_estimate: FrictionEstimate

    def set_friction(self, friction) -> None:
        """The model's new tau_f^: the friction estimate starts again from it."""
        self.friction = friction
        self.friction_estimate.set_friction(friction)

    def _with_friction(self, tau, q, v, s, dt) -> np.ndarray:
        """tau + Y_f(v) theta_f^ (s: the error signal of the friction update), remembered for the
        prediction error."""
        friction = None
        if self.friction_estimate.active:
            friction = self.friction_estimate.torque(v, s, dt)
            tau = tau + friction
        self.prediction.remember(q, v, tau, friction)
        return tau

    def observe_applied(self, tau: np.ndarray) -> None:
        """tau_p of the prediction error; freezes the step's tracking gradients where the model
        did not hold (docs/math.md section 6)."""
        if not self.prediction.applied(tau):
            self.estimate.drop_tracking()
            self.friction_estimate.stop_rate()

    def describe(self) -> dict:
        """The estimate's counters, for diagnostics."""
        out = {"adaptation frozen steps (total)": self.estimate.frozen}
        if self.estimate.physically_consistent:
            out["consistency repairs (total)"] = self.estimate.repairs
        return out

    @property
    def pi_hat(self) -> np.ndarray:
        return self.estimate.pi_hat

    @pi_hat.setter
    def pi_hat(self, value: np.ndarray) -> None:
        self.estimate.seed(value)
