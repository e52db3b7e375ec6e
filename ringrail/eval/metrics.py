"""Per-rollout metrics on plain arrays.

Everything here works on numpy arrays so that it can be tested against hand-computed
values without MuJoCo: a rollout is a pose trajectory with per-step contact flags,
clearances and progress, as returned by ``RingRailEnv.execute``.

Definitions (all per rollout):

* ``success``: the ring reached the rail's end (``completion >= completion_threshold``)
  with zero contact steps.
* ``contact_steps``: number of control steps whose contact flag is set (the LED was on
  during at least one physics substep of that step); ``contact_fraction`` divides by the
  number of steps; ``contact_events`` counts rising edges of the flag (a step in contact
  whose predecessor was not; a rollout starting in contact counts one event at step 0).
* ``min_clearance`` / ``mean_clearance``: ring-to-wire surface distance (m), <= 0 in contact.
* ``completion``: the largest progress (fraction of arc length) reached.
* ``rmse_centreline``: RMS distance (m) of the ring centre to the wire's centreline.
* ``rmse_demo``: RMS position error (m) to the nearest successful demonstration, both
  resampled to a common normalised time; NaN when no demonstration succeeded. It mixes
  timing with shape: a faithful path traversed at another pace scores badly.
* ``rmse_demo_path``: the timing-free counterpart: RMS distance (m) of each rollout
  position to the closest point of a successful demonstration's path (a KD-tree
  search), for the demonstration that minimises it; NaN when none succeeded.
* ``path_length``: summed length (m) of the ring-centre path.
* ``jerk``: RMS magnitude of the third time derivative of position (m/s^3), by finite
  differences; ``angular_jerk``: RMS magnitude of the second derivative of the angular
  velocity (rad/s^3), the angular velocity being the body-frame rotation vector between
  consecutive quaternions divided by ``dt``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError

__all__ = [
    "METRIC_NAMES",
    "angular_velocity",
    "angular_jerk",
    "contact_events",
    "linear_jerk",
    "path_length",
    "path_rmse_to_nearest",
    "rmse_to_nearest",
    "rollout_metrics",
]

# Order of the metrics in tables; booleans/counts are aggregated like any other number.
METRIC_NAMES = (
    "success",
    "contact_steps",
    "contact_fraction",
    "contact_events",
    "min_clearance",
    "mean_clearance",
    "completion",
    "rmse_centreline",
    "rmse_demo",
    "rmse_demo_path",
    "path_length",
    "jerk",
    "angular_jerk",
    "cmd_jerk",
    "cmd_angular_jerk",
    "tracking_error_mean",
    "tracking_error_max",
)


def _as_1d(name: str, value, length: int | None = None, dtype=float) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != 1:
        raise InvalidParameterError(f"{name} must be 1-D, got shape {arr.shape!r}")
    if length is not None and arr.shape[0] != length:
        raise InvalidParameterError(f"{name} must have length {length}, got {arr.shape[0]!r}")
    if dtype is float and not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{name} contains non-finite values: {arr[~np.isfinite(arr)][:3]!r}"
        )
    return arr


def _as_poses(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 7 or arr.shape[0] < 1:
        raise InvalidParameterError(f"{name} must have shape (T, 7) with T >= 1, got {arr.shape!r}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidParameterError(
            f"{name} contains non-finite values, first at [{bad[0]}, {bad[1]}]: {arr[tuple(bad)]!r}"
        )
    return arr


def contact_events(contact) -> int:
    """Number of contact events: rising edges of the per-step contact flag.

    Args:
        contact: shape (T,), bool (or 0/1).

    Returns:
        The count of steps in contact whose previous step was not (step 0 counts when
        it is in contact).
    """
    c = np.asarray(contact).astype(bool).ravel()
    if c.size == 0:
        return 0
    return int(c[0]) + int(np.count_nonzero(c[1:] & ~c[:-1]))


def path_length(positions) -> float:
    """Summed Euclidean length of a polyline.

    Args:
        positions: shape (T, D).
    """
    p = np.asarray(positions, dtype=float)
    if p.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _rms_norm(v: np.ndarray) -> float:
    if v.shape[0] == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(v * v, axis=1))))


def linear_jerk(positions, dt: float) -> float:
    """RMS magnitude of the jerk (third derivative) of a sampled path.

    Uses the third forward difference divided by ``dt**3``, which is exact for cubic
    motion; NaN when fewer than 4 samples.

    Args:
        positions: shape (T, 3) metres, sampled every ``dt`` seconds.
        dt: sample period, seconds.

    Returns:
        RMS jerk in m/s^3.
    """
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    p = np.asarray(positions, dtype=float)
    return _rms_norm(np.diff(p, n=3, axis=0) / dt**3)


def angular_velocity(quaternions, dt: float) -> np.ndarray:
    """Body-frame angular velocity between consecutive orientations.

    Args:
        quaternions: shape (T, 4), qw qx qy qz (need not be sign-continuous).
        dt: sample period, seconds.

    Returns:
        shape (T - 1, 3), rad/s: ``log(R_t^-1 R_{t+1}) / dt``.
    """
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    q = np.asarray(quaternions, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InvalidParameterError(f"quaternions must have shape (T, 4), got {q.shape!r}")
    if q.shape[0] < 2:
        return np.zeros((0, 3))
    rot = Rotation.from_quat(q, scalar_first=True)
    rel = rot[:-1].inv() * rot[1:]
    return rel.as_rotvec() / dt


def angular_jerk(quaternions, dt: float) -> float:
    """RMS magnitude of the angular jerk (second derivative of angular velocity).

    Args:
        quaternions: shape (T, 4), qw qx qy qz.
        dt: sample period, seconds.

    Returns:
        RMS angular jerk in rad/s^3; NaN when fewer than 4 samples.
    """
    w = angular_velocity(quaternions, dt)
    return _rms_norm(np.diff(w, n=2, axis=0) / dt**2)


def _resample(path: np.ndarray, n: int) -> np.ndarray:
    """Linear resampling of a (T, D) path to n samples over normalised time."""
    src = np.linspace(0.0, 1.0, path.shape[0])
    dst = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.interp(dst, src, path[:, d]) for d in range(path.shape[1])])


def _references(references: Sequence, dim: int, min_len: int) -> list[np.ndarray]:
    """The reference paths as float arrays, each checked to be (T_i >= min_len, dim)."""
    out = []
    for i, ref in enumerate(references):
        r = np.asarray(ref, dtype=float)
        if r.ndim != 2 or r.shape[1] != dim or r.shape[0] < min_len:
            raise InvalidParameterError(
                f"references[{i}] must have shape (T_i >= {min_len}, {dim}), got {r.shape!r}"
            )
        out.append(r)
    return out


def rmse_to_nearest(positions, references: Sequence) -> float:
    """RMS position error to the nearest of several reference paths.

    Each reference is resampled (linearly, over normalised time 0..1) to the length of
    ``positions``; the error is the RMS Euclidean distance at equal normalised time, and
    the smallest over references is returned.

    Args:
        positions: shape (T, D).
        references: sequence of arrays of shape (T_i, D), T_i >= 2.

    Returns:
        The smallest RMSE, or NaN when ``references`` is empty.
    """
    p = np.asarray(positions, dtype=float)
    errs = [_rms_norm(p - _resample(r, p.shape[0])) for r in _references(references, p.shape[1], 2)]
    return min(errs, default=float("nan"))


def path_rmse_to_nearest(positions, references: Sequence) -> float:
    """RMS closest-point distance to the nearest of several reference paths.

    For each reference, every position is matched to the reference's closest sample
    (``scipy.spatial.cKDTree``); the RMS of those distances is taken and the smallest over
    references returned. Time plays no part.

    Args:
        positions: shape (T, D).
        references: sequence of arrays of shape (T_i, D), T_i >= 1.

    Returns:
        The smallest RMS distance, or NaN when ``references`` is empty.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(positions, dtype=float)
    errs = [
        float(np.sqrt(np.mean(cKDTree(r).query(p)[0] ** 2)))
        for r in _references(references, p.shape[1], 1)
    ]
    return min(errs, default=float("nan"))


