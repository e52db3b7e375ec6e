"""Small unit-quaternion helpers (w x y z order, MuJoCo's) for the per-step control loop.

:mod:`ringrail.geometry.rotations` has vectorised versions of the same formulas (tested
to agree in ``tests/demos/test_quat.py``); these scalar ones cost ~1-2 us per call
against its ~7-10 us, which matters in the closed loop (several calls per control step).
Slerp has no counterpart there.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["quat_mul", "quat_conj", "quat_from_rotvec", "quat_to_rotvec", "quat_slerp"]


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions of shape (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``v`` (axis times angle, rad), shape (3,) -> (4,)."""
    angle = math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]]) / math.sqrt(
            1 + 0.25 * angle * angle
        )
    s = math.sin(0.5 * angle) / angle
    return np.array([math.cos(0.5 * angle), s * v[0], s * v[1], s * v[2]])


def quat_slerp(q0: np.ndarray, q1: np.ndarray, frac: float) -> np.ndarray:
    """Spherical interpolation from ``q0`` to ``q1`` by ``frac`` in [0, 1], shortest arc."""
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: normalised linear interpolation is exact to round-off
        q = q0 + frac * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(1.0, dot))
    s = math.sin(theta)
    return (math.sin((1 - frac) * theta) * q0 + math.sin(frac * theta) * q1) / s


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), shape (4,)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle in [0, pi], rad) of the unit quaternion ``q``.

    Shape (4,) -> (3,).
    """
    if q[0] < 0:  # same rotation, shortest angle
        q = -q
    v = q[1:]
    s = math.sqrt(float(v @ v))
    if s < 1e-12:
        return 2.0 * v
    angle = 2.0 * math.atan2(s, float(q[0]))
    return v * (angle / s)
