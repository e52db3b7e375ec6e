"""RingRail-v0: a dVRK-style PSM guides a ring along a curved wire without touching it."""

from __future__ import annotations

import math
import numbers
import os
import sys
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ringrail._validation import Interval, StrOptions, check_array, check_scalar, validate_params
from ringrail.envs.arm import PSMArm
from ringrail.envs.psm_kinematics import IKResult
from ringrail.envs.scene import DEFAULT_RCM_HEIGHT, load_scene
from ringrail.envs.task import RingRailTask
from ringrail.errors import InvalidParameterError, RingRailError, SceneError
from ringrail.geometry import Rail, as_rail_spec
from ringrail.geometry.rotations import normalize_quat, quat_mul, rotvec_to_quat

ACTION_MODES = ("delta", "pose", "joint")
RENDER_MODES = ("human", "rgb_array", "depth_array")
CAMERAS = ("overhead", "oblique")
RENDER_QUALITIES = ("fast", "high")
LED_OFF = np.array([0.3, 0.3, 0.3, 1.0], dtype=np.float32)
LED_ON = np.array([1.0, 0.12, 0.08, 1.0], dtype=np.float32)
# Reset noise at init_noise = 1: per-axis position std (m) and rotation std (rad), each
# truncated at 3 std so that a noisy start never touches the wire.
INIT_POS_STD = 3e-4
INIT_ROT_STD = 0.01
# IK must place the ring within this of a target for the rail to count as reachable.
REACH_TOL = 5e-4
# Delta mode: the target position stays within this of the measured ring centre, so that
# pushing against the wire cannot wind the target up (free-motion tracking lag is
# < 0.5 mm even at the largest delta, so this never binds away from contact).
MAX_TARGET_GAP = 3e-3
# gym.make's default time limit (without max_episode_steps): the time a careful operator
# needs to pass the rail (the nominal pace below: the slowest operator preset's, the
# expert's; its demos took 1.00-1.03x it on development rails), EPISODE_SLACK times over,
# and never less than the fixed 1000 steps (40 s) of earlier versions.
NOMINAL_SPEED = 0.018  # m/s on straight wire
BEND_SLOWDOWN = 0.015  # m: speed / (1 + BEND_SLOWDOWN * curvature) in bends
EPISODE_SLACK = 1.15
MIN_EPISODE_STEPS = 1000
# Quaternion entries of pose targets beyond this are refused by execute() (a pose with
# such numbers is a bug upstream, not a rotation).
MAX_QUAT_ENTRY = 1e6
_OBS_VEL = np.array([10, 10, 1, 10, 10, 10.0])

_PARAMETER_CONSTRAINTS = {
    "action_mode": [StrOptions(set(ACTION_MODES))],
    "render_mode": [StrOptions(set(RENDER_MODES)), None],
    "camera": [StrOptions(set(CAMERAS))],
    "render_quality": [StrOptions(set(RENDER_QUALITIES))],
    "width": [Interval(numbers.Integral, 16, 8192)],
    "height": [Interval(numbers.Integral, 16, 8192)],
    "frame_skip": [Interval(numbers.Integral, 1, 1000)],
    "max_delta_pos": [Interval(numbers.Real, 1e-6, 0.05)],
    "max_delta_rot": [Interval(numbers.Real, 1e-6, 1.0)],
    "progress_scale": [Interval(numbers.Real, 0.0, 1e6)],
    "contact_penalty": [Interval(numbers.Real, 0.0, 1e6)],
    "derail_penalty": [Interval(numbers.Real, 0.0, 1e6)],
    "init_noise": [Interval(numbers.Real, 0.0, 10.0)],
    "rcm_height": [Interval(numbers.Real, 0.03, 0.2)],
}


