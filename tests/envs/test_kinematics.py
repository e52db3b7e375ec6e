"""PSM kinematics: the MJCF matches the dVRK DH table; IK reaches reachable poses."""

import mujoco
import numpy as np
import pytest

from ringrail.assets import asset_path
from ringrail.envs.psm_kinematics import JOINT_NAMES, LOWER, UPPER, PSMKinematics


@pytest.mark.parametrize("name", ["psm.xml", "scene.xml"])
def test_asset_loads_alone_with_dvrk_limits_and_home_key(name):
    """Each MJCF file is usable on its own (menagerie style), in radians."""
    m = mujoco.MjModel.from_xml_path(asset_path(name))
    ranges = np.array([m.joint(n).range for n in JOINT_NAMES])
    # The dVRK classic PSM's published ranges (written once, on the joints in psm.xml).
    dvrk = [
        (-1.588, 1.588),
        (-0.925, 0.925),
        (0.0, 0.240),
        (-4.538, 4.538),
        (-1.396, 1.396),
        (-1.396, 1.396),
    ]
    np.testing.assert_array_equal(ranges, dvrk)
    np.testing.assert_array_equal(ranges[:, 0], LOWER)  # read from the MJCF at import
    np.testing.assert_array_equal(ranges[:, 1], UPPER)
    ref = np.array([m.actuator(n + "_servo").actrange for n in JOINT_NAMES])
    np.testing.assert_array_equal(ref, ranges)  # inherited by the servos' references
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    np.testing.assert_allclose(d.qpos[:6], [0, 0, 0.1, 0, 0, 0])
    np.testing.assert_allclose(d.act[:6], d.qpos[:6])  # the servos hold the home pose
    # The arm never collides: only the env's ring and wire geoms may.
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()


def test_tool_tip_on_shaft_at_dvrk_distance(env):
    """Independent of the DH code: with the wrist straight the tool tip lies on the shaft,
    (q3 - 0.4318 + 0.4162 + 0.0091 + 0.0102) m from the RCM; at yaw = pitch = 0 the shaft
    points straight down."""
    kin = PSMKinematics(env.rcm, env.rail_spec.ring_core_radius)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(LOWER, UPPER)
        q[4:] = 0.0
        tip = kin.tip_fk(q)[:3, 3]
        assert np.linalg.norm(tip - env.rcm) == pytest.approx(
            q[2] - 0.4318 + 0.4162 + 0.0091 + 0.0102, abs=1e-12
        )
        shaft = kin.frames(q)[3][:3, 2]
        np.testing.assert_allclose(np.cross(tip - env.rcm, shaft), 0.0, atol=1e-12)
    q = np.array([0.0, 0.0, 0.12, 0.7, 0.0, 0.0])
    np.testing.assert_allclose(
        kin.tip_fk(q)[:3, 3], env.rcm - [0.0, 0.0, 0.12 + 0.0037], atol=1e-12
    )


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


def test_jacobians_match_finite_differences(env):
    """The IK's MuJoCo Jacobian (env.arm.jacobian) and the numpy one agree with central
    differences of the numpy forward kinematics."""
    from ringrail.envs.psm_kinematics import rotation_error

    kin = PSMKinematics(env.rcm, env.rail_spec.ring_core_radius)
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(5):
        q = rng.uniform(LOWER + 0.1, UPPER - 0.1)
        fd = np.empty((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            tp, tm = kin.fk(q + dq), kin.fk(q - dq)
            fd[:3, i] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
            fd[3:, i] = rotation_error(tp[:3, :3], tm[:3, :3]) / (2 * h)
        jac_np, _ = kin.jacobian(q)
        jac_mj, pos, rot = env.arm.jacobian(q)
        np.testing.assert_allclose(jac_np, fd, atol=1e-6)
        np.testing.assert_allclose(jac_mj, fd, atol=1e-6)
        np.testing.assert_allclose(pos, kin.fk(q)[:3, 3], atol=1e-12)


def test_closed_form_ik_is_exact_continuous_and_vectorised_bit_for_bit(env):
    from ringrail.envs.closed_form_ik import ClosedFormIK

    arm = env.arm
    lim = arm.limits
    ik = ClosedFormIK(arm._kin_model, lim.lower, lim.upper)
    rng = np.random.default_rng(4)
    qs = rng.uniform(lim.lower, lim.upper, (200, 6))
    qs[:, 2] = rng.uniform(0.05, lim.upper[2], 200)  # the wrist below the RCM
    poses = np.array([arm.fk_pose(q) for q in qs])
    for q, pose in zip(qs, poses):
        sol = ik.solve(pose, q + rng.normal(0.0, 0.05, 6))
        assert sol is not None
        reached = arm.fk_pose(sol)
        np.testing.assert_allclose(reached[:3], pose[:3], atol=1e-12)
        assert abs(abs(reached[3:] @ pose[3:]) - 1.0) < 1e-12  # the same rotation
        np.testing.assert_allclose(sol, q, atol=1e-9)  # the configuration near the seed
        if q[3] + 2 * np.pi <= lim.upper[3]:  # roll: the 2 pi multiple nearest the seed
            shifted = q.copy()
            shifted[3] += 2 * np.pi
            assert ik.solve(pose, shifted)[3] == pytest.approx(shifted[3], abs=1e-9)
    # Whole trajectory at once: row for row what solve gives, seeded by the previous row.
    many = ik.solve_many(poses, qs[0])
    seed = qs[0]
    for pose, row in zip(poses, many):
        one = ik.solve(pose, seed)
        np.testing.assert_array_equal(row, one)
        seed = one
    far = poses[0].copy()
    far[2] -= 0.5  # half a metre below the RCM's reach
    assert ik.solve(far, qs[0]) is None
