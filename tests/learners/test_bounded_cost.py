"""Inputs that used to cost minutes or gigabytes are bounded or refused early."""

from __future__ import annotations

import numpy as np
import pytest

from ringrail.errors import InvalidParameterError
from ringrail.learners import make_learner, preprocess

from ._data import wave_demos


@pytest.mark.parametrize("name", ["gmm", "tlfsd", "proposed"])
def test_huge_n_samples_is_refused_before_any_work(name):
    X, L = wave_demos(np.random.default_rng(0))
    with pytest.raises(InvalidParameterError, match=r"n_samples.*10000"):
        make_learner(name, n_samples=10**6).fit(X, L)
    # The cap itself is accepted (the grid is the cost driver, not the demos' length).
    assert make_learner("gmm", n_samples=preprocess.MAX_SAMPLES, n_components=4).fit(
        X, L
    ).t_.shape == (10_000,)


def test_long_demos_get_a_capped_grid():
    t = np.linspace(0, 1, 12_000)
    X = [np.c_[np.sin(3 * t), np.cos(2 * t)] + 0.01 * k for k in range(2)]
    learner = make_learner("gmm", n_components=6, align="linear").fit(X)
    assert learner.t_.shape == (preprocess.MAX_SAMPLES,)


@pytest.mark.parametrize("name", ["gmm", "tlfsd", "proposed"])
def test_complex_data_is_refused(name):
    X, L = wave_demos(np.random.default_rng(1))
    X[1] = X[1] + 1e-3j
    with pytest.raises(InvalidParameterError, match=r"X\[1\] must be real"):
        make_learner(name).fit(X, L)


def test_absurd_n_components_is_refused_with_the_limit():
    X, L = wave_demos(np.random.default_rng(2))
    with pytest.raises(
        InvalidParameterError, match=r"n_components=1000000 .*choose n_components <= \d+"
    ):
        make_learner("gmm", n_components=10**6).fit(X, L)


@pytest.mark.parametrize("band", [0.0, -0.1, 1.5, "wide", True])
def test_bad_dtw_band(band):
    X, L = wave_demos(np.random.default_rng(3))
    with pytest.raises(InvalidParameterError, match="dtw_band"):
        make_learner("gmm", dtw_band=band).fit(X, L)


def test_exact_dtw_is_an_option_and_agrees_on_mild_warps():
    X, L = wave_demos(np.random.default_rng(4))
    a = make_learner("gmm", random_state=0, n_components=6).fit(X, L)
    b = make_learner("gmm", random_state=0, n_components=6, dtw_band=None).fit(X, L)
    np.testing.assert_allclose(a.aligned_, b.aligned_)
