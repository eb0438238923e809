"""What the two adaptive laws share at run time: the projection box, the consistency
certificate, the Euler update of pi^ and the prediction-error term (their gains and their
design: `_adaptation_gains`)."""

from __future__ import annotations

import numpy as np

from .. import bounds, inertia_param
from . import _consistency
from ._adaptation_gains import AdaptationGains, per_parameter
from ._consistency import direction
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
    """pi^ integrated by explicit Euler between calls, kept in the box and every body
    physically consistent with a margin (docs/math.md section 9).

    Consistent: each body's pseudo-inertia J(pi_b) = [[Sigma, h], [h^T, m]], Sigma = 1/2 tr(I)
    1 - I, positive definite: m > 0 and Sigma_c = Sigma - h h^T / m > 0 (its Schur
    complement), i.e. the principal moments about the centre of mass satisfy the triangle
    inequalities (stronger than I_c >= 0). The margin: Sigma_c >= f_b 1, f_b = FLOOR tr of the
    nominal body's Sigma_c. One step of dt:

    - pi^ + dt pi^_dot clipped to the box (bounds.parameter_box, every model of the stated
      uncertainty; Gamma diagonal, so clipping is the Gamma-metric projection and never
      increases pi~^T Gamma pi~);
    - the certificate: one batched Cholesky factorization of [[m, h^T], [h, Sigma - f_b 1]]
      per body (it succeeds exactly when m > 0 and Sigma_c > f_b 1), no eigenvalue problem;
    - only for a body it refuses: Sigma_c's eigenvalues raised to 1.001 f_b (`make_consistent`; m
      and h kept, I raised by a positive semidefinite matrix: the first moment a payload
      needs is not held back), then the box again; where the box undid the repair (an
      inertia at the box's edge), the body's first moment h goes back towards the nominal
      h_c, m and I kept, as far as they hold it (`_retract`: the root of a quadratic in
      scalar arithmetic, keeping 1e-6 of the room of (m, h_c, I)); the whole body towards
      its nominal value where even (m, h_c, I) is not consistent.
    The repair is the identity on the certified set and continuous at its edge (an
    eigenvalue clamp at the certificate's threshold; the retraction moves h by 1e-6 of its
    distance to h_c where it starts), so the estimate is a continuous function of the loop's
    inputs to that 1e-6, and every step's estimate is certified with room, so that no later
    step hinges on a rounding error. (Before, the body moved from its previous value
    towards the repaired one, keeping 1 % of that value's room: at the box it came within
    1e-16 of the margin in 7-8 steps, and then the sign of a 1e-17 decided whether it
    restarted from its nominal value or stayed where it was.) Neither the repair nor the
    retraction is the Gamma-metric projection onto the consistent set, so either may raise
    pi~^T Gamma pi~ when it acts.
    Why not the log-Cholesky coordinates theta of `inertia_param` (every theta consistent):
    the chain rule with the metric that keeps pi^_dot the designed one reproduces the
    designed flow, which heads out of the set on the payload runs; in theta it stalls at the
    boundary instead of raising I, and the 3 kg payload run ended at 0.145 rad final RMS
    against 0.046 with this repair (docs/math.md section 9).

    With physically_consistent=False (passivity_adaptive) only the box: that law needs no
    M^^-1, and on the 3 kg payload run the repair raised its final RMS error from 0.0025 to
    0.45 rad (the box-only estimate explains the payload with an inconsistent last body).

    A seeded estimate (`seed`, `restart`: another law's, a replay's, the last good one) goes
    through the same box, certificate, repair and retraction; a body that is not finite
    takes its nominal value.
    """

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
        """pi^_dot for the next `advance`: the tracking gradient plus the prediction-error
        term (None: off or frozen). Keeps `tracking` (the caller's new array)."""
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
        """pi^ += dt * (rate of the previous call), then box and certificate; returns dt
        (0 on the first call)."""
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
        """Box, certificate, repair of refused bodies (`make_consistent`), box, and the
        retraction of those the box made inconsistent again."""
        pi = self.pi_hat
        self._clip(pi)
        if not self.physically_consistent:
            return
        refused = self._refused(pi)
        if refused and not self._repair_bodies(refused):
            self._repair_batched()

    def _repair_bodies(self, refused: list[int]) -> bool:
        """`_repair_batched` for the usual case, a refused body with one low eigenvalue of
        Sigma_c: its repair and box in scalar arithmetic (`_consistency.repair`; J from
        the same batched product and the eigenvalues from the same LAPACK kernel, so the
        same numbers to the last bit), then its certificate and retraction in one
        (`_consistency.held`). False, with pi^ untouched, where a body needs the general
        path."""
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
        """The general path of the repair (any number of refused bodies, non-positive
        masses, two low eigenvalues): batched numpy."""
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
        """`moved` (body index -> its values, in the box) certified and written into
        `bodies` (all of pi^'s), retracted where the certificate refuses them (the box undid
        a repair; an inertia at the box's edge):
        - their first moment h moved back towards the nominal's h_c, mass and inertia kept,
          as far as those hold it (`_consistency.held`: h_c + s (h - h_c),
          s = _RETRACT s* from a quadratic's root, scalar arithmetic). The result is in the
          box, keeps 1e-6 of the room of (m, h_c, I) and is a continuous function of the
          body; at the box's inertia edge h slides along the consistent set as the update
          moves it;
        - where (m, h_c, I) is itself not consistent (an inertia the box let fall far),
          the whole body moves back towards its nominal value c instead: c + s (pi_b - c),
          s = _RETRACT min(1, s*), s* = 1 / lambda_max(-L^-1 B L^-T) with A_c = L L^T
          (c's certificate matrix, factored in `configure`) and B that of pi_b - c."""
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
        """Set the estimate (e.g. from another law at a switch), through the box, the
        certificate and the repair as in `advance` (the nominal body where that fails)."""
        self.pi_hat[:] = pi_hat
        if getattr(self, "lower", None) is None:
            return
        bodies = self.pi_hat.reshape(-1, 10)
        bad = ~np.isfinite(bodies).all(axis=1)
        bodies[bad] = self.pi_0.reshape(-1, 10)[bad]
        self._project()

    def restart(self, pi_hat: np.ndarray, t: float | None = None) -> None:
        """Continue from an estimate known at time t (a replay after a gap in the recording):
        the next `advance(t)` keeps it, as the estimate's own update would have left it.
        Without t, the next `advance` keeps it too and still sees the step's real dt."""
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
    """The retraction's centres: the nominal bodies in the box, their certificate matrices
    and the inverses of those matrices' Cholesky factors (made once per box)."""

    def __init__(self, center: np.ndarray, margin: np.ndarray):
        self.bodies = center.reshape(-1, 10)
        self.first_moments = [tuple(h) for h in self.bodies[:, 1:4].tolist()]
        self.mass_first = inertia_param.mass_first(self.bodies)
        # raises np.linalg.LinAlgError for a nominal body without room (not consistent)
        self.factor_inverses = np.linalg.inv(np.linalg.cholesky(self.mass_first - margin))