def rollout_metrics(
    pose,
    contact,
    clearance,
    progress,
    dt: float,
    *,
    centreline_distance=None,
    success_demo_positions: Sequence = (),
    commanded_pose=None,
    tracking_error=None,
    completion_threshold: float = 0.99,
) -> dict[str, float]:
    """All metrics of one rollout.

    Args:
        pose: shape (T, 7), reached ring-centre poses x y z qw qx qy qz.
        contact: shape (T,), bool, per-step contact flag.
        clearance: shape (T,), metres.
        progress: shape (T,), fraction of the rail's arc length, 0..1.
        dt: control period, seconds.
        centreline_distance: shape (T,), distance (m) of the ring centre to the wire's
            centreline (``Rail.closest(points)[1]``); NaN metric if omitted.
        success_demo_positions: sequence of (T_i, 3) positions of the successful demos.
        commanded_pose: shape (T, 7), the trajectory sent to the controller; its jerks
            measure the learner's own smoothness.
        tracking_error: shape (T,), metres.
        completion_threshold: progress fraction that counts as reaching the rail's end.

    Returns:
        dict with the keys of :data:`METRIC_NAMES` (``success`` as 0.0/1.0) plus
        ``n_steps`` and ``duration``.
    """
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    pose = _as_poses("pose", pose)
    n = pose.shape[0]
    c = np.asarray(contact)
    if c.shape != (n,):
        raise InvalidParameterError(f"contact must have shape ({n},), got {c.shape!r}")
    c = c.astype(bool)
    clr = _as_1d("clearance", clearance, n)
    prog = _as_1d("progress", progress, n)
    check_scalar(completion_threshold, "completion_threshold", min_val=0, max_val=1, closed="right")

    completion = float(prog.max())
    n_contact = int(np.count_nonzero(c))
    out = {
        "success": float(completion >= completion_threshold and n_contact == 0),
        "contact_steps": float(n_contact),
        "contact_fraction": n_contact / n,
        "contact_events": float(contact_events(c)),
        "min_clearance": float(clr.min()),
        "mean_clearance": float(clr.mean()),
        "completion": completion,
        "rmse_centreline": float("nan"),
        "rmse_demo": rmse_to_nearest(pose[:, :3], success_demo_positions),
        "rmse_demo_path": path_rmse_to_nearest(pose[:, :3], success_demo_positions),
        "path_length": path_length(pose[:, :3]),
        "jerk": linear_jerk(pose[:, :3], dt),
        "angular_jerk": angular_jerk(pose[:, 3:], dt),
        "cmd_jerk": float("nan"),
        "cmd_angular_jerk": float("nan"),
        "tracking_error_mean": float("nan"),
        "tracking_error_max": float("nan"),
        "n_steps": float(n),
        "duration": n * dt,
    }
    if centreline_distance is not None:
        d = _as_1d("centreline_distance", centreline_distance, n)
        out["rmse_centreline"] = float(np.sqrt(np.mean(d * d)))
    if commanded_pose is not None:
        cmd = _as_poses("commanded_pose", commanded_pose)
        out["cmd_jerk"] = linear_jerk(cmd[:, :3], dt)
        out["cmd_angular_jerk"] = angular_jerk(cmd[:, 3:], dt)
    if tracking_error is not None:
        e = _as_1d("tracking_error", tracking_error, n)
        out["tracking_error_mean"] = float(e.mean())
        out["tracking_error_max"] = float(e.max())
    return out
