"""Rotations, one module for the whole package: unit quaternions in MuJoCo's (w, x, y, z)
order, rotation vectors, log/exp maps, slerp, rotation matrices.

Every function takes one rotation, shape (4,) / (3,) / (3, 3), or a stack, shape
(N, 4) / (N, 3) / (N, 3, 3) (products broadcast). One rotation takes a scalar path in
plain Python floats, about a microsecond a call on an idle machine and 10-60x faster
than scipy's ``Rotation`` for one rotation; stacks take vectorised numpy, which beats
scipy for products and logarithms but not for matrices (``benchmarks/
bench_rotations.py``). MuJoCo's ``mju_mulQuat``, ``mju_quat2Vel`` and ``mju_quat2Mat``
are faster still from Python for one rotation (about 0.6-0.8 us against 1-3 us in the
same run): callers that already hold MuJoCo and an output array in a hot loop (the env)
may keep them, and the agreement test checks them against this module. This module
does not use them because it must not import MuJoCo (learners use it) and imports no
scipy either.

Conventions:

- ``quat_mul(a, b)`` is the Hamilton product: apply ``b`` first, then ``a``.
- Rotation vectors are axis times angle (radians); ``quat_to_rotvec`` returns the
  shortest one, angle in [0, pi].
- ``q`` and ``-q`` are the same rotation; :func:`normalize_quat` picks w >= 0 and
  :func:`make_continuous` makes a sequence's signs continuous.
- The tangent space about a reference rotation ``q_ref`` (learners regress vectors, not
  quaternion components) is the body-frame offset: ``quat_log(q, q_ref) =
  log(q_ref^-1 q)`` and ``quat_exp(r, q_ref) = q_ref exp(r)``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ringrail.errors import InvalidParameterError

__all__ = [
    "as_quaternions",
    "normalize_quat",
    "quat_mul",
    "quat_conj",
    "quat_rotate",
    "quat_to_mat",
    "mat_to_quat",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "quat_angle",
    "quat_slerp",
    "make_continuous",
    "unwrap_rotvec",
    "mean_rotation",
    "quat_log",
    "quat_exp",
]

# Below this angle (rad) the series of sin(x/2)/x is exact to round-off.
_SMALL_ANGLE = 1e-8
# Above this dot product (arcs under ~5e-4 rad) slerp falls back to normalised lerp,
# whose error, ~theta^3, is then below 1e-10 rad; the usual 0.9995 would err by 4e-8.
_SLERP_LINEAR = 1.0 - 1e-7


def _last_axis(x: np.ndarray, size: int, name: str) -> None:
    if x.ndim == 0 or x.shape[-1] != size:
        raise InvalidParameterError(
            f"{name} must have shape ({size},) or (N, {size}), got shape {x.shape}"
        )


def _as_rows(x: ArrayLike, size: int, name: str) -> np.ndarray:
    """``x`` as a float array of shape (N, size); shape (size,) becomes (1, size)."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != size:
        raise InvalidParameterError(
            f"{name} must have shape ({size},) or (N, {size}), got shape {np.shape(x)!r}"
        )
    return arr


def as_quaternions(q: ArrayLike, name: str = "q") -> np.ndarray:
    """Validate and normalise quaternions.

    Args:
        q: array-like, shape (4,) or (N, 4), order (qw, qx, qy, qz); need not be unit.
        name: argument name quoted in error messages.

    Returns:
        Unit quaternions, shape (N, 4) (a single quaternion gives N = 1).

    Raises:
        InvalidParameterError: wrong shape, non-finite values or a (near) zero norm.
    """
    arr = _as_rows(q, 4, name)
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        raise InvalidParameterError(
            f"{name} contains non-finite values: {arr[~finite][:1]!r} at row "
            f"{int(np.argmin(finite))}"
        )
    norm = np.linalg.norm(arr, axis=1)
    if np.any(norm < 1e-9):
        raise InvalidParameterError(
            f"{name} contains a zero-norm quaternion at row {int(np.argmin(norm))!r}"
        )
    return arr / norm[:, None]


