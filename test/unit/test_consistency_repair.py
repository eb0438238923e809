"""The repair step's scalar path (laws/_consistency.py) against the batched numpy path it
stands in for (the same numbers to the last bit), and the retraction where the box undoes a
repair (`ParameterEstimate._retract`): certified with room, so that no rounding decides a
later step."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from torque_control import design, inertia_param
from torque_control.laws import _consistency, make_law
from torque_control.model import RobotModel


@pytest.fixture(scope="module")
def estimate():
    model = RobotModel.from_urdf("iiwa")
    gains = design.default_gains(model, "adaptive_inverse_dynamics",
                                 design.Uncertainty(payload_mass=(0.0, 3.0)))
    return make_law("adaptive_inverse_dynamics", model, gains).estimate


def positive_definite(matrix) -> bool:
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True


def test_refused_names_the_matrices_cholesky_refuses():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(200, 4, 4))
    A = X @ X.transpose(0, 2, 1) - rng.uniform(0.0, 0.6, (200, 1, 1)) * np.eye(4)
    expected = [k for k in range(200) if not positive_definite(A[k])]
    assert 20 < len(expected) < 180
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a failed factor raises no FP warning either
        assert _consistency.refused(A) == expected
        assert _consistency.refused(np.delete(A, expected, axis=0)) == []


def refusing_steps(est, count: int, seed: int):
    """(previous, pi) pairs like the payload run's: a certified estimate whose last body's
    first moment grows past what its inertia holds; every other one with that inertia's
    moments at its box's upper edge, so the box undoes the repair and the retraction runs."""
    rng = np.random.default_rng(seed)
    last = slice(len(est.pi_0) - 10, len(est.pi_0))
    lower, upper = est.lower[last], est.upper[last]
    cases = []
    for trial in range(50 * count):
        fallback = est.pi_0.copy()
        body = fallback[last]  # (a view)
        if trial % 2:
            body[[4, 6, 9]] = upper[[4, 6, 9]] * (1.0 - 1e-6 * rng.uniform(size=3))
            body[1:4] = rng.uniform(-0.05, 0.05, 3)
        pi = fallback.copy()
        pi[last][1:4] = rng.uniform(lower[1:4], upper[1:4]) if trial % 2 else \
            rng.uniform(-0.04, 0.04, 3)
        if est.certified(fallback) and not est.certified(np.clip(pi, est.lower, est.upper)):
            cases.append((fallback, pi))
            if len(cases) == count:
                return cases
    raise AssertionError(f"only {len(cases)} refusing steps")


def test_the_scalar_repair_is_the_batched_one_to_the_last_bit(estimate, monkeypatch):
    est = estimate
    cases = refusing_steps(est, 300, 17)
    fast, searched = [], 0
    calls = {"retract": 0}
    retract = est._retract

    def counted(bodies, moved):
        retract(bodies, moved)
        calls["retract"] += any(bodies[b].tolist() != body for b, body in moved.items())

    monkeypatch.setattr(est, "_retract", counted)
    for _, pi in cases:
        est.pi_hat[:] = pi
        before, calls["retract"] = est.repairs, 0
        est._project()
        fast.append((est.pi_hat.copy(), est.repairs - before))
        searched += calls["retract"] > 0
    monkeypatch.setattr(est, "_repair_bodies", lambda refused: False)
    for (_, pi), (got, repairs) in zip(cases, fast):
        est.pi_hat[:] = pi
        before = est.repairs
        est._project()  # the general path: make_consistent, box, _retract
        assert est.repairs - before == repairs == 1
        assert np.array_equal(got, est.pi_hat)
        assert est.certified(got)
    assert 50 < searched < 250  # both kinds of step


def test_the_scalar_certificate_is_lapacks_away_from_its_edge(estimate):
    """`held` keeps a body exactly where LAPACK's Cholesky factor of the certificate's
    matrix exists (checked where q(1) is not within 1e-9 of the mass of zero)."""
    est = estimate
    rng = np.random.default_rng(23)
    f, h_c = est.floor[-1], tuple(est._center.bodies[-1, 1:4])
    margin = np.zeros((4, 4))
    margin[1:, 1:] = f * np.eye(3)
    decided = {True: 0, False: 0}
    for fallback, pi in refusing_steps(est, 100, 29):
        for s in rng.uniform(0.0, 1.0, 5):
            body = (fallback + s * (pi - fallback))[-10:]
            if abs(schur_room(body, f)) < 1e-9 * body[0]:
                continue
            kept = _consistency.held(body.tolist(), h_c, f, 1.0 - 1e-6) == body.tolist()
            assert kept == positive_definite(inertia_param.mass_first(body[None])[0] - margin)
            decided[kept] += 1
    assert min(decided.values()) > 100


