"""The contract every registered learner must satisfy."""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.base import clone

from ringrail.errors import NotFittedError
from ringrail.learners import available_learners, make_learner

from ._data import pose_demos, wave_demos

LEARNERS = available_learners()


def test_builtins_registered():
    assert {"gmm", "tlfsd", "proposed"} <= set(LEARNERS)


@pytest.fixture(scope="module")
def data():
    return wave_demos(np.random.default_rng(0))


@pytest.mark.parametrize("name", LEARNERS)
def test_fit_returns_self_and_shapes(name, data):
    X, L = data
    learner = make_learner(name, random_state=0)
    assert learner.fit(X, L) is learner
    Y = learner.reproduce(37)
    assert Y.shape == (37, 2)
    assert np.all(np.isfinite(Y))
    assert learner.n_features_in_ == 2
    # The reproduction stays on the data's scale (a loose sanity bound, not a tuning).
    assert np.abs(Y).max() < 3.0


@pytest.mark.parametrize("name", LEARNERS)
def test_q1_and_equal_lengths(name):
    X, L = wave_demos(np.random.default_rng(1), Q=1, vary_length=False)
    Y = make_learner(name, random_state=0, align="linear").fit(X, L).reproduce(20)
    assert Y.shape == (20, 1)


@pytest.mark.parametrize("name", LEARNERS)
def test_same_seed_same_output(name, data):
    X, L = data
    a = make_learner(name, random_state=3).fit(X, L).reproduce(50)
    b = make_learner(name, random_state=3).fit(X, L).reproduce(50)
    np.testing.assert_array_equal(a, b)
    g1 = make_learner(name, random_state=np.random.default_rng(7)).fit(X, L).reproduce(50)
    g2 = make_learner(name, random_state=np.random.default_rng(7)).fit(X, L).reproduce(50)
    np.testing.assert_array_equal(g1, g2)


@pytest.mark.parametrize("name", LEARNERS)
def test_hyper_parameters_stored_unchanged(name, data):
    X, L = data
    learner = make_learner(name, random_state=0)
    before = learner.get_params()
    snapshot = copy.deepcopy(before)  # catches in-place changes to mutable values too
    learner.fit(X, L)
    after = learner.get_params()
    assert before.keys() == after.keys()
    for key in before:
        assert after[key] is before[key], key  # not replaced...
        assert type(after[key]) is type(snapshot[key]) and after[key] == snapshot[key], (
            key
        )  # ...nor mutated
    assert clone(learner).get_params().keys() == before.keys()


@pytest.mark.parametrize("name", LEARNERS)
def test_not_fitted(name):
    learner = make_learner(name, random_state=0)
    with pytest.raises(NotFittedError):
        learner.reproduce(10)
    with pytest.raises(NotFittedError):
        learner.reproduce_poses(10)


@pytest.mark.parametrize("name", LEARNERS)
def test_bad_input(name, data):
    X, L = data
    learner = make_learner(name, random_state=0)
    bad = [x.copy() for x in X]
    bad[1][3, 0] = np.nan
    with pytest.raises(ValueError, match=r"X\[1\].*nan"):
        learner.fit(bad, L)
    with pytest.raises(ValueError, match="X must contain at least one"):
        learner.fit([], [])
    mixed = [X[0], X[1][:, :1]]
    with pytest.raises(ValueError, match=r"X\[1\] has Q = 1"):
        learner.fit(mixed, L[:2])
    short = [L[0][:-1]] + L[1:]
    with pytest.raises(ValueError, match=r"labels\[0\] must have shape"):
        learner.fit(X, short)
    with pytest.raises(ValueError, match="labels must have one array per demonstration"):
        learner.fit(X, L[:-1])
    learner.fit(X, L)
    for n in (1, 0, -3, 2.5, True, "10"):
        with pytest.raises(ValueError, match=r"n_steps must be an int in the range \[2, inf\)"):
            learner.reproduce(n)


@pytest.mark.parametrize("name", LEARNERS)
def test_bad_hyper_parameter_raises_in_fit(name, data):
    X, L = data
    learner = make_learner(name, random_state=0, align="bogus")  # the constructor accepts anything
    with pytest.raises(ValueError, match="align must be one of"):
        learner.fit(X, L)
    with pytest.raises(ValueError, match="random_state"):
        make_learner(name, random_state="seed").fit(X, L)


@pytest.mark.parametrize("name", LEARNERS)
def test_fit_demos_and_poses(name):
    demos = pose_demos(np.random.default_rng(2))
    learner = make_learner(name, random_state=0)
    assert learner.fit_demos(demos) is learner
    assert learner.n_features_in_ == 6
    expected = np.mean([d.t[-1] - d.t[0] for d in demos])
    assert learner.duration_ == pytest.approx(expected)
    P = learner.reproduce_poses(40)
    assert P.shape == (40, 7)
    np.testing.assert_allclose(np.linalg.norm(P[:, 3:], axis=1), 1.0, atol=1e-12)
    # Consecutive quaternions on one hemisphere (no sign flips along the trajectory).
    assert np.all(np.einsum("ij,ij->i", P[1:, 3:], P[:-1, 3:]) > 0)
    # Positions stay near the demonstrated path (few-cm task; 5 mm is a loose bound).
    assert np.abs(P[0, :3] - demos[0].pose[0, :3]).max() < 5e-3
    # A plain fit afterwards forgets the pose attributes.
    learner.fit([d.pose[:, :3] for d in demos], [d.contact for d in demos])
    with pytest.raises(NotFittedError):
        learner.reproduce_poses(10)


def test_fit_demos_bad_input():
    learner = make_learner("gmm", random_state=0)
    with pytest.raises(ValueError, match="demo_set must contain"):
        learner.fit_demos([])
    with pytest.raises(ValueError, match=r"demo_set\[0\] has no attribute 't'"):
        learner.fit_demos([object()])
    # Lengths of .t, .pose and .contact must agree (checked before any resampling).
    good = pose_demos(np.random.default_rng(6))
    short_pose = SimpleNamespace(t=good[1].t, pose=good[1].pose[:-1], contact=good[1].contact)
    with pytest.raises(ValueError, match=r"demo_set\[1\].pose must have one row per time stamp"):
        learner.fit_demos([good[0], short_pose])
    short_contact = SimpleNamespace(t=good[0].t, pose=good[0].pose, contact=good[0].contact[:-1])
    with pytest.raises(ValueError, match=r"demo_set\[0\].contact must have shape"):
        learner.fit_demos([short_contact])


def test_fit_demos_uneven_time_stamps():
    demos = pose_demos(np.random.default_rng(5))
    for d in demos:
        d.t = d.t + 0.005 * np.sin(np.arange(len(d.t)))  # jittered clock, still increasing
    learner = make_learner("gmm", random_state=0).fit_demos(demos)
    assert learner.reproduce_poses(10).shape == (10, 7)
    demos[0].t = demos[0].t[::-1].copy()
    with pytest.raises(ValueError, match=r"demo_set\[0\].t must be strictly increasing"):
        make_learner("gmm").fit_demos(demos)