def normalize_quat(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with a non-negative w (the same rotations, one sign each).

    Args:
        q: shape (4,) or (N, 4), w x y z. A zero quaternion is returned as zeros.

    Returns:
        Array of the same shape.
    """
    q = np.asarray(q, dtype=float)
    _last_axis(q, 4, "q")
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if n == 0.0:
            return np.zeros(4)
        n = -n if w < 0 else n
        return np.array([w / n, x / n, y / n, z / n])
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(n > 0, n, 1.0)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``).

    Args:
        a: shape (4,) or (N, 4).
        b: shape (4,) or (N, 4); broadcast against ``a``.

    Returns:
        shape (4,) or the broadcast shape.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1 and a.size == 4 and b.size == 4:
        aw, ax, ay, az = a.tolist()
        bw, bx, by, bz = b.tolist()
        return np.array(
            [
                aw * bw - ax * bx - ay * by - az * bz,
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
            ]
        )
    _last_axis(a, 4, "a")
    _last_axis(b, 4, "b")
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion); a new array of the same shape."""
    q = np.array(q, dtype=float)
    _last_axis(q, 4, "q")
    q[..., 1:] *= -1.0
    return q


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors by unit quaternions: ``q v q^-1``.

    Args:
        q: shape (4,) or (N, 4), unit.
        v: shape (3,) or (N, 3); broadcast against ``q``.

    Returns:
        The rotated vectors, the broadcast shape (..., 3).
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    _last_axis(q, 4, "q")
    _last_axis(v, 3, "v")
    w = q[..., :1]
    u = q[..., 1:]
    # v' = v + 2 u x (u x v + w v), two cross products instead of a matrix.
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Quaternions (w x y z, normalised here) to rotation matrices.

    Args:
        q: shape (4,) or (N, 4).

    Returns:
        shape (3, 3) or (N, 3, 3).
    """
    q = np.asarray(q, dtype=float)
    _last_axis(q, 4, "q")
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        s = 2.0 / (w * w + x * x + y * y + z * z)  # normalises as it goes
        return np.array(
            [  # a flat list then a reshape: twice as fast as nested lists
                1 - s * (y * y + z * z),
                s * (x * y - w * z),
                s * (x * z + w * y),
                s * (x * y + w * z),
                1 - s * (x * x + z * z),
                s * (y * z - w * x),
                s * (x * z - w * y),
                s * (y * z + w * x),
                1 - s * (x * x + y * y),
            ]
        ).reshape(3, 3)
    q = q.reshape(-1, 4)
    w, x, y, z = (q * np.sqrt(2.0 / np.einsum("ij,ij->i", q, q))[:, None]).T
    m = np.empty((q.shape[0], 3, 3))
    m[:, 0, 0] = 1 - (y * y + z * z)
    m[:, 0, 1] = x * y - w * z
    m[:, 0, 2] = x * z + w * y
    m[:, 1, 0] = x * y + w * z
    m[:, 1, 1] = 1 - (x * x + z * z)
    m[:, 1, 2] = y * z - w * x
    m[:, 2, 0] = x * z - w * y
    m[:, 2, 1] = y * z + w * x
    m[:, 2, 2] = 1 - (x * x + y * y)
    return m


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices to unit quaternions (w x y z), robust everywhere (Shepperd).

    Args:
        m: shape (3, 3) or (N, 3, 3).

    Returns:
        shape (4,) or (N, 4), with w >= 0.
    """
    m = np.asarray(m, dtype=float)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise InvalidParameterError(f"m must have shape (3, 3) or (N, 3, 3), got {m.shape}")
    single = m.ndim == 2
    m = m.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    q = np.empty((m.shape[0], 4))
    # Per matrix, divide by the largest of (w, x, y, z): no cancellation.
    k = np.argmax(np.concatenate([tr[:, None], diag], axis=1), axis=1)
    for case in range(4):
        idx = np.nonzero(k == case)[0]
        if idx.size == 0:
            continue
        r = m[idx]
        d01, d02, d12 = r[:, 0, 1] - r[:, 1, 0], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 2] - r[:, 2, 1]
        s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
        if case == 0:
            s = np.sqrt(1.0 + tr[idx]) * 2.0
            q[idx] = np.stack([0.25 * s, -d12 / s, d02 / s, -d01 / s], axis=1)
        elif case == 1:
            s = np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2]) * 2.0
            q[idx] = np.stack([-d12 / s, 0.25 * s, s01 / s, s02 / s], axis=1)
        elif case == 2:
            s = np.sqrt(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2]) * 2.0
            q[idx] = np.stack([d02 / s, s01 / s, 0.25 * s, s12 / s], axis=1)
        else:
            s = np.sqrt(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1]) * 2.0
            q[idx] = np.stack([-d01 / s, s02 / s, s12 / s, 0.25 * s], axis=1)
    q = normalize_quat(q)
    return q[0] if single else q


