"""Unit quaternions <-> a Euclidean tangent space about a mean rotation.

Learners regress vectors, not quaternions: raw quaternion components live on the unit
sphere, carry the q / -q double cover and cannot be averaged or interpolated
component-wise. Every orientation is therefore expressed as the rotation vector
(log map) of its offset from a mean rotation ``q_ref``::

    r = log(q_ref^-1 * q)        (3,), radians, |r| <= pi
    q = q_ref * exp(r)

The offset is taken in the body frame of ``q_ref``. Both q and -q map to the same
rotation vector (scipy's ``as_rotvec`` always returns the shortest rotation), so the
sign ambiguity disappears on the way in; on the way out the signs are made continuous
along the trajectory with the scalar part of the first sample non-negative.

Quaternions are in MuJoCo's order ``(qw, qx, qy, qz)`` everywhere.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "unwrap_rotvec",
    "as_quaternions",
    "mean_rotation",
    "quat_log",
    "quat_exp",
    "make_continuous",
]


def as_quaternions(q, name: str = "q") -> np.ndarray:
    """Validate and normalise quaternions.

    Args:
        q: array-like, shape (4,) or (N, 4), order (qw, qx, qy, qz); need not be unit.
        name: argument name quoted in error messages.

    Returns:
        Unit quaternions, shape (N, 4) (a single quaternion gives N = 1).

    Raises:
        ValueError: wrong shape, non-finite values or a (near) zero norm.
    """
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must have shape (4,) or (N, 4), got shape {np.shape(q)!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values: {arr[~np.isfinite(arr).all(axis=1)][:1]!r}")
    norm = np.linalg.norm(arr, axis=1)
    if np.any(norm < 1e-9):
        raise ValueError(f"{name} contains a zero-norm quaternion at row {int(np.argmin(norm))!r}")
    return arr / norm[:, None]


def _to_rotation(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q, scalar_first=True)


def mean_rotation(q) -> np.ndarray:
    """Chordal L2 mean of rotations, insensitive to the sign of each quaternion.

    Args:
        q: shape (N, 4) quaternions (qw, qx, qy, qz).

    Returns:
        shape (4,), unit quaternion with qw >= 0.
    """
    mean = _to_rotation(as_quaternions(q)).mean().as_quat(scalar_first=True)
    return mean if mean[0] >= 0 else -mean


def unwrap_rotvec(rotvec) -> np.ndarray:
    """Make a sequence of rotation vectors continuous across the 180-degree cut.

    ``as_rotvec`` returns the shortest vector, |r| <= pi, which jumps from about pi u to
    about -pi u when a trajectory's offset from the mean rotation passes 180 degrees (a
    ring carried round a 270-degree bend does). r and (|r| + 2 pi n) r / |r| (any integer
    n, negative allowed) are the same rotation, so along the sequence the axis sign is
    kept continuous and the angle unwrapped; sequences that stay within 180 degrees are
    returned unchanged.

    Args:
        rotvec: shape (T, 3), consecutive samples of one trajectory.

    Returns:
        shape (T, 3), the same rotations, continuous in time.
    """
    r = np.asarray(rotvec, dtype=float)
    theta = np.linalg.norm(r, axis=1)
    if len(r) < 2 or theta.max() < 0.5 * np.pi:
        return r.copy()
    axis = np.divide(r, theta[:, None], out=np.zeros_like(r), where=theta[:, None] > 0)
    # Rows with a (near) zero angle have no axis: carry the previous one.
    valid = theta > 1e-9
    idx = np.where(valid, np.arange(len(r)), 0)
    np.maximum.accumulate(idx, out=idx)
    axis = axis[idx]
    if not valid[0]:
        axis[: np.argmax(valid)] = axis[np.argmax(valid)] if valid.any() else 0.0
    dots = np.einsum("ij,ij->i", axis[1:], axis[:-1])
    sign = np.concatenate([[1.0], np.where(np.cumsum(dots < 0) % 2 == 1, -1.0, 1.0)])
    phi = np.unwrap(sign * theta)
    return (phi * sign)[:, None] * axis


def quat_log(q, q_ref, warn: bool = True) -> np.ndarray:
    """Rotation vectors of ``q`` relative to ``q_ref`` (body frame): log(q_ref^-1 q).

    Args:
        q: shape (4,) or (N, 4).
        q_ref: shape (4,), the tangent point (usually :func:`mean_rotation`).

    Returns:
        shape (N, 3) rotation vectors in radians, norms in [0, pi]. q and -q give the
        same vector.

    Warns:
        RuntimeWarning: some offsets exceed 0.9 pi, close to the cut locus where the
        log map jumps (use :func:`unwrap_rotvec` on trajectories, as
        :func:`ringrail.learners.preprocess.poses_to_features` does).
    """
    ref = _to_rotation(as_quaternions(q_ref, "q_ref")[0])
    rotvec = (ref.inv() * _to_rotation(as_quaternions(q))).as_rotvec()
    angle = np.linalg.norm(rotvec, axis=1)
    if warn and angle.size and angle.max() > 0.9 * np.pi:
        warnings.warn(
            f"orientations up to {np.degrees(angle.max()):.0f} deg from the mean rotation: the "
            "log map is discontinuous at 180 deg, so tangent-space learning may break",
            RuntimeWarning,
            stacklevel=2,
        )
    return rotvec


def quat_exp(rotvec, q_ref) -> np.ndarray:
    """Inverse of :func:`quat_log`: q = q_ref * exp(rotvec).

    Args:
        rotvec: shape (3,) or (N, 3) rotation vectors (radians).
        q_ref: shape (4,).

    Returns:
        shape (N, 4) unit quaternions (qw, qx, qy, qz), signs continuous along N with
        qw >= 0 for the first row.
    """
    r = np.asarray(rotvec, dtype=float)
    if r.ndim == 1:
        r = r[None, :]
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"rotvec must have shape (3,) or (N, 3), got shape {np.shape(rotvec)!r}")
    ref = _to_rotation(as_quaternions(q_ref, "q_ref")[0])
    q = (ref * Rotation.from_rotvec(r)).as_quat(scalar_first=True)
    return make_continuous(q)


def make_continuous(q) -> np.ndarray:
    """Flip quaternion signs so consecutive rows have a non-negative dot product.

    Args:
        q: shape (N, 4).

    Returns:
        shape (N, 4), same rotations, first row with qw >= 0.
    """
    q = np.array(q, dtype=float, copy=True)
    if len(q) == 0:
        return q
    if q[0, 0] < 0:
        q[0] = -q[0]
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    # A sign flip at row i flips every later row relative to the first one.
    flips = np.cumsum(dots < 0) % 2 == 1
    q[1:][flips] *= -1.0
    return q
