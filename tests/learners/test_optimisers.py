"""Analytic gradients of the trajectory optimisers against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import check_grad

from ringrail.learners.objective import BandedQuadratic
from ringrail.learners.proposed import ProposedObjective, _near_in_time
from ringrail.learners.tlfsd import TLFSDObjective


def _proposed_objective(mode, rng, T=30, Q=3, transport=False):
    t = np.linspace(0, 1, T)
    m_s = rng.normal(size=(T, Q))
    m_f = rng.normal(size=(T, Q))
    f_t = rng.random(40)
    failures = rng.normal(size=(40, Q))
    near = _near_in_time(f_t, t, 0.1, 8) if mode == "hinge" else None
    lag = points = None
    if transport:  # the learner's lag and transported failure points (one per pair)
        safe = np.minimum(near, len(f_t) - 1)
        lag = (t[:, None] - f_t[safe]) / 0.1
        points = failures[safe] + 0.3 * rng.normal(size=safe.shape + (Q,))
    return ProposedObjective(
        T, [(1.0, m_s), (0.3, m_f)], 50.0, 1.5, mode, failures, near, 1e-5, 1e-2,
        rng.normal(size=(T - 1, Q)) * 0.1, (rng.random(T - 1) > 0.2).astype(float),
        near_lag=lag, near_points=points,
    )


@pytest.mark.parametrize("mode, transport", [("hinge", False), ("hinge", True), ("paper", False)])
def test_proposed_gradient_matches_finite_differences(mode, transport):
    rng = np.random.default_rng(0)
    obj = _proposed_objective(mode, rng, transport=transport)
    T, Q = 30, 3
    f = lambda x: obj.value_and_grad(x.reshape(T, Q))[0]  # noqa: E731
    g = lambda x: obj.value_and_grad(x.reshape(T, Q))[1].ravel()  # noqa: E731
    for _ in range(4):
        x = rng.normal(size=T * Q)
        err = check_grad(f, g, x, epsilon=1e-6)
        assert err < 1e-5 * max(1.0, np.linalg.norm(g(x)))
    # The hinge is active at these points (otherwise the test would prove little).
    assert obj.terms(rng.normal(size=(T, Q)))["avoid"] > 0


def test_proposed_terms_sum_to_value():
    rng = np.random.default_rng(1)
    obj = _proposed_objective("hinge", rng)
    X = rng.normal(size=(30, 3))
    assert sum(obj.terms(X).values()) == pytest.approx(obj.value_and_grad(X)[0], rel=1e-12)


def test_quadratic_start_is_the_exact_minimiser_without_avoidance():
    rng = np.random.default_rng(2)
    obj = _proposed_objective("hinge", rng)
    obj.use_avoid = False
    X = obj.quadratic().solve(obj.quadratic_rhs())
    assert np.abs(obj.value_and_grad(X)[1]).max() < 1e-10


def test_tlfsd_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    T, Q = 25, 2

    def spd():
        A = rng.normal(size=(T, Q, Q))
        return np.einsum("tij,tkj->tik", A, A) + 0.5 * np.eye(Q)

    obj = TLFSDObjective(
        rng.normal(size=(T, Q)), spd(), rng.normal(size=(T, Q)), spd(), rng.random(T) * 0.3,
        1.0, 1e-2, rng.normal(size=Q), rng.normal(size=Q),
    )
    f = lambda x: obj.value_and_grad(x)[0]  # noqa: E731
    g = lambda x: obj.value_and_grad(x)[1]  # noqa: E731
    for _ in range(4):
        x = rng.normal(size=(T - 2) * Q)
        assert check_grad(f, g, x, epsilon=1e-6) < 1e-5 * max(1.0, np.linalg.norm(g(x)))


def test_banded_quadratic_matches_dense():
    rng = np.random.default_rng(4)
    T = 12
    w = rng.random(T - 1)
    bq = BandedQuadratic(T, 0.7, 2.0, w, 3.0)
    eye = np.eye(T)
    D1, D2 = np.diff(eye, axis=0), np.diff(eye, 2, axis=0)
    A = 0.7 * eye + 2.0 * D1.T @ np.diag(w) @ D1 + 3.0 * D2.T @ D2
    X = rng.normal(size=(T, 2))
    np.testing.assert_allclose(bq.matvec(X), A @ X, atol=1e-12)
    np.testing.assert_allclose(bq.solve(X), np.linalg.solve(A, X), atol=1e-10)
    L = np.linalg.cholesky(A)
    np.testing.assert_allclose(bq.to_u(X), L.T @ X, atol=1e-12)
    np.testing.assert_allclose(bq.to_x(bq.to_u(X)), X, atol=1e-10)
    np.testing.assert_allclose(bq.grad_to_u(X), np.linalg.solve(L, X), atol=1e-10)


def test_near_in_time_window_and_thinning():
    f_t = np.linspace(0, 1, 101)
    near = _near_in_time(f_t, np.array([0.5, 2.0]), 0.1, 5)
    got = f_t[near[0]]
    assert np.all(np.abs(got - 0.5) <= 0.1 + 1e-12) and len(set(near[0])) == 5
    assert np.ptp(got) > 0.1  # spread over the window, not the 5 nearest
    assert np.all(near[1] == len(f_t))  # nothing within the window: padding
