"""The teleoperator's scalar quaternion helpers agree with ringrail.geometry.rotations."""

from __future__ import annotations

import numpy as np
import pytest

from ringrail.demos import _quat
from ringrail.geometry import rotations


def _unit(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_same_results_as_the_vectorised_geometry_helpers():
    rng = np.random.default_rng(0)
    qa, qb = _unit(rng, 200), _unit(rng, 200)
    # Rotation vectors from 1e-6 rad (tremor scale) to nearly pi.
    v = rng.standard_normal((200, 3))
    v *= (10.0 ** rng.uniform(-6, np.log10(3.0), 200) / np.linalg.norm(v, axis=1))[:, None]
    for a, b, r in zip(qa, qb, v):
        # Same formula, same operation order: identical bits.
        np.testing.assert_array_equal(_quat.quat_mul(a, b), rotations.quat_mul(a, b))
        np.testing.assert_array_equal(_quat.quat_conj(a), rotations.quat_conj(a))
        np.testing.assert_allclose(
            _quat.quat_from_rotvec(r), rotations.rotvec_to_quat(r), rtol=0, atol=1e-15
        )
        np.testing.assert_allclose(
            _quat.quat_to_rotvec(a), rotations.quat_to_rotvec(a), rtol=0, atol=1e-12
        )
    assert np.array_equal(_quat.quat_from_rotvec(np.zeros(3)), [1.0, 0, 0, 0])


@pytest.mark.parametrize("frac", [0.0, 0.3, 1.0])
def test_slerp_moves_along_the_geodesic(frac):
    rng = np.random.default_rng(1)
    for q0, q1 in zip(_unit(rng, 50), _unit(rng, 50)):
        q = _quat.quat_slerp(q0, q1, frac)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
        total = rotations.quat_angle(q0, q1)
        assert rotations.quat_angle(q0, q) == pytest.approx(frac * total, abs=1e-9)
        assert rotations.quat_angle(q, q1) == pytest.approx((1 - frac) * total, abs=1e-9)
    # Nearly equal inputs take the normalised-lerp branch and stay exact.
    q0 = np.array([1.0, 0, 0, 0])
    q1 = rotations.rotvec_to_quat(np.array([1e-4, 0, 0]))
    np.testing.assert_allclose(
        _quat.quat_slerp(q0, q1, 0.5), rotations.rotvec_to_quat(np.array([5e-5, 0, 0])), atol=1e-12
    )
