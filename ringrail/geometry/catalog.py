"""Naming a rail: one function turns what users write into a :class:`RailSpec`.

Accepted everywhere a rail is asked for (``gym.make(..., rail=...)``, the CLI's
``--rail``): a :class:`RailSpec`, its ``to_dict()`` mapping, ``None`` or ``"default"``
for the default rail. Named rail families (``"family:difficulty:seed"``) are added here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ringrail.errors import InvalidParameterError
from ringrail.geometry.spec import RailSpec

__all__ = ["as_rail_spec"]


def as_rail_spec(rail: Any, name: str = "rail") -> RailSpec:
    """Return the :class:`RailSpec` that ``rail`` names.

    Args:
        rail: a RailSpec, a mapping from ``RailSpec.to_dict()``, None or ``"default"``.
        name: the argument's name, used in messages.

    Raises:
        InvalidParameterError: anything else (the message lists the accepted forms).
    """
    if rail is None or (isinstance(rail, str) and rail == "default"):
        return RailSpec.default()
    if isinstance(rail, RailSpec):
        return rail
    if isinstance(rail, Mapping):
        return RailSpec.from_dict(dict(rail))
    raise InvalidParameterError(f"{name} must be None, 'default', a RailSpec or a RailSpec dict, got {rail!r}")
