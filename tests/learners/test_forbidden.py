"""Failed demos bend into a forbidden region: the proposed method stays out of it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from ringrail.learners import make_learner
from ringrail.learners.failures import (
    FailureSamples,
    _across_motion,
    _motion,
    _stretch_means,
    danger_directions,
)


def _half_circle_set(rng, n_succ, n_fail, centres=None, T=120, amp=0.8, noise=0.01):
    """Demos along the unit half circle; failed ones bulge outwards radially.

    A step is labelled failed where the bulge exceeds 0.25, so the forbidden region is
    radius > 1.25 near the bulge's time.
    """
    X, L = [], []
    for i in range(n_succ + n_fail):
        s = np.linspace(0.0, 1.0, T)
        y = np.stack([np.cos(np.pi * s), np.sin(np.pi * s)], axis=1) + noise * rng.standard_normal(
            (T, 2)
        )
        lab = np.zeros(T, dtype=bool)
        if i >= n_succ:
            c = 0.5 if centres is None else centres[i - n_succ]
            bump = amp * np.exp(-0.5 * ((s - c) / 0.05) ** 2)
            y = y * (1.0 + bump[:, None])
            lab = bump > 0.25
        X.append(y)
        L.append(lab)
    return X, L


def _max_radius(Y):
    return float(np.linalg.norm(Y, axis=1).max())


def test_proposed_stays_out_where_gmm_enters():
    X, L = _half_circle_set(np.random.default_rng(0), n_succ=2, n_fail=4)
    gmm = make_learner("gmm", random_state=0).fit(X, L).reproduce(200)
    prop = make_learner("proposed", random_state=0).fit(X, L).reproduce(200)
    assert _max_radius(gmm) > 1.25  # the baseline follows the failures into the region
    assert _max_radius(prop) < 1.25
    # ...while still doing the task: close to the unit half circle.
    assert np.abs(np.linalg.norm(prop, axis=1) - 1.0).max() < 0.1


def test_all_failed_set_uses_the_non_failed_segments():
    # Every demo fails, at different times: the prior is built from the steps that did
    # not fail, and the result avoids every failure.
    X, L = _half_circle_set(
        np.random.default_rng(1), n_succ=0, n_fail=4, centres=[0.3, 0.45, 0.6, 0.75]
    )
    gmm = make_learner("gmm", random_state=0).fit(X, L).reproduce(200)
    learner = make_learner("proposed", random_state=0).fit(X, L)
    prop = learner.reproduce(200)
    assert learner.m_f_ is not None and learner.success_gmr_ is not None
    assert _max_radius(gmm) > 1.25
    assert _max_radius(prop) < 1.25
    tl = make_learner("tlfsd", random_state=0).fit(X, L)
    # TLFSD without successes: mu_s is the straight line between the mean endpoints
    # (1, 0) and (-1, 0), so it pulls the reproduction far inside the circle.
    line = tl.mu_s_
    np.testing.assert_allclose(np.diff(line, 2, axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(line[[0, -1]], [[1.0, 0.0], [-1.0, 0.0]], atol=0.02)
    assert np.linalg.norm(tl.reproduce(201)[50:151], axis=1).max() < 0.7


def test_refit_without_failures_drops_the_dmm():
    X, L = _half_circle_set(np.random.default_rng(5), n_succ=1, n_fail=2, T=60)
    learner = make_learner("proposed", random_state=0).fit(X, L)
    assert learner.dmm_ is not None and learner.m_f_ is not None
    learner.fit(X[:1], L[:1])
    assert learner.dmm_ is None and learner.m_f_ is None


def test_all_successful_set_has_no_avoidance():
    X, L = _half_circle_set(np.random.default_rng(2), n_succ=4, n_fail=0)
    learner = make_learner("proposed", random_state=0).fit(X, L)
    assert learner.m_f_ is None and learner.failure_points_.shape == (0, 2)
    assert learner.costs_["avoid"] == 0.0
    Y = learner.reproduce(100)
    assert np.abs(np.linalg.norm(Y, axis=1) - 1.0).max() < 0.05


def test_paper_avoidance_pulls_towards_d_max_everywhere():
    # Eq. 12 as printed pulls every point to distance d_max from *all* failure points,
    # far ones included, so it distorts the whole trajectory: the hinge does not.
    X, L = _half_circle_set(np.random.default_rng(0), n_succ=2, n_fail=4)
    hinge = make_learner("proposed", random_state=0).fit(X, L)
    paper = make_learner("proposed", random_state=0, avoid="paper").fit(X, L)
    r_h = np.linalg.norm(hinge.reproduce(200), axis=1)
    r_p = np.linalg.norm(paper.reproduce(200), axis=1)
    assert np.abs(r_h - 1).mean() < np.abs(r_p - 1).mean()
    assert paper.costs_["avoid"] > 0


def test_scale_invariance_of_the_defaults():
    # The same demos in millimetres instead of metres give the same trajectory (x 1000).
    X, L = _half_circle_set(np.random.default_rng(3), n_succ=2, n_fail=3, T=80)
    a = make_learner("proposed", random_state=0).fit(X, L).reproduce(60)
    b = make_learner("proposed", random_state=0).fit([1000.0 * x for x in X], L).reproduce(60)
    np.testing.assert_allclose(b, 1000.0 * a, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize(
    "bad", [{"avoid": "soft"}, {"alpha3": -1.0}, {"epsilon": 1.5}, {"d_max": 0.0}, {"n_near": 0}]
)
def test_proposed_bad_hyper_parameters(bad):
    X, L = _half_circle_set(np.random.default_rng(0), n_succ=1, n_fail=1, T=30)
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        make_learner("proposed", **bad).fit(X, L)


def _band_signal_set(rng, T=200, n=6, n_failed=3, band=0.15):
    """The study's 2-D kind of data: sin(2 pi t) demos, failed ones overshoot the crest."""
    t = np.linspace(0, 1, T)
    g = np.sin(2 * np.pi * t)
    X, L = [], []
    for i in range(n):
        y = g * (1 + 0.03 * rng.standard_normal()) + 0.01 * np.sin(
            2 * np.pi * (rng.uniform(0.5, 3) * t + rng.random())
        )
        y = y + 0.005 * rng.standard_normal(T)
        if i < n_failed:
            y = y + rng.uniform(0.35, 0.55) * np.exp(
                -0.5 * ((t - 0.25 - 0.03 * rng.standard_normal()) / 0.05) ** 2
            )
        X.append(y[:, None])
        L.append(np.abs(y - g) > band)
    return X, L, g


