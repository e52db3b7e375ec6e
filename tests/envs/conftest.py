"""Shared, module-scoped environments: building a scene takes ~1 s."""

import pytest

from ringrail.envs.ring_rail_v0 import RingRailEnv


@pytest.fixture(scope="module")
def env():
    e = RingRailEnv()
    yield e
    e.close()
