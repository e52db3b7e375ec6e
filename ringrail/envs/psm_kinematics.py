"""dVRK classic PSM kinematics (modified DH) and damped-least-squares IK.

Plain numpy apart from MuJoCo's 6x6 Cholesky helpers in the IK step.

The numbers are those of the dVRK's public PSM kinematic files (see
``ringrail/assets/README.md``); ``ringrail/assets/psm.xml`` places its MuJoCo bodies on
exactly these frames, and a test checks that both agree. The joint limits are written
only in ``psm.xml``: ``LOWER`` and ``UPPER`` are read from it when this module loads.

Joint order: yaw, pitch, insertion, roll, wrist pitch, wrist yaw (the jaws do not move
the held ring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ringrail.assets import asset_path
from ringrail.envs.limits import ARM_JOINTS, JointLimits
from ringrail.geometry.rotations import quat_to_mat

H = np.pi / 2
# (alpha, a, offset, d, type) of each modified-DH row: T_i = Rx(alpha) Tx(a) Rz(theta) Tz(d).
DH_ROWS = (
    (+H, 0.0, +H, 0.0, "R"),  # outer yaw
    (-H, 0.0, -H, 0.0, "R"),  # outer pitch
    (+H, 0.0, -0.4318, 0.0, "P"),  # insertion: d = q - 0.4318
    (0.0, 0.0, 0.0, 0.4162, "R"),  # instrument roll
    (-H, 0.0, -H, 0.0, "R"),  # wrist pitch
    (-H, 0.0091, -H, 0.0, "R"),  # wrist yaw
)
JOINT_NAMES = ARM_JOINTS
# The arm's limits as psm.xml writes them (loading the arm alone takes a few ms).
PSM_LIMITS = JointLimits.from_model(mujoco.MjModel.from_xml_path(asset_path("psm.xml")))
LOWER, UPPER = PSM_LIMITS.lower, PSM_LIMITS.upper
# Tool tip in the wrist-yaw frame: 10.2 mm along y6; tool z (approach) = y6.
TOOL_TIP = np.array(
    [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0102], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
# Held ring in the tool-tip frame: jaws grip the top of the ring's tube, so the ring
# centre is one core radius further along tool z; ring x = -tool z (up to the jaws),
# ring y = tool x, ring z (axis) = -tool y.
RING_IN_TIP_ROT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
# Base (RCM) orientation in the world: rotated by pi about z (see psm.xml).
BASE_QUAT = np.array([0.0, 0.0, 0.0, 1.0])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def _fixed_parts() -> list[np.ndarray]:
    """Constant part of each row, so T_i = T_{i-1} A_i J(q_i) with J a pure z motion."""
    out = []
    for alpha, a, offset, d, kind in DH_ROWS:
        if kind == "R":
            out.append(_rx(alpha) @ _trans(x=a) @ _rz(offset) @ _trans(z=d))
        else:
            out.append(_rx(alpha) @ _trans(x=a) @ _trans(z=offset))
    return out


_FIXED = _fixed_parts()


@dataclass
class IKResult:
    """Outcome of :meth:`PSMKinematics.ik`.

    Attributes:
        q: joint positions, shape (6,), within the limits.
        pos_error: remaining position error, metres.
        rot_error: remaining orientation error, radians.
        iterations: DLS iterations used.
        success: both errors below the tolerances.
    """

    q: np.ndarray
    pos_error: float
    rot_error: float
    iterations: int
    success: bool


class PSMKinematics:
    """Forward kinematics, Jacobian and IK of the PSM holding a ring.

    Args:
        rcm: world position of the remote centre of motion, shape (3,).
        ring_core_radius: distance from the jaws' grip point to the ring centre, m.
        base_quat: world orientation of the PSM base (w x y z).
    """

    def __init__(self, rcm, ring_core_radius: float, base_quat=BASE_QUAT) -> None:
        self.rcm = np.asarray(rcm, dtype=float).copy()
        self.base = np.eye(4)
        self.base[:3, :3] = quat_to_mat(np.asarray(base_quat, dtype=float))
        self.base[:3, 3] = self.rcm
        ring = np.eye(4)
        ring[:3, :3] = RING_IN_TIP_ROT
        ring[2, 3] = ring_core_radius
        self.tip_to_ring = ring
        self.ee = TOOL_TIP @ ring  # wrist-yaw frame -> ring frame
        self.lower, self.upper = LOWER.copy(), UPPER.copy()

    # ------------------------------------------------------------------ forward
    def frames(self, q) -> list[np.ndarray]:
        """World transforms (4, 4) of the six DH frames at joint positions q (6,)."""
        t = self.base
        out = []
        for i, fixed in enumerate(_FIXED):
            t = t @ fixed
            if DH_ROWS[i][4] == "R":
                c, s = np.cos(q[i]), np.sin(q[i])
                m = t.copy()
                m[:3, 0] = c * t[:3, 0] + s * t[:3, 1]
                m[:3, 1] = -s * t[:3, 0] + c * t[:3, 1]
                t = m
            else:
                t = t.copy()
                t[:3, 3] = t[:3, 3] + q[i] * t[:3, 2]
            out.append(t)
        return out

    def fk(self, q) -> np.ndarray:
        """Ring-centre transform (4, 4) in the world at joint positions q, shape (6,)."""
        return self.frames(q)[-1] @ self.ee

    def tip_fk(self, q) -> np.ndarray:
        """Tool-tip transform (4, 4) in the world (the jaws' grip point)."""
        return self.frames(q)[-1] @ TOOL_TIP

    def jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Geometric Jacobian of the ring centre.

        Returns:
            (J, T): J shape (6, 6), rows linear velocity then angular velocity (world
            frame), columns joints; T the ring transform (4, 4).
        """
        fr = self.frames(q)
        t = fr[-1] @ self.ee
        p = t[:3, 3]
        jac = np.empty((6, 6))
        for i, f in enumerate(fr):
            z = f[:3, 2]
            if DH_ROWS[i][4] == "R":
                jac[:3, i] = np.cross(z, p - f[:3, 3])
                jac[3:, i] = z
            else:
                jac[:3, i] = z
                jac[3:, i] = 0.0
        return jac, t

    # ------------------------------------------------------------------ inverse
    def ik(self, target_pos, target_rot, q0, **kwargs) -> IKResult:
        """Damped-least-squares IK on these kinematics; see :func:`dls_ik` for kwargs.

        Args:
            target_pos: ring-centre position, shape (3,), world.
            target_rot: ring orientation matrix, shape (3, 3), world.
            q0: start joints, shape (6,) (warm start; clipped to the limits).
        """

        def jac(q):
            j, t = self.jacobian(q)
            return j, t[:3, 3], t[:3, :3]

        return dls_ik(jac, target_pos, target_rot, q0, self.lower, self.upper, **kwargs)


def dls_ik(
    jac_fn,
    target_pos,
    target_rot,
    q0,
    lower,
    upper,
    tol_pos: float = 1e-5,
    tol_rot: float = 1e-4,
    max_iter: int = 50,
    damping: float = 1e-3,
    rot_weight: float = 0.02,
) -> IKResult:
    """Damped-least-squares IK with joint limits; the RCM holds by construction.

    Joints at a limit that a step would push further out are held for that step (an
    active set, recomputed every iteration), so the other joints keep reducing the
    error; any remaining overshoot is clipped to the limits.

    Args:
        jac_fn: ``q -> (J (6, n), position (3,), rotation (3, 3))`` of the ring centre,
            J rows linear then angular velocity in the world frame.
        target_pos: shape (3,), world, metres.
        target_rot: shape (3, 3), world.
        q0: warm start, shape (n,); clipped to the limits.
        lower, upper: joint limits, shape (n,).
        tol_pos: position tolerance, metres.
        tol_rot: orientation tolerance, radians.
        max_iter: iteration cap.
        damping: DLS damping lambda (in metres of weighted error).
        rot_weight: metres per radian weighing orientation against position.

    Returns:
        :class:`IKResult`.
    """
    q = np.minimum(np.maximum(np.asarray(q0, dtype=float), lower), upper)
    tp = np.asarray(target_pos, dtype=float)
    tr = np.asarray(target_rot, dtype=float)
    w = np.array((1.0, 1.0, 1.0, rot_weight, rot_weight, rot_weight))
    wcol = w[:, None]
    lam2 = damping**2
    ep = er = np.inf
    best = None
    for it in range(max_iter + 1):
        jac, pos, rot = jac_fn(q)
        dp = tp - pos
        dr = rotation_error(tr, rot)
        ep, er = math.sqrt(float(dp @ dp)), math.sqrt(float(dr @ dr))
        cost = ep * ep + (rot_weight * er) ** 2
        if best is None or cost < best[0]:
            best = (cost, q, ep, er)
        elif cost > best[0]:
            # The last step made things worse (far from the target, where the linear model
            # is poor): go back and damp harder, as Levenberg-Marquardt does.
            lam2 *= 4.0
            q = best[1]
            jac, pos, rot = jac_fn(q)
            dp = tp - pos
            dr = rotation_error(tr, rot)
            ep, er = best[2], best[3]
        if (ep < tol_pos and er < tol_rot) or it == max_iter:
            break
        e = np.concatenate([dp, dr]) * w
        j = jac * wcol
        dq = _dls_step(j, e, lam2)
        qn = q + dq
        inside = float((qn - lower).min()) >= 0.0 and float((upper - qn).min()) >= 0.0
        if not inside:
            # Some joint would leave its range: hold the joints at a limit that the step
            # pushes outwards (an active set) and let the others take up the error.
            low, high = q <= lower, q >= upper
            for _ in range(3):
                push = (low & (dq < 0)) | (high & (dq > 0))
                if not push.any():
                    break
                j = j.copy()
                j[:, push] = 0.0
                dq = _dls_step(j, e, lam2)
        big = float(np.abs(dq).max())
        if big > 0.5:  # keep far-off starts from leaping across the workspace
            dq *= 0.5 / big
            inside = False
        if not inside:
            qn = np.minimum(np.maximum(q + dq, lower), upper)
        q = qn
        if lam2 > damping**2:
            lam2 = max(lam2 / 2.0, damping**2)
    if best is not None and best[0] < ep * ep + (rot_weight * er) ** 2:
        _, q, ep, er = best
    return IKResult(q, ep, er, it, ep < tol_pos and er < tol_rot)


def _dls_step(j: np.ndarray, e: np.ndarray, lam2: float) -> np.ndarray:
    """dq = J^T (J J^T + lambda^2 I)^-1 e, by MuJoCo's small dense Cholesky (fast for 6x6)."""
    a = j @ j.T
    a.flat[:: a.shape[0] + 1] += lam2
    x = np.empty(a.shape[0])
    mujoco.mju_cholFactor(a, 0.0)
    mujoco.mju_cholSolve(x, a, e)
    return j.T @ x


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (world frame) taking ``current`` to ``target``, shape (3,)."""
    r = target @ current.T
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    cos = min(max(0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0), -1.0), 1.0)
    s = math.sqrt(float(v @ v))
    if s < 1e-9:
        if cos > 0:
            return 0.5 * v
        # 180 deg: axis from the largest column of r + I.
        m = r + np.eye(3)
        axis = m[:, int(np.argmax(np.diag(m)))]
        return np.pi * axis / np.linalg.norm(axis)
    return v * (math.atan2(0.5 * s, cos) / s)