def make_consistent(bodies: np.ndarray, floor, lift=None) -> int:
    """Raise the inertia of the bodies (bodies, 10; in place) whose Sigma_c = Sigma - h h^T / m
    has an eigenvalue <= floor (per body): those eigenvalues set to `lift` (default floor),
    m and h kept, I = tr(Sigma) 1 - Sigma (raised by a positive semidefinite matrix). One
    batched eigvalsh; the direction of a single low eigenvalue by scalar arithmetic
    (`direction`), eigh where two are low. Bodies with m <= 0 or non-finite values are left
    to the caller. Returns the number of bodies changed."""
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
    """`pi_hat` of an adaptive law (its `estimate`): read, or seeded from another law's; and
    the applied torque's use (`observe_applied`)."""

    estimate: ParameterEstimate
    prediction: PredictionError

    def observe_applied(self, tau: np.ndarray) -> None:
        """tau_p of the prediction error; and where the model did not hold (the command
        clipped or changed, or a joint at a stop) the step's tracking gradient is frozen:
        it assumes the law's own torque made the tracking error (otherwise the closed loop
        gains a term no pi~ explains, e.g. M r_dot + (C + Kv) r = -Y pi~ + tau_applied - tau,
        and pi^ winds up on it: conditional integration, as an integrator's anti-windup).
        On the compute bench's states (another law's run, saturated and on the stops) the
        tracking gradient took pi^ to the box's edge, half its width from the truth, and
        the certificate refused 2370 bodies in 10000 steps."""
        if not self.prediction.applied(tau):
            self.estimate.drop_tracking()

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