@pytest.mark.parametrize("seed", [0, 1])
def test_band_study_proposed_stays_in_the_band(seed):
    # Failures on a steep stretch must not push the good path off course: the hinge
    # compares X with failures transported along the prior (module doc of proposed).
    X, L, g = _band_signal_set(np.random.default_rng(seed))
    prop = make_learner("proposed", random_state=0).fit(X, L)
    Y = prop.reproduce(len(g))[:, 0]
    # Within half the band (measured: 0.02-0.05 over seeds 0-5; comparing raw failure
    # positions instead, 0.09-0.12 -- still inside the band, but pushed off course).
    assert np.abs(Y - g).max() < 0.075
    assert np.sqrt(np.mean((Y - g) ** 2)) < 0.03
    gmm = (
        make_learner("gmm", random_state=0).fit(X).reproduce(len(g))[:, 0]
    )  # no labels, as in the study
    assert np.abs(gmm - g).max() > 0.15


@pytest.mark.parametrize("avoid, name", [("side", "margin"), ("hinge", "d_max")])
def test_explicit_margin_is_in_data_units(avoid, name):
    X, L = _half_circle_set(np.random.default_rng(4), n_succ=2, n_fail=2, T=60)
    learner = make_learner("proposed", random_state=0, avoid=avoid, **{name: 0.2}).fit(
        [10 * x for x in X], L
    )
    assert learner.margin_ == pytest.approx(0.2)
    auto = make_learner("proposed", random_state=0, avoid=avoid).fit(X, L)
    assert 0 < auto.margin_ < 1.0


def _corner_cut_set(rng, n=5, T=300, clearance=0.06):
    """Every demo cuts the same corner into an obstacle (no successful demo).

    The path runs up x = 1, round a quarter circle of radius 1 about the origin and
    along y = 1; each demo is the path low-passed (zero-phase Gaussian, std 12-15 % of
    the run), which cuts the corner by up to ~0.11. The obstacle is the inside of the
    corner, radius < 1 - clearance; a step is failed inside it.
    """
    u = np.linspace(0.0, 2.0 + np.pi / 2, T)
    th = np.clip(u - 1.0, 0.0, np.pi / 2)
    path = np.c_[np.cos(th), np.sin(th)]
    path[u < 1.0, 1] = u[u < 1.0] - 1.0
    out = u > 1.0 + np.pi / 2
    path[out, 0] = -(u[out] - 1.0 - np.pi / 2)
    X, L = [], []
    for _ in range(n):
        y = gaussian_filter1d(path, T * rng.uniform(0.12, 0.15), axis=0, mode="nearest")
        y = y + 0.005 * rng.standard_normal((T, 2))
        r = np.linalg.norm(y, axis=1)
        X.append(y)
        L.append((r < 1.0 - clearance) & (y[:, 0] > 0) & (y[:, 1] > 0))
    return X, L


