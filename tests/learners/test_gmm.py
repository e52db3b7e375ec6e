"""GMM/GMR against analytic answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from ringrail.learners import make_learner
from ringrail.learners.gmm import GMR, fit_time_gmm


def test_gmr_single_gaussian_is_the_analytic_conditional():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    cov = A @ A.T + 0.5 * np.eye(3)
    mean = np.array([0.4, -1.0, 2.0])
    gmr = GMR(np.ones(1), mean[None], cov[None], n_in=1)
    t = np.linspace(-1, 2, 9)
    m, c = gmr.predict(t, return_cov=True)
    expected_m = mean[1:] + np.outer(t - mean[0], cov[1:, 0] / cov[0, 0])
    expected_c = cov[1:, 1:] - np.outer(cov[1:, 0], cov[0, 1:]) / cov[0, 0]
    np.testing.assert_allclose(m, expected_m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c, np.broadcast_to(expected_c, c.shape), rtol=1e-12, atol=1e-12)


def test_gmr_uses_responsibilities_and_spread_of_means():
    # Two components at t = 0 and t = 1 with different x means and no t-x correlation.
    means = np.array([[0.0, -1.0], [1.0, 3.0]])
    covs = np.array([np.diag([0.04, 0.01]), np.diag([0.09, 0.04])])
    w = np.array([0.3, 0.7])
    gmr = GMR(w, means, covs)
    t = np.array([0.2, 0.5, 0.9])
    m, c = gmr.predict(t, return_cov=True)
    p = w * np.stack([norm.pdf(t, 0.0, 0.2), norm.pdf(t, 1.0, 0.3)], axis=1)
    h = p / p.sum(axis=1, keepdims=True)
    mu = h @ means[:, 1]
    var = h @ covs[:, 1, 1] + h @ means[:, 1] ** 2 - mu**2
    np.testing.assert_allclose(m[:, 0], mu, rtol=1e-12)
    np.testing.assert_allclose(c[:, 0, 0], var, rtol=1e-12)
    # The study's printed formula (weights pi_k) would give a constant mean: not this.
    assert np.ptp(m[:, 0]) > 1.0


def test_gmr_is_stable_far_from_the_data():
    gmr = GMR(
        np.array([0.5, 0.5]), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([np.eye(2) * 1e-4] * 2)
    )
    m = gmr.predict(np.array([-50.0, 60.0]))
    assert np.all(np.isfinite(m))


def test_bic_prefers_few_components_for_a_line_and_more_for_a_wave():
    rng = np.random.default_rng(1)
    t = np.tile(np.linspace(0, 1, 200), 3)
    line = (2 * t - 1)[:, None] + 0.02 * rng.normal(size=(600, 1))
    wave = np.sin(4 * np.pi * t)[:, None] + 0.02 * rng.normal(size=(600, 1))
    gauss = rng.normal(size=(600, 2))
    _, info_gauss = fit_time_gmm(gauss[:, 0], gauss[:, 1:], max_components=8)
    _, info_line = fit_time_gmm(t, line, max_components=8)
    _, info_wave = fit_time_gmm(t, wave, max_components=8)
    assert info_gauss["n_components"] == 1
    # A uniform time axis itself takes a few Gaussians; a wave takes many more.
    assert info_line["n_components"] <= 3
    assert info_wave["n_components"] >= 6
    gm, info = fit_time_gmm(t, wave, n_components=3)
    assert info["n_components"] == 3 and gm.n_components == 3


def test_gmm_learner_conditional_mean_tracks_the_data():
    from ringrail.learners import make_learner

    rng = np.random.default_rng(2)
    s = np.linspace(0, 1, 150)
    X = [np.sin(2 * np.pi * s)[:, None] + 0.01 * rng.normal(size=(150, 1)) for _ in range(4)]
    learner = make_learner("gmm", random_state=0, align="linear").fit(X)
    Y = learner.reproduce(150)
    assert np.sqrt(np.mean((Y[:, 0] - np.sin(2 * np.pi * s)) ** 2)) < 0.05
    mean, cov = learner.predict_distribution(150)
    np.testing.assert_allclose(mean, Y)
    # The gmm learner chooses K by held-out reproduction error; the mixtures inside
    # tlfsd and proposed keep BIC.
    assert learner.selection_ == "reproduction"
    assert learner.bic_[learner.n_components_] == min(learner.bic_.values())
    for other in ("tlfsd", "proposed"):
        assert make_learner(other).gmm_settings().selection == "bic"
    assert cov.shape == (150, 1, 1) and np.all(cov > 0)
    with pytest.raises(ValueError, match="max_components"):
        make_learner("gmm", max_components=0).fit(X)
    with pytest.raises(ValueError, match="reg_covar"):
        make_learner("gmm", reg_covar=-1.0).fit(X)


def test_identical_gmm_fits_are_made_once(monkeypatch):
    # tlfsd's success mixture is proposed's prior and both fit the same failure mixture:
    # fitted one after the other on the same demos, the second makes no EM fit at all.
    from ringrail.learners import gmm as gmm_module

    from ._data import wave_demos

    X, L = wave_demos(np.random.default_rng(7))
    gmm_module._FIT_CACHE.clear()
    calls = []
    real = gmm_module.fit_time_gmm

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(gmm_module, "fit_time_gmm", counting)
    make_learner("proposed", random_state=0).fit(X, L)
    assert len(calls) == 2  # successes, failures
    cached = make_learner("tlfsd", random_state=1).fit(X, L)
    assert len(calls) == 2
    gmm_module._FIT_CACHE.clear()
    fresh = make_learner("tlfsd", random_state=1).fit(X, L)
    assert len(calls) == 4
    np.testing.assert_array_equal(cached.trajectory_, fresh.trajectory_)
    # Other settings are another fit.
    make_learner("tlfsd", random_state=1, n_components=3).fit(X, L)
    assert len(calls) == 6


def _winding_demos(seed: int, n_demos: int = 5, n_steps: int = 50):
    """One and a half turns of a circle, each demo offset by its own smooth drift (correlated over
    time, as an operator's deviation is), plus a little white noise."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, n_steps)
    phase = 3 * np.pi * s
    demos = []
    for _ in range(n_demos):
        drift = 0.2 * rng.normal(size=(1, 2)) * np.sin(np.pi * s)[:, None]
        noise = 0.002 * rng.normal(size=(n_steps, 2))
        demos.append(np.column_stack([np.cos(phase), np.sin(phase)]) + drift + noise)
    t = np.tile(s, n_demos)
    groups = np.repeat(np.arange(n_demos), n_steps)
    return t, np.concatenate(demos), groups


def test_reproduction_selection_is_deterministic_and_fits_a_winding_path_finer_than_bic():
    t, Z, groups = _winding_demos(0)
    kw = dict(max_components=16, groups=groups)
    _, bic = fit_time_gmm(t, Z, selection="bic", **kw)
    gm, rep = fit_time_gmm(t, Z, selection="reproduction", **kw)
    gm2, rep2 = fit_time_gmm(t, Z, selection="reproduction", seed=5, **kw)
    assert rep["selection"] == "reproduction" and bic["selection"] == "bic"
    # BIC weighs the demos' smooth drift as evidence against more components.
    assert rep["n_components"] > bic["n_components"]
    assert rep2["n_components"] == rep["n_components"] and rep2["bic"] == rep["bic"]
    np.testing.assert_array_equal(gm.means_, gm2.means_)
    # The held-out reproduction error falls as the bends get their components.
    assert rep["bic"][rep["n_components"]] < rep["bic"][bic["n_components"]]
    # Finer K follows the demos' mean more closely.
    mean = Z.reshape(5, -1, 2).mean(axis=0)
    s = t[:50]
    fine = np.abs(GMR.from_mixture(gm).predict(s) - mean).max()
    coarse_gm, _ = fit_time_gmm(t, Z, n_components=bic["n_components"])
    coarse = np.abs(GMR.from_mixture(coarse_gm).predict(s) - mean).max()
    assert fine < coarse


def test_held_out_selections_fall_back_to_bic_with_one_demo_and_refuse_bad_arguments():
    t, Z, groups = _winding_demos(1, n_demos=1)
    _, info = fit_time_gmm(t, Z, selection="reproduction", groups=groups, max_components=8)
    assert info["selection"] == "bic"
    with pytest.raises(ValueError, match="selection must be one of"):
        fit_time_gmm(t, Z, selection="aic")
    with pytest.raises(ValueError, match=r"groups must have shape \(50,\)"):
        fit_time_gmm(t, Z, selection="reproduction", groups=groups[:-1])
    X = [Z[:, :1]]
    with pytest.raises(ValueError, match="selection"):
        make_learner("gmm", selection="cv").fit(X)
    with pytest.raises(ValueError, match="selection"):
        make_learner("gmm", selection=None).fit(X)
