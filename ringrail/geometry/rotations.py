"""Quaternion helpers in MuJoCo's (w, x, y, z) order: re-exported from :mod:`ringrail.rotations`.

Kept so that existing imports keep working; new code imports :mod:`ringrail.rotations`.
"""

from ringrail.rotations import (
    mat_to_quat,
    normalize_quat,
    quat_angle,
    quat_conj,
    quat_mul,
    quat_to_mat,
    quat_to_rotvec,
    rotvec_to_quat,
)

__all__ = [
    "normalize_quat",
    "mat_to_quat",
    "quat_to_mat",
    "quat_mul",
    "quat_conj",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "quat_angle",
]
