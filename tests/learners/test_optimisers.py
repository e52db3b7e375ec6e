"""Analytic gradients of the trajectory optimisers against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import check_grad

from ringrail.learners.failures import HingeAvoid, PaperAvoid, SideAvoid, near_in_time
from ringrail.learners.objective import BandedQuadratic
from ringrail.learners.proposed import ObjectiveData, ProposedObjective
from ringrail.learners.tlfsd import TLFSDObjective


def _avoid_term(mode, rng, T, Q, F=40, k=8):
    t = np.linspace(0, 1, T)
    f_t = rng.random(F)
    failures = rng.normal(size=(F, Q))
    if mode == "paper":
        return PaperAvoid(failures, 1.5, 50.0 / (T * F))
    near = near_in_time(f_t, t, 0.1, k)
    safe = np.minimum(near, F - 1)
    weights = 50.0 / T * (near < F) / k
    points = failures[safe] + 0.3 * rng.normal(size=safe.shape + (Q,))
    if mode == "hinge":
        return HingeAvoid(points, (t[:, None] - f_t[safe]) / 0.1, weights, 1.5)
    normals = rng.normal(size=safe.shape + (Q,))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return SideAvoid(points, normals, weights, 0.7)


def _proposed_objective(mode, rng, T=30, Q=3):
    data = ObjectiveData(
        targets=[(1.0, rng.normal(size=(T, Q))), (0.3, rng.normal(size=(T, Q)))],
        alpha4=1e-5,
        alpha5=1e-2,
        ref_diff=rng.normal(size=(T - 1, Q)) * 0.1,
        diff_weight=(rng.random(T - 1) > 0.2).astype(float),
        avoid=None if mode is None else _avoid_term(mode, rng, T, Q),
    )
    return ProposedObjective(data)


def _check_gradient(value_and_grad, shape, rng, n=4):
    f = lambda x: value_and_grad(x.reshape(shape))[0]  # noqa: E731
    g = lambda x: np.ravel(value_and_grad(x.reshape(shape))[1])  # noqa: E731
    for _ in range(n):
        x = rng.normal(size=int(np.prod(shape)))
        assert check_grad(f, g, x, epsilon=1e-6) < 1e-5 * max(1.0, np.linalg.norm(g(x)))


@pytest.mark.parametrize("mode", ["side", "hinge", "paper"])
def test_avoid_terms_gradients_match_finite_differences(mode):
    rng = np.random.default_rng(0)
    term = _avoid_term(mode, rng, 30, 3)
    _check_gradient(term.value_and_grad, (30, 3), rng)
    # The term is active at these points (otherwise the test would prove little).
    assert term.value_and_grad(rng.normal(size=(30, 3)))[0] > 0


@pytest.mark.parametrize("mode", ["side", "hinge", "paper", None])
def test_proposed_gradient_matches_finite_differences(mode):
    rng = np.random.default_rng(1)
    obj = _proposed_objective(mode, rng)
    _check_gradient(obj.value_and_grad, (30, 3), rng)


def test_side_term_is_one_sided_and_exact():
    # One failure at the origin with danger direction +x and margin 0.5: the half-space
    # x <= -0.5 is free; beyond it the cost is w (x + 0.5)^2, whatever y is.
    term = SideAvoid(np.zeros((1, 1, 2)), np.array([[[1.0, 0.0]]]), np.ones((1, 1)), 0.5)
    for x, y in ((-0.6, 0.0), (-3.0, 5.0), (-0.5, -2.0)):
        J, G = term.value_and_grad(np.array([[x, y]]))
        assert J == 0.0 and not G.any()
    J, G = term.value_and_grad(np.array([[0.25, 7.0]]))
    assert pytest.approx(0.75**2) == J and pytest.approx(np.array([[1.5, 0.0]])) == G


def test_proposed_terms_sum_to_value():
    rng = np.random.default_rng(1)
    obj = _proposed_objective("side", rng)
    X = rng.normal(size=(30, 3))
    assert sum(obj.terms(X).values()) == pytest.approx(obj.value_and_grad(X)[0], rel=1e-12)


def test_quadratic_start_is_the_exact_minimiser_without_avoidance():
    rng = np.random.default_rng(2)
    obj = _proposed_objective(None, rng)
    X = obj.quadratic().solve(obj.quadratic_rhs())
    assert np.abs(obj.value_and_grad(X)[1]).max() < 1e-10


def test_tlfsd_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    T, Q = 25, 2

    def spd():
        A = rng.normal(size=(T, Q, Q))
        return np.einsum("tij,tkj->tik", A, A) + 0.5 * np.eye(Q)

    obj = TLFSDObjective(
        rng.normal(size=(T, Q)),
        spd(),
        rng.normal(size=(T, Q)),
        spd(),
        rng.random(T) * 0.3,
        1.0,
        1e-2,
        rng.normal(size=Q),
        rng.normal(size=Q),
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
    near = near_in_time(f_t, np.array([0.5, 2.0]), 0.1, 5)
    got = f_t[near[0]]
    assert np.all(np.abs(got - 0.5) <= 0.1 + 1e-12) and len(set(near[0])) == 5
    assert np.ptp(got) > 0.1  # spread over the window, not the 5 nearest
    assert np.all(near[1] == len(f_t))  # nothing within the window: padding
