"""Shared, module-scoped environments (each scene is compiled once per process anyway)."""

import pytest

from ringrail.envs.ring_rail_v0 import RingRailEnv


@pytest.fixture(scope="module")
def env():
    e = RingRailEnv()
    yield e
    e.close()