class RingRailEnv(gym.Env):
    r"""A dVRK-style PSM carries a ring along a curved wire; touching the wire is a failure.

    ## Description
    The surgical ring-and-rail training task: the Patient Side Manipulator (PSM) holds a
    rigid ring in its jaws and must slide it along a curved wire, from the first end
    post to the last, without the ring ever touching the wire. On the real trainer a
    touch lights an LED; here every physics substep is checked, ``info["contact"]``
    reports it and the scene's LED lights up in rendered frames. A ring that leaves the
    wire (the wire no longer passes through it) is *derailed*: the episode ends as a
    failure.

    The arm uses the dVRK classic PSM kinematics (remote centre of motion above the
    rail; yaw, pitch, insertion, instrument roll, wrist pitch, wrist yaw; two jaws)
    driven by position servos with velocity feed-forward. Cartesian commands become
    joint targets through closed-form IK from the RCM geometry (exact; damped least
    squares within the joint limits only for poses out of reach). The servos approach a
    target within the dVRK's joint velocity and acceleration limits
    (``ringrail/assets/psm.xml``), so in free motion the ring moves at most a fraction of
    a millimetre in one physics substep, far less than it would take to jump the wire
    untouched: contact can never be skipped.

    The env composes two parts: :class:`ringrail.envs.arm.PSMArm` (model, IK, servo
    references, stepping, contacts; attribute ``arm``) and
    :class:`ringrail.envs.task.RingRailTask` (progress, clearance, threading, reward,
    termination; attribute ``task``).

    ## Action Space
    ``action_mode="delta"`` (default): ``Box(-1, 1, (6,), float32)``, a change of the
    *target* ring-centre pose per step: elements 0-2 times ``max_delta_pos`` are dx,
    dy, dz (m, world frame); elements 3-5 times ``max_delta_rot`` are a rotation
    vector (rad, world frame) applied on the left of the target orientation. The
    target is kept reachable: if IK cannot reach it (joint limits), the target becomes
    the pose IK did reach, so commands never wind up beyond the workspace; and its
    position is kept within ``MAX_TARGET_GAP`` (3 mm) of the measured ring centre, so
    pushing against the wire does not wind it up either.

    ``action_mode="pose"``: ``Box((7,), float64)``, the absolute target ring-centre pose
    x y z qw qx qy qz (world frame; the position is clipped into the box, the quaternion
    is normalised, it must not be zero).

    ``action_mode="joint"``: ``Box(LOWER, UPPER, (6,), float64)``, joint position targets
    for yaw, pitch, insertion, roll, wrist pitch, wrist yaw (rad, m for insertion).

    Actions must be real and finite (complex arrays are refused). Zero ``delta`` actions
    (or repeating the current pose) hold the ring still.

    ## Observation Space
    ``Box((20,), float64)`` with finite bounds (values are clipped into them):

    | idx   | observation                                    | bounds                     |
    |-------|------------------------------------------------|----------------------------|
    | 0-2   | ring-centre position x, y, z (m, world)        | RCM +- 0.3 m               |
    | 3-6   | ring orientation qw, qx, qy, qz                | [-1, 1]                    |
    | 7-12  | joint positions (yaw, pitch, insertion, roll, wrist p., wrist y.) | limits +- 0.05 |
    | 13-18 | joint velocities (rad/s, m/s for insertion)    | +-10 (rad/s), +-1 (m/s)    |
    | 19    | progress along the rail's task segment         | [0, 1]                     |

    ## Rewards
    ``reward = progress_scale * (progress_t - progress_{t-1}) - contact_penalty * contact_t``
    with ``progress_scale = 100`` and ``contact_penalty = 1`` by default: a clean run
    from start to finish earns about 100, each step with any contact costs 1. On the
    step the ring derails the progress term is replaced by ``-derail_penalty`` (100).

    ## Starting State
    The ring is threaded on the wire, centred, at arc length ``rail.s_start`` (one
    ``lead_length`` after the first post), with Gaussian noise of 0.3 mm per axis and
    0.01 rad per axis times ``init_noise`` (truncated at 3 std; pass
    ``options={"init_noise": 0.0}`` to ``reset`` for an exact start). Joint positions
    are set by IK, velocities are zero.

    ## Episode End
    ``terminated`` when the ring, threaded, has its closest centreline point within
    0.5 mm of the end of the task segment (progress > 0.998 on the default rail), or
    when it derails. ``truncated`` by ``gym.make``'s ``max_episode_steps``; without one,
    by :attr:`default_max_episode_steps`, derived from the rail (a careful operator's
    traversal time, ``EPISODE_SLACK`` times over, at least 1000 steps = 40 s at 25 Hz).

    ## Info
    Every ``reset`` and ``step`` returns: ``"contact"`` (bool, ring-wire contact during
    any physics substep of the step), ``"n_contacts"`` (int, the most ring-wire contacts
    in any substep), ``"clearance"`` (float, m, ring-to-wire surface distance from the
    analytic geometry, <= 0 in contact), ``"progress"`` (float in [0, 1]),
    ``"tip_pose"`` ((7,) ring-centre pose), ``"threaded"`` (bool, the wire passes
    through the ring's disc), ``"derailed"`` (bool, not threaded: the episode ends as a
    failure), ``"physics_reset"`` (bool, MuJoCo found the simulation unstable during the
    step and reset its state), ``"joint_limits"`` ((6,) bool, joint within 1e-3 of a
    limit), ``"target_pose"`` ((7,) commanded pose), ``"ik_error"`` (float, m, position
    error of the IK solution for the commanded target: 0 when the closed form solves it
    exactly, else what the iterative solver could not close, e.g. out of reach), ``"s"``
    (float, m, arc length of the closest centreline point), ``"qpos"`` ((6,) arm joint
    positions).

    ## Arguments
    - ``rail``: anything :func:`ringrail.geometry.as_rail_spec` accepts (a
      :class:`ringrail.geometry.RailSpec`, its ``to_dict()`` form, None or
      ``"default"`` for the default rail, ...).
    - ``action_mode``: ``"delta"`` | ``"pose"`` | ``"joint"``.
    - ``render_mode``: None | ``"rgb_array"`` | ``"depth_array"`` | ``"human"``.
    - ``width``, ``height``: render size in pixels (640 x 480).
    - ``camera``: ``"overhead"`` (like the trainer's) | ``"oblique"``.
    - ``render_quality``: ``"fast"`` (no shadows, no multisampling; ~60+ fps on CPU) |
      ``"high"``.
    - ``frame_skip``: physics steps of 2 ms per env step (20, so dt = 0.04 s: 25 Hz, the
      frame rate at which the trainer's overhead camera labels the LED).
    - ``max_delta_pos`` (0.002 m), ``max_delta_rot`` (0.1 rad): delta action scales
      (5 cm/s and 2.5 rad/s at 25 Hz; the ring turns ~2.3 rad/s in the tightest bend at
      1.5 cm/s).
    - ``progress_scale`` (100), ``contact_penalty`` (1), ``derail_penalty`` (100):
      reward terms.
    - ``init_noise`` (1.0): scale of the reset noise.
    - ``rcm_height`` (0.10 m): RCM height above the wire's mean height.

    ## Helpers
    :meth:`execute` runs a whole pose trajectory (one ``mujoco.rollout`` call) and
    returns per-step records; :meth:`set_external_wrench` applies a force/torque to the
    ring (its lateral stiffness against the servos is ~9 N/mm); :meth:`tip_pose`,
    :meth:`joint_positions`, :meth:`ik`, :meth:`set_led`; attributes ``arm``, ``task``,
    ``rail``, ``rail_spec``, ``rcm``, ``model``, ``data``, ``dt``, ``qpos_adr``,
    ``default_max_episode_steps`` (the time limit ``gym.make`` applies unless given
    ``max_episode_steps``; see :mod:`ringrail.envs.time_limit`). The env
    pickles (the rail is rebuilt from its spec).

    Rendering off-screen needs a GL platform chosen before MuJoCo is imported: importing
    ``ringrail`` first selects EGL on a headless Linux machine.

    ## Version History
    - v0: initial version (ringrail 0.1.0). Since 0.2: joint speed limits, ``threaded``
      / ``derailed`` / ``physics_reset`` info, ``derail_penalty``; ``gym.make``'s default
      time limit derived from the rail (1000 steps on the default rail, as before).
    """

    # render_fps is reset per instance to 1 / dt (25 at the default frame_skip).
    metadata: ClassVar[dict] = {"render_modes": list(RENDER_MODES), "render_fps": 25}

    def __init__(
        self,
        rail: Any = None,
        action_mode: str = "delta",
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "overhead",
        render_quality: str = "fast",
        frame_skip: int = 20,
        max_delta_pos: float = 0.002,
        max_delta_rot: float = 0.1,
        progress_scale: float = 100.0,
        contact_penalty: float = 1.0,
        derail_penalty: float = 100.0,
        init_noise: float = 1.0,
        rcm_height: float = DEFAULT_RCM_HEIGHT,
    ) -> None:
        spec = as_rail_spec(rail)
        params = dict(
            action_mode=action_mode,
            render_mode=render_mode,
            width=width,
            height=height,
            camera=camera,
            render_quality=render_quality,
            frame_skip=frame_skip,
            max_delta_pos=max_delta_pos,
            max_delta_rot=max_delta_rot,
            progress_scale=progress_scale,
            contact_penalty=contact_penalty,
            derail_penalty=derail_penalty,
            init_noise=init_noise,
            rcm_height=rcm_height,
        )
        validate_params(params, _PARAMETER_CONSTRAINTS, caller="RingRailEnv")
        if (
            render_mode == "human"
            and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        ):
            raise InvalidParameterError(
                "render_mode='human' needs a display (DISPLAY is not set); "
                "use render_mode='rgb_array' on a headless machine"
            )
        self.rail_spec = spec
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera = camera
        self.render_quality = render_quality
        self.frame_skip = int(frame_skip)
        self.max_delta_pos = float(max_delta_pos)
        self.max_delta_rot = float(max_delta_rot)
        self.init_noise = float(init_noise)

        scene = load_scene(spec, rcm_height=rcm_height, width=self.width, height=self.height)
        self.arm = PSMArm(scene, self.frame_skip)
        self.task = RingRailTask(scene.rail, progress_scale, contact_penalty, derail_penalty)
        self.rcm = scene.rcm
        if render_quality == "fast":
            self.model.vis.quality.shadowsize = 0
            self.model.vis.quality.offsamples = 0
        self._led = self.model.geom("led").id
        self._led_on = None  # unknown: the first set_led writes the colour
        lim = self.arm.limits
        self._near_lower, self._near_upper = lim.lower + 1e-3, lim.upper - 1e-3

        # ---- spaces
        lo = np.concatenate([self.rcm - 0.3, -np.ones(4), lim.lower - 0.05, -_OBS_VEL, [0.0]])
        hi = np.concatenate([self.rcm + 0.3, np.ones(4), lim.upper + 0.05, _OBS_VEL, [1.0]])
        self._obs_lo, self._obs_hi = lo, hi
        self._pos_lo, self._pos_hi = lo[:3].tolist(), hi[:3].tolist()
        self.observation_space = spaces.Box(lo, hi, dtype=np.float64)
        if action_mode == "delta":
            self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        elif action_mode == "pose":
            self.action_space = spaces.Box(
                np.concatenate([lo[:3], -np.ones(4)]),
                np.concatenate([hi[:3], np.ones(4)]),
                dtype=np.float64,
            )
        else:
            self.action_space = spaces.Box(lim.lower.copy(), lim.upper.copy(), dtype=np.float64)
        self._action_shape = self.action_space.shape
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.dt)))

        # ---- reachability of the whole rail with the ring threaded (once per scene)
        if "q_start" not in scene.memo:
            scene.memo["q_start"] = self._check_reachability()
        self._q_start = scene.memo["q_start"]
        if "traversal_time" not in scene.memo:
            scene.memo["traversal_time"] = self.task.traversal_time(NOMINAL_SPEED, BEND_SLOWDOWN)
        self.default_max_episode_steps = max(
            MIN_EPISODE_STEPS, math.ceil(EPISODE_SLACK * scene.memo["traversal_time"] / self.dt)
        )
        self._renderer = None
        self._human = None
        self._reset_internal(self.rail.threaded_pose(self.rail.s_start))

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Control period, seconds (timestep x frame_skip)."""
        return self.arm.dt

    @property
    def model(self) -> mujoco.MjModel:
        """The scene's MuJoCo model."""
        return self.arm.model

    @property
    def data(self) -> mujoco.MjData:
        """The scene's MuJoCo data."""
        return self.arm.data

    @property
    def rail(self) -> Rail:
        """The wire's geometry."""
        return self.task.rail

    @property
    def progress_scale(self) -> float:
        """Reward per unit of progress."""
        return self.task.progress_scale

    @property
    def contact_penalty(self) -> float:
        """Reward subtracted per step with contact."""
        return self.task.contact_penalty

    @property
    def qpos_adr(self) -> np.ndarray:
        """qpos addresses of the six arm joints (yaw ... wrist yaw), shape (6,)."""
        return self.arm.qadr.copy()

    # ------------------------------------------------------------------ kinematics
    def ik(self, pose, q0=None, **kwargs) -> IKResult:
        """Joint positions that put the ring centre at ``pose``.

        Args:
            pose: shape (7,), x y z qw qx qy qz.
            q0: warm start, shape (6,) (default: the current joint targets).
            **kwargs: passed to :func:`ringrail.envs.psm_kinematics.dls_ik`.

        Returns:
            :class:`ringrail.envs.psm_kinematics.IKResult`.
        """
        pose = self._check_pose(check_array(pose, "pose", shape=(7,)), "pose")
        q0 = self.arm.q_target if q0 is None else check_array(q0, "q0", shape=(6,))
        kwargs.setdefault("max_iter", 50)
        return self.arm.ik(pose, q0, **kwargs)

    def _check_reachability(self) -> np.ndarray:
        rail = self.rail
        # Seed: shaft roughly vertical, roll turned to the start tangent's heading.
        t0 = rail.tangent(rail.s_start)
        q = np.array([0.0, 0.0, 0.09, np.arctan2(t0[1], t0[0]), 0.0, 0.0])
        q_first = None
        for s, pose in zip(*self._reach_poses()):
            res = self.arm.ik(pose, q)
            if res.pos_error > REACH_TOL or res.rot_error > 0.01:
                raise SceneError(
                    f"rail {self.rail_spec.name!r} is not reachable by the PSM with the ring "
                    f"threaded at s = {s:.4f} m (IK error {res.pos_error * 1e3:.2f} mm, "
                    f"{res.rot_error:.3f} rad)"
                )
            q = res.q
            if q_first is None:
                q_first = q.copy()
        return q_first

    def _reach_poses(self) -> tuple[np.ndarray, np.ndarray]:
        rail = self.rail
        s_all = np.arange(rail.s_start, rail.s_end + 1e-9, 0.002)
        return s_all, rail.threaded_pose(s_all)

    # ------------------------------------------------------------------ state
    def joint_positions(self) -> np.ndarray:
        """Arm joint positions (yaw, pitch, insertion, roll, wrist pitch, wrist yaw), shape (6,)."""
        return self.arm.joint_positions()

    def tip_pose(self) -> np.ndarray:
        """Current ring-centre pose, shape (7,): x y z qw qx qy qz (world frame)."""
        return self.arm.tip_pose()

    def set_external_wrench(self, wrench) -> None:
        """Apply a force (N) and torque (N m), world frame, at the ring; held until changed/reset.

        Args:
            wrench: shape (6,): fx fy fz tx ty tz; |force| <= 50 N, |torque| <= 0.5 N m
                (larger wrenches make MuJoCo's solver diverge and are refused).
        """
        self.arm.set_wrench(wrench)

    def _reset_internal(self, pose: np.ndarray) -> None:
        res = self.arm.ik(pose, self._q_start)
        self.arm.reset(res.q)
        self._target_pose = self.tip_pose()
        self._contact, self._n_contacts, self._physics_reset = False, 0, False
        self._resets = self.arm.unstable_resets()
        self.set_led(False)
        self._meas = None
        self._measure()
        self._progress = self._meas.progress

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        scale = self.init_noise
        if options is not None:
            if not isinstance(options, Mapping):
                raise InvalidParameterError(f"options must be None or a dict, got {options!r}")
            unknown = set(options) - {"init_noise"}
            if unknown:
                raise InvalidParameterError(
                    f"options may contain only 'init_noise', got {sorted(unknown)!r}"
                )
            if "init_noise" in options:
                scale = check_scalar(
                    options["init_noise"], "options['init_noise']", min_val=0.0, max_val=10.0
                )
        pose = self.rail.threaded_pose(self.rail.s_start)
        dp = np.clip(self.np_random.normal(0.0, 1.0, 3), -3, 3) * INIT_POS_STD * scale
        dr = np.clip(self.np_random.normal(0.0, 1.0, 3), -3, 3) * INIT_ROT_STD * scale
        pose = np.concatenate(
            [pose[:3] + dp, normalize_quat(quat_mul(rotvec_to_quat(dr), pose[3:]))]
        )
        self._reset_internal(pose)
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    # ------------------------------------------------------------------ stepping
    def _validate_action(self, action) -> list[float]:
        """The action as a list of floats, after checking its dtype, shape and values."""
        a = action if type(action) is np.ndarray else np.asarray(action)
        kind = a.dtype.kind
        if kind != "f":
            if kind not in "biu":
                raise InvalidParameterError(
                    f"action must be a real numeric array of shape {self._action_shape}, "
                    f"got {action!r}"
                )
            a = a.astype(float)
        if a.shape != self._action_shape:
            raise InvalidParameterError(
                f"action must have shape {self._action_shape} for "
                f"action_mode={self.action_mode!r}, "
                f"got shape {a.shape!r}: {action!r}"
            )
        # Python floats from here on (float32 values exactly, as astype(float) gives them):
        # on six numbers scalar code beats numpy's per-call cost. Each value is tested
        # on its own, not through a sum, which huge finite entries would overflow.
        v = a.tolist()
        if not all(map(math.isfinite, v)):
            raise InvalidParameterError(f"action must be finite, got {action!r}")
        return v

    def _pose_from_action(self, v: list[float]) -> np.ndarray | None:
        # Scalar Python: on 3- and 4-vectors numpy's per-call cost exceeds the arithmetic;
        # min()/max() spelled as conditional expressions (same values, cheaper).
        lo, hi = self._pos_lo, self._pos_hi
        if self.action_mode == "pose":  # the position is clipped into the box, like delta's
            pos = [lo[i] if lo[i] > v[i] else (hi[i] if hi[i] < v[i] else v[i]) for i in (0, 1, 2)]
            return self._check_pose(np.array(pos + v[3:]), "action")
        if not any(v):  # hold: the target (and so its IK solution) is unchanged
            return None
        v = [-1.0 if x < -1.0 else (1.0 if x > 1.0 else x) for x in v]
        tx, ty, tz, qw, qx, qy, qz = self._target_pose.tolist()
        mx, my, mz = self._meas_pose[:3].tolist()
        gx, gy, gz = tx - mx, ty - my, tz - mz
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        if g > MAX_TARGET_GAP:  # blocked (by the wire): do not wind the target up
            f = MAX_TARGET_GAP / g
            tx, ty, tz = mx + gx * f, my + gy * f, mz + gz * f
        step = self.max_delta_pos
        pos = [tx + v[0] * step, ty + v[1] * step, tz + v[2] * step]
        pos = [lo[i] if lo[i] > x else (hi[i] if hi[i] < x else x) for i, x in enumerate(pos)]
        rot = self.max_delta_rot
        rx, ry, rz = v[3] * rot, v[4] * rot, v[5] * rot
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        if angle > 0.0:
            # quat = exp(rotvec / 2) * quat (a rotation in the world frame), renormalised.
            sh = math.sin(0.5 * angle) / angle
            dw, dx, dy, dz = math.cos(0.5 * angle), rx * sh, ry * sh, rz * sh
            qw, qx, qy, qz = (
                dw * qw - dx * qx - dy * qy - dz * qz,
                dw * qx + dx * qw + dy * qz - dz * qy,
                dw * qy - dx * qz + dy * qw + dz * qx,
                dw * qz + dx * qy - dy * qx + dz * qw,
            )
            n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
        return np.array(pos + [qw, qx, qy, qz])

    @staticmethod
    def _check_pose(p: np.ndarray, name: str) -> np.ndarray:
        v = p.tolist()
        q = v[3:]
        big = max(abs(x) for x in q)
        if big > 0.0:
            q = [x / big for x in q]  # scaled first: the norm of huge entries would overflow
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if n < 1e-6 or big < 1e-12:
            raise InvalidParameterError(
                f"{name} quaternion (elements 3-6) must be non-zero, got {p!r}"
            )
        return np.array(v[:3] + [x / n for x in q])

    def step(self, action):
        a = self._validate_action(action)
        arm = self.arm
        if self.action_mode == "joint":
            arm.set_joint_target(np.array(a))
            self._target_pose = arm.fk_pose(arm.q_target)
        else:
            pose = self._pose_from_action(a)
            if pose is not None:  # None: a zero delta holds the current target
                self._target_pose = arm.track(pose, clamp=self.action_mode == "delta")
        self._contact, self._n_contacts = arm.step()
        resets = self.arm.unstable_resets()
        self._physics_reset, self._resets = resets != self._resets, resets
        self.set_led(self._contact)
        self._measure()
        m = self._meas
        reward = self.task.reward(self._progress, m, self._contact)
        self._progress = m.progress
        terminated = self.task.terminated(m)
        obs, info = self._obs(), self._info()
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), False, info

    def _measure(self) -> None:
        """Read the ring pose and its rail-relative quantities once per step."""
        self._meas_pose = self.arm.tip_pose()
        hint = None if self._meas is None else self._meas.index
        self._meas = self.task.measure(self._meas_pose[:3], self.arm.ring_axis(), hint)

    def _obs(self) -> np.ndarray:
        arm = self.arm
        obs = np.empty(20)
        obs[:7] = self._meas_pose
        obs[7:13] = arm.qpos_view
        obs[13:19] = arm.qvel_view
        obs[19] = self._meas.progress
        # In-place clip (np.clip's wrapper costs more than the work on 20 numbers).
        np.maximum(obs, self._obs_lo, out=obs)
        return np.minimum(obs, self._obs_hi, out=obs)

    def _info(self) -> dict:
        q = self.arm.qpos_view.copy()
        m = self._meas
        return {
            "contact": bool(self._contact),
            "n_contacts": int(self._n_contacts),
            "clearance": m.clearance,
            "progress": m.progress,
            "tip_pose": self._meas_pose.copy(),
            "threaded": m.threaded,
            "derailed": not m.threaded,
            "physics_reset": self._physics_reset,
            "joint_limits": (q <= self._near_lower) | (q >= self._near_upper),
            "target_pose": self._target_pose.copy(),
            "ik_error": float(self.arm.ik_error),
            "s": m.s,
            "qpos": q,
        }

    # ------------------------------------------------------------------ helpers
    def execute(self, traj) -> dict[str, np.ndarray]:
        """Run a pose trajectory through the PSM, one target per control step.

        Starts from the current state (call ``reset`` first); each row is a target
        ring-centre pose passed through IK, exactly like a ``"pose"``-mode step. The IK
        chain is solved first, then the whole trajectory runs in one ``mujoco.rollout``
        call; the records equal those of stepping row by row, bit for bit, and the env
        is left in the same state. The trajectory runs to its end even if the ring
        derails (see ``"derailed"``).

        Args:
            traj: shape (T, 7), x y z qw qx qy qz targets (world frame); positions within
                the workspace box (RCM +- 0.3 m), quaternion entries within +-1e6 and
                not all zero.

        Returns:
            dict of per-step arrays after each step: ``"pose"`` (T, 7) reached,
            ``"contact"`` (T,) bool, ``"n_contacts"`` (T,) int, ``"clearance"`` (T,) m,
            ``"progress"`` (T,), ``"threaded"`` (T,) bool, ``"derailed"`` (T,) bool (at or
            after the first step not threaded), ``"tracking_error"`` (T,) m (reached
            minus target position), ``"qpos"`` (T, 6) arm joints, ``"target"`` (T, 7).

        Raises:
            InvalidParameterError: a malformed trajectory, naming its first bad row;
                raised before the first step.
        """
        tr = check_array(traj, "traj", shape=(None, 7), min_rows=1, finite=False)
        # Every row is checked before the first step, so a bad row never leaves the env
        # half-way along the trajectory.
        finite = np.isfinite(tr).all(axis=1)
        if not finite.all():
            i = int(np.argmin(finite))
            raise InvalidParameterError(f"traj must be finite, got traj[{i}] = {tr[i]!r}")
        outside = ((tr[:, :3] < self._obs_lo[:3]) | (tr[:, :3] > self._obs_hi[:3])).any(axis=1)
        if outside.any():
            i = int(np.argmax(outside))
            raise InvalidParameterError(
                f"traj[{i}] position must lie within the workspace box "
                f"{self._obs_lo[:3].tolist()!r} .. "
                f"{self._obs_hi[:3].tolist()!r}, got {tr[i]!r}"
            )
        quat = np.abs(tr[:, 3:])
        huge = quat.max(axis=1) > MAX_QUAT_ENTRY
        if huge.any():
            i = int(np.argmax(huge))
            raise InvalidParameterError(
                f"traj[{i}] quaternion entries must be within +-{MAX_QUAT_ENTRY:g}, got {tr[i]!r}"
            )
        norms = np.linalg.norm(tr[:, 3:], axis=1)
        if norms.min() < 1e-6:
            i = int(np.argmin(norms))
            raise InvalidParameterError(
                f"traj[{i}] quaternion (elements 3-6) must be non-zero, got {tr[i]!r}"
            )
        n = len(tr)
        arm = self.arm
        targets = np.array([self._check_pose(tr[i], f"traj[{i}]") for i in range(n)])
        rec = arm.rollout(arm.solve_chain(targets))
        resets = self.arm.unstable_resets()
        self._physics_reset, self._resets = resets != self._resets, resets
        clearance, progress, threaded = np.empty(n), np.empty(n), np.empty(n, dtype=bool)
        meas = self._meas
        for i in range(n):
            meas = self.task.measure(rec["pose"][i, :3], rec["axis"][i], meas.index)
            clearance[i], progress[i], threaded[i] = meas.clearance, meas.progress, meas.threaded
        pose = rec["pose"]
        self._meas, self._meas_pose = meas, pose[-1].copy()
        self._target_pose = targets[-1].copy()
        self._contact, self._n_contacts = bool(rec["contact"][-1]), int(rec["n_contacts"][-1])
        self._progress = meas.progress
        self.set_led(self._contact)
        return {
            "pose": pose,
            "contact": rec["contact"],
            "n_contacts": rec["n_contacts"],
            "clearance": clearance,
            "progress": progress,
            "threaded": threaded,
            "derailed": np.logical_or.accumulate(~threaded),
            "tracking_error": np.linalg.norm(pose[:, :3] - targets[:, :3], axis=1),
            "qpos": rec["qpos"],
            "target": targets,
        }

    # ------------------------------------------------------------------ rendering
    def set_led(self, on: bool) -> None:
        """Light (or darken) the trainer's LED in rendered frames; steps set it from contact."""
        on = bool(on)
        if on != self._led_on:  # (writing the colour every step costs more than this test)
            self.model.geom_rgba[self._led] = LED_ON if on else LED_OFF
            self._led_on = on

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "render() called with render_mode=None; pass render_mode to the constructor"
            )
            return None
        if self.render_mode == "human":
            if self._human is None:
                from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

                self._human = MujocoRenderer(
                    self.model,
                    self.data,
                    width=self.width,
                    height=self.height,
                    camera_name=self.camera,
                )
            return self._human.render("human")
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
            except Exception as exc:  # mujoco.FatalError: no usable GL platform
                raise RingRailError(
                    f"off-screen rendering failed ({exc}); on a headless machine import "
                    "ringrail before mujoco, or set MUJOCO_GL=egl (or osmesa) before starting "
                    "Python"
                ) from exc
            if self.render_mode == "depth_array":
                self._renderer.enable_depth_rendering()
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._human is not None:
            self._human.close()
            self._human = None

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        # Renderers hold GL contexts: a copy opens its own on first render.
        state = self.__dict__.copy()
        state["_renderer"] = state["_human"] = None
        return state
