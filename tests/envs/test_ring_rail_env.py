"""RingRail-v0: Gymnasium contract, determinism, physics sanity, contact labels."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ringrail  # noqa: F401  (registers the id)
from ringrail.demos import ScriptedTeleoperator, collect_demos
from ringrail.envs.ring_rail_v0 import MAX_TARGET_GAP, RingRailEnv
from ringrail.errors import SceneError
from ringrail.geometry import Rail, RailSpec

INFO_KEYS = {"contact", "n_contacts", "clearance", "progress", "tip_pose", "joint_limits"}


def warnings_of(data):
    return {
        mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number
    }


def test_check_env_passes_on_unwrapped(env):
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("mode", ["pose", "joint"])
def test_check_env_other_action_modes(mode):
    e = RingRailEnv(action_mode=mode)
    check_env(e, skip_render_check=True)
    e.close()


def test_gym_make_registration_and_truncation():
    e = gym.make("ringrail/RingRail-v0", max_episode_steps=5)
    obs, info = e.reset(seed=1)
    assert e.observation_space.contains(obs)
    assert set(info) >= INFO_KEYS
    for _ in range(5):
        obs, r, term, trunc, info = e.step(np.zeros(6, dtype=np.float32))
    assert trunc and not term
    assert e.spec.max_episode_steps == 5
    e.close()


def _time_limits(env):
    found = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            found.append(env.spec.max_episode_steps)
        env = env.env
    return found


def test_default_time_limit_follows_the_rail(default_env):
    # The registry fixes no limit; the default rail keeps the 1000 steps it always had.
    assert gym.spec("ringrail/RingRail-v0").max_episode_steps is None
    assert _time_limits(default_env) == [1000] == [default_env.spec.max_episode_steps]
    # A long hard rail: the careful expert's nominal traversal fits with >= 10 % to spare.
    long = gym.make("ringrail/RingRail-v0", rail="spatial:hard:1003")
    u = long.unwrapped
    nominal = ScriptedTeleoperator.from_preset("expert").suggested_steps(u.rail, u.dt, factor=1.0)
    assert _time_limits(long) == [u.default_max_episode_steps] == [long.spec.max_episode_steps]
    assert u.default_max_episode_steps >= 1.1 * nominal > 1000
    # An explicit limit, shorter or longer, is the only one.
    for steps in (7, 5000):
        e = gym.make("ringrail/RingRail-v0", rail="spatial:hard:1003", max_episode_steps=steps)
        again = gym.make(e.spec)  # re-made from its spec
        assert _time_limits(e) == [steps] == [e.spec.max_episode_steps] == _time_limits(again)
        e.close()
        again.close()
    long.close()


@pytest.mark.slow
def test_expert_demo_on_a_long_hard_rail_is_not_truncated():
    # Test rail; with the old fixed 1000-step limit this demo was cut off.
    env = gym.make("ringrail/RingRail-v0", rail="planar:hard:1001", action_mode="pose")
    (demo,) = collect_demos(env, ScriptedTeleoperator.from_preset("expert"), 1, seed=0)
    assert demo.completed and 1000 < len(demo) < env.spec.max_episode_steps
    env.close()


def test_reset_info_and_obs(env):
    obs, info = env.reset(seed=0)
    assert obs.shape == (20,) and np.all(np.isfinite(env.observation_space.low))
    assert np.all(np.isfinite(env.observation_space.high))
    assert set(info) >= INFO_KEYS
    assert info["contact"] is False and info["n_contacts"] == 0
    assert info["clearance"] > 0.002
    assert info["progress"] == pytest.approx(0.0, abs=0.01)
    assert info["tip_pose"].shape == (7,) and info["joint_limits"].shape == (6,)
    np.testing.assert_allclose(obs[:7], info["tip_pose"])
    np.testing.assert_allclose(obs[7:13], env.joint_positions())


def test_reset_noise_is_seeded_and_optional(env):
    a = env.reset(seed=3)[1]["tip_pose"]
    b = env.reset(seed=3)[1]["tip_pose"]
    c = env.reset(seed=4)[1]["tip_pose"]
    np.testing.assert_array_equal(a, b)
    assert np.linalg.norm(a[:3] - c[:3]) > 1e-6
    exact = env.reset(seed=4, options={"init_noise": 0.0})[1]["tip_pose"]
    target = env.rail.threaded_pose(env.rail.s_start)
    np.testing.assert_allclose(exact[:3], target[:3], atol=1e-5)
    assert np.linalg.norm(exact[:3] - c[:3]) < 3 * np.sqrt(3) * 3e-4 + 1e-5
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options={"noise": 1.0})


def test_determinism_identical_seeds_and_actions():
    results = []
    for _ in range(2):
        e = RingRailEnv()
        obs, _ = e.reset(seed=11)
        rng = np.random.default_rng(5)
        trace = [np.append(obs, 0.0)]
        infos = []
        for _ in range(30):
            obs, r, term, trunc, info = e.step(rng.uniform(-1, 1, 6).astype(np.float32))
            trace.append(np.append(obs, r))
            infos.append(info)
        results.append((np.array(trace), infos))
        e.close()
    np.testing.assert_array_equal(results[0][0], results[1][0])
    for i1, i2 in zip(results[0][1], results[1][1]):
        for k in i1:
            np.testing.assert_array_equal(np.asarray(i1[k]), np.asarray(i2[k]))


def test_zero_actions_hold_still_without_contact(env):
    obs0, info0 = env.reset(seed=2)
    for _ in range(50):
        obs, r, term, trunc, info = env.step(np.zeros(6, dtype=np.float32))
        assert not info["contact"]
    np.testing.assert_allclose(info["tip_pose"][:3], info0["tip_pose"][:3], atol=2e-6)
    assert abs(r) < 1e-6


@pytest.mark.parametrize("rail_seed", [None, 1, 2])
def test_one_second_of_random_actions_no_warnings_no_nan(rail_seed):
    spec = RailSpec.default() if rail_seed is None else RailSpec.random(rail_seed)
    e = RingRailEnv(rail=spec)
    e.reset(seed=0)
    rng = np.random.default_rng(rail_seed or 0)
    n = int(np.ceil(1.0 / e.dt))
    for _ in range(n):
        obs, r, term, trunc, info = e.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert np.all(np.isfinite(e.data.qpos)) and np.all(np.isfinite(e.data.qvel))
    assert warnings_of(e.data) == {}
    e.close()


def test_following_centreline_has_no_contact_and_terminates():
    e = RingRailEnv(action_mode="pose")
    e.reset(seed=0, options={"init_noise": 0.0})
    r = e.rail
    n = int((r.s_end - r.s_start) / (0.015 * e.dt))  # 1.5 cm/s
    traj = r.threaded_pose(np.linspace(r.s_start, r.s_end, n))
    rec = e.execute(traj[: n // 2])
    assert set(rec) >= {
        "pose",
        "contact",
        "n_contacts",
        "clearance",
        "progress",
        "tracking_error",
        "qpos",
    }
    assert rec["pose"].shape == (n // 2, 7) and rec["qpos"].shape == (n // 2, 6)
    assert not rec["contact"].any()
    # Starting at once at 1.5 cm/s from rest, the ring lags under the joints' acceleration
    # limits for a few tenths of a second; then it tracks with velocity feed-forward.
    settled = int(0.5 / e.dt)
    assert rec["tracking_error"].max() < 1e-3
    assert rec["tracking_error"][settled:].max() < 1e-4
    assert rec["clearance"].min() > 0.001
    # The second half through step(): same targets, terminated at the end.
    terminated = False
    for pose in traj[n // 2 :]:
        obs, reward, terminated, trunc, info = e.step(pose)
        assert not info["contact"]
    assert terminated and info["progress"] > 0.99
    assert warnings_of(e.data) == {}
    e.close()


def test_pushing_sideways_lights_contact_and_led(env):
    env.reset(seed=0, options={"init_noise": 0.0})
    frame = env.rail.frames(env.rail.s_start)
    sideways = np.concatenate([frame[:, 1], np.zeros(3)]).astype(
        np.float32
    )  # ring y: horizontal, across the wire
    led = env.model.geom("led").id
    off = env.model.geom_rgba[led].copy()
    hit = None
    for k in range(6):
        obs, reward, term, trunc, info = env.step(sideways)
        if info["contact"]:
            hit = k
            break
    assert hit is not None and hit <= 3
    assert info["n_contacts"] >= 1
    assert info["clearance"] < 2e-4
    assert reward <= -env.contact_penalty + 1.0
    assert not np.allclose(env.model.geom_rgba[led], off)
    # Back off to the centre: contact clears and the LED goes dark again.
    for _ in range(hit + 1):
        obs, reward, term, trunc, info = env.step(-sideways)
    for _ in range(10):  # the servos brake within the joints' acceleration limits
        obs, reward, term, trunc, info = env.step(np.zeros(6, dtype=np.float32))
    assert not info["contact"]
    np.testing.assert_allclose(env.model.geom_rgba[led], off)


def test_delta_target_does_not_wind_up_against_the_wire(env):
    env.reset(seed=0, options={"init_noise": 0.0})
    up = np.array([0, 0, 1, 0, 0, 0], dtype=np.float32)  # the wire blocks the ring's top
    for _ in range(80):
        obs, reward, term, trunc, info = env.step(up)
    assert info["contact"]
    gap = np.linalg.norm(info["target_pose"][:3] - info["tip_pose"][:3])
    assert gap <= MAX_TARGET_GAP + env.max_delta_pos + 1e-5  # + the ring's motion in the step
    z_blocked = info["tip_pose"][2]
    # Reversing takes effect at once, not after 80 steps: the target leaves the wire within
    # two steps, and the servos then accelerate the ring away within their limits.
    free = []
    for _ in range(5):
        obs, reward, term, trunc, info = env.step(-up)
        free.append(not info["contact"])
    assert z_blocked - info["tip_pose"][2] > 1.5e-3
    assert free[-1]


def test_reward_is_progress_gain_minus_contact_penalty():
    e = RingRailEnv(action_mode="pose", progress_scale=50.0, contact_penalty=2.0)
    obs, info = e.reset(seed=0, options={"init_noise": 0.0})
    r = e.rail
    prev = info["progress"]
    obs, reward, *_, info = e.step(r.threaded_pose(r.s_start + 0.003))
    assert not info["contact"]
    assert reward == pytest.approx(50.0 * (info["progress"] - prev), abs=1e-12)
    e.close()


def test_ik_error_is_the_real_error_of_the_joint_targets():
    """info["ik_error"] is measured by forward kinematics, also in fast turns where one
    linearised IK step falls short (through the tight bend at 3 cm/s)."""
    from ringrail.envs.psm_kinematics import PSMKinematics

    e = RingRailEnv(action_mode="pose")
    e.reset(seed=0, options={"init_noise": 0.0})
    kin = PSMKinematics(e.rcm, e.rail_spec.ring_core_radius)
    r = e.rail
    errs = []
    for s in np.arange(r.s_start, 0.11, 0.03 * e.dt):
        target = r.threaded_pose(s)
        info = e.step(target)[4]
        q_target = e.arm.q_target
        errs.append((info["ik_error"], np.linalg.norm(kin.fk(q_target)[:3, 3] - target[:3])))
    errs = np.array(errs)
    np.testing.assert_allclose(errs[:, 0], errs[:, 1], rtol=1e-6, atol=1e-9)
    e.close()


def test_joint_mode_and_wrench(env):
    e = RingRailEnv(action_mode="joint")
    e.reset(seed=0)
    q = e.joint_positions()
    q[3] += 0.05  # roll the instrument a little
    for _ in range(10):
        obs, *_ = e.step(q)
    np.testing.assert_allclose(obs[7:13], q, atol=1e-3)
    # A lateral force displaces the ring against the servos' stiffness; release restores it.
    e.reset(seed=0, options={"init_noise": 0.0})
    p0, hold = e.tip_pose(), e.joint_positions()
    e.set_external_wrench([0.0, 5.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(10):
        e.step(hold)
    moved = e.tip_pose()[:3] - p0[:3]
    assert 1e-4 < moved[1] < 2e-3  # ~0.5 mm at 5 N: the wrist servos' stiffness
    e.set_external_wrench(np.zeros(6))
    for _ in range(10):
        e.step(hold)
    np.testing.assert_allclose(e.tip_pose()[:3], p0[:3], atol=2e-6)
    e.reset(seed=0)
    np.testing.assert_array_equal(e.data.xfrc_applied, 0.0)  # reset clears the wrench
    with pytest.raises(ValueError, match="wrench"):
        e.set_external_wrench([1.0, 2.0])
    e.close()


@pytest.mark.parametrize("bad", [np.full(6, np.nan), np.zeros(5), np.zeros((2, 6)), "left"])
def test_bad_actions_raise_value_error(env, bad):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


def test_only_ring_wire_pairs_can_collide(env):
    """data.ncon counts ring-wire contacts only: no other geom pair passes MuJoCo's filter."""
    m = env.model
    names = [m.geom(i).name for i in range(m.ngeom)]
    ct, ca = m.geom_contype, m.geom_conaffinity
    live = np.nonzero(ct | ca)[0]
    pairs = {
        (names[i].rsplit("_", 1)[0], names[j].rsplit("_", 1)[0])
        for i in live
        for j in live
        if i < j and (ct[i] & ca[j] or ct[j] & ca[i])
    }
    assert pairs == {("wire_capsule", "ring_capsule")} or pairs == {
        ("ring_capsule", "wire_capsule")
    }
    assert m.npair == 0  # no explicit contact pairs either