def test_without_numpys_private_kernels_the_same_numbers(estimate, monkeypatch):
    """numpy.linalg._umath_linalg is private: without it the np.linalg functions (and a
    per-body loop to name the refused bodies) give the same estimate."""
    est = estimate
    cases = refusing_steps(est, 40, 31)
    with_kernels = []
    for _, pi in cases:
        est.pi_hat[:] = pi
        est._project()
        with_kernels.append(est.pi_hat.copy())
    for name in ("_cholesky_kernel", "_eigvalsh_kernel", "_inv_kernel"):
        monkeypatch.setattr(_consistency, name, None)
    for (_, pi), expected in zip(cases, with_kernels):
        est.pi_hat[:] = pi
        est._project()
        assert np.array_equal(est.pi_hat, expected)


def schur_room(body: np.ndarray, floor: float) -> float:
    """m - h^T (Sigma - f 1)^-1 h of one body (> 0 with Sigma - f 1 > 0: certified)."""
    J = inertia_param.pseudo_inertia(body[None])[0]
    W = J[:3, :3] - floor * np.eye(3)
    assert np.linalg.eigvalsh(W)[0] > 0.0
    return float(body[0] - body[1:4] @ np.linalg.solve(W, body[1:4]))


def test_the_retraction_moves_h_back_as_far_as_mass_and_inertia_hold_it(estimate,
                                                                          monkeypatch):
    est = estimate
    h_c = est._center.bodies[-1, 1:4]
    f = est.floor[-1]
    seen = []
    retract = est._retract

    def recorded(bodies, moved):
        retract(bodies, moved)
        seen.extend((np.array(body), bodies[b].copy()) for b, body in moved.items())

    monkeypatch.setattr(est, "_retract", recorded)
    for _, pi in refusing_steps(est, 300, 41):
        est.pi_hat[:] = pi
        est._project()
        got = est.pi_hat
        assert est.certified(got)
        assert ((est.lower <= got) & (got <= est.upper)).all()
    slid = 0
    for before, after in seen:
        if np.array_equal(before, after):
            continue  # certified as the repair and the box left it
        start = after.copy()
        start[1:4] = h_c
        if _consistency.held(before.tolist(), tuple(h_c), f, 0.5) is None:
            continue  # (m, h_c, I) not consistent: the radial way, the next test's
        slid += 1
        np.testing.assert_array_equal(after[[0, *range(4, 10)]], before[[0, *range(4, 10)]])
        s = (after[1:4] - h_c) / (before[1:4] - h_c)  # on the segment from h_c
        np.testing.assert_allclose(s, s[0], rtol=1e-9)
        assert 0.0 < s[0] < 1.0
        assert schur_room(after, f) >= 0.5e-6 * schur_room(start, f)  # the room kept
        further = after.copy()  # and no more than that: 1e-5 further is refused
        further[1:4] = h_c + s[0] * (1.0 + 1e-5) * (before[1:4] - h_c)
        assert schur_room(further, f) < 0.0
    assert slid > 50


def test_where_the_inertia_cannot_hold_the_nominal_h_the_body_goes_back_radially(estimate):
    est = estimate
    center = est._center
    b = len(est.floor) - 1
    c = center.bodies[b]
    c_room = np.linalg.eigvalsh(center.mass_first[b] - est._margin[b])[0]
    rng = np.random.default_rng(53)
    radial = 0
    for _ in range(100):
        body = c.copy()
        body[4:] *= rng.uniform(1e-4, 1e-1)  # an inertia below what h_c needs
        body[1:4] += rng.uniform(-0.02, 0.02, 3)
        if _consistency.held(body.tolist(), tuple(c[1:4]), est.floor[b], 0.5) is not None:
            continue
        radial += 1
        bodies = est.pi_0.reshape(-1, 10).copy()
        est._retract(bodies, {b: body.tolist()})
        got = bodies[b]
        s = (got - c) / np.where(body != c, body - c, 1.0)
        np.testing.assert_allclose(s[body != c], s[body != c][0], rtol=1e-9)
        assert 0.0 < s[body != c][0] < 1.0
        room = np.linalg.eigvalsh(inertia_param.mass_first(got[None])[0] - est._margin[b])[0]
        assert room >= 0.5e-6 * c_room
    assert radial > 50


def test_no_rounding_decides_a_step(estimate):
    """Inputs 1e-14 apart give estimates 1e-9 apart: no step restarts a body or leaves it
    stuck for the sign of a rounding error (before: a body left within 1e-16 of its margin
    by the line search restarted from nominal or not, as a 1e-17 fell)."""
    est = estimate
    rng = np.random.default_rng(43)
    for _, pi in refusing_steps(est, 200, 47):
        est.pi_hat[:] = pi
        est._project()
        first = est.pi_hat.copy()
        est.pi_hat[:] = pi * (1.0 + 1e-14 * rng.uniform(-1.0, 1.0, pi.shape))
        est._project()
        np.testing.assert_allclose(est.pi_hat, first, rtol=1e-9, atol=1e-12)


