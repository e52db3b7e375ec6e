"""DTW alignment, resampling, labels through the warp, and the rotation maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ringrail.learners import preprocess
from ringrail.learners.rotations import make_continuous, mean_rotation, quat_exp, quat_log


def _curve(s):
    return np.stack([np.sin(3 * np.pi * s), np.cos(2 * np.pi * s), s**2], axis=1)


def test_dtw_c_backend_is_used(monkeypatch):
    preprocess.check_dtw_backend()  # raises DTWBackendError without the C library
    from dtaidistance import dtw, dtw_cc

    # dtw_path must run the compiled multivariate kernel (the pure-Python fallback
    # never calls it), banded by default and unbanded when asked for exact DTW.
    calls = []
    kernel = dtw_cc.warping_path_ndim

    def spy(*args, **kwargs):
        calls.append(kwargs.get("window"))
        return kernel(*args, **kwargs)

    monkeypatch.setattr(dtw.dtw_cc, "warping_path_ndim", spy)
    s = np.linspace(0, 1, 40)
    i, j = preprocess.dtw_path(_curve(s), _curve(s[::2]))
    assert i[-1] == 39 and j[-1] == 19
    i, j = preprocess.dtw_path(_curve(s), _curve(s[::2]), band=None)
    assert len(calls) == 2 and calls[0] == preprocess.dtw_window(40, 20, 0.1) == 24
    assert calls[1] in (None, 0)  # dtaidistance's "no window"


def test_banded_dtw_stays_in_its_band_and_matches_exact_on_mild_warps():
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 300)
    ref = _curve(s) + 0.01 * rng.standard_normal((300, 3))
    demo = _curve(np.linspace(0, 1, 280) ** 1.1) + 0.01 * rng.standard_normal((280, 3))
    exact = preprocess.dtw_path(ref, demo, band=None)
    banded = preprocess.dtw_path(ref, demo)
    np.testing.assert_array_equal(banded[0], exact[0])
    np.testing.assert_array_equal(banded[1], exact[1])
    # A tight band forces the path to stay within it, whatever the data say.
    w = preprocess.dtw_window(300, 280, 0.01)
    i, j = preprocess.dtw_path(ref, demo[::-1].copy(), band=0.01)
    assert np.abs(i - j).max() <= w and i[-1] == 299 and j[-1] == 279


def test_dtw_recovers_known_time_warp():
    n_ref, n_dem = 400, 300
    s_ref = np.linspace(0, 1, n_ref)
    ref = _curve(s_ref)
    # The demo runs the same curve with a known monotone time warp w(u) = u^1.6.
    u = np.linspace(0, 1, n_dem)
    warp = u**1.6
    demo = _curve(warp)
    i, j = preprocess.dtw_path(ref, demo)
    assert i[0] == 0 and j[0] == 0 and i[-1] == n_ref - 1 and j[-1] == n_dem - 1
    assert np.all(np.diff(i) >= 0) and np.all(np.diff(j) >= 0)
    # Along the path the demo's phase matches the reference's phase.
    err = np.abs(s_ref[i] - warp[j])
    assert np.max(err) < 0.02
    # The demo mapped onto the reference's clock reproduces the reference.
    warped, _ = preprocess.warp_to_reference(demo, np.zeros(n_dem, bool), i, j, n_ref)
    assert np.max(np.abs(warped - ref)) < 0.05


def test_labels_travel_with_the_warp():
    n = 200
    s = np.linspace(0, 1, n)
    ref = _curve(s)
    u = np.linspace(0, 1, 150)
    demo = _curve(u**1.5)
    lab = (u**1.5 > 0.6) & (u**1.5 < 0.7)  # failure at phase 0.6..0.7
    aligned = preprocess.align_demos(
        [ref, demo], [np.zeros(n, bool), lab], method="dtw", n_samples=101
    )
    assert aligned.reference == 0
    assert aligned.Y.shape == (2, 101, 3)
    t_fail = aligned.t[aligned.labels[1]]
    assert t_fail.min() == pytest.approx(0.6, abs=0.03) and t_fail.max() == pytest.approx(
        0.7, abs=0.03
    )
    assert not aligned.labels[0].any()
    assert aligned.failed.tolist() == [False, True]


def test_resample_labels_never_drops_a_failure():
    lab = np.zeros(1000, bool)
    lab[457] = True
    out = preprocess.resample_labels(lab, 50)
    assert out.sum() == 1 and out[round(457 / 999 * 49)]
    up = preprocess.resample_labels(np.array([False, True, False]), 9)
    assert up.tolist() == [
        False,
        False,
        False,
        True,
        True,
        True,
        False,
        False,
        False,
    ]  # nearest step


def test_resample_linear_is_exact_on_lines():
    x = np.stack([np.linspace(0, 2, 7), np.linspace(1, -1, 7)], axis=1)
    y = preprocess.resample(x, 13)
    np.testing.assert_allclose(y, np.stack([np.linspace(0, 2, 13), np.linspace(1, -1, 13)], axis=1))


def test_reference_is_median_length_success():
    demos = [np.zeros((n, 1)) for n in (50, 80, 60, 70, 90)]
    ok = [np.zeros(len(d), bool) for d in demos]
    assert preprocess.choose_reference(demos, ok) == 3  # median length 70
    labels = [lab.copy() for lab in ok]
    labels[3][5] = True  # the 70-step demo failed: 50, 60, 80, 90 -> lower median 60
    assert preprocess.choose_reference(demos, labels) == 2
    all_failed = [np.ones(len(d), bool) for d in demos]
    assert preprocess.choose_reference(demos, all_failed) == 3  # no success: all demos count


def test_quaternion_log_exp_round_trip_and_sign():
    rng = np.random.default_rng(0)
    ref = Rotation.from_rotvec([0.3, -0.2, 0.5])
    R = ref * Rotation.from_rotvec(rng.uniform(-1, 1, (200, 3)) * 0.8)
    q = R.as_quat(scalar_first=True)
    signs = np.where(rng.random(200) < 0.5, -1.0, 1.0)[:, None]
    q_flipped = q * signs
    q_ref = mean_rotation(q_flipped)
    r1 = quat_log(q, q_ref)
    r2 = quat_log(q_flipped, q_ref)
    np.testing.assert_allclose(r1, r2, atol=1e-12)  # q and -q: same tangent vector
    back = quat_exp(r1, q_ref)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", back, q)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-12)
    # The mean rotation of rotations spread symmetrically about ref is ref.
    sym = ref * Rotation.from_rotvec(np.vstack([np.eye(3) * 0.4, -np.eye(3) * 0.4]))
    m = mean_rotation(sym.as_quat(scalar_first=True))
    assert abs(abs(np.dot(m, ref.as_quat(scalar_first=True))) - 1.0) < 1e-12


def test_make_continuous():
    q = np.tile([1.0, 0, 0, 0], (5, 1))
    q[[1, 3]] *= -1
    out = make_continuous(q)
    assert np.all(out[:, 0] == 1.0)


def test_pose_features_round_trip():
    rng = np.random.default_rng(1)
    R = Rotation.from_rotvec(rng.normal(size=(30, 3)) * 0.3)
    poses = np.hstack([rng.normal(size=(30, 3)) * 0.01, R.as_quat(scalar_first=True)])
    feats, q_ref = preprocess.poses_to_features([poses], rotation_length=0.02)
    assert feats[0].shape == (30, 6)
    back = preprocess.features_to_poses(feats[0], q_ref, rotation_length=0.02)
    np.testing.assert_allclose(back[:, :3], poses[:, :3])
    np.testing.assert_allclose(
        np.abs(np.einsum("ij,ij->i", back[:, 3:], poses[:, 3:])), 1.0, atol=1e-12
    )
    with pytest.raises(ValueError, match="rotation_length"):
        preprocess.poses_to_features([poses], rotation_length=0.0)
    with pytest.raises(ValueError, match=r"pose\[0\] must have shape"):
        preprocess.poses_to_features([poses[:, :6]])


def test_validate_demos_messages():
    with pytest.raises(ValueError, match=r"X\[0\] must have at least 2 time steps"):
        preprocess.validate_demos([np.zeros((1, 2))])
    with pytest.raises(ValueError, match=r"labels\[0\] must be boolean"):
        preprocess.validate_demos([np.zeros((3, 1))], [np.array([0, 2, 1])])
    with pytest.raises(ValueError, match="single array of shape"):
        preprocess.validate_demos(np.zeros((5, 2)))
    demos, labels = preprocess.validate_demos(np.zeros((2, 5, 3)))
    assert len(demos) == 2 and labels[0].dtype == bool


def test_unwrap_rotvec_keeps_a_long_turn_continuous():
    from ringrail.learners.rotations import unwrap_rotvec

    # A ring turned by 300 degrees about z, with a wobble, logged about its start.
    s = np.linspace(0, 1, 400)
    R = Rotation.from_rotvec(np.stack([0.1 * np.sin(6 * s), 0.05 * s, np.radians(300) * s], axis=1))
    q = R.as_quat(scalar_first=True)
    q_ref = q[0]
    raw = quat_log(q, q_ref, warn=False)
    assert np.abs(np.diff(raw, axis=0)).max() > 1.0  # the principal log jumps at 180 deg
    r = unwrap_rotvec(raw)
    assert np.abs(np.diff(r, axis=0)).max() < 0.05
    back = quat_exp(r, q_ref)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", back, q)), 1.0, atol=1e-10)
    small = raw[:50]
    np.testing.assert_array_equal(unwrap_rotvec(small), small)  # within 90 deg: unchanged


def test_missing_dtw_c_library_fails_loudly(monkeypatch):
    from dtaidistance import dtw

    monkeypatch.setattr(preprocess, "_DTW_CHECKED", False)
    monkeypatch.setattr(dtw, "try_import_c", lambda verbose=False: False)
    with pytest.raises(preprocess.DTWBackendError, match="C library"):
        preprocess.dtw_path(np.zeros((5, 2)), np.ones((6, 2)))
    # Linear alignment does not need it.
    aligned = preprocess.align_demos(
        [np.zeros((5, 2)), np.ones((6, 2))], [np.zeros(5, bool), np.zeros(6, bool)], method="linear"
    )
    assert aligned.Y.shape == (2, 5, 2)


def test_uniform_in_time():
    t = np.array([0.0, 0.1, 0.3, 0.6, 1.0])
    x = np.stack([2 * t, t**0 * 3], axis=1)
    lab = np.array([0, 0, 1, 0, 0], bool)
    y, lab2 = preprocess.uniform_in_time(x, lab, t)
    np.testing.assert_allclose(y[:, 0], 2 * np.linspace(0, 1, 5))
    assert lab2.any() and lab2.sum() <= 2


@pytest.mark.parametrize("band", [0.1, None])
def test_dtw_of_one_dimensional_series(band):
    s = np.linspace(0, 1, 60)
    i, j = preprocess.dtw_path(
        np.sin(4 * s)[:, None], np.sin(4 * s[::2] ** 1.1)[:, None], band=band
    )
    assert i[0] == j[0] == 0 and i[-1] == 59 and j[-1] == 29


def _warp(s, c):
    k = np.arange(1, len(c) + 1)
    return s + (np.sin(np.pi * np.outer(s, k)) / (np.pi * k)) @ np.asarray(c)


def test_register_warp_recovers_a_smooth_warp_and_ignores_masked_failures():
    s = np.linspace(0.0, 1.0, 200)
    ref = np.stack([np.sin(2 * np.pi * s), np.cos(3 * np.pi * s)], axis=1)
    g_true = _warp(s, [-0.15, 0.05, 0.02])
    series = np.stack([np.sin(2 * np.pi * g_true), np.cos(3 * np.pi * g_true)], axis=1)
    # A failure bump the labels mark: left out by the guard, it must not bend the warp.
    labels = np.abs(s - 0.3) < 0.04
    series[:, 0] += 0.6 * np.exp(-0.5 * ((s - 0.3) / 0.03) ** 2)
    g = preprocess.register_warp(ref, series, preprocess.guard_mask(labels), ridge=0.0)
    assert np.max(np.abs(g - g_true)) < 2e-3
    assert np.all(np.diff(g) > 0) and g[0] == 0.0 and g[-1] == 1.0
    # With the failed steps weighted in, the bump pulls the warp off (the guard matters).
    g_all = preprocess.register_warp(ref, series, np.ones(200), ridge=0.0)
    assert np.max(np.abs(g_all - g_true)) > 5 * np.max(np.abs(g - g_true))
    warped, lab = preprocess.apply_warp(series, labels, g)
    inside = ~preprocess.guard_mask(lab)
    np.testing.assert_allclose(warped[~inside], ref[~inside], atol=0.02)
    # The failed stretch is marked exactly where its samples were mapped to, unbroken.
    idx = np.flatnonzero(lab)
    span = np.rint(g[labels][[0, -1]] * 199).astype(int)
    assert abs(idx[0] - span[0]) <= 1 and abs(idx[-1] - span[1]) <= 1
    assert np.array_equal(idx, np.arange(idx[0], idx[-1] + 1))


def test_guard_mask_grows_each_stretch_by_its_length():
    labels = np.zeros(100, dtype=bool)
    labels[20:30] = True  # 10 steps -> 5 either side
    labels[70:72] = True  # 2 steps -> 1 either side
    ok = preprocess.guard_mask(labels, grow=0.5)
    assert np.array_equal(np.flatnonzero(~ok), np.r_[15:35, 69:73])
    assert preprocess.guard_mask(np.zeros(5, dtype=bool)).all()


def test_register_warp_is_the_identity_without_enough_samples():
    s = np.linspace(0.0, 1.0, 50)
    ref = np.sin(2 * np.pi * s)[:, None]
    w = np.zeros(50)
    w[:3] = 1.0
    np.testing.assert_array_equal(preprocess.register_warp(ref, ref + 0.1, w), s)
