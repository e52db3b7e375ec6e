"""Meshes, capsule chains and rotation helpers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ringrail.geometry import Rail, RailSpec
from ringrail.geometry.mesh import torus_mesh, tube_mesh
from ringrail.geometry.pieces import DEFAULT_SAG, ring_capsules, wire_capsules
from ringrail.geometry.rotations import (
    mat_to_quat,
    quat_angle,
    quat_mul,
    quat_to_mat,
    quat_to_rotvec,
    rotvec_to_quat,
)


def test_torus_mesh_volume_and_watertight():
    R, r = 0.005, 0.001
    mesh = torus_mesh(R, r, n_major=96, n_minor=24)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(2 * np.pi**2 * R * r**2, rel=0.02)


def test_tube_mesh_straight_is_cylinder():
    pts = np.column_stack([np.linspace(0, 0.1, 11), np.zeros(11), np.zeros(11)])
    mesh = tube_mesh(pts, 0.001, n_sides=48)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(np.pi * 0.001**2 * 0.1, rel=0.01)
    with pytest.raises(ValueError, match="radius"):
        tube_mesh(pts, -1.0)


def test_ring_capsules_midpoints_on_core_circle():
    caps = ring_capsules(0.005, 24)
    mid = caps.mean(axis=1)
    np.testing.assert_allclose(np.linalg.norm(mid, axis=1), 0.005, atol=1e-12)
    np.testing.assert_allclose(caps[1:, 0], caps[:-1, 1])  # chain shares end points
    np.testing.assert_allclose(caps[0, 0], caps[-1, 1], atol=1e-15)


def test_wire_capsules_follow_centreline_within_sag():
    rail = Rail(RailSpec.default())
    caps = wire_capsules(rail)
    chain = caps[:-2]
    np.testing.assert_allclose(chain[1:, 0], chain[:-1, 1])
    # Every dense centreline sample is within the sag bound of some capsule axis.
    a, b = chain[:, 0], chain[:, 1]
    p = rail.dense_points[::7]
    ab = b - a
    t = np.clip(
        np.einsum("pkj,kj->pk", p[:, None, :] - a[None], ab) / np.einsum("kj,kj->k", ab, ab), 0, 1
    )
    q = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(p[:, None, :] - q, axis=2).min(axis=1)
    assert dist.max() < 1.2 * DEFAULT_SAG
    # Posts go down to the base plate.
    assert caps[-1, 1, 2] == 0.0 and caps[-2, 1, 2] == 0.0


unit_vecs = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(unit_vecs)
def test_rotvec_quat_matrix_round_trips(v):
    v = np.asarray(v)
    q = rotvec_to_quat(v)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    m = quat_to_mat(q)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    q2 = mat_to_quat(m)
    assert quat_angle(q, q2) < 1e-6
    back = rotvec_to_quat(quat_to_rotvec(q))
    assert quat_angle(q, back) < 1e-6


def test_quat_mul_composes_like_matrices():
    rng = np.random.default_rng(0)
    a, b = rotvec_to_quat(rng.normal(size=3)), rotvec_to_quat(rng.normal(size=3))
    np.testing.assert_allclose(
        quat_to_mat(quat_mul(a, b)), quat_to_mat(a) @ quat_to_mat(b), atol=1e-12
    )
