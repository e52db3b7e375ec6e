"""The arm's reach check, sampled rails in the environment, 3-D (spatial) rails end to end."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ringrail  # noqa: F401  (registers the id)
from ringrail.demos import ScriptedTeleoperator, collect_demos
from ringrail.envs.reach import JOINT_MARGIN, check_reach, rcm_position, unusable_reason
from ringrail.envs.ring_rail_v0 import RingRailEnv
from ringrail.geometry import FAMILIES, Rail, RailSpec, as_rail_spec


def test_reach_of_the_default_rail_agrees_with_the_env():
    rail = Rail(RailSpec.default())
    reach = check_reach(rail)
    assert reach.usable and reach.problem is None
    assert reach.margin >= 1.0 and reach.max_ik_error < 1e-4
    env = RingRailEnv(action_mode="pose")
    np.testing.assert_allclose(env.rcm, rcm_position(rail), atol=1e-12)
    env.close()


def test_rail_beyond_the_arm_is_unusable_with_a_reason():
    far = np.array(RailSpec.default().control_points) * [3.0, 3.0, 1.0]
    reason = unusable_reason(RailSpec(control_points=tuple(map(tuple, far)), name="huge"))
    assert reason is not None and ("IK cannot place" in reason or "limit" in reason)
    # A spec that Rail refuses is unusable too, with Rail's reason.
    x = np.linspace(0, 0.1, 6)
    steep = RailSpec(
        control_points=tuple(map(tuple, np.column_stack([x, np.zeros(6), 0.02 + 1.5 * x])))
    )
    assert "slope" in unusable_reason(steep)


@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_sampled_rails_are_usable_in_the_env(family):
    """A sample of the families' test seeds: the env's own IK check passes, with margin."""
    for level, seed in (("easy", 1000), ("hard", 1001)):
        spec = as_rail_spec(f"{family}:{level}:{seed}")
        reach = check_reach(spec)
        assert reach.usable and reach.margin >= 1.0, (spec.name, reach)
        env = RingRailEnv(rail=spec.name, action_mode="pose")  # builds and checks reach itself
        assert env.rail_spec == spec
        env.close()


@pytest.fixture(scope="module")
def spatial_env():
    # A hard rail is ~0.39 m long: the careful expert needs ~1,000 of its 2,100 suggested
    # steps, more than gym.make's default limit of 1,000.
    env = gym.make(
        "ringrail/RingRail-v0", rail="spatial:hard:1003", action_mode="pose", max_episode_steps=2500
    )
    yield env
    env.close()


def test_check_env_on_a_spatial_rail():
    env = RingRailEnv(rail="spatial:hard:1003")
    assert env.rail.summary["max_slope"] > 0.4
    check_env(env, skip_render_check=True)
    env.close()


def test_spatial_rail_followed_in_3d(spatial_env):
    u = spatial_env.unwrapped
    spatial_env.reset(seed=0, options={"init_noise": 0.0})
    r = u.rail
    # 1 cm/s: the arm's joint acceleration limits lag the exact centreline by up to ~6 mm
    # at 2 cm/s in the hard levels' ~7 mm bends (measured), touching the wire.
    n = int((r.s_end - r.s_start) / (0.01 * u.dt))
    s = np.linspace(r.s_start, r.s_end, n)
    rec = u.execute(r.threaded_pose(s))
    assert not rec["contact"].any()
    assert rec["progress"][-1] > 0.99
    # Clearance and progress are measured in 3-D: the ring climbs with the wire.
    z = np.asarray(rec["pose"])[:, 2]
    assert np.ptp(z) > 0.8 * np.ptp(r.point(s)[:, 2]) > 0.005
    assert np.all(np.diff(rec["progress"]) > -1e-3)
    np.testing.assert_allclose(rec["clearance"], r.clearance(np.asarray(rec["pose"])), atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["expert", "study", "novice"])
def test_teleoperator_presets_follow_a_spatial_rail(spatial_env, preset):
    op = ScriptedTeleoperator.from_preset(preset, random_state=1)
    u = spatial_env.unwrapped
    # The operator's own time limit, as the evaluation gives it.
    ds = collect_demos(spatial_env, op, 2, seed=1, max_steps=op.suggested_steps(u.rail, u.dt))
    for demo in ds:
        assert demo.progress[-1] > 0.98  # reaches the end of the climbing, twisting wire
        assert np.ptp(demo.pose[:, 2]) > 0.005
    if preset == "expert":
        assert not any(d.failed for d in ds)


def test_joint_margin_is_positive_per_joint():
    assert JOINT_MARGIN.shape == (6,) and np.all(JOINT_MARGIN > 0)