def test_a_body_pushed_against_the_box_slides_without_jumps(estimate):
    """The payload run's situation step by step: each step the last body's first moment
    grows outward while its inertia is at the box's edge. Every step's estimate is certified
    (before, a line search left it within rounding of the margin, then refused), the body
    keeps moving (it neither restarts from nominal nor stays stuck), and no step moves it by
    more than a tenth of its distance to the nominal (retracted radially, the whole body
    went back 40 % of the way every ~27 steps)."""
    est = estimate
    last = slice(len(est.pi_0) - 10, len(est.pi_0))
    pi = est.pi_0.copy()
    pi[last][[4, 6, 9]] = est.upper[last][[4, 6, 9]]
    est.pi_hat[:] = pi
    est._project()
    push = np.zeros_like(pi)
    push[last][1:4] = 2e-3 * (est.upper[last][1:4] - est.lower[last][1:4]) * np.array(
        [0.3, -0.5, 1.0])
    c = est._center.bodies.reshape(-1)
    repairs, worst = est.repairs, 0.0
    for _ in range(300):
        before = est.pi_hat.copy()
        est.pi_hat += push
        est._project()
        assert est.certified(est.pi_hat)
        worst = max(worst, np.abs(est.pi_hat - before).max() / np.abs(before - c).max())
    assert est.repairs - repairs >= 100  # the box did undo the repairs
    assert worst < 0.1
    assert (est.pi_hat - pi)[last][3] > 0.1 * 300 * push[last][3]  # not stuck


@st.composite
def bodies_and_moments(draw):
    """A rigid body (mass, centre of mass, principal moments obeying the triangle inequality,
    any orientation) as (m, h, I about the frame origin), another first moment h0 and a
    scale of the inertia: the bodies `held` meets, on an arm of any size."""
    m = draw(st.floats(0.05, 20.0))
    c = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3)))
    a, b = draw(st.floats(1e-4, 1.0)), draw(st.floats(1e-4, 1.0))
    moments = np.array([a, b, draw(st.floats(abs(a - b) + 1e-6, a + b))]) * m * 0.01
    angles = draw(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3))
    R = Rotation.from_euler("xyz", angles).as_matrix()
    inertia = R @ np.diag(moments) @ R.T + m * (c @ c * np.eye(3) - np.outer(c, c))
    inertia *= draw(st.floats(0.3, 3.0))  # an inertia the box let rise or fall
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = inertia
    body = np.array([m, *(m * c), ixx, ixy, iyy, ixz, iyz, izz])
    h0 = m * np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3)))
    return body, tuple(h0.tolist())


@settings(max_examples=300, deadline=None)
@given(case=bodies_and_moments())
def test_held_keeps_certified_bodies_and_retracts_the_others_with_room(case):
    body, h0 = case
    floor = 1e-6 * float(np.trace(inertia_param.pseudo_inertia(body[None])[0, :3, :3]))
    got = _consistency.held(body.tolist(), h0, floor, 1.0 - 1e-6)
    start = body.copy()
    start[1:4] = h0
    W = inertia_param.pseudo_inertia(body[None])[0, :3, :3] - floor * np.eye(3)
    if np.linalg.eigvalsh(W)[0] <= 0.0 or schur_room(start, floor) <= 0.0:
        if got is not None:  # (m, h0, I) not consistent: only a certified body comes back
            assert got == body.tolist() and schur_room(body, floor) > -1e-12 * body[0]
        return
    assert got is not None
    got = np.array(got)
    np.testing.assert_array_equal(got[[0, *range(4, 10)]], body[[0, *range(4, 10)]])
    if np.array_equal(got, body):
        assert schur_room(body, floor) > -1e-12 * body[0]  # certified (to rounding)
        return
    s = (got[1:4] - start[1:4]) @ (body[1:4] - start[1:4]) / np.sum(
        (body[1:4] - start[1:4]) ** 2)
    np.testing.assert_allclose(got[1:4], start[1:4] + s * (body[1:4] - start[1:4]),
                               rtol=1e-9, atol=1e-12)
    assert 0.0 <= s < 1.0
    assert schur_room(got, floor) >= 0.5e-6 * schur_room(start, floor)


def test_a_body_that_is_not_finite_is_retracted_to_its_nominal_value(estimate):
    est = estimate
    b = len(est.floor) - 1
    for bad in (np.nan, np.inf, -np.inf):
        bodies = est.pi_0.reshape(-1, 10).copy()
        bodies[b, 5] = bad
        est._retract(bodies, {b: bodies[b].tolist()})
        assert np.isfinite(bodies).all()
        np.testing.assert_allclose(bodies[b], est._center.bodies[b], rtol=1e-12)
        assert est.certified(bodies.reshape(-1))
