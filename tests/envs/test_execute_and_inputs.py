"""Rollout-based execute equals step-by-step execution bit for bit; pickling; refused inputs."""

import pickle

import numpy as np
import pytest

from ringrail.envs.ring_rail_v0 import RingRailEnv
from ringrail.errors import InvalidParameterError

KEYS = {
    "pose": "tip_pose",
    "contact": "contact",
    "n_contacts": "n_contacts",
    "clearance": "clearance",
    "progress": "progress",
    "threaded": "threaded",
    "qpos": "qpos",
    "target": "target_pose",
}


@pytest.fixture(scope="module")
def pose_env():
    e = RingRailEnv(action_mode="pose")
    yield e
    e.close()


def _trajectory(env, sideways: float):
    """Along the rail for 2 cm at ~1.5 cm/s, pushed ``sideways`` metres across it."""
    r = env.rail
    s = np.linspace(r.s_start, r.s_start + 0.02, 35)
    traj = r.threaded_pose(s)
    traj[:, :3] += sideways * r.frames(s)[:, :, 1] * np.linspace(0, 1, len(s))[:, None]
    return traj


@pytest.mark.parametrize(
    "sideways, wrench", [(0.0, None), (0.006, None), (0.0, [0.0, 4.0, 1.0, 0.0, 0.0, 0.01])]
)
def test_rollout_execute_is_bit_identical_to_stepping(pose_env, sideways, wrench):
    e = pose_env
    e.reset(seed=3)
    if wrench is not None:
        e.set_external_wrench(wrench)
    twin = pickle.loads(pickle.dumps(e))  # the same state, stepped one target at a time
    traj = _trajectory(e, sideways)
    rec = e.execute(traj)
    infos = [twin.step(p)[4] for p in traj]
    for key, info_key in KEYS.items():
        np.testing.assert_array_equal(rec[key], np.array([i[info_key] for i in infos]), err_msg=key)
    np.testing.assert_array_equal(e.data.qpos, twin.data.qpos)
    np.testing.assert_array_equal(e.data.qvel, twin.data.qvel)
    np.testing.assert_array_equal(e.data.qacc_warmstart, twin.data.qacc_warmstart)
    # Both keep going identically afterwards.
    a, b = e.step(traj[-1]), twin.step(traj[-1])
    np.testing.assert_array_equal(a[0], b[0])
    assert rec["contact"].any() == (sideways > 0)  # the cases exercise what they claim
    twin.close()


def test_env_pickles_and_continues_identically(env):
    env.reset(seed=5)
    for _ in range(3):
        env.step(np.full(6, 0.3, dtype=np.float32))
    copy = pickle.loads(pickle.dumps(env))
    assert copy.rail_spec == env.rail_spec
    # The arm's views of the data read the copy's own data, not the original's.
    for view, name in ((copy.arm.qpos_view, "qpos"), (copy.arm._sensordata, "sensordata")):
        assert np.shares_memory(view, getattr(copy.data, name))
        assert not np.shares_memory(view, getattr(env.data, name))
    assert copy.arm._warnings.ctypes.data == copy.data.warning.number.ctypes.data
    act = np.array([0.5, -0.2, 0.1, 0.0, 0.3, 0.0], dtype=np.float32)
    for _ in range(5):
        a, b = env.step(act), copy.step(act)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    np.testing.assert_array_equal(env.reset(seed=9)[0], copy.reset(seed=9)[0])
    copy.close()


def test_gym_made_env_pickles_with_its_wrappers():
    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the id)

    e = gym.make("ringrail/RingRail-v0", max_episode_steps=5)
    e.reset(seed=0)
    twin = pickle.loads(pickle.dumps(e))
    act = np.full(6, 0.2, dtype=np.float32)
    for _ in range(5):
        a, b = e.step(act), twin.step(act)
        np.testing.assert_array_equal(a[0], b[0])
    assert a[3] and b[3]  # the time limit travelled with the copy


def test_complex_actions_are_refused(env):
    env.reset(seed=0)
    with pytest.raises(InvalidParameterError, match="action must be a real"):
        env.step(np.zeros(6, dtype=complex))


def test_huge_finite_actions_are_not_called_infinite(env, pose_env):
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.full(6, 1e308))  # a delta action: clipped to 1
    assert np.isfinite(obs).all() and np.isfinite(r)
    pose_env.reset(seed=0)
    obs, r, term, trunc, info = pose_env.step(np.full(7, 1e308))  # clipped into the box
    assert np.isfinite(obs).all() and np.isfinite(info["target_pose"]).all()
    np.testing.assert_allclose(np.linalg.norm(info["target_pose"][3:]), 1.0)
    with pytest.raises(InvalidParameterError, match="action must be finite"):
        env.step(np.array([np.inf, 0, 0, 0, 0, 0]))


@pytest.mark.parametrize(
    "row, value, word",
    [(0, 1e300, "position"), (3, 1e200, "quaternion entries"), (4, np.nan, "finite")],
)
def test_execute_refuses_absurd_rows_before_any_step(pose_env, row, value, word):
    e = pose_env
    e.reset(seed=0)
    traj = _trajectory(e, 0.0)[:6]
    col = 0 if word == "position" else 4
    traj[row, col] = value
    t0 = e.data.time
    with pytest.raises(InvalidParameterError, match=rf"traj\[{row}\].*|{word}") as err:
        e.execute(traj)
    assert word in str(err.value) and f"traj[{row}]" in str(err.value)
    assert e.data.time == t0


@pytest.mark.parametrize(
    "wrench", [[1e9, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 5.0], [0, 0, 1j, 0, 0, 0]]
)
def test_absurd_wrenches_are_refused(env, wrench):
    env.reset(seed=0)
    with pytest.raises(InvalidParameterError, match="wrench"):
        env.set_external_wrench(np.array(wrench))
    np.testing.assert_array_equal(env.data.xfrc_applied, 0.0)


def test_a_mujoco_state_reset_is_reported(env, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    env.reset(seed=0)
    info = env.step(np.zeros(6, dtype=np.float32))[4]
    assert info["physics_reset"] is False
    env.data.qvel[:] = 1e12  # diverged: MuJoCo resets the state in the next step
    info = env.step(np.zeros(6, dtype=np.float32))[4]
    assert info["physics_reset"] is True
    assert info["derailed"]  # the reset arm is nowhere near the wire


@pytest.mark.parametrize("options", [5, "init_noise", [("init_noise", 0.0)]])
def test_reset_options_must_be_a_dict(env, options):
    with pytest.raises(InvalidParameterError, match="options"):
        env.reset(seed=0, options=options)


def test_a_servo_reference_moved_outside_the_env_is_adopted(env):
    """Raw mj_steps with a reference velocity move MuJoCo's servo reference (act); the
    next env steps continue from there and bring the arm back to its target."""
    import mujoco

    env.reset(seed=0, options={"init_noise": 0.0})
    d = env.data
    target = env.arm.q_target.copy()
    d.ctrl[:6] = 0.5  # the six servos' reference velocity, rad/s (m/s)
    for _ in range(50):
        mujoco.mj_step(env.model, d)
    moved = d.act[:6].copy()
    assert np.abs(moved - target).max() > 0.04
    hold = np.zeros(6, dtype=np.float32)
    env.step(hold)
    # No jump back: the first step starts from where the reference was moved to.
    assert np.abs(d.act[:6] - moved).max() <= env.arm.limits.velocity.max() * env.dt
    for _ in range(30):
        env.step(hold)
    np.testing.assert_allclose(d.act[:6], target, atol=1e-9)
