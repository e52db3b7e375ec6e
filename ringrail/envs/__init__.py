"""Gymnasium environments of the ring-and-rail task.

``RingRailEnv`` (id ``ringrail/RingRail-v0``) is imported lazily, so that importing
``ringrail.envs.commands`` for the command line does not load MuJoCo.
"""

from __future__ import annotations

__all__ = ["RingRailEnv"]


def __getattr__(name: str):
    if name == "RingRailEnv":
        from ringrail.envs.ring_rail_v0 import RingRailEnv

        return RingRailEnv
    raise AttributeError(f"module 'ringrail.envs' has no attribute {name!r}")
