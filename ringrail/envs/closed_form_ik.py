"""Closed-form inverse kinematics of the PSM holding the ring, from its RCM geometry.

The dVRK classic PSM's shaft always passes through the remote centre of motion (RCM);
the wrist-pitch axis z5 is perpendicular to both the shaft and the wrist-yaw axis z6, and
the wrist-yaw origin lies 9.1 mm from the wrist-pitch origin along x5 (modified DH,
``psm_kinematics.DH_ROWS``). So, for a target ring pose:

1. the wrist-yaw frame follows from the ring's fixed pose in it: origin o6, axes x6, z6;
2. RCM, o5 and o6 lie in the plane normal to z5, hence z5 = +-(z6 x (o6 - RCM)) / |...|
   (two wrist branches), x5 = z6 x z5 and o5 = o6 - a6 x5;
3. the shaft direction (o5 - RCM) / |o5 - RCM| gives yaw and pitch, its length the
   insertion;
4. roll, wrist pitch and wrist yaw are the angles of z5 about the shaft, of x5 about z5
   and of x6 about z6.

Among the branches (and roll +- 2 pi) within the joint limits the solution closest to a
seed is chosen (continuity when tracking). No iteration: the result is exact to rounding.

The same algebra runs on floats (one pose, :meth:`ClosedFormIK.solve`) and on numpy
arrays (a whole trajectory, :meth:`ClosedFormIK.solve_many`): elementwise IEEE
arithmetic in the same order, and ``math.atan2`` for every angle, so both give the same
joint positions bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from ringrail.envs.limits import ARM_JOINTS
from ringrail.envs.psm_kinematics import DH_ROWS

TWO_PI = 2.0 * math.pi
# Wrist-yaw origin from the wrist-pitch origin along x5 (DH row 6's a), metres.
WRIST_LINK = DH_ROWS[5][1]
# Insertion joint value minus the RCM-to-wrist-pitch distance (DH rows 3 and 4), metres.
INSERTION_OFFSET = -(DH_ROWS[2][2] + DH_ROWS[3][3])
# Below this |z6 x (o6 - RCM)|^2 (m^2) the wrist-yaw axis points at the RCM: the branch
# plane is undefined and the caller falls back to iterative IK.
_DEGENERATE = 1e-14
_TINY = 1e-300  # keeps 1 / sqrt(0) finite; never changes a non-degenerate value
# The wrist branches (signs of z5) in the order tried. The first is the one with the
# wrist-yaw origin on the RCM's side of z6, i.e. |wrist pitch| < 90 deg when the wrist is
# far from the RCM compared with the 9.1 mm wrist link; with the wrist pitch limited to
# +-80 deg at most one branch is then within the limits.
BRANCHES = (-1.0, 1.0)


def _wrist_frame(p: tuple, r: tuple, c: tuple) -> tuple:
    """The wrist-yaw frame of a target ring pose, in the base frame, relative to the RCM.

    Floats or equally shaped arrays throughout.

    Args:
        p: target ring-centre position (x, y, z), world.
        r: target ring rotation matrix, row-major (r00, r01, ..., r22), world.
        c: constants of :class:`ClosedFormIK` (base frame, ring in the wrist frame).

    Returns:
        ``(x6, z6, o6)``: axes and origin, 3-tuples each.
    """
    px, py, pz = p
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    (b00, b01, b02, b10, b11, b12, b20, b21, b22), (cx, cy, cz), u0, u2, w = c
    # World wrist-yaw axes x6 = R u0, z6 = R u2 and origin o6 = p - R w (relative to RCM).
    xw0 = r00 * u0[0] + r01 * u0[1] + r02 * u0[2]
    xw1 = r10 * u0[0] + r11 * u0[1] + r12 * u0[2]
    xw2 = r20 * u0[0] + r21 * u0[1] + r22 * u0[2]
    zw0 = r00 * u2[0] + r01 * u2[1] + r02 * u2[2]
    zw1 = r10 * u2[0] + r11 * u2[1] + r12 * u2[2]
    zw2 = r20 * u2[0] + r21 * u2[1] + r22 * u2[2]
    ox = px - (r00 * w[0] + r01 * w[1] + r02 * w[2]) - cx
    oy = py - (r10 * w[0] + r11 * w[1] + r12 * w[2]) - cy
    oz = pz - (r20 * w[0] + r21 * w[1] + r22 * w[2]) - cz
    # Into the base frame (B^T v): the yaw/pitch formulas are written there.
    return (
        (
            b00 * xw0 + b10 * xw1 + b20 * xw2,
            b01 * xw0 + b11 * xw1 + b21 * xw2,
            b02 * xw0 + b12 * xw1 + b22 * xw2,
        ),
        (
            b00 * zw0 + b10 * zw1 + b20 * zw2,
            b01 * zw0 + b11 * zw1 + b21 * zw2,
            b02 * zw0 + b12 * zw1 + b22 * zw2,
        ),
        (
            b00 * ox + b10 * oy + b20 * oz,
            b01 * ox + b11 * oy + b21 * oz,
            b02 * ox + b12 * oy + b22 * oz,
        ),
    )


def _branch(frame: tuple, sign: float, sqrt: Callable, atan2: Callable) -> tuple:
    """Joint positions of one wrist branch; floats or equally shaped arrays throughout.

    Args:
        frame: :func:`_wrist_frame`'s result.
        sign: +1.0 or -1.0, the wrist branch (the sign of z5).
        sqrt, atan2: ``math`` or numpy versions (atan2 elementwise, ``math.atan2``'s values).

    Returns:
        ``(q1, ..., q6, degeneracy)``: roll in (-pi, pi]; ``degeneracy`` is
        |z6 x (o6 - RCM)|^2 (branch undefined below ``_DEGENERATE``).
    """
    x6, (z6x, z6y, z6z), (dx, dy, dz) = frame
    # z5 = sign * (z6 x d) / |z6 x d|; x5 = z6 x z5.
    nx, ny, nz = z6y * dz - z6z * dy, z6z * dx - z6x * dz, z6x * dy - z6y * dx
    n2 = nx * nx + ny * ny + nz * nz
    f = sign / sqrt(n2 + _TINY)
    z5x, z5y, z5z = nx * f, ny * f, nz * f
    x5x, x5y, x5z = z6y * z5z - z6z * z5y, z6z * z5x - z6x * z5z, z6x * z5y - z6y * z5x
    # Shaft: RCM to the wrist-pitch origin o5 = o6 - a6 x5, direction (s1 c2, -s2, -c1 c2).
    sx, sy, sz = dx - WRIST_LINK * x5x, dy - WRIST_LINK * x5y, dz - WRIST_LINK * x5z
    length = sqrt(sx * sx + sy * sy + sz * sz)
    ux, uy, uz = sx / length, sy / length, sz / length
    c2 = sqrt(ux * ux + uz * uz)
    s1, c1, s2 = ux / c2, -uz / c2, -uy
    q1 = atan2(ux, -uz)
    q2 = atan2(-uy, c2)
    # Frame 3's x and y axes (base frame); roll turns y3 onto z5 about the shaft.
    x3x, x3y, x3z = -s1 * s2, -c2, c1 * s2
    y3x, y3z = -c1, -s1
    c4 = z5x * y3x + z5z * y3z
    s4 = -(z5x * x3x + z5y * x3y + z5z * x3z)
    q4 = atan2(s4, c4)
    x4x, x4y, x4z = c4 * x3x + s4 * y3x, c4 * x3y, c4 * x3z + s4 * y3z
    q5 = atan2(x4x * x5x + x4y * x5y + x4z * x5z, ux * x5x + uy * x5y + uz * x5z)
    q6 = atan2(x6[0] * x5x + x6[1] * x5y + x6[2] * x5z, x6[0] * z5x + x6[1] * z5y + x6[2] * z5z)
    return q1, q2, length + INSERTION_OFFSET, q4, q5, q6, n2


def _atan2_many(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Elementwise ``math.atan2`` (numpy's own may differ from libm in the last bit)."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), dtype=float, count=len(y))


def _quat_rows(quat: Any) -> tuple:
    """Row-major rotation matrix of unit quaternion(s) (w, x, y, z); floats or arrays."""
    w, x, y, z = quat
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return (
        1.0 - 2.0 * (yy + zz),
        2.0 * (xy - wz),
        2.0 * (xz + wy),
        2.0 * (xy + wz),
        1.0 - 2.0 * (xx + zz),
        2.0 * (yz - wx),
        2.0 * (xz - wy),
        2.0 * (yz + wx),
        1.0 - 2.0 * (xx + yy),
    )


class ClosedFormIK:
    """Exact PSM inverse kinematics of the ring centre, the constants read from a model.

    Args:
        model: a compiled model with the PSM (``psm_base``, the six arm joints) and the
            ring-centre site ``ring_center`` on the wrist-yaw link (the scene's
            kinematic model).
        lower, upper: joint limits, shape (6,).
    """

    def __init__(self, model: mujoco.MjModel, lower: np.ndarray, upper: np.ndarray) -> None:
        d = mujoco.MjData(model)
        mujoco.mj_kinematics(model, d)
        base = model.body("psm_base").id
        wrist = model.body(model.jnt_bodyid[model.joint(ARM_JOINTS[5]).id]).id
        site = model.site("ring_center").id
        r6 = d.xmat[wrist].reshape(3, 3)
        # The ring in the wrist-yaw frame (E, t): R6 = R E^T, o6 = p - R E^T t.
        e = r6.T @ d.site_xmat[site].reshape(3, 3)
        t = r6.T @ (d.site_xpos[site] - d.xpos[wrist])
        self._c = (
            tuple(d.xmat[base].tolist()),
            tuple(d.xpos[base].tolist()),
            tuple(e[0].tolist()),  # u0 = E^T e_x: x6 = R u0
            tuple(e[2].tolist()),  # u2 = E^T e_z: z6 = R u2
            tuple((e.T @ t).tolist()),
        )
        self.rcm = d.xpos[base].copy()
        self._lo = tuple(float(v) for v in lower)
        self._hi = tuple(float(v) for v in upper)

    def solve(self, pose: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        """Joint positions (6,) placing the ring at ``pose`` (7,, unit quaternion), roll the
        2 pi multiple nearest ``seed`` (6,); None if no solution is within the limits
        (out of reach, or the wrist singularity)."""
        v = pose.tolist()
        frame = _wrist_frame(v[:3], _quat_rows(v[3:]), self._c)
        s = seed.tolist()
        for sign in BRANCHES:
            q = self._within_limits(_branch(frame, sign, math.sqrt, math.atan2), s)
            if q is not None:
                return np.array(q)
        return None

    def solve_many(self, poses: np.ndarray, seed: np.ndarray) -> list[np.ndarray | None]:
        """:meth:`solve` for each row of ``poses`` (T, 7), each seeded by the previous
        row's solution (the first by ``seed``, (6,); after a None, by the last solution).

        The algebra runs on whole columns; only the roll's 2 pi multiple and the limit
        check are per row. Row for row the result equals :meth:`solve`'s, bit for bit.

        Returns:
            T entries: shape (6,) or None (see :meth:`solve`).
        """
        frame = _wrist_frame(
            tuple(poses[:, i] for i in range(3)),
            _quat_rows(tuple(poses[:, i] for i in range(3, 7))),
            self._c,
        )
        cols = [np.column_stack(_branch(frame, s, np.sqrt, _atan2_many)).tolist() for s in BRANCHES]
        out: list[np.ndarray | None] = []
        last = seed.tolist()
        for rows in zip(*cols):
            for row in rows:
                q = self._within_limits(row, last)
                if q is not None:
                    out.append(np.array(q))
                    last = q
                    break
            else:
                out.append(None)
        return out

    def _within_limits(self, branch: Any, seed: list[float]) -> list[float] | None:
        """The branch with roll shifted by the 2 pi multiple nearest the seed's, if that is
        within the limits (and the branch is defined), else None."""
        if branch[6] < _DEGENERATE:
            return None
        q = list(branch[:6])
        q[3] += TWO_PI * round((seed[3] - q[3]) / TWO_PI)
        lo, hi = self._lo, self._hi
        if q[3] > hi[3]:
            q[3] -= TWO_PI
        elif q[3] < lo[3]:
            q[3] += TWO_PI
        for i in range(6):
            if not lo[i] <= q[i] <= hi[i]:
                return None
        return q
