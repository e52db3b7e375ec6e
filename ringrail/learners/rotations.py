"""Unit quaternions <-> a Euclidean tangent space about a mean rotation.

Learners regress vectors, not quaternions: raw quaternion components live on the unit
sphere, carry the q / -q double cover and cannot be averaged or interpolated
component-wise. Every orientation is therefore expressed as the rotation vector
(log map) of its offset from a mean rotation ``q_ref``::

    r = log(q_ref^-1 * q)        (3,), radians, |r| <= pi
    q = q_ref * exp(r)

The offset is taken in the body frame of ``q_ref``. Both q and -q map to the same
rotation vector (the log map returns the shortest rotation), so the
sign ambiguity disappears on the way in; on the way out the signs are made continuous
along the trajectory with the scalar part of the first sample non-negative.

Quaternions are in MuJoCo's order ``(qw, qx, qy, qz)`` everywhere. The functions live
in :mod:`ringrail.rotations` (no scipy, no MuJoCo); this module re-exports them so that
existing imports keep working.
"""

from ringrail.rotations import (
    as_quaternions,
    make_continuous,
    mean_rotation,
    quat_exp,
    quat_log,
    unwrap_rotvec,
)

__all__ = [
    "unwrap_rotvec",
    "as_quaternions",
    "mean_rotation",
    "quat_log",
    "quat_exp",
    "make_continuous",
]
