"""Demonstrations: data classes, HDF5 I/O and scripted teleoperators.

Importing this package imports nothing heavy: each public name is loaded from its module
on first use (PEP 562), so ``ringrail --version`` and the command line's argument parser
stay fast, and learners can read DemoSets on machines without MuJoCo
(:func:`collect_demos` is given the env to drive). Plotting lives in
:mod:`ringrail.demos.plot` (matplotlib), the Minari bridge in
:mod:`ringrail.demos.minari_io` (the optional ``minari`` package).
"""

from __future__ import annotations

import importlib
from typing import Any

# Public name -> module that defines it.
_EXPORTS = {
    "Demonstration": "ringrail.demos.data",
    "DemoSet": "ringrail.demos.data",
    "load_demos": "ringrail.demos.io",
    "save_demos": "ringrail.demos.io",
    "SCHEMA_VERSION": "ringrail.demos.io",
    "ScriptedTeleoperator": "ringrail.demos.teleop",
    "TeleopParams": "ringrail.demos.presets",
    "OPERATOR_PRESETS": "ringrail.demos.presets",
    "FAILURE_MODES": "ringrail.demos.presets",
    "LabelModel": "ringrail.demos.labels",
    "collect_demos": "ringrail.demos.collect",
    "replay_demo": "ringrail.demos.collect",
    "make_env_from_meta": "ringrail.demos.collect",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'ringrail.demos' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
