"""Shared test set-up: headless rendering before anything imports MuJoCo, and shared envs.

Fixtures any test can opt into:

- ``session_env(**kwargs)``: ``gym.make("ringrail/RingRail-v0", **kwargs)`` built once per
  session for each distinct set of keyword arguments (building a scene costs ~1 s) and
  closed at the end. Tests share it, so each must ``reset(seed=...)`` before stepping and
  must not change its attributes; a test that needs a private or modified env builds
  its own.
- ``default_env``: ``session_env()``, the default configuration.

Inner loop: ``python -m pytest -q -m "not slow"`` (end-to-end tests are marked slow).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


@pytest.fixture(scope="session")
def session_env() -> Iterator[Callable[..., Any]]:
    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the env id)

    envs: dict[str, Any] = {}

    def make(**kwargs: Any) -> Any:
        key = repr(sorted(kwargs.items()))  # values may be unhashable (a rail dict)
        if key not in envs:
            envs[key] = gym.make("ringrail/RingRail-v0", **kwargs)
        return envs[key]

    yield make
    for env in envs.values():
        env.close()


@pytest.fixture(scope="session")
def default_env(session_env: Callable[..., Any]) -> Any:
    return session_env()
