"""RingRail-v0: a dVRK-style PSM guides a ring along a curved wire without touching it."""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ringrail.envs.psm_kinematics import JOINT_NAMES, LOWER, UPPER, IKResult, dls_ik
from ringrail.envs.scene import DEFAULT_RCM_HEIGHT, build_scene
from ringrail.errors import RingRailError, SceneError
from ringrail.geometry import Rail, RailSpec, as_rail_spec
from ringrail.geometry.rotations import mat_to_quat, normalize_quat, quat_mul, rotvec_to_quat

ACTION_MODES = ("delta", "pose", "joint")
RENDER_MODES = ("human", "rgb_array", "depth_array")
CAMERAS = ("overhead", "oblique")
RENDER_QUALITIES = ("fast", "high")
# Jaw angle (rad, each jaw) that closes the jaws on the ring's tube; visual only.
JAW_GRASP = 0.12
LED_OFF = np.array([0.3, 0.3, 0.3, 1.0], dtype=np.float32)
LED_ON = np.array([1.0, 0.12, 0.08, 1.0], dtype=np.float32)
# Reset noise at init_noise = 1: per-axis position std (m) and rotation std (rad), each
# truncated at 3 std so that a noisy start never touches the wire.
INIT_POS_STD = 3e-4
INIT_ROT_STD = 0.01
# A joint within 1e-3 (rad, or m for insertion) of a limit is flagged in info.
_NEAR_LOWER = LOWER + 1e-3
_NEAR_UPPER = UPPER - 1e-3
# The episode ends when the ring's closest centreline point is this close to the end of
# the task segment, metres (a tracked trajectory ending exactly there reaches it).
GOAL_TOLERANCE = 5e-4
# IK must place the ring within this of a target for the rail to count as reachable.
REACH_TOL = 5e-4
# Delta mode: the target position stays within this of the measured ring centre, so that
# pushing against the wire cannot wind the target up (free-motion tracking lag is
# < 0.5 mm even at the largest delta, so this never binds away from contact).
MAX_TARGET_GAP = 3e-3


