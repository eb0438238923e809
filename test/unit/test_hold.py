"""The driver's hold (`torque_control.hold`, the plant's nominal model only, the real
PyBullet plant) keeps the arm at rest within 0.05 rad of where the hold started for 2 s on
every scenario, the unknown payload included. From speed (the standard motion's state)
the stopping distance is bounded by the torque limits: those figures are printed."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torque_control.errors import GainError
from torque_control.hold import Hold, check_hold_gains
from torque_control.trajectories import standard_sinusoid
from torque_control_sim.scenarios import build_scenario, scenario_names

DT = 1e-3
HOLD_SECONDS = 2.0
DRIFT_BOUND = 0.05  # [rad] (issue 10, item 4)
SETTLE = 0.1       # [s] after a disturbance pulse: the hold (omega 158 rad/s) has stopped it
# Before: tau = g(q) - 20 M(q) v let the payload scenario's arm fall 0.67 rad in 2 s.


def hold_seconds(sc) -> float:
    """HOLD_SECONDS, or until SETTLE after the end of a disturbance pulse that starts in them
    (the speed at the end then says whether the hold stopped the arm, not when a pulse came)."""
    pulses = sc.disturbance
    if pulses is None:
        return HOLD_SECONDS
    ends = [t + pulses.width for t in pulses.starts if t < HOLD_SECONDS]
    return max([HOLD_SECONDS, *(t + SETTLE for t in ends)])


def hold_drift(scenario: str, robot: str, start_time: float, hold=None,
               moving: bool = False) -> tuple[float, float]:
    """(max |q - q_h| over the hold [rad], |v| at its end [rad/s]) for a hold that starts at
    the standard motion's posture at `start_time` (at rest, or `moving` at its velocity),
    `hold_seconds` long."""
    sc = build_scenario(scenario, robot)
    q0, v0, _ = standard_sinusoid(sc.nominal).sample(start_time)
    v0 = v0 if moving else np.zeros_like(v0)
    hold = hold or Hold(sc.nominal, period=DT, torque_limits=sc.torque_limits)
    with sc.make_plant(DT) as plant:
        plant.reset(q0, v0)
        hold.start(q0)
        drift = 0.0
        for _ in range(int(round(hold_seconds(sc) / DT))):
            _, q, v = plant.state()
            plant.step(hold.torque(q, v))
            drift = max(drift, float(np.max(np.abs(plant.state()[1] - q0))))
        return drift, float(np.max(np.abs(plant.state()[2])))


CASES = [(robot, scenario) for robot in ("iiwa", "panda") for scenario in scenario_names()]


@pytest.mark.parametrize("robot, scenario", CASES)
def test_the_hold_keeps_the_arm_within_bound_for_2_s(robot, scenario):
    figures = []
    for start_time in (0.0, 1.3, 2.5, 5.0):  # postures along the standard motion
        drift, speed = hold_drift(scenario, robot, start_time)
        figures.append(f"{drift:.4f}")
        assert drift < DRIFT_BOUND, f"posture at {start_time} s: {drift:.4f} rad"
        assert speed < 0.05, f"posture at {start_time} s: still {speed:.3g} rad/s"
    moving = [hold_drift(scenario, robot, t, moving=True)[0] for t in (0.0, 2.5)]
    print(f"hold drift {robot} {scenario}: at rest {', '.join(figures)} rad; from the "
          f"motion's speed at 0 s, 2.5 s: {moving[0]:.3f}, {moving[1]:.3f} rad")


class UniformlyScaled(Hold):
    """The hold before: tau = g + s M a, the largest s in [0, 1] within the limits."""

    def torque(self, q, v):
        a = self.kp * (self.q_hold - q) - self.kd * v
        g, f = self.model.gravity(q), self.model.mass_matrix(q) @ a
        return g + uniform_scale(g, f, self.torque_limits) * f


def uniform_scale(base, feedback, limits) -> float:
    size = np.abs(feedback)
    moving = size > 0.0
    room = (limits[moving] - np.sign(feedback[moving]) * base[moving]) / size[moving]
    return float(np.clip(np.min(room, initial=1.0), 0.0, 1.0))


def test_a_uniformly_scaled_hold_loses_the_panda_to_its_disturbance_pulses():
    """Why the hold projects in the M metric: scaling all of the feedback down for the one
    joint a pulse saturates lets the others go (before: 0.41-0.70 rad)."""
    sc = build_scenario("disturbance", "panda")
    drift, _ = hold_drift("disturbance", "panda", 0.0, UniformlyScaled(
        sc.nominal, period=DT, torque_limits=sc.torque_limits))
    print(f"uniformly scaled hold, panda disturbance at 0 s: {drift:.3f} rad")
    assert drift > 4 * DRIFT_BOUND


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from(["iiwa", "panda"]))
def test_the_hold_torque_is_the_achievable_one_closest_in_the_mass_metric(seed, robot):
    """Within the limits; a hold torque within them is kept; otherwise no feasible torque
    that a uniform scaling, a per-joint clip or a random point of the box gives is closer
    to tau_h in (tau - tau_h)^T M^-1 (tau - tau_h)."""
    sc = build_scenario("saturation", robot)
    model, limits = sc.nominal, sc.torque_limits
    rng = np.random.default_rng(seed)
    lo, hi = model.limits.lower, model.limits.upper
    q = lo + rng.uniform(0.1, 0.9, model.n) * (hi - lo)
    hold = Hold(model, period=DT, torque_limits=limits)
    hold.start(q + rng.normal(0.0, 10.0 ** rng.uniform(-4, -1), model.n))
    v = rng.normal(0.0, 10.0 ** rng.uniform(-3, 0.5), model.n)
    tau = hold.torque(q, v)
    m = model.mass_matrix(q)
    a = hold.kp * (hold.q_hold - q) - hold.kd * v
    tau_h = model.gravity(q) + m @ a
    assert np.all(np.abs(tau) <= limits * (1 + 1e-9))
    if np.all(np.abs(tau_h) <= limits):
        np.testing.assert_allclose(tau, tau_h, rtol=0, atol=1e-9)
        return
    cost = lambda x: float((x - tau_h) @ np.linalg.solve(m, x - tau_h))  # noqa: E731
    g, f = model.gravity(q), m @ a
    others = [g + uniform_scale(g, f, limits) * f, np.clip(tau_h, -limits, limits),
              *rng.uniform(-limits, limits, (20, model.n))]
    feasible = [x for x in others if np.all(np.abs(x) <= limits)]
    assert all(cost(tau) <= cost(x) * (1 + 1e-9) + 1e-12 for x in feasible)


def test_damping_alone_lets_the_payload_fall():
    """The old hold (kp = 0, kd = 20) on the payload: the drift the stiff hold removes."""
    drift, _ = hold_drift("payload", "iiwa", 5.0, Hold(build_scenario("payload").nominal,
                                                         stiffness=0.0, damping=20.0))
    print(f"damping-only hold, iiwa payload: {drift:.3f} rad in {HOLD_SECONDS} s")
    assert drift > 10 * DRIFT_BOUND


@pytest.mark.parametrize("kp, kd, reason", [
    (25000.0, 2000.0, "kd T < 2"), (1e6, 100.0, "kp T < 2 kd"),
    (1.5e6, 1500.0, "kp T^2 + 2 kd T < 4"), (-1.0, 20.0, "must be >= 0"),
    (100.0, 0.0, "> 0"), (np.nan, 20.0, "finite")])
def test_an_unstable_hold_is_refused_with_the_reason(kp, kd, reason):
    with pytest.raises(GainError, match=re.escape(reason)):
        check_hold_gains(kp, kd, DT)
