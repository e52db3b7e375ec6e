"""The simulated PSM holding the ring: the physics half of RingRail (dm_control's Physics).

:class:`PSMArm` owns the MuJoCo model and data, the joint addresses, the IK, the ring's
pose and the stepping: a joint target becomes a speed-limited reference velocity
(:class:`ringrail.envs.limits.ReferenceLimiter`), constant over a control period, which
the servos integrate into their position reference inside MuJoCo (integrated-velocity
actuators), and every substep's ring-wire contacts are counted. :meth:`PSMArm.rollout`
runs a whole sequence of joint targets in one ``mujoco.rollout`` call and gives the same
numbers, bit for bit, as stepping them one by one.

It knows nothing of the rail, rewards or episodes (see :mod:`ringrail.envs.task`).
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from ringrail.envs.closed_form_ik import ClosedFormIK
from ringrail.envs.limits import ARM_JOINTS, JointLimits, ReferenceLimiter
from ringrail.envs.psm_kinematics import IKResult, dls_ik, rotation_error
from ringrail.envs.scene import Scene
from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry.rotations import mat_to_quat

# Jaw angle (rad, each jaw) that closes the jaws on the ring's tube; visual only.
JAW_GRASP = 0.12
# Largest external force (N) and torque (N m) accepted on the ring. The servos hold the
# ring at ~9 N/mm; 50 N already pushes it several mm, far beyond any clinical knock, and
# far larger wrenches make MuJoCo's solver diverge and reset the state.
MAX_FORCE = 50.0
MAX_TORQUE = 0.5
# The servo reference MuJoCo integrates and the limiter's may differ by this much (rad,
# m) before the arm adopts MuJoCo's: rounding leaves them ~1e-15 apart per step.
REFERENCE_SYNC_TOL = 1e-7
# MuJoCo resets the state when the simulation becomes unstable and counts it here.
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _quat2mat(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) to rotation matrix (3, 3) via MuJoCo (fast for one)."""
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


