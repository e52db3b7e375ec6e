"""Demonstrations: data classes, HDF5 I/O and scripted teleoperators.

Importing this package does not import MuJoCo or :mod:`ringrail.envs` (learners read
DemoSets on machines without MuJoCo); :func:`collect_demos` is given the env to drive.
Plotting lives in :mod:`ringrail.demos.plot` (imports matplotlib on first use).
"""

from ringrail.demos.collect import collect_demos, make_env_from_meta, replay_demo
from ringrail.demos.data import Demonstration, DemoSet
from ringrail.demos.io import SCHEMA_VERSION, load_demos, save_demos
from ringrail.demos.teleop import OPERATOR_PRESETS, ScriptedTeleoperator, TeleopParams

__all__ = [
    "Demonstration",
    "DemoSet",
    "load_demos",
    "save_demos",
    "SCHEMA_VERSION",
    "ScriptedTeleoperator",
    "TeleopParams",
    "OPERATOR_PRESETS",
    "collect_demos",
    "replay_demo",
    "make_env_from_meta",
]
