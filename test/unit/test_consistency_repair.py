"""The repair step's scalar path (laws/_consistency.py) against the batched numpy path it
stands in for: the same numbers to the last bit, since a run depends on every rounding where
a line search leaves a body at the margin (`ParameterEstimate`)."""

import warnings

import numpy as np
import pytest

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
    """(fallback, pi) pairs like the payload run's: a certified estimate whose last body's
    first moment grows past what its inertia holds; every other one with that inertia's
    moments at its box's upper edge, so the box undoes the repair and the line search runs."""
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
    calls = {"towards": 0}
    towards = est._towards

    def counted(*args):
        calls["towards"] += 1
        return towards(*args)

    monkeypatch.setattr(est, "_towards", counted)
    for fallback, pi in cases:
        est.pi_hat[:] = pi
        before, calls["towards"] = est.repairs, 0
        est._project(fallback)
        fast.append((est.pi_hat.copy(), est.repairs - before))
        searched += calls["towards"] > 0
    monkeypatch.setattr(est, "_repair_bodies", lambda refused, fallback: False)
    for (fallback, pi), (got, repairs) in zip(cases, fast):
        est.pi_hat[:] = pi
        before = est.repairs
        est._project(fallback)  # the general path: make_consistent, box, _towards
        assert est.repairs - before == repairs == 1
        assert np.array_equal(got, est.pi_hat)
        assert est.certified(got)
    assert 50 < searched < 250  # both kinds of step


def test_the_scalar_certificate_is_lapacks_where_it_decides(estimate):
    est = estimate
    rng = np.random.default_rng(23)
    decided = 0
    for fallback, pi in refusing_steps(est, 100, 29):
        for s in rng.uniform(0.0, 1.0, 5):
            body = (fallback + s * (pi - fallback))[-10:]
            verdict = _consistency.certified(body.tolist(), est.floor[-1])
            if verdict is not None:
                decided += 1
                margin = np.zeros((4, 4))
                margin[1:, 1:] = est.floor[-1] * np.eye(3)
                assert verdict == positive_definite(
                    inertia_param.mass_first(body[None])[0] - margin)
    assert decided > 450


def test_without_numpys_private_kernels_the_same_numbers(estimate, monkeypatch):
    """numpy.linalg._umath_linalg is private: without it the np.linalg functions (and a
    per-body loop to name the refused bodies) give the same estimate."""
    est = estimate
    cases = refusing_steps(est, 40, 31)
    with_kernels = []
    for fallback, pi in cases:
        est.pi_hat[:] = pi
        est._project(fallback)
        with_kernels.append(est.pi_hat.copy())
    for name in ("_cholesky_kernel", "_eigvalsh_kernel", "_inv_kernel"):
        monkeypatch.setattr(_consistency, name, None)
    for (fallback, pi), expected in zip(cases, with_kernels):
        est.pi_hat[:] = pi
        est._project(fallback)
        assert np.array_equal(est.pi_hat, expected)