class PSMArm:
    """The PSM, its servos and the ring it holds, in one MuJoCo model.

    Args:
        scene: the compiled scene (:func:`ringrail.envs.scene.load_scene`); the arm
            takes ownership of its models.
        frame_skip: physics substeps per control step.

    Attributes:
        model, data: the MuJoCo model and data of the whole scene.
        limits: :class:`~ringrail.envs.limits.JointLimits` read from the model.
        rcm: world position of the remote centre of motion, shape (3,).
        qadr, dadr: qpos / qvel addresses of the six arm joints, shape (6,).
        qpos_slice, qvel_slice: the same as slices (the joints are contiguous).
        qpos_view, qvel_view: read-only live views of the six joints' qpos / qvel, shape (6,).
        q_target: the current joint target (IK solution), shape (6,).
        ik_error: position error of the last pose target's IK solution, metres.
    """

    def __init__(self, scene: Scene, frame_skip: int) -> None:
        m = self.model = scene.model
        self.data = mujoco.MjData(m)
        # IK runs on a copy of the arm without the rail's ~150 geoms: 4x cheaper kinematics.
        self._kin_model = scene.kinematic_model
        self._kin_data = mujoco.MjData(self._kin_model)
        self.rcm = scene.rcm
        self.frame_skip = int(frame_skip)
        self.limits = JointLimits.from_model(m)
        self._limiter = ReferenceLimiter(self.limits, self.dt)
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ARM_JOINTS])
        self.dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in ARM_JOINTS])
        for adr in (self.qadr, self.dadr):
            if not np.array_equal(adr, np.arange(adr[0], adr[0] + 6)):
                raise SceneError(f"the PSM's six joints must be contiguous, got {adr}")
        # Slices of qpos / qvel: faster than indexing with the address arrays.
        self.qpos_slice = slice(int(self.qadr[0]), int(self.qadr[0]) + 6)
        self.qvel_slice = slice(int(self.dadr[0]), int(self.dadr[0]) + 6)
        self._jaw_qadr = np.array(
            [m.jnt_qposadr[m.joint(n).id] for n in ("psm_jaw_left", "psm_jaw_right")]
        )
        servo = [m.actuator(n + "_servo").id for n in ARM_JOINTS]
        damper = [m.actuator(n + "_damper").id for n in ARM_JOINTS]
        self._jaw_act = np.array(
            [m.actuator(n + "_servo").id for n in ("psm_jaw_left", "psm_jaw_right")]
        )
        # Contiguous blocks let every substep write its six references with one slice copy.
        if servo != list(range(servo[0], servo[0] + 6)) or damper != list(
            range(damper[0], damper[0] + 6)
        ):
            raise SceneError(
                f"the PSM's servos and dampers must be contiguous, got {servo} and {damper}"
            )
        self._servo = slice(servo[0], servo[0] + 6)
        self._damper = slice(damper[0], damper[0] + 6)
        act = [int(m.actuator_actadr[i]) for i in servo]
        if act != list(range(act[0], act[0] + 6)):
            raise SceneError(f"the PSM's servo references must be contiguous, got {act}")
        self._ref = slice(act[0], act[0] + 6)
        self._ring_body = m.body("ring").id
        adr = {
            n: int(m.sensor_adr[m.sensor(n).id])
            for n in ("ring_contacts", "ring_pos", "ring_quat", "ring_axis")
        }
        self._s_contacts = adr["ring_contacts"]
        self._s_pos = slice(adr["ring_pos"], adr["ring_pos"] + 3)
        self._s_quat = slice(adr["ring_quat"], adr["ring_quat"] + 4)
        self._s_axis = slice(adr["ring_axis"], adr["ring_axis"] + 3)
        if adr["ring_quat"] != adr["ring_pos"] + 3:
            raise SceneError("the ring's position and orientation sensors must be adjacent")
        self._s_pose = slice(adr["ring_pos"], adr["ring_pos"] + 7)
        km = self._kin_model
        self._kin_qadr = np.array([km.jnt_qposadr[km.joint(n).id] for n in ARM_JOINTS])
        kin_dadr = np.array([km.jnt_dofadr[km.joint(n).id] for n in ARM_JOINTS])
        self._kin_site = km.site("ring_center").id
        self._closed_form = ClosedFormIK(km, self.limits.lower, self.limits.upper)
        # One (6, nv) buffer: mj_jacSite fills its two (contiguous) row blocks in place.
        self._jac_buf = np.zeros((6, km.nv))
        self._jac_cols = slice(0, 6) if np.array_equal(kin_dadr, np.arange(6)) else kin_dadr
        self.wrench = np.zeros(6)
        self.q_target = np.zeros(6)
        self.ik_error = 0.0
        # The limiter's state, plain lists of 6 floats (see ReferenceLimiter.advance).
        self._q_ref = [0.0] * 6
        self._v_ref = [0.0] * 6
        self._last_target = [0.0] * 6
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the data read every step (a property access builds a new one)."""
        d = self.data
        self._sensordata, self._ctrl = d.sensordata, d.ctrl
        # A memoryview reads a Python float ~2x faster than indexing the numpy array.
        self._sensors = memoryview(d.sensordata)
        self._warnings = d.warning.number
        self.qpos_view = d.qpos[self.qpos_slice]
        self.qvel_view = d.qvel[self.qvel_slice]
        for view in (self.qpos_view, self.qvel_view):
            view.flags.writeable = False

    def __getstate__(self) -> dict:
        # Views of the data are bound again to the copy's own data.
        state = self.__dict__.copy()
        for name in ("_sensordata", "_ctrl", "_sensors", "_warnings", "qpos_view", "qvel_view"):
            del state[name]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    @property
    def dt(self) -> float:
        """Control period, seconds (timestep x frame_skip)."""
        return float(self.model.opt.timestep * self.frame_skip)

    # ------------------------------------------------------------------ kinematics
    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ring-centre Jacobian (6, 6) (linear rows, then angular; world frame), position
        (3,) and rotation matrix (3, 3) at joint positions q, shape (6,)."""
        m, d = self._kin_model, self._kin_data
        d.qpos[self._kin_qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        buf = self._jac_buf
        mujoco.mj_jacSite(m, d, buf[:3], buf[3:], self._kin_site)
        # The Jacobian is a view of the buffer: valid until the next call, which is all
        # the IK needs.
        return (
            buf[:, self._jac_cols],
            d.site_xpos[self._kin_site].copy(),
            d.site_xmat[self._kin_site].reshape(3, 3).copy(),
        )

    def fk_pose(self, q: np.ndarray) -> np.ndarray:
        """Ring-centre pose (7,) (x y z qw qx qy qz, w >= 0) at joint positions q (6,)."""
        d = self._kin_data
        d.qpos[self._kin_qadr] = q
        mujoco.mj_kinematics(self._kin_model, d)
        quat = mat_to_quat(d.site_xmat[self._kin_site].reshape(3, 3))
        return np.concatenate([d.site_xpos[self._kin_site], quat])

    def ik(self, pose: np.ndarray, q_seed: np.ndarray, **kwargs: Any) -> IKResult:
        """Joint positions placing the ring at ``pose`` (7,, unit quaternion).

        Closed form (:class:`~ringrail.envs.closed_form_ik.ClosedFormIK`, roll nearest
        ``q_seed`` (6,)); if no exact solution is within the limits, damped least squares
        from ``q_seed`` (:func:`~ringrail.envs.psm_kinematics.dls_ik`, which ``kwargs``
        go to; ``max_iter`` 100 unless given) finds the nearest reachable pose.
        """
        rot = _quat2mat(pose[3:])
        q = self._closed_form.solve(pose, q_seed)
        if q is not None:
            _, pos, reached = self.jacobian(q)
            dp = pose[:3] - pos
            dr = rotation_error(rot, reached)
            return IKResult(q, math.sqrt(float(dp @ dp)), math.sqrt(float(dr @ dr)), 0, True)
        lim = self.limits
        kwargs.setdefault("max_iter", 100)
        return dls_ik(self.jacobian, pose[:3], rot, q_seed, lim.lower, lim.upper, **kwargs)

    def track(self, pose: np.ndarray, clamp: bool = False) -> np.ndarray:
        """Make ``pose`` (7,) the new target, solved by closed-form IK (roll nearest the
        last target's).

        Args:
            pose: ring-centre pose, unit quaternion.
            clamp: if the pose is out of reach, make the pose IK reached the target
                (delta mode: commands never wind up beyond the workspace).

        Returns:
            The target pose actually adopted, shape (7,).
        """
        q = self._closed_form.solve(pose, self.q_target)
        if q is not None:
            self.adopt(q)
            return pose
        return self._track_iteratively(pose, clamp)

    def adopt(self, q: np.ndarray) -> None:
        """Make q (6,), an exact IK solution (closed form), the target."""
        self.q_target = q
        self.ik_error = 0.0  # exact to rounding (~1e-15 m; checked by the tests)

    def _track_iteratively(self, pose: np.ndarray, clamp: bool) -> np.ndarray:
        """:meth:`track` for a pose without an exact solution within the limits."""
        # Warm-started from the last solution (lighter damping than a cold solve: the
        # start is already close, and the Levenberg-Marquardt fallback re-damps if a step
        # ever makes things worse); 5 iterations bound the cost.
        lim = self.limits
        res = dls_ik(
            self.jacobian,
            pose[:3],
            _quat2mat(pose[3:]),
            self.q_target,
            lim.lower,
            lim.upper,
            max_iter=5,
            damping=3e-4,
        )
        if clamp and not res.success:
            _, pos, rot = self.jacobian(res.q)
            pose = np.concatenate([pos, mat_to_quat(rot)])
        self.ik_error = res.pos_error  # how far short of the command the arm stops
        self.q_target = res.q
        return pose

    def solve_chain(self, poses: np.ndarray) -> np.ndarray:
        """Joint targets of a pose trajectory (T, 7), as :meth:`track` row by row would
        make them (the closed form vectorised over the rows); the arm's target is left at
        the last row's.

        Returns:
            shape (T, 6).
        """
        q_all = self._closed_form.solve_many(poses, self.q_target)
        out = np.empty((len(poses), 6))
        for i, q in enumerate(q_all):
            if q is None:  # no exact solution: this row and the rest one by one
                if i:
                    self.q_target = out[i - 1]
                for j in range(i, len(poses)):
                    self.track(poses[j])
                    out[j] = self.q_target
                return out
            out[i] = q
        self.adopt(q_all[-1])
        return out

    def set_joint_target(self, q: np.ndarray) -> None:
        """Make joint positions q (6,) the target (clipped to the limits)."""
        self.q_target = np.minimum(np.maximum(q, self.limits.lower), self.limits.upper)
        self.ik_error = 0.0

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray) -> None:
        """Arm at rest at joint positions q (6,), jaws closed, no wrench, servos on q."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = np.asarray(q, dtype=float)
        d.qpos[self.qadr] = q
        d.qpos[self._jaw_qadr] = JAW_GRASP
        d.act[self._ref] = q
        d.ctrl[self._jaw_act] = JAW_GRASP
        self.wrench = np.zeros(6)
        self.q_target = q.copy()
        self._q_ref = q.tolist()
        self._v_ref = [0.0] * 6
        self._last_target = q.tolist()
        self.ik_error = 0.0
        mujoco.mj_forward(m, d)

    def joint_positions(self) -> np.ndarray:
        """Arm joint positions (yaw ... wrist yaw), shape (6,)."""
        return self.data.qpos[self.qpos_slice].copy()

    def tip_pose(self) -> np.ndarray:
        """Ring-centre pose, shape (7,): x y z qw qx qy qz (world frame, w >= 0).

        Read from the frame sensors, i.e. at the start of the last physics substep, as
        MuJoCo's ``site_xpos`` is after ``mj_step``.
        """
        pose = self._sensordata[self._s_pose].copy()
        if pose[3] < 0:  # one sign convention everywhere: w >= 0
            pose[3:] *= -1.0
        return pose

    def ring_axis(self) -> np.ndarray:
        """Ring axis (its local z) in the world, unit, shape (3,)."""
        return self._sensordata[self._s_axis].copy()

    def set_wrench(self, wrench: np.ndarray) -> None:
        """Apply a force (N) and torque (N m), world frame, at the ring; shape (6,).

        Raises:
            InvalidParameterError: not a real, finite (6,) array, or a force above
                ``MAX_FORCE`` / a torque above ``MAX_TORQUE``.
        """
        w = np.asarray(wrench)
        if w.dtype.kind not in "biuf" or w.shape != (6,):
            raise InvalidParameterError(
                f"wrench must be a real array of shape (6,), got {wrench!r}"
            )
        w = w.astype(float)
        if not np.isfinite(w).all():
            raise InvalidParameterError(f"wrench must be finite, got {wrench!r}")
        force, torque = float(np.linalg.norm(w[:3])), float(np.linalg.norm(w[3:]))
        if force > MAX_FORCE or torque > MAX_TORQUE:
            raise InvalidParameterError(
                f"wrench must have |force| <= {MAX_FORCE} N and |torque| <= {MAX_TORQUE} N m, got "
                f"{force:.4g} N and {torque:.4g} N m: {wrench!r}"
            )
        self.wrench = w
        self.data.xfrc_applied[self._ring_body] = w

    def unstable_resets(self) -> int:
        """How often MuJoCo has reset the state as unstable (bad qpos/qvel/qacc) since the
        data was last reset."""
        n = self._warnings
        return int(n[_BADQPOS] + n[_BADQVEL] + n[_BADQACC])

    def mujoco_warnings(self) -> dict[str, int]:
        """MuJoCo's warning counters that are non-zero (e.g. ``{"mjWARN_BADQACC": 1}``)."""
        return {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.data.warning)
            if w.number
        }

    # ------------------------------------------------------------------ motion
    def _reference_velocity(self) -> list[float]:
        """Advance the servo reference one control period towards the target.

        Returns:
            The reference velocity for the period, 6 floats: the servos' ``ctrl``, which
            MuJoCo integrates into their reference (``act``) every substep, and their
            velocity feed-forward.
        """
        target = self.q_target.tolist()
        q1, v = self._limiter.advance(self._q_ref, self._v_ref, target, self._last_target)
        self._q_ref, self._v_ref, self._last_target = q1, v, target
        return v

    def _sync_reference(self) -> None:
        """Adopt MuJoCo's servo reference if something else moved it.

        Stepping through the arm, MuJoCo's integrated reference (``act``) follows the
        limiter's to rounding (~1e-15 rad per step). If the data was stepped or set
        from outside (or MuJoCo reset an unstable state), the reference is where
        ``act`` says, and the limiter continues from there.
        """
        act = self.data.act[self._ref].tolist()
        for a, q in zip(act, self._q_ref):  # (a loop: any() over a generator costs 2x)
            if abs(a - q) > REFERENCE_SYNC_TOL:
                self._q_ref = act
                return

    def step(self) -> tuple[bool, int]:
        """One control period: ``frame_skip`` physics substeps towards the target.

        Returns:
            ``(contact, n_contacts)``: ring-wire contact in any substep, and the most
            contacts in one substep.
        """
        m, d = self.model, self.data
        self._sync_reference()
        v = self._reference_velocity()
        ctrl = self._ctrl
        ctrl[self._servo] = v
        ctrl[self._damper] = v
        sd, adr, step = self._sensors, self._s_contacts, mujoco.mj_step
        most = 0.0
        for _ in range(self.frame_skip):
            step(m, d)
            n = sd[adr]  # only ring-wire pairs can collide (see assets/scene.xml)
            if n > most:
                most = n
        return most > 0, int(most)

    def rollout(self, q_targets: np.ndarray) -> dict[str, np.ndarray]:
        """Step through joint targets, one per control period, in one ``mujoco.rollout``.

        Equivalent to ``for q in q_targets: arm.q_target = q; arm.step()``, bit for bit,
        and leaves the arm in the same state.

        Args:
            q_targets: shape (T, 6), within the limits.

        Returns:
            per control step: ``"contact"`` (T,) bool, ``"n_contacts"`` (T,) int,
            ``"pose"`` (T, 7) ring pose, ``"axis"`` (T, 3) ring axis, ``"qpos"`` (T, 6).
        """
        m, d = self.model, self.data
        n, k = len(q_targets), self.frame_skip
        ctrl_spec = mujoco.mjtState.mjSTATE_CTRL
        if self.wrench.any():  # rollouts clear what the control does not carry
            ctrl_spec |= mujoco.mjtState.mjSTATE_XFRC_APPLIED
        one = np.empty(mujoco.mj_stateSize(m, ctrl_spec))
        mujoco.mj_getState(m, d, one, ctrl_spec)
        rows = np.tile(one, (n, 1))
        self._sync_reference()  # as the first step would; later steps find nothing to do
        for i, q in enumerate(q_targets):
            self.q_target = q
            rows[i, self._servo] = rows[i, self._damper] = self._reference_velocity()
        control = np.repeat(rows, k, axis=0)  # constant within a control period
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        # The rollout steps this very MjData, so it ends where stepping would.
        states, sensors = mj_rollout.rollout(
            m,
            d,
            state,
            control,
            control_spec=int(ctrl_spec),
            initial_warmstart=d.qacc_warmstart.copy(),
        )
        counts = sensors[0, :, self._s_contacts].reshape(n, k).max(axis=1)
        last = sensors[0, k - 1 :: k]
        quat = last[:, self._s_quat].copy()
        quat[quat[:, 0] < 0] *= -1.0
        qpos0 = 1  # FULLPHYSICS state: time, then qpos
        return {
            "contact": counts > 0,
            "n_contacts": counts.astype(int),
            "pose": np.concatenate([last[:, self._s_pos], quat], axis=1),
            "axis": last[:, self._s_axis].copy(),
            "qpos": states[0, k - 1 :: k][:, qpos0 + self.qadr],
        }