def test_bad_trajectory_row_raises_before_any_step(env):
    env.reset(seed=0, options={"init_noise": 0.0})
    traj = env.rail.threaded_pose(np.linspace(env.rail.s_start, env.rail.s_start + 0.01, 5))
    traj[3, 3:] = 0.0
    t0, q0 = env.data.time, env.data.qpos.copy()
    with pytest.raises(ValueError, match=r"traj\[3\]"):
        env.execute(traj)
    traj[3, 3:] = traj[2, 3:]
    traj[4, 0] = np.inf
    with pytest.raises(ValueError, match=r"traj\[4\]"):
        env.execute(traj)
    assert env.data.time == t0
    np.testing.assert_array_equal(env.data.qpos, q0)


def test_bad_pose_and_trajectory(env):
    e = RingRailEnv(action_mode="pose")
    e.reset(seed=0)
    with pytest.raises(ValueError, match="quaternion"):
        e.step(np.array([0, 0, 0.03, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="traj"):
        e.execute(np.zeros((4, 6)))
    with pytest.raises(ValueError, match="traj"):
        e.execute(np.full((2, 7), np.nan))
    e.close()


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"action_mode": "torque"}, "action_mode"),
        ({"camera": "side"}, "camera"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"render_quality": "ultra"}, "render_quality"),
        ({"width": 0}, "width"),
        ({"frame_skip": 2.5}, "frame_skip"),
        ({"max_delta_pos": -1.0}, "max_delta_pos"),
        ({"rail": 42}, "rail"),
        ({"rail": "nonsense"}, "rail"),
    ],
)
def test_bad_constructor_args_raise_value_error(kwargs, word):
    with pytest.raises(ValueError, match=word):
        RingRailEnv(**kwargs)