def _corner_radius(Y):
    q = (Y[:, 0] > 0) & (Y[:, 1] > 0)
    return float(np.linalg.norm(Y[q], axis=1).min())


@pytest.mark.parametrize("seed", [0, 1])
def test_every_demo_cuts_the_corner_and_the_reproduction_clears_it(seed):
    X, L = _corner_cut_set(np.random.default_rng(seed))
    assert all(lab.any() for lab in L) and min(_corner_radius(x) for x in X) < 0.9
    # The labels say the obstacle lies inside the bend the demos cut: the half-spaces
    # move the reproduction out of it by the margin (here in data units: the depth the
    # demos reached, ~0.1). The data alone cannot tell how wide the free side is: with
    # the data-driven margin (the demos' spread, ~0.01) it moves out only a little.
    prop = make_learner("proposed", random_state=0, margin=0.1).fit(X, L)
    assert _corner_radius(prop.reproduce(300)) > 0.94
    assert prop.referenced_.mean() < 0.05  # the bend, not a reference, gave the side
    for name, kw in (("gmm", {}), ("tlfsd", {}), ("proposed", {"avoid": "hinge", "d_max": 0.1})):
        assert (
            _corner_radius(make_learner(name, random_state=0, **kw).fit(X, L).reproduce(300)) < 0.94
        )
    default = make_learner("proposed", random_state=0).fit(X, L).reproduce(300)
    gmm = make_learner("gmm", random_state=0).fit(X, L).reproduce(300)
    assert _corner_radius(default) > _corner_radius(gmm)  # the right side, too little


@pytest.mark.parametrize("seed", [0, 1])
def test_danger_directions_point_into_the_obstacle_across_the_path(seed):
    # The obstacle is the disc inside the corner: at a failed sample x_f the true danger
    # direction is -x_f / |x_f|. One direction per stretch, across the motion, is closer
    # to it than the samples' own bend normals (median 7 degrees, 90th percentile 24-44).
    X, L = _corner_cut_set(np.random.default_rng(seed))
    prop = make_learner("proposed", random_state=0, margin=0.1).fit(X, L)
    F, n = prop.failure_points_, prop.danger_directions_
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    cos = np.einsum("fq,fq->f", n, -F / np.linalg.norm(F, axis=1)[:, None])
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert np.median(angle) < 5.5 and np.percentile(angle, 90) < 15.0


def test_a_failed_stretch_has_one_direction_across_the_motion():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 200)
    fails = FailureSamples(
        t=t[50:60], x=rng.standard_normal((10, 3)), demo=np.zeros(10, int), index=np.arange(10)
    )
    normals = rng.standard_normal((10, 3))
    prior = np.c_[t, np.zeros_like(t), np.zeros_like(t)]  # motion along x
    Z = prior[None] + 0.01 * rng.standard_normal((3, 200, 3))
    labels = np.zeros((3, 200), bool)
    out = _across_motion(_stretch_means(fails, normals), _motion(fails.t, t, prior))
    np.testing.assert_allclose(out, np.broadcast_to(out[0], out.shape))
    np.testing.assert_allclose(out[:, 0], 0.0, atol=1e-9)
    mean = normals.mean(axis=0)
    np.testing.assert_allclose(out[0, 1:], mean[1:] / np.linalg.norm(mean[1:]))
    full, _ = danger_directions(fails, Z, labels, t, prior)
    np.testing.assert_allclose(np.abs(full[:, 0]), 0.0, atol=1e-9)


def test_a_failure_on_the_far_side_does_not_move_the_reproduction():
    # Successes along y = 0; one failed demo far above them (its whole bump labelled).
    # Its half-spaces start margin behind its own samples, far from the successes: the
    # reproduction is the one without that failure, exactly.
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 100)
    X = [np.c_[t, 0.01 * rng.standard_normal(100)] for _ in range(3)]
    bad = np.c_[t, 0.01 * rng.standard_normal(100)]
    bump = np.exp(-0.5 * ((t - 0.5) / 0.05) ** 2)
    bad[:, 1] += 2.0 * bump
    lab = bump > 0.5  # only the far part is failed
    with_f = make_learner("proposed", random_state=0, alpha2=0.0).fit(
        X + [bad], [np.zeros(100, bool)] * 3 + [lab]
    )
    assert with_f.costs_["avoid"] == 0.0
    without = make_learner("proposed", random_state=0, alpha2=0.0).fit(X, None)
    np.testing.assert_allclose(with_f.m_s_, without.m_s_, atol=1e-9)
    np.testing.assert_allclose(with_f.reproduce(100), without.reproduce(100), atol=1e-9)


