"""The shared env fixtures of tests/conftest.py."""

import numpy as np


def test_session_env_is_built_once_per_configuration(session_env, default_env):
    assert session_env() is default_env
    pose = session_env(action_mode="pose", max_episode_steps=50)
    assert pose is session_env(max_episode_steps=50, action_mode="pose")
    assert pose is not default_env
    assert pose.unwrapped.action_mode == "pose"


def test_shared_env_resets_deterministically(default_env):
    a, _ = default_env.reset(seed=3)
    default_env.step(default_env.action_space.sample())
    b, _ = default_env.reset(seed=3)
    np.testing.assert_array_equal(a, b)
