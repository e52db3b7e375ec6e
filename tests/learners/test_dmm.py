"""Donut density: gradient, validity conditions, ascent to the analytic ring."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import approx_fprime

from ringrail.learners.dmm import (
    DonutMixture,
    DonutMixtureModel,
    default_gamma,
    donut_validity,
    escape_directions,
    ring_radius,
    spread,
)


def _mixture(rng, Q=3, K=3, eps=0.8):
    means = rng.normal(size=(K, Q))
    covs = []
    for _ in range(K):
        A = rng.normal(size=(Q, Q))
        covs.append(A @ A.T + 0.3 * np.eye(Q))
    w = rng.dirichlet(np.ones(K))
    ra, rb = spread(eps, 1.0, 0.5), spread(eps, 1.0, 1.0)
    return DonutMixture(w, means, np.array(covs), ra, rb, default_gamma(2.0, Q))


def test_donut_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    dm = _mixture(rng)
    for x in rng.normal(size=(5, 3)) * 1.5:
        g = dm.grad(x[None])[0]
        fd = approx_fprime(x, lambda z: dm.pdf(z[None])[0], 1e-7)
        np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-9)
        gl = dm.grad_logpdf(x[None])[0]
        fdl = approx_fprime(x, lambda z: dm.logpdf(z[None])[0], 1e-7)
        np.testing.assert_allclose(gl, fdl, rtol=1e-4, atol=1e-7)


def test_corrected_gradient_formula_single_donut():
    # grad D = S^-1 (x - mu) [(g - 1) rb^2 N_b - g ra^2 N_a]
    # (the corrected eq. 9: signs and r^2 factors, see docs/learners.md).
    from scipy.stats import multivariate_normal as mvn

    S = np.array([[0.5, 0.1], [0.1, 0.3]])
    mu = np.array([0.2, -0.1])
    ra, rb, g = 0.8, 1.0, 2.5  # rho^2 = 1.56 <= g / (g - 1) = 1.67: valid
    dm = DonutMixture(np.ones(1), mu[None], S[None], ra, rb, g)
    x = np.array([0.9, 0.4])
    na = mvn(mu, S / ra**2).pdf(x)
    nb = mvn(mu, S / rb**2).pdf(x)
    expected = np.linalg.solve(S, x - mu) * ((g - 1) * rb**2 * nb - g * ra**2 * na)
    np.testing.assert_allclose(dm.grad(x[None])[0], expected, rtol=1e-10)
    np.testing.assert_allclose(dm.pdf(x[None])[0], g * na - (g - 1) * nb, rtol=1e-10)
    assert np.allclose(dm.grad(mu[None]), 0.0)  # the centre is a stationary point


@pytest.mark.parametrize("Q", [1, 2, 6])
def test_gradient_ascent_reaches_the_analytic_ring(Q):
    g = default_gamma(2.0, Q)
    ra, rb = 0.5, 1.0
    m_star = ring_radius(ra, rb, g, Q)
    assert m_star == pytest.approx(np.sqrt(3 * np.log(2) / 0.75))  # closed form at eps = 1
    S = np.diag(np.linspace(0.5, 2.0, Q))
    dm = DonutMixture(np.ones(1), np.zeros((1, Q)), S[None], ra, rb, g)
    x0 = np.random.default_rng(Q).normal(size=(6, Q)) * 0.1
    x, _ = dm.ascend(x0, metric=S, tol=1e-10, ftol=1e-14, max_iter=2000)
    maha = np.sqrt(np.einsum("ni,ij,nj->n", x, np.linalg.inv(S), x))
    np.testing.assert_allclose(maha, m_star, rtol=1e-4)


def test_validity_conditions():
    # Non-negative iff rho^Q <= gamma / (gamma - 1); a ring iff rho^(Q+2) > gamma / (gamma - 1).
    v = donut_validity(0.5, 1.0, default_gamma(2.0, 3), 3)
    assert v["non_negative"] and v["ring"] and v["radius"] > 0
    assert not donut_validity(0.5, 1.0, 3.0, 3)["non_negative"]  # 2^3 > 1.5
    assert not donut_validity(0.95, 1.0, 2.0, 1)["ring"]  # rho^3 = 1.17 < 2: a single peak
    with pytest.raises(ValueError, match="negative"):
        DonutMixture(np.ones(1), np.zeros((1, 3)), np.eye(3)[None], 0.5, 1.0, 3.0)
    # Numerically: the valid donut is >= 0 on a grid through its centre.
    dm = DonutMixture(
        np.ones(1), np.zeros((1, 2)), np.eye(2)[None], 0.5, 1.0, default_gamma(2.0, 2)
    )
    grid = np.stack(np.meshgrid(np.linspace(-4, 4, 41), np.linspace(-4, 4, 41)), -1).reshape(-1, 2)
    assert dm.pdf(grid).min() >= 0


def test_epsilon_zero_is_the_gaussian():
    from scipy.stats import multivariate_normal as mvn

    S = np.array([[1.0, 0.3], [0.3, 0.5]])
    dm = DonutMixture(
        np.ones(1), np.zeros((1, 2)), S[None], spread(0.0, 1.0, 0.5), spread(0.0, 1.0, 1.0), 1.9
    )
    x = np.random.default_rng(0).normal(size=(10, 2))
    np.testing.assert_allclose(dm.pdf(x), mvn(np.zeros(2), S).pdf(x), rtol=1e-10)


def test_mode_trajectory_moves_away_from_failures():
    # 1-D: failed demos bulge upwards at t ~ 0.5; the donut mode must go below their mean.
    rng = np.random.default_rng(0)
    T, N = 80, 4
    t = np.linspace(0, 1, T)
    bump = np.exp(-0.5 * ((t - 0.5) / 0.08) ** 2)
    Z = np.stack([np.sin(2 * np.pi * t) + bump * (0.8 + 0.1 * k) for k in range(N)])[:, :, None]
    Z = Z + 0.05 * rng.normal(size=Z.shape)
    labels = np.broadcast_to(bump > 0.5, (N, T)).copy()
    model = DonutMixtureModel(epsilon=1.0, max_components=6).fit(np.tile(t, N), Z.reshape(-1, 1))
    v = escape_directions(Z, labels, model.time_window)
    assert np.all(v[labels[0], 0] < 0)  # from the failures towards the non-failed data
    m_f = model.mode_trajectory(t, v, rng=np.random.default_rng(1))
    mean = model.gmr_.predict(t)
    assert np.all(m_f[labels[0], 0] < mean[labels[0], 0])