def rotvec_to_quat(v: np.ndarray) -> np.ndarray:
    """The exponential map: rotation vectors (axis times angle, rad) to unit quaternions.

    Args:
        v: shape (3,) or (N, 3).

    Returns:
        shape (4,) or (N, 4); w = cos(angle / 2), negative for angles above pi.
    """
    v = np.asarray(v, dtype=float)
    _last_axis(v, 3, "v")
    if v.ndim == 1:
        x, y, z = v.tolist()
        angle = math.sqrt(x * x + y * y + z * z)
        k = 0.5 - angle * angle / 48.0 if angle < _SMALL_ANGLE else math.sin(0.5 * angle) / angle
        return np.array([math.cos(0.5 * angle), k * x, k * y, k * z])
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    small = angle < _SMALL_ANGLE
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(0.5 * angle), v * k], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """The logarithm map: quaternions (normalised here) to the shortest rotation vectors.

    Args:
        q: shape (4,) or (N, 4).

    Returns:
        shape (3,) or (N, 3), angle (the norm) in [0, pi]; q and -q give the same vector.
    """
    q = np.asarray(q, dtype=float)
    _last_axis(q, 4, "q")
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        if w < 0:  # the same rotation, the shortest angle
            w, x, y, z = -w, -x, -y, -z
        s = math.sqrt(x * x + y * y + z * z)
        # atan2 needs no unit norm; the small-angle branch (2 / w) normalises by |q| ~ w.
        k = 2.0 / (w or 1.0) if s <= _SMALL_ANGLE * w else 2.0 * math.atan2(s, w) / s
        return np.array([k * x, k * y, k * z])
    unit = normalize_quat(q)
    ws = unit[..., :1]
    xyz = unit[..., 1:]
    sin_half = np.linalg.norm(xyz, axis=-1, keepdims=True)
    small = sin_half < _SMALL_ANGLE
    angle = 2.0 * np.arctan2(sin_half, ws)
    scale = np.where(
        small, 2.0 / np.where(ws == 0, 1.0, ws), angle / np.where(small, 1.0, sin_half)
    )
    return xyz * scale


def quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """Angle (rad, in [0, pi]) of the rotation between ``a`` and ``b``, broadcast.

    Args:
        a: shape (4,) or (N, 4).
        b: shape (4,) or (N, 4).

    Returns:
        A float for two single quaternions, else shape (N,).
    """
    a = normalize_quat(a)
    b = normalize_quat(b)
    d = np.abs(np.sum(a * b, axis=-1))
    # 2 atan2(|a - b| form) would be better conditioned near 0; arccos is within 1e-8
    # rad of it there, far below any tolerance this package uses.
    angle = 2.0 * np.arccos(np.clip(d, 0.0, 1.0))
    return float(angle) if np.ndim(angle) == 0 else angle


def quat_slerp(q0: np.ndarray, q1: np.ndarray, frac: float | np.ndarray) -> np.ndarray:
    """Spherical linear interpolation from ``q0`` to ``q1`` along the shortest arc.

    Args:
        q0: shape (4,) or (N, 4), unit.
        q1: shape (4,) or (N, 4), unit.
        frac: interpolation fraction(s), 0 gives ``q0`` and 1 gives ``q1`` (or ``-q1``,
            the same rotation); a scalar, or shape (M,) for M samples of one arc
            (single ``q0``, ``q1``) or (N,) per pair.

    Returns:
        shape (4,) for a single pair and scalar ``frac``, else (M, 4) or (N, 4).
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    if q0.ndim == 1 and q1.ndim == 1 and np.ndim(frac) == 0 and q0.size == 4 and q1.size == 4:
        t = float(frac)
        dot = float(q0 @ q1)
        if dot < 0:
            q1, dot = -q1, -dot
        if dot > _SLERP_LINEAR:
            q = q0 + t * (q1 - q0)
            return q / math.sqrt(float(q @ q))
        theta = math.acos(min(1.0, dot))
        s = math.sin(theta)
        return (math.sin((1.0 - t) * theta) * q0 + math.sin(t * theta) * q1) / s
    _last_axis(q0, 4, "q0")
    _last_axis(q1, 4, "q1")
    ts = np.asarray(frac, dtype=float)[..., None]
    dots = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dots < 0, -q1, q1)
    dots = np.abs(dots)
    thetas = np.arccos(np.clip(dots, -1.0, 1.0))
    linear = dots > _SLERP_LINEAR
    sines = np.where(linear, 1.0, np.sin(thetas))
    w0 = np.where(linear, 1.0 - ts, np.sin((1.0 - ts) * thetas) / sines)
    w1 = np.where(linear, ts, np.sin(ts * thetas) / sines)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def make_continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so consecutive rows have a non-negative dot product.

    Args:
        q: shape (N, 4).

    Returns:
        shape (N, 4), a new array of the same rotations, the first row with w >= 0.
    """
    q = np.array(q, dtype=float, copy=True)
    if len(q) == 0:
        return q
    _last_axis(q, 4, "q")
    if q[0, 0] < 0:
        q[0] = -q[0]
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    # A sign flip at row i flips every later row relative to the first one.
    flips = np.cumsum(dots < 0) % 2 == 1
    q[1:][flips] *= -1.0
    return q


