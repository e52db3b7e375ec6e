"""PSM kinematics: the MJCF matches the dVRK DH table; IK reaches reachable poses."""

import mujoco
import numpy as np
import pytest

from ringrail.envs.psm_kinematics import LOWER, UPPER, PSMKinematics
from ringrail.envs.scene import asset_path


def test_mjcf_matches_dvrk_modified_dh(env):
    m = mujoco.MjModel.from_xml_path(asset_path("scene.xml"))
    d = mujoco.MjData(m)
    kin = PSMKinematics(m.body("psm_base").pos.copy(), ring_core_radius=0.005)
    site = m.site("psm_tool_tip").id
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(LOWER, UPPER)
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        t = kin.tip_fk(q)
        np.testing.assert_allclose(t[:3, 3], d.site_xpos[site], atol=1e-12)
        np.testing.assert_allclose(t[:3, :3], d.site_xmat[site].reshape(3, 3), atol=1e-12)


def test_numpy_ring_fk_matches_env_site(env):
    env.reset(seed=0)
    kin = PSMKinematics(env.rcm, env.rail_spec.ring_core_radius)
    t = kin.fk(env.joint_positions())
    np.testing.assert_allclose(t[:3, 3], env.tip_pose()[:3], atol=1e-9)
    # The shaft passes through the RCM whatever the joints.
    for q in np.random.default_rng(1).uniform(LOWER, UPPER, (10, 6)):
        fr = kin.frames(q)
        shaft_point, axis = fr[3][:3, 3], fr[3][:3, 2]
        off = env.rcm - shaft_point
        assert np.linalg.norm(off - (off @ axis) * axis) < 1e-12


def test_ik_reaches_reachable_poses_within_half_a_millimetre(env):
    """Poses made by FK from random in-range joints, solved from a distant start."""
    rng = np.random.default_rng(7)
    kin = PSMKinematics(env.rcm, env.rail_spec.ring_core_radius)
    lo = np.array([-0.9, -0.6, 0.05, -3.0, -1.0, -1.0])
    hi = -lo
    hi[2] = 0.2
    errs = []
    for _ in range(40):
        q_true = rng.uniform(lo, hi)
        t = kin.fk(q_true)
        q0 = np.clip(q_true + rng.normal(0, [0.3, 0.3, 0.03, 0.5, 0.4, 0.4]), LOWER, UPPER)
        pose = np.concatenate([t[:3, 3], np.zeros(4)])
        mujoco.mju_mat2Quat(pose[3:], t[:3, :3].ravel())
        res = env.ik(pose, q0, max_iter=200)
        assert np.all(res.q >= LOWER) and np.all(res.q <= UPPER)
        reached = kin.fk(res.q)
        errs.append(np.linalg.norm(reached[:3, 3] - t[:3, 3]))
        assert errs[-1] < 5e-4
        assert res.rot_error < 1e-2
    assert np.median(errs) < 1e-5


def test_ik_respects_limits_for_unreachable_target(env):
    env.reset(seed=0)
    pose = env.tip_pose()
    pose[2] -= 0.5  # far below the insertion range
    res = env.ik(pose, max_iter=100)
    assert not res.success
    assert np.all(res.q >= LOWER) and np.all(res.q <= UPPER)
    assert res.q[2] == pytest.approx(UPPER[2])


def test_numpy_ik_agrees(env):
    kin = PSMKinematics(env.rcm, env.rail_spec.ring_core_radius)
    pose = env.rail.threaded_pose(0.1)
    from ringrail.geometry.rotations import quat_to_mat

    res = kin.ik(pose[:3], quat_to_mat(pose[3:]), np.array([0, 0, 0.1, 0, 0, 0.0]), max_iter=200)
    assert res.success and res.pos_error < 1e-5
