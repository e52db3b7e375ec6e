"""Naming a rail: one function turns what users write into a :class:`RailSpec`.

Accepted everywhere a rail is asked for (``gym.make(..., rail=...)``, the CLI's
``--rail``):

- a :class:`RailSpec`, or its ``to_dict()`` mapping;
- ``None`` or ``"default"``: the built-in rail;
- ``"family:difficulty:seed"``, e.g. ``"spatial:hard:7"`` or ``"omega:0.3:12"``: the rail
  :func:`sample_rail` draws (families and levels in :mod:`ringrail.geometry.families`;
  difficulty a level name or a number in [0, 1]; seed an integer >= 0);
- the path of a JSON file holding a ``to_dict()`` mapping (ending in ``.json``).

Named rails are always usable by the PSM: :func:`sample_rail` passes the arm's reach
check (:func:`ringrail.envs.reach.unusable_reason`) to the family sampler. That check is
the one place where geometry meets the arm, and it is imported only when a rail is
sampled, so ``import ringrail.geometry`` loads neither MuJoCo nor :mod:`ringrail.envs`.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry import families
from ringrail.geometry.spec import RailSpec

__all__ = ["as_rail_spec", "parse_rail_name", "sample_rail"]

_NAME = re.compile(r"^(?P<family>[a-z]+):(?P<difficulty>[a-z]+|[0-9]*\.?[0-9]+):(?P<seed>[0-9]+)$")
_FORMS = (
    "None, 'default', 'family:difficulty:seed' (e.g. 'spatial:hard:7'), the path of a rail "
    "JSON file, a RailSpec or a RailSpec dict"
)


def _arm_check(spec: RailSpec) -> str | None:
    from ringrail.envs.reach import unusable_reason

    return unusable_reason(spec)


def sample_rail(
    family: str,
    difficulty: str | float = "medium",
    random_state: int | np.random.Generator | None = None,
    **overrides: Any,
) -> RailSpec:
    """A rail of a family at a difficulty that the PSM can follow with the ring threaded.

    :func:`ringrail.geometry.families.sample` with the arm's reach check as its
    ``usable`` predicate: candidates the arm cannot follow are redrawn, deterministically
    per seed.

    Args:
        family: one of ``families.FAMILIES`` (planar, omega, tight, spatial).
        difficulty: ``"easy"``, ``"medium"``, ``"hard"`` or a number in [0, 1].
        random_state: None, an int seed or a ``numpy.random.Generator``.
        **overrides: RailSpec fields set on every candidate.

    Raises:
        InvalidParameterError: bad family, difficulty or random_state.
        SceneError: no usable rail within 100 draws.
    """
    return families.sample(family, difficulty, random_state, usable=_arm_check, **overrides)


def parse_rail_name(text: str, name: str = "rail") -> tuple[str, str | float, int]:
    """Split ``"family:difficulty:seed"`` into its parts, checking each.

    Returns:
        ``(family, difficulty, seed)``; difficulty a level name or a float in [0, 1].

    Raises:
        InvalidParameterError: the text does not have that form, naming ``name``.
    """
    m = _NAME.match(text.strip())
    if not m:
        raise InvalidParameterError(f"{name} must be {_FORMS}; got {text!r}")
    family, level = m["family"], m["difficulty"]
    if family not in families.FAMILIES:
        raise InvalidParameterError(
            f"{name} {text!r}: unknown family {family!r}; families: {list(families.FAMILIES)!r}"
        )
    difficulty: str | float = level if level.isalpha() else float(level)
    families.difficulty_value(difficulty, f"{name} {text!r}: difficulty")
    return family, difficulty, int(m["seed"])


@functools.lru_cache(maxsize=64)
def _named(family: str, difficulty: str | float, seed: int) -> RailSpec:
    return sample_rail(family, difficulty, seed)


def as_rail_spec(rail: Any, name: str = "rail") -> RailSpec:
    """Return the :class:`RailSpec` that ``rail`` names (forms in the module docstring).

    Args:
        rail: what the user wrote.
        name: the argument's name, used in messages.

    Raises:
        InvalidParameterError: an unrecognised value (the message lists the forms).
        SceneError: a named family has no usable rail for that seed (not expected), or a
            JSON file's spec is malformed.
    """
    if rail is None or (isinstance(rail, str) and rail == "default"):
        return RailSpec.default()
    if isinstance(rail, RailSpec):
        return rail
    if isinstance(rail, Mapping):
        return RailSpec.from_dict(dict(rail))
    if isinstance(rail, Path) or (isinstance(rail, str) and rail.endswith(".json")):
        return _from_json(Path(rail), name)
    if isinstance(rail, str):
        return _named(*parse_rail_name(rail, name))
    raise InvalidParameterError(f"{name} must be {_FORMS}; got {rail!r}")


def _from_json(path: Path, name: str) -> RailSpec:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InvalidParameterError(f"{name} {str(path)!r}: no such file") from None
    except OSError as exc:
        raise InvalidParameterError(
            f"{name} {str(path)!r}: cannot be read ({exc.strerror})"
        ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidParameterError(f"{name} {str(path)!r} is not valid JSON: {exc}") from None
    try:
        return RailSpec.from_dict(data)
    except (InvalidParameterError, SceneError) as exc:
        raise type(exc)(f"{name} {str(path)!r}: {exc}") from None
