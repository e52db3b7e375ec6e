"""ringrail.rotations: the scalar path, the vectorised path, scipy and MuJoCo agree."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ringrail import rotations as R
from ringrail.errors import InvalidParameterError

ATOL = 1e-12


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    # Edge cases: identity, both signs, a half turn (w = 0), near-identity.
    q[:5] = [[1, 0, 0, 0], [-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -0.6, 0.8], [1, 1e-10, 0, 0]]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _random_rotvecs(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0, np.pi, size=(n, 1))
    v = axis * angle
    v[:3] = [[0, 0, 0], [1e-10, 0, 0], [0, 0, np.pi - 1e-9]]
    return v


def _same_rotation(a, b, atol=ATOL):
    """q and -q are the same rotation."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    sign = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, rtol=0, atol=atol)


def _scipy(q):
    return Rotation.from_quat(q, scalar_first=True)


def test_every_path_agrees():
    """Scalar (one rotation) vs vectorised (a stack) vs scipy vs MuJoCo's mju_*."""
    qs = _random_quats(64)
    ps = _random_quats(64, seed=5)
    vs = _random_rotvecs(64)
    out4, out3, out9 = np.empty(4), np.empty(3), np.empty(9)

    mul = R.quat_mul(qs, ps)
    to_vec = R.quat_to_rotvec(qs)
    from_vec = R.rotvec_to_quat(vs)
    mats = R.quat_to_mat(qs)
    back = R.mat_to_quat(mats)
    rotated = R.quat_rotate(qs, vs)
    for i in range(len(qs)):
        q, p, v = qs[i], ps[i], vs[i]
        # The scalar path gives the same numbers as the vectorised one.
        np.testing.assert_allclose(R.quat_mul(q, p), mul[i], rtol=0, atol=ATOL)
        np.testing.assert_allclose(R.quat_to_rotvec(q), to_vec[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(R.rotvec_to_quat(v), from_vec[i], rtol=0, atol=ATOL)
        np.testing.assert_allclose(R.normalize_quat(q * 3), R.normalize_quat(qs[i : i + 1] * 3)[0])
        # MuJoCo.
        mujoco.mju_mulQuat(out4, q, p)
        np.testing.assert_allclose(mul[i], out4, rtol=0, atol=ATOL)
        mujoco.mju_quat2Mat(out9, q)
        np.testing.assert_allclose(mats[i], out9.reshape(3, 3), rtol=0, atol=ATOL)
        mujoco.mju_rotVecQuat(out3, v, q)
        np.testing.assert_allclose(rotated[i], out3, rtol=0, atol=1e-12)
        mujoco.mju_quat2Vel(out3, q, 1.0)  # MuJoCo does not take the shortest arc
        _same_rotation(R.rotvec_to_quat(out3), q, atol=1e-9)
    # scipy.
    _same_rotation(mul, (_scipy(qs) * _scipy(ps)).as_quat(scalar_first=True))
    # At a half turn (w = 0) +pi u and -pi u are both shortest; elsewhere scipy's exactly.
    unique = np.abs(qs[:, 0]) > 1e-6
    np.testing.assert_allclose(to_vec[unique], _scipy(qs[unique]).as_rotvec(), atol=1e-9)
    _same_rotation(R.rotvec_to_quat(to_vec), qs)
    assert np.all(np.linalg.norm(to_vec, axis=1) <= np.pi + 1e-12)
    _same_rotation(from_vec, Rotation.from_rotvec(vs).as_quat(scalar_first=True))
    np.testing.assert_allclose(mats, _scipy(qs).as_matrix(), rtol=0, atol=ATOL)
    _same_rotation(back, qs)
    assert np.all(back[:, 0] >= 0)
    np.testing.assert_allclose(rotated, _scipy(qs).apply(vs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        R.quat_angle(qs, ps), (_scipy(qs).inv() * _scipy(ps)).magnitude(), rtol=0, atol=1e-7
    )


def test_legacy_modules_are_the_same_functions():
    from ringrail.demos import _quat
    from ringrail.geometry import rotations as geo
    from ringrail.learners import rotations as lr

    assert _quat.quat_from_rotvec is R.rotvec_to_quat and _quat.quat_slerp is R.quat_slerp
    for name in geo.__all__:
        assert getattr(geo, name) is getattr(R, name)
    for name in lr.__all__:
        assert getattr(lr, name) is getattr(R, name)


@pytest.mark.parametrize("frac", [0.0, 0.25, 0.5, 0.9, 1.0])
def test_slerp_matches_scipy_scalar_and_vectorised(frac):
    qs = _random_quats(32)
    ps = _random_quats(32, seed=9)
    ps[10] = qs[10] * np.array([1, 1, 1, 1 + 1e-6])  # nearly equal: the linear branch
    ps[10] /= np.linalg.norm(ps[10])
    ps[11] = -qs[11] + 0.01  # nearly opposite signs: the shortest arc
    ps[11] /= np.linalg.norm(ps[11])
    stack = R.quat_slerp(qs, ps, np.full(32, frac))
    for i in range(32):
        one = R.quat_slerp(qs[i], ps[i], frac)
        np.testing.assert_allclose(one, stack[i], rtol=0, atol=1e-12)
        ref = Slerp([0, 1], _scipy(np.stack([qs[i], ps[i]])))([frac])
        _same_rotation(one, ref.as_quat(scalar_first=True), atol=1e-9)


def test_slerp_many_fractions_of_one_arc():
    q0, q1 = R.rotvec_to_quat([0, 0, 0]), R.rotvec_to_quat([0, 0, 2.0])
    out = R.quat_slerp(q0, q1, np.linspace(0, 1, 5))
    np.testing.assert_allclose(R.quat_to_rotvec(out)[:, 2], np.linspace(0, 2.0, 5), atol=1e-12)


def test_log_exp_tangent_space_round_trip_and_scipy():
    qs = _random_quats(50)
    ref = R.mean_rotation(qs)
    np.testing.assert_allclose(
        np.abs(ref), np.abs(_scipy(qs).mean().as_quat(scalar_first=True)), atol=1e-12
    )
    near = R.quat_mul(ref, R.rotvec_to_quat(_random_rotvecs(40) * 0.8))
    r = R.quat_log(near, ref)
    expected = (_scipy(ref).inv() * _scipy(near)).as_rotvec()
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(R.quat_log(-near, ref), r, rtol=0, atol=1e-9)
    _same_rotation(R.quat_exp(r, ref), near, atol=1e-12)
    with pytest.warns(RuntimeWarning, match="log map is discontinuous"):
        R.quat_log(R.rotvec_to_quat([0, 0, 0.95 * np.pi]), [1, 0, 0, 0])


def test_make_continuous_and_unwrap():
    q = R.rotvec_to_quat(np.outer(np.linspace(0, 6, 61), [0, 0, 1]))
    flipped = q * np.where(np.arange(61) % 3 == 0, -1.0, 1.0)[:, None]
    cont = R.make_continuous(flipped)
    assert np.all(np.einsum("ij,ij->i", cont[1:], cont[:-1]) > 0) and cont[0, 0] >= 0
    r = R.unwrap_rotvec(R.quat_to_rotvec(q))
    np.testing.assert_allclose(r[:, 2], np.linspace(0, 6, 61), atol=1e-9)


def test_mat_to_quat_every_branch():
    # Half turns about x, y, z and the identity pick each of Shepperd's four divisors.
    for v in ([0, 0, 0], [np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [2.0, -1.0, 0.5]):
        q = R.rotvec_to_quat(np.array(v, dtype=float))
        _same_rotation(R.mat_to_quat(R.quat_to_mat(q)), q)


def test_bad_shapes_and_values_name_the_argument():
    with pytest.raises(InvalidParameterError, match=r"q must have shape \(4,\) or \(N, 4\)"):
        R.quat_to_mat(np.zeros(3))
    with pytest.raises(InvalidParameterError, match=r"v must have shape \(3,\)"):
        R.rotvec_to_quat(np.zeros(4))
    with pytest.raises(InvalidParameterError, match=r"m must have shape \(3, 3\)"):
        R.mat_to_quat(np.eye(4))
    with pytest.raises(InvalidParameterError, match="q_ref contains a zero-norm"):
        R.quat_log([1, 0, 0, 0], np.zeros(4))
    with pytest.raises(InvalidParameterError, match="q contains non-finite values"):
        R.mean_rotation([[1, 0, 0, np.nan]])
    with pytest.raises(InvalidParameterError, match="rotvec must have shape"):
        R.quat_exp(np.zeros((2, 2)), [1, 0, 0, 0])
