"""A kinematic stand-in for RingRailEnv, for unit tests of the teleoperator model alone.

The ring follows the commanded pose through a first-order servo (no PSM, no physics);
contact and clearance come from :meth:`ringrail.geometry.Rail.clearance`. The real
environment is used by ``test_collect.py``.
"""

from __future__ import annotations

import numpy as np

from ringrail.demos.noise import FirstOrderLag
from ringrail.geometry import Rail, RailSpec


class KinematicRingEnv:
    action_mode = "pose"

    def __init__(
        self,
        spec: RailSpec | None = None,
        dt: float = 0.02,
        servo_tau: float = 0.03,
        action_mode: str = "pose",
    ) -> None:
        self.rail_spec = spec or RailSpec.default()
        self.rail = Rail(self.rail_spec)
        self.dt = dt
        self.action_mode = action_mode
        self._servo = FirstOrderLag(servo_tau, dt)
        self.unwrapped = self
        self.wrenches: list[np.ndarray] = []

    def tip_pose(self) -> np.ndarray:
        return self.pose.copy()

    def set_external_wrench(self, w) -> None:
        self.wrenches.append(np.asarray(w, dtype=float))

    def reset(self, seed=None, options=None):
        rng = np.random.default_rng(seed)
        noise = (options or {}).get("init_noise", 5e-4)
        self.pose = self.rail.threaded_pose(self.rail.s_start).copy()
        self.pose[:3] += rng.normal(0.0, noise, 3)
        self._servo.reset(self.pose)
        return None, self._info()

    def _info(self) -> dict:
        c = float(self.rail.clearance(self.pose))
        return {
            "tip_pose": self.pose.copy(),
            "contact": c <= 0,
            "n_contacts": int(c <= 0),
            "clearance": c,
            "progress": float(self.rail.progress(self.pose[:3])),
        }

    def step(self, action):
        self.pose = self._servo(np.asarray(action, dtype=float))
        info = self._info()
        return None, 0.0, info["progress"] >= 1.0, False, info