def test_ring_smaller_than_wire_and_unreachable_rail():
    with pytest.raises(ValueError, match="ring_inner_radius"):
        RingRailEnv(rail=RailSpec.default(ring_inner_radius=0.0008))
    # A rail larger than the arm's reach (insertion range) from the RCM.
    far = np.array(RailSpec.default().control_points) * [3.0, 3.0, 1.0]
    with pytest.raises(SceneError, match="not reachable by the PSM"):
        RingRailEnv(rail=RailSpec(control_points=tuple(map(tuple, far)), name="huge"))


def test_rail_from_dict_kwarg():
    spec = RailSpec.random(3)
    e = RingRailEnv(rail=spec.to_dict())
    assert e.rail_spec == spec
    assert e.rail.length == pytest.approx(Rail(spec).length)
    e.close()


@pytest.mark.slow
@pytest.mark.parametrize("rail_seed", [0, 3, 4, 5, 6])
def test_random_rails_are_reachable_and_followable(rail_seed):
    """Construction checks IK along the whole threaded rail; following it is contact-free."""
    e = RingRailEnv(rail=RailSpec.random(rail_seed), action_mode="pose")
    e.reset(seed=0, options={"init_noise": 0.0})
    r = e.rail
    n = int((r.s_end - r.s_start) / (0.02 * e.dt))  # 2 cm/s
    rec = e.execute(r.threaded_pose(np.linspace(r.s_start, r.s_end, n)))
    assert not rec["contact"].any() and rec["threaded"].all()
    assert rec["progress"][-1] > 0.99
    # Lag at the start (from rest) and in the tightest bends, where the instrument's roll
    # needs more than its acceleration limit at 2 cm/s; elsewhere it tracks closely.
    assert rec["tracking_error"].max() < 2e-3
    assert np.median(rec["tracking_error"]) < 2e-5
    e.close()
