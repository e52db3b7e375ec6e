"""Hand-written MJCF of the PSM, ring and rail scene (see README.md beside this file)."""

from __future__ import annotations

from importlib import resources


def asset_path(name: str) -> str:
    """Absolute path of a file in ``ringrail/assets``, e.g. ``asset_path("psm.xml")``."""
    return str(resources.files("ringrail.assets").joinpath(name))