def test_a_stretch_that_changes_side_keeps_each_sides_direction():
    # One failed demo slides along the successes' path and crosses it: +y for t in
    # [0.40, 0.53), -y for [0.53, 0.60] (a long touch through an S-bend). The whole
    # stretch's mean points +y everywhere, the wrong way on its second part; the mean
    # within +-stretch_window of each sample keeps both sides.
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 201)
    path = np.c_[t, np.zeros_like(t)]
    Z = np.stack([path + 0.01 * rng.standard_normal(path.shape) for _ in range(4)])
    failed = path.copy()
    side = np.where(t < 0.53, 0.5, -0.5)
    lab = (t >= 0.40) & (t <= 0.60)
    failed[lab, 1] = side[lab]
    Z = np.concatenate([Z, failed[None]])
    labels = np.zeros((5, len(t)), bool)
    labels[4] = lab
    fails = FailureSamples(
        t=t[lab], x=failed[lab], demo=np.full(lab.sum(), 4), index=np.flatnonzero(lab)
    )
    true_side = np.sign(side[lab])
    whole, _ = danger_directions(fails, Z, labels, t, path, stretch_window=None)
    assert np.all(np.sign(whole[:, 1]) == 1.0)  # the -y part points the wrong way
    local, _ = danger_directions(fails, Z, labels, t, path, stretch_window=0.03)
    away = np.abs(fails.t - 0.53) > 0.03
    np.testing.assert_array_equal(np.sign(local[away, 1]), true_side[away])
    np.testing.assert_allclose(np.abs(local[away, 1]), 1.0, atol=1e-6)
    with pytest.raises(ValueError, match="stretch_window"):
        danger_directions(fails, Z, labels, t, path, stretch_window=0.0)


def _knocked_set(rng, T=300, lag=0.03, knock=0.06):
    """Five demos along a half circle in the x-y plane, a little ahead of or behind each
    other (``lag`` in phase), each knocked once, briefly, up or down (z) by ``knock``.

    Their spread at one phase is mostly along the path (~0.07), the knocks leave it by
    about one such spread, yet lie 10 times the demos' spread across the path away.

    Returns:
        (X list of (T, 3), labels list of (T,), true danger side (5,) +-1 in z).
    """
    s = np.linspace(0.0, 1.0, T)
    X, L, side = [], [], []
    for n, (c, up) in enumerate(zip([0.2, 0.35, 0.5, 0.65, 0.8], [1, -1, -1, 1, 1])):
        phase = np.clip(s + lag * (n - 2) / 2, 0.0, 1.0)
        y = np.stack([np.cos(np.pi * phase), np.sin(np.pi * phase), 0 * s], axis=1)
        y += 0.005 * rng.standard_normal((T, 3))
        bump = np.exp(-0.5 * ((s - c) / 0.01) ** 2)
        y[:, 2] += up * knock * bump
        X.append(y)
        L.append(bump > 0.5)
        side.append(up)
    return X, L, np.array(side)


@pytest.mark.parametrize("seed", [5, 42])
def test_brief_knocks_to_either_side_are_read_from_what_worked(seed):
    # A knock off a good path tells its own side: the demos that were not knocked there
    # differ mostly along the path, not across it, so the knock is a clear outlier across
    # it. Measured with the demos' total spread it would not be (0-8 % of the samples),
    # and the bend's inside (radial here, 90 degrees from the knock) would be taken
    # instead. Only a stretch's first or last sample, at the label's edge, may not be.
    X, L, side = _knocked_set(np.random.default_rng(seed))
    prop = make_learner("proposed", random_state=0).fit(X, L)
    assert prop.referenced_.mean() > 0.9
    n = prop.danger_directions_
    cos = n[:, 2] * side[prop.failure_demo_]
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() < 20.0
    # ...so the half-spaces already hold where the good demos are: the reproduction is
    # the one without the failure term (with the bend's inside: pushed 0.022 outwards).
    good = make_learner("proposed", random_state=0, alpha3=0.0).fit(X, L).reproduce(200)
    assert np.abs(prop.reproduce(200) - good).max() < 0.005