def unwrap_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Make a sequence of rotation vectors continuous across the 180-degree cut.

    The shortest vector, |r| <= pi, jumps from about pi u to about -pi u when a
    trajectory's offset from the reference passes 180 degrees (a ring carried round a
    270-degree bend does). r and (|r| + 2 pi n) r / |r| (any integer n, negative
    allowed) are the same rotation, so along the sequence the axis sign is kept
    continuous and the angle unwrapped; sequences within 90 degrees are returned
    unchanged.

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


def mean_rotation(q: np.ndarray) -> np.ndarray:
    """Chordal L2 mean of rotations, insensitive to the sign of each quaternion.

    The rotation minimising the summed squared Frobenius distances of the rotation
    matrices: the eigenvector of the largest eigenvalue of sum_i q_i q_i^T (Markley et
    al. 2007), as scipy's ``Rotation.mean``.

    Args:
        q: shape (4,) or (N, 4) quaternions (qw, qx, qy, qz).

    Returns:
        shape (4,), unit quaternion with qw >= 0.

    Raises:
        InvalidParameterError: as :func:`as_quaternions`.
    """
    unit = as_quaternions(q)
    _, vectors = np.linalg.eigh(unit.T @ unit)
    mean = vectors[:, -1]
    return mean if mean[0] >= 0 else -mean


def quat_log(q: np.ndarray, q_ref: np.ndarray, warn: bool = True) -> np.ndarray:
    """Rotation vectors of ``q`` relative to ``q_ref`` (body frame): log(q_ref^-1 q).

    Args:
        q: shape (4,) or (N, 4).
        q_ref: shape (4,), the tangent point (usually :func:`mean_rotation`).
        warn: warn when offsets approach the cut locus (below).

    Returns:
        shape (N, 3) rotation vectors in radians, norms in [0, pi]. q and -q give the
        same vector.

    Warns:
        RuntimeWarning: some offsets exceed 0.9 pi, close to the cut locus where the
        log map jumps (use :func:`unwrap_rotvec` on trajectories).
    """
    ref = as_quaternions(q_ref, "q_ref")[0]
    rotvec = quat_to_rotvec(quat_mul(quat_conj(ref), as_quaternions(q)))
    angle = np.linalg.norm(rotvec, axis=1)
    if warn and angle.size and angle.max() > 0.9 * np.pi:
        warnings.warn(
            f"orientations up to {np.degrees(angle.max()):.0f} deg from the mean rotation: "
            "the log map is discontinuous at 180 deg, so tangent-space learning may break",
            RuntimeWarning,
            stacklevel=2,
        )
    return rotvec


def quat_exp(rotvec: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Inverse of :func:`quat_log`: q = q_ref * exp(rotvec).

    Args:
        rotvec: shape (3,) or (N, 3) rotation vectors (radians).
        q_ref: shape (4,).

    Returns:
        shape (N, 4) unit quaternions (qw, qx, qy, qz), signs continuous along N with
        qw >= 0 for the first row.
    """
    r = _as_rows(rotvec, 3, "rotvec")
    ref = as_quaternions(q_ref, "q_ref")[0]
    return make_continuous(quat_mul(ref, rotvec_to_quat(r)))
