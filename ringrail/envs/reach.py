"""Can the PSM carry the threaded ring along a whole rail? The check rail generators use.

This module sees both the geometry (:class:`~ringrail.geometry.Rail`) and the arm
(:mod:`ringrail.envs.psm_kinematics`), which geometry itself must not import; the rail
families (:mod:`ringrail.geometry.families`) take its :func:`unusable_reason` as their
``usable`` predicate. It needs no compiled MuJoCo scene: the arm's forward kinematics
here are the same modified-DH chain the scene's MJCF is built on (a test checks that they
agree), so one check costs ~20-40 ms instead of a scene build.

A rail is *usable* when, for a ring centred and aligned on the wire every 2 mm of the
task segment (warm-started along the wire, as the environment does on construction):

- IK reaches the threaded pose to 0.1 mm and 0.005 rad (the environment's own check
  asks 0.5 mm and 0.01 rad, so a usable rail always passes it);
- every joint stays :data:`JOINT_MARGIN` inside its limits (room for an operator's
  deviations, and away from the wrist's singular pitch of +-90 deg beyond them);
- the jaws stay at least :data:`MIN_RCM_DEPTH` below the remote centre of motion, away
  from the RCM singularity where yaw and pitch no longer move the tip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ringrail.envs.psm_kinematics import JOINT_NAMES, LOWER, UPPER, PSMKinematics
from ringrail.errors import SceneError
from ringrail.geometry import Rail, RailSpec

# Height of the RCM above the wire's mean height, metres: like a port ~10 cm above the
# task, leaving the insertion joint mid-range over the whole rail.
DEFAULT_RCM_HEIGHT = 0.10
# Smallest distance of every joint from its limits (rad; m for the insertion joint).
JOINT_MARGIN = np.array([0.05, 0.05, 0.005, 0.05, 0.05, 0.05])
# Smallest distance of the jaws below the RCM, metres.
MIN_RCM_DEPTH = 0.03
POS_TOL, ROT_TOL = 1e-4, 5e-3
STEP = 0.002


def rcm_position(rail: Rail, rcm_height: float = DEFAULT_RCM_HEIGHT) -> np.ndarray:
    """Where the scene puts the PSM's remote centre of motion for a rail, shape (3,).

    Above the centre of the wire's bounding box, ``rcm_height`` over its mean height.
    """
    x = rail.dense_points
    centre = 0.5 * (x.min(axis=0) + x.max(axis=0))
    return np.array([centre[0], centre[1], float(x[:, 2].mean()) + rcm_height])


@dataclass(frozen=True)
class Reach:
    """Outcome of :func:`check_reach`.

    Attributes:
        usable: the rail passes every criterion of the module docstring.
        problem: why not (None when usable).
        margin: smallest distance of any joint from its limits along the rail, in units
            of :data:`JOINT_MARGIN` (>= 1 when usable; the *reachability margin*).
        limiting_joint: the joint where that margin is smallest.
        limiting_s: arc length (m) where it is smallest.
        min_rcm_depth: smallest distance of the jaws below the RCM, metres.
        max_ik_error: largest IK position error along the rail, metres.
    """

    usable: bool
    problem: str | None
    margin: float
    limiting_joint: str
    limiting_s: float
    min_rcm_depth: float
    max_ik_error: float

    def to_dict(self) -> dict:
        """JSON-able dict of the fields."""
        return dict(self.__dict__)


def check_reach(rail: Rail | RailSpec, rcm_height: float = DEFAULT_RCM_HEIGHT) -> Reach:
    """Follow the threaded ring along the task segment with IK and measure the margins.

    Args:
        rail: a :class:`Rail`, or a :class:`RailSpec` (built here; an infeasible one
            raises :class:`~ringrail.errors.SceneError`).
        rcm_height: RCM height above the wire's mean height, metres (as the env's).

    Returns:
        :class:`Reach`.
    """
    if isinstance(rail, RailSpec):
        rail = Rail(rail)
    rcm = rcm_position(rail, rcm_height)
    kin = PSMKinematics(rcm, rail.ring_core_radius)
    t0 = rail.tangent(rail.s_start)
    # The environment's seed: shaft roughly vertical, roll turned to the start heading.
    q = np.array([0.0, 0.0, 0.09, np.arctan2(t0[1], t0[0]), 0.0, 0.0])
    s_all = np.arange(rail.s_start, rail.s_end + 1e-9, STEP)
    poses = rail.threaded_pose(s_all)
    frames = rail.frames(s_all)
    worst = (np.inf, 0, 0.0)
    depth, max_err, problem = np.inf, 0.0, None
    for s, pose, rot in zip(s_all, poses, frames):
        res = kin.ik(pose[:3], rot, q, max_iter=100)
        max_err = max(max_err, res.pos_error)
        if res.pos_error > POS_TOL or res.rot_error > ROT_TOL:
            problem = (
                f"IK cannot place the threaded ring at s = {s:.4f} m (error "
                f"{res.pos_error * 1e3:.2f} mm, {res.rot_error:.3f} rad)"
            )
            break
        q = res.q
        room = np.minimum(q - LOWER, UPPER - q) / JOINT_MARGIN
        j = int(np.argmin(room))
        if room[j] < worst[0]:
            worst = (float(room[j]), j, float(s))
        tip = kin.tip_fk(q)[:3, 3]
        depth = min(depth, float(rcm[2] - tip[2]))
    margin, j, s_lim = worst
    if problem is None and margin < 1.0:
        problem = (
            f"joint {JOINT_NAMES[j]} comes within {margin * JOINT_MARGIN[j]:.4f} of its limit "
            f"at s = {s_lim:.4f} m (margin {JOINT_MARGIN[j]})"
        )
    if problem is None and depth < MIN_RCM_DEPTH:
        problem = (
            f"the jaws come within {depth * 1e3:.1f} mm of the RCM (< {MIN_RCM_DEPTH * 1e3:.0f} mm)"
        )
    return Reach(
        usable=problem is None,
        problem=problem,
        margin=float(margin),
        limiting_joint=JOINT_NAMES[j],
        limiting_s=s_lim,
        min_rcm_depth=float(depth),
        max_ik_error=float(max_err),
    )


def unusable_reason(spec: RailSpec) -> str | None:
    """The ``usable`` predicate of the rail families: None if usable, else the reason."""
    try:
        reach = check_reach(spec)
    except SceneError as exc:
        return str(exc)
    return reach.problem