def _quat2mat(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) to rotation matrix (3, 3) via MuJoCo (fast for one)."""
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def _check_choice(name: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)!r}, got {value!r}")


def _check_number(name: str, value: Any, lo: float, hi: float, integer: bool = False) -> float:
    ok_types = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, bool) or not isinstance(value, ok_types) or not np.isfinite(value) or not lo <= value <= hi:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name} must be {kind} in [{lo}, {hi}], got {value!r}")
    return value


class RingRailEnv(gym.Env):
    r"""A dVRK-style PSM carries a ring along a curved wire; touching the wire is a failure.

    ## Description
    The surgical ring-and-rail training task: the Patient Side Manipulator (PSM) holds a
    rigid ring in its jaws and must slide it along a curved wire, from the first end
    post to the last, without the ring ever touching the wire. On the real trainer a
    touch lights an LED; here every physics substep is checked, ``info["contact"]``
    reports it and the scene's LED lights up in rendered frames.

    The arm uses the dVRK classic PSM kinematics (remote centre of motion above the
    rail; yaw, pitch, insertion, instrument roll, wrist pitch, wrist yaw; two jaws)
    driven by position servos. Cartesian commands become joint targets through
    damped-least-squares IK that respects the joint limits (the RCM holds by the
    arm's construction).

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
    x y z qw qx qy qz (world frame; the quaternion is normalised, it must not be zero).

    ``action_mode="joint"``: ``Box(LOWER, UPPER, (6,), float64)``, joint position targets
    for yaw, pitch, insertion, roll, wrist pitch, wrist yaw (rad, m for insertion).

    Zero ``delta`` actions (or repeating the current pose) hold the ring still.

    ## Observation Space
    ``Box((20,), float64)`` with finite bounds (values are clipped into them):

    | idx   | observation                                    | bounds                     |
    |-------|------------------------------------------------|----------------------------|
    | 0-2   | ring-centre position x, y, z (m, world)        | RCM +- 0.3 m               |
    | 3-6   | ring orientation qw, qx, qy, qz                | [-1, 1]                    |
    | 7-12  | joint positions (yaw, pitch, insertion, roll, wrist pitch, wrist yaw) | limits +- 0.05 |
    | 13-18 | joint velocities (rad/s, m/s for insertion)    | +-10 (rad/s), +-1 (m/s)    |
    | 19    | progress along the rail's task segment         | [0, 1]                     |

    ## Rewards
    ``reward = progress_scale * (progress_t - progress_{t-1}) - contact_penalty * contact_t``
    with ``progress_scale = 100`` and ``contact_penalty = 1`` by default: a clean run
    from start to finish earns about 100, each step with any contact costs 1.

    ## Starting State
    The ring is threaded on the wire, centred, at arc length ``rail.s_start`` (one
    ``lead_length`` after the first post), with Gaussian noise of 0.3 mm per axis and
    0.01 rad per axis times ``init_noise`` (truncated at 3 std; pass
    ``options={"init_noise": 0.0}`` to ``reset`` for an exact start). Joint positions
    are set by IK, velocities are zero.

    ## Episode End
    ``terminated`` when the ring's closest centreline point is within 0.5 mm of the end
    of the task segment (progress > 0.998 on the default rail). ``truncated`` by
    ``max_episode_steps`` (1000 via ``gym.make``, i.e. 40 s at the default 25 Hz).

    ## Info
    Every ``reset`` and ``step`` returns: ``"contact"`` (bool, ring-wire contact during
    any physics substep of the step), ``"n_contacts"`` (int, the most ring-wire contacts
    in any substep), ``"clearance"`` (float, m, ring-to-wire surface distance from the
    analytic geometry, <= 0 in contact), ``"progress"`` (float in [0, 1]),
    ``"tip_pose"`` ((7,) ring-centre pose), ``"joint_limits"`` ((6,) bool, joint within
    1e-3 of a limit), ``"target_pose"`` ((7,) commanded pose), ``"ik_error"`` (float,
    m, position error of the IK solution for the commanded target, by forward
    kinematics), ``"s"`` (float, m, arc
    length of the closest centreline point), ``"qpos"`` ((6,) arm joint positions).

    ## Arguments
    - ``rail``: a :class:`ringrail.geometry.RailSpec` (default ``RailSpec.default()``), its
      ``to_dict()`` form, or a name such as ``"spatial:hard:7"`` (family:difficulty:seed;
      any form :func:`ringrail.geometry.as_rail_spec` accepts).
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
    - ``progress_scale`` (100), ``contact_penalty`` (1): reward terms.
    - ``init_noise`` (1.0): scale of the reset noise.
    - ``rcm_height`` (0.10 m): RCM height above the wire's mean height.

    ## Helpers
    :meth:`execute` runs a whole pose trajectory and returns per-step records;
    :meth:`set_external_wrench` applies a force/torque to the ring (its lateral
    stiffness against the servos is ~9 N/mm); :meth:`tip_pose`, :meth:`joint_positions`,
    :meth:`ik`, :meth:`set_led`; attributes ``rail``, ``rail_spec``, ``rcm``, ``model``,
    ``data``, ``dt``, ``qpos_adr``.

    Rendering off-screen needs a GL platform chosen before MuJoCo is imported: importing
    ``ringrail`` first selects EGL on a headless Linux machine.

    ## Version History
    - v0: initial version (ringrail 0.1.0).
    """

    # render_fps is reset per instance to 1 / dt (25 at the default frame_skip).
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 25}

    def __init__(self, rail: RailSpec | dict | None = None, action_mode: str = "delta",
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 camera: str = "overhead", render_quality: str = "fast", frame_skip: int = 20,
                 max_delta_pos: float = 0.002, max_delta_rot: float = 0.1,
                 progress_scale: float = 100.0, contact_penalty: float = 1.0,
                 init_noise: float = 1.0, rcm_height: float = DEFAULT_RCM_HEIGHT) -> None:
        rail = as_rail_spec(rail, "rail")
        _check_choice("action_mode", action_mode, ACTION_MODES)
        if render_mode is not None:
            _check_choice("render_mode", render_mode, RENDER_MODES)
        if render_mode == "human" and sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("render_mode='human' needs a display (DISPLAY is not set); "
                             "use render_mode='rgb_array' on a headless machine")
        _check_choice("camera", camera, CAMERAS)
        _check_choice("render_quality", render_quality, RENDER_QUALITIES)
        _check_number("width", width, 16, 8192, integer=True)
        _check_number("height", height, 16, 8192, integer=True)
        _check_number("frame_skip", frame_skip, 1, 1000, integer=True)
        _check_number("max_delta_pos", max_delta_pos, 1e-6, 0.05)
        _check_number("max_delta_rot", max_delta_rot, 1e-6, 1.0)
        _check_number("progress_scale", progress_scale, 0.0, 1e6)
        _check_number("contact_penalty", contact_penalty, 0.0, 1e6)
        _check_number("init_noise", init_noise, 0.0, 10.0)
        _check_number("rcm_height", rcm_height, 0.03, 0.2)

        self.rail_spec = rail
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera = camera
        self.render_quality = render_quality
        self.frame_skip = int(frame_skip)
        self.max_delta_pos = float(max_delta_pos)
        self.max_delta_rot = float(max_delta_rot)
        self.progress_scale = float(progress_scale)
        self.contact_penalty = float(contact_penalty)
        self.init_noise = float(init_noise)

        scene = build_scene(rail, rcm_height=rcm_height, width=self.width, height=self.height)
        self.scene = scene
        self.rail: Rail = scene.rail
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        # IK runs on a copy of the arm without the rail's ~150 geoms: 4x cheaper kinematics.
        self._kin_model = scene.kinematic_model
        self._ik_data = mujoco.MjData(self._kin_model)
        self.rcm = scene.rcm
        if render_quality == "fast":
            self.model.vis.quality.shadowsize = 0
            self.model.vis.quality.offsamples = 0
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self._jaw_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("psm_jaw_left", "psm_jaw_right")])
        self._act = np.array([m.actuator(n + "_servo").id for n in JOINT_NAMES])
        self._jaw_act = np.array([m.actuator(n + "_servo").id for n in ("psm_jaw_left", "psm_jaw_right")])
        self._site = m.site("ring_center").id
        self._ring_body = m.body("ring").id
        self._led = m.geom("led").id
        km = self._kin_model
        self._kin_qadr = np.array([km.jnt_qposadr[km.joint(n).id] for n in JOINT_NAMES])
        self._kin_dadr = np.array([km.jnt_dofadr[km.joint(n).id] for n in JOINT_NAMES])
        self._kin_site = km.site("ring_center").id
        # One (6, nv) buffer: mj_jacSite fills its two (contiguous) row blocks in place.
        self._jac_buf = np.zeros((6, km.nv))
        self._jac_cols = self._kin_dadr if not np.array_equal(self._kin_dadr, np.arange(6)) else slice(0, 6)
        self._quat_buf = np.zeros(4)

        # ---- spaces
        lo = np.concatenate([self.rcm - 0.3, -np.ones(4), LOWER - 0.05, -np.array([10, 10, 1, 10, 10, 10.0]), [0.0]])
        hi = np.concatenate([self.rcm + 0.3, np.ones(4), UPPER + 0.05, np.array([10, 10, 1, 10, 10, 10.0]), [1.0]])
        self._obs_lo, self._obs_hi = lo, hi
        self.observation_space = spaces.Box(lo, hi, dtype=np.float64)
        if action_mode == "delta":
            self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        elif action_mode == "pose":
            self.action_space = spaces.Box(np.concatenate([lo[:3], -np.ones(4)]),
                                           np.concatenate([hi[:3], np.ones(4)]), dtype=np.float64)
        else:
            self.action_space = spaces.Box(LOWER.copy(), UPPER.copy(), dtype=np.float64)
        self._action_shape = self.action_space.shape
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.dt)))

        # ---- reachability of the whole rail with the ring threaded, and the start seed
        self._q_start = self._check_reachability()
        self._renderer = None
        self._human = None
        self._wrench = np.zeros(6)
        self._reset_internal(self.rail.threaded_pose(self.rail.s_start), self._q_start)

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Control period, seconds (timestep x frame_skip)."""
        return float(self.model.opt.timestep * self.frame_skip)

    # ------------------------------------------------------------------ kinematics
    def _jac(self, q: np.ndarray):
        m, d = self._kin_model, self._ik_data
        d.qpos[self._kin_qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        buf = self._jac_buf
        mujoco.mj_jacSite(m, d, buf[:3], buf[3:], self._kin_site)
        return buf[:, self._jac_cols], d.site_xpos[self._kin_site].copy(), d.site_xmat[self._kin_site].reshape(3, 3).copy()

    def ik(self, pose, q0=None, **kwargs) -> IKResult:
        """Joint positions that put the ring centre at ``pose``.

        Args:
            pose: shape (7,), x y z qw qx qy qz.
            q0: warm start, shape (6,) (default: the current joint targets).
            **kwargs: passed to :func:`ringrail.envs.psm_kinematics.dls_ik`.

        Returns:
            :class:`ringrail.envs.psm_kinematics.IKResult`.
        """
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pose must be a finite array of shape (7,), got {pose!r}")
        pose = self._check_pose(pose, "pose")
        if q0 is None:
            q0 = self._q_target
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be a finite array of shape (6,), got {q0!r}")
        return dls_ik(self._jac, pose[:3], _quat2mat(pose[3:]), q0, LOWER, UPPER, **kwargs)

    def _check_reachability(self) -> np.ndarray:
        rail = self.rail
        # Seed: shaft roughly vertical, roll turned to the start tangent's heading.
        t0 = rail.tangent(rail.s_start)
        seed = np.array([0.0, 0.0, 0.09, np.arctan2(t0[1], t0[0]), 0.0, 0.0])
        s_all = np.arange(rail.s_start, rail.s_end + 1e-9, 0.002)
        q = seed
        q_first = None
        for s in s_all:
            pose = rail.threaded_pose(s)
            res = dls_ik(self._jac, pose[:3], _quat2mat(pose[3:]), q, LOWER, UPPER, max_iter=100)
            if res.pos_error > REACH_TOL or res.rot_error > 0.01:
                raise SceneError(
                    f"rail {self.rail_spec.name!r} is not reachable by the PSM with the ring threaded at "
                    f"s = {s:.4f} m (IK error {res.pos_error * 1e3:.2f} mm, {res.rot_error:.3f} rad)"
                )
            q = res.q
            if q_first is None:
                q_first = q.copy()
        return q_first

    # ------------------------------------------------------------------ state
    @property
    def qpos_adr(self) -> np.ndarray:
        """qpos addresses of the six arm joints (yaw ... wrist yaw), shape (6,)."""
        return self._qadr.copy()

    def joint_positions(self) -> np.ndarray:
        """Current arm joint positions (yaw, pitch, insertion, roll, wrist pitch, wrist yaw), shape (6,)."""
        return self.data.qpos[self._qadr].copy()

    def tip_pose(self) -> np.ndarray:
        """Current ring-centre pose, shape (7,): x y z qw qx qy qz (world frame)."""
        quat = self._quat_buf
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self._site])
        if quat[0] < 0:  # one sign convention everywhere: w >= 0
            quat = -quat
        return np.concatenate([self.data.site_xpos[self._site], quat])

    def set_external_wrench(self, wrench) -> None:
        """Apply a force (N, world) and torque (N m, world) at the ring's body, held until changed or reset.

        Args:
            wrench: shape (6,): fx fy fz tx ty tz.
        """
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise ValueError(f"wrench must be a finite array of shape (6,), got {wrench!r}")
        self._wrench = w.copy()
        self.data.xfrc_applied[self._ring_body] = w

    def _reset_internal(self, pose: np.ndarray, q_seed: np.ndarray) -> None:
        d = self.data
        mujoco.mj_resetData(self.model, d)
        res = self.ik(pose, q_seed, max_iter=100)
        self._q_target = res.q.copy()
        d.qpos[self._qadr] = res.q
        d.qpos[self._jaw_qadr] = JAW_GRASP
        d.ctrl[self._act] = res.q
        d.ctrl[self._jaw_act] = JAW_GRASP
        self._wrench = np.zeros(6)
        d.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self._target_pose = self.tip_pose()
        self._ik_error = res.pos_error
        self._contact = False
        self._n_contacts = int(d.ncon)
        self.set_led(False)
        self._s_index = None
        self._measure()
        self._progress = self._meas_progress

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        scale = self.init_noise
        if options:
            unknown = set(options) - {"init_noise"}
            if unknown:
                raise ValueError(f"options may contain only 'init_noise', got {sorted(unknown)!r}")
            if "init_noise" in options:
                scale = float(_check_number("options['init_noise']", options["init_noise"], 0.0, 10.0))
        pose = self.rail.threaded_pose(self.rail.s_start)
        dp = np.clip(self.np_random.normal(0.0, 1.0, 3), -3, 3) * INIT_POS_STD * scale
        dr = np.clip(self.np_random.normal(0.0, 1.0, 3), -3, 3) * INIT_ROT_STD * scale
        pose = np.concatenate([pose[:3] + dp, normalize_quat(quat_mul(rotvec_to_quat(dr), pose[3:]))])
        self._reset_internal(pose, self._q_start)
        self._progress = self._meas_progress
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    # ------------------------------------------------------------------ stepping
    def _validate_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a numeric array of shape {self.action_space.shape}, got {action!r}") from None
        if a.shape != self._action_shape:
            raise ValueError(f"action must have shape {self.action_space.shape} for action_mode={self.action_mode!r}, "
                             f"got shape {a.shape!r}: {action!r}")
        if not math.isfinite(float(a.sum())):  # one reduction catches any NaN or inf
            raise ValueError(f"action must be finite, got {action!r}")
        return a

    def _pose_from_action(self, a: np.ndarray) -> np.ndarray | None:
        if self.action_mode == "delta":
            if not a.any():  # hold: the target (and so its IK solution) is unchanged
                return None
            a = np.minimum(np.maximum(a, -1.0), 1.0)
            base = self._target_pose[:3]
            gap = base - self._meas_pose[:3]
            g = float(np.sqrt(gap @ gap))
            if g > MAX_TARGET_GAP:  # blocked (by the wire): do not wind the target up
                base = self._meas_pose[:3] + gap * (MAX_TARGET_GAP / g)
            pos = np.minimum(np.maximum(base + a[:3] * self.max_delta_pos, self._obs_lo[:3]), self._obs_hi[:3])
            quat = self._target_pose[3:].copy()
            rv = a[3:] * self.max_delta_rot
            angle = float(np.sqrt(rv @ rv))
            if angle > 0.0:
                dq = np.zeros(4)
                mujoco.mju_axisAngle2Quat(dq, rv / angle, angle)
                mujoco.mju_mulQuat(quat, dq, self._target_pose[3:])
                mujoco.mju_normalize4(quat)
            return np.concatenate([pos, quat])
        return self._check_pose(a, "action")  # "pose" mode

    @staticmethod
    def _check_pose(p: np.ndarray, name: str) -> np.ndarray:
        n = np.linalg.norm(p[3:])
        if n < 1e-6:
            raise ValueError(f"{name} quaternion (elements 3-6) must be non-zero, got {p!r}")
        return np.concatenate([p[:3], p[3:] / n])

    def _apply_pose_target(self, pose: np.ndarray, clamp: bool = False) -> None:
        # Warm-started from the last solution, a reachable target usually takes one
        # iteration (lighter damping than a cold solve: the start is already close, and
        # the Levenberg-Marquardt fallback re-damps if a step ever makes things worse);
        # 5 bounds the cost of unreachable ones.
        res = dls_ik(self._jac, pose[:3], _quat2mat(pose[3:]), self._q_target, LOWER, UPPER, max_iter=5,
                     damping=3e-4, trust_linear=True)
        if clamp and not res.success:
            # Delta mode: do not let the target wind up beyond what the arm can reach, so
            # that reversing a command takes effect at once.
            _, pos, rot = self._jac(res.q)
            pose = np.concatenate([pos, mat_to_quat(rot)])
            self._ik_error = res.pos_error  # how far short of the command the arm stops
        elif res.success:
            # trust_linear reports the linearised residual, which under-states the error
            # in fast turns (1e-7 m predicted against 0.19 mm real at 3 cm/s in the tight
            # bend); one forward-kinematics pass (~3 us) measures it.
            d = self._ik_data
            d.qpos[self._kin_qadr] = res.q
            mujoco.mj_kinematics(self._kin_model, d)
            self._ik_error = float(np.linalg.norm(d.site_xpos[self._kin_site] - pose[:3]))
        else:
            self._ik_error = res.pos_error
        self._target_pose = pose
        self._q_target = res.q
        self.data.ctrl[self._act] = res.q

    def _simulate(self) -> None:
        m, d = self.model, self.data
        any_contact = False
        most = 0
        for _ in range(self.frame_skip):
            mujoco.mj_step(m, d)
            n = d.ncon  # only ring-wire pairs can collide (see assets/scene.xml)
            if n:
                any_contact = True
                if n > most:
                    most = n
        self._contact = any_contact
        self._n_contacts = most
        self.set_led(any_contact)

    def step(self, action):
        a = self._validate_action(action)
        if self.action_mode == "joint":
            q = np.clip(a, LOWER, UPPER)
            self._q_target = q
            self.data.ctrl[self._act] = q
            _, pos, rot = self._jac(q)
            self._target_pose = np.concatenate([pos, mat_to_quat(rot)])
            self._ik_error = 0.0
        else:
            pose = self._pose_from_action(a)
            if pose is not None:  # None: a zero delta holds the current target
                self._apply_pose_target(pose, clamp=self.action_mode == "delta")
        self._simulate()
        self._measure()
        prev = self._progress
        self._progress = self._meas_progress
        obs = self._obs()
        reward = self.progress_scale * (self._progress - prev) - self.contact_penalty * float(self._contact)
        terminated = self._meas_s >= self.rail.s_end - GOAL_TOLERANCE
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), False, info

    def _measure(self) -> None:
        """Read the ring pose and its rail-relative quantities once per step."""
        pose = self.tip_pose()
        xmat = self.data.site_xmat[self._site]
        axis = np.array([xmat[2], xmat[5], xmat[8]])  # ring local z in the world
        s, _, idx, clearance = self.rail.measure_one(pose[:3], axis, self._s_index)
        self._s_index = idx
        self._meas_pose = pose
        self._meas_s = s
        span = self.rail.s_end - self.rail.s_start
        self._meas_progress = min(max((s - self.rail.s_start) / span, 0.0), 1.0)
        self._meas_clearance = clearance

    def _obs(self) -> np.ndarray:
        d = self.data
        obs = np.empty(20)
        obs[:7] = self._meas_pose
        obs[7:13] = d.qpos[self._qadr]
        obs[13:19] = d.qvel[self._dadr]
        obs[19] = self._meas_progress
        # In-place clip (np.clip's wrapper costs more than the work on 20 numbers).
        np.maximum(obs, self._obs_lo, out=obs)
        return np.minimum(obs, self._obs_hi, out=obs)

    def _info(self) -> dict:
        q = self.data.qpos[self._qadr]
        return {
            "contact": bool(self._contact),
            "n_contacts": int(self._n_contacts),
            "clearance": self._meas_clearance,
            "progress": self._meas_progress,
            "tip_pose": self._meas_pose.copy(),
            "joint_limits": (q <= _NEAR_LOWER) | (q >= _NEAR_UPPER),
            "target_pose": self._target_pose.copy(),
            "ik_error": float(self._ik_error),
            "s": self._meas_s,
            "qpos": q.copy(),
        }

    # ------------------------------------------------------------------ helpers
    def execute(self, traj) -> dict[str, np.ndarray]:
        """Run a pose trajectory through the PSM, one target per control step.

        Starts from the current state (call ``reset`` first); each row is a target
        ring-centre pose passed through IK, exactly like a ``"pose"``-mode step.

        Args:
            traj: shape (T, 7), x y z qw qx qy qz targets (world frame).

        Returns:
            dict of per-step arrays after each step: ``"pose"`` (T, 7) reached,
            ``"contact"`` (T,) bool, ``"n_contacts"`` (T,) int, ``"clearance"`` (T,) m,
            ``"progress"`` (T,), ``"tracking_error"`` (T,) m (reached minus target
            position), ``"qpos"`` (T, 6) arm joints, ``"target"`` (T, 7).
        """
        tr = np.asarray(traj, dtype=float)
        if tr.ndim != 2 or tr.shape[1] != 7 or len(tr) == 0:
            raise ValueError(f"traj must have shape (T, 7) with T >= 1, got shape {np.shape(traj)!r}")
        finite = np.isfinite(tr).all(axis=1)
        if not finite.all():
            i = int(np.argmin(finite))
            raise ValueError(f"traj must be finite, got traj[{i}] = {tr[i]!r}")
        # Every row is checked before the first step, so a bad row never leaves the env
        # half-way along the trajectory.
        norms = np.linalg.norm(tr[:, 3:], axis=1)
        if norms.min() < 1e-6:
            i = int(np.argmin(norms))
            raise ValueError(f"traj[{i}] quaternion (elements 3-6) must be non-zero, got {tr[i]!r}")
        n = len(tr)
        out = {
            "pose": np.empty((n, 7)), "contact": np.zeros(n, dtype=bool), "n_contacts": np.zeros(n, dtype=int),
            "clearance": np.empty(n), "progress": np.empty(n), "tracking_error": np.empty(n),
            "qpos": np.empty((n, 6)), "target": np.empty((n, 7)),
        }
        for i in range(n):
            target = self._check_pose(tr[i], f"traj[{i}]")  # normalised exactly as a "pose" step
            self._apply_pose_target(target)
            self._simulate()
            self._measure()
            pose = self._meas_pose
            out["pose"][i] = pose
            out["contact"][i] = self._contact
            out["n_contacts"][i] = self._n_contacts
            out["clearance"][i] = self._meas_clearance
            out["progress"][i] = self._meas_progress
            out["tracking_error"][i] = np.linalg.norm(pose[:3] - target[:3])
            out["qpos"][i] = self.data.qpos[self._qadr]
            out["target"][i] = target
        self._progress = float(out["progress"][-1])
        return out

    # ------------------------------------------------------------------ rendering
    def set_led(self, on: bool) -> None:
        """Light (or darken) the trainer's LED in rendered frames; steps set it from contact."""
        self.model.geom_rgba[self._led] = LED_ON if on else LED_OFF

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode to the constructor")
            return None
        if self.render_mode == "human":
            if self._human is None:
                from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

                self._human = MujocoRenderer(self.model, self.data, width=self.width, height=self.height,
                                             camera_name=self.camera)
            return self._human.render("human")
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
            except Exception as exc:  # mujoco.FatalError: no usable GL platform
                raise RingRailError(
                    f"off-screen rendering failed ({exc}); on a headless machine import ringrail before "
                    "mujoco, or set MUJOCO_GL=egl (or osmesa) before starting Python"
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
