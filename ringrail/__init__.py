"""ringrail: a MuJoCo + Gymnasium testbed for learning from imperfect demonstrations
on the surgical ring-and-rail training task.

Importing the package registers the Gymnasium environment ids (``ringrail/RingRail-v0``)
without importing MuJoCo itself; learners (:mod:`ringrail.learners`) never import MuJoCo.
"""

import os
import sys

__version__ = "0.1.0"

# Off-screen rendering on headless machines: MuJoCo picks its GL backend when it is
# first imported, so this must run before any ``import mujoco`` in the package.
if (
    "MUJOCO_GL" not in os.environ
    and not os.environ.get("DISPLAY")
    and sys.platform.startswith("linux")
):
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from gymnasium.envs.registration import WrapperSpec as _WrapperSpec
from gymnasium.envs.registration import register as _register

from ringrail.errors import DemoFileError, NotFittedError, RingRailError, SceneError

# No fixed max_episode_steps: without an explicit one, gym.make's time limit is the
# env's default_max_episode_steps, derived from the rail (see ringrail.envs.time_limit).
_register(
    id="ringrail/RingRail-v0",
    entry_point="ringrail.envs.ring_rail_v0:RingRailEnv",
    additional_wrappers=(
        _WrapperSpec("RailTimeLimit", "ringrail.envs.time_limit:rail_time_limit", {}),
    ),
)

__all__ = ["__version__", "RingRailError", "NotFittedError", "DemoFileError", "SceneError"]
