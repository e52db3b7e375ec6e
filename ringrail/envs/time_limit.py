"""The default time limit of ``gym.make("ringrail/RingRail-v0")``, derived from the rail.

A fixed ``max_episode_steps`` in the registry cannot fit every rail: the longest hard
rails take a careful operator longer than 1000 steps. So the id is registered without
one, and this function, an ``additional_wrappers`` entry of the id's spec (applied by
``gym.make`` after its own ``TimeLimit``), adds a ``TimeLimit`` of the env's
:attr:`~ringrail.envs.ring_rail_v0.RingRailEnv.default_max_episode_steps` unless
``gym.make`` was given an explicit ``max_episode_steps`` (then it changes nothing).
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.wrappers import TimeLimit


def rail_time_limit(env: gym.Env) -> gym.Env:
    """``env`` in a ``TimeLimit`` of the rail's default episode length, unless a
    ``TimeLimit`` already wraps it.

    Args:
        env: a (wrapped) :class:`~ringrail.envs.ring_rail_v0.RingRailEnv`.

    Returns:
        ``env`` itself, or ``TimeLimit(env, env.unwrapped.default_max_episode_steps)``.
    """
    inner = env
    while isinstance(inner, gym.Wrapper):
        if isinstance(inner, TimeLimit):
            return env
        inner = inner.env
    return TimeLimit(env, int(env.unwrapped.default_max_episode_steps))
