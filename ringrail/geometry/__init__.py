"""Rail curves, wire and ring geometry, clearance, rail families. Never imports MuJoCo.

>>> from ringrail.geometry import RailSpec, Rail, as_rail_spec
>>> rail = Rail(RailSpec.default())
>>> spec = as_rail_spec("spatial:hard:7")  # a usable rail of a family, by name

The names are imported on first use, so that the command line can import
``ringrail.geometry.commands`` without loading scipy.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "RailSpec": "ringrail.geometry.spec",
    "Rail": "ringrail.geometry.rail",
    "as_rail_spec": "ringrail.geometry.catalog",
    "sample_rail": "ringrail.geometry.catalog",
    "FAMILIES": "ringrail.geometry.families",
    "LEVELS": "ringrail.geometry.families",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'ringrail.geometry' has no attribute {name!r}")
