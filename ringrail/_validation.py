"""One way to check arguments: declarative constraints, random state, numeric arrays.

In the spirit of scikit-learn's ``_parameter_constraints``: a learner (or any class or
function) declares, per parameter, a list of accepted constraints, and
:func:`validate_params` raises :class:`~ringrail.errors.InvalidParameterError` naming the
parameter, quoting the value and listing what is accepted::

    _parameter_constraints = {
        "n_components": [Interval(Integral, 1, None, closed="left"), StrOptions({"bic"})],
        "avoid": [StrOptions({"hinge", "paper"})],
        "margin": [Interval(Real, 0, None, closed="left"), None],
        "random_state": ["random_state"],
    }
    validate_params({"n_components": 5, ...}, _parameter_constraints)

A constraint is an :class:`Interval`, :class:`Options`/:class:`StrOptions`, ``None``
(the value ``None``), a type (``isinstance``; ``bool`` never counts as a number), or one
of the strings ``"boolean"``, ``"random_state"``, ``"array-like"``, ``"callable"``.

Numbers: ``bool`` (and ``numpy.bool_``) is never accepted where a number is expected;
NaN never satisfies an interval; ±inf only where that side is unbounded and
``allow_inf=True``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ringrail.errors import InvalidParameterError

__all__ = [
    "Interval",
    "Options",
    "StrOptions",
    "validate_params",
    "check_scalar",
    "check_bool",
    "check_random_state",
    "check_array",
    "InvalidParameterError",
]


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _is_number(value: Any, kind: type) -> bool:
    return isinstance(value, kind) and not _is_bool(value)


@dataclass(frozen=True)
class Interval:
    """Numbers of ``type`` (``numbers.Integral`` or ``numbers.Real``) between two bounds.

    Args:
        type: ``numbers.Integral`` (ints, numpy ints) or ``numbers.Real`` (also ints).
        left: lower bound, or None for unbounded.
        right: upper bound, or None for unbounded.
        closed: which bounds belong to the interval: "both", "left", "right" or "neither".
        allow_inf: accept ±inf on an unbounded side (Real only).
    """

    type: type
    left: float | None
    right: float | None
    closed: str = "both"
    allow_inf: bool = False

    def __post_init__(self) -> None:
        if self.closed not in ("both", "left", "right", "neither"):
            raise ValueError(f"closed must be 'both', 'left', 'right' or 'neither', got {self.closed!r}")
        if self.type not in (numbers.Integral, numbers.Real):
            raise ValueError(f"Interval type must be numbers.Integral or numbers.Real, got {self.type!r}")

    def is_satisfied_by(self, value: Any) -> bool:
        if not _is_number(value, self.type):
            return False
        v = float(value)
        if math.isnan(v):
            return False
        if math.isinf(v):
            unbounded = self.left is None if v < 0 else self.right is None
            return self.allow_inf and unbounded
        if self.left is not None:
            if v < self.left or (v == self.left and self.closed in ("right", "neither")):
                return False
        if self.right is not None:
            if v > self.right or (v == self.right and self.closed in ("left", "neither")):
                return False
        return True

    def __str__(self) -> str:
        kind = "an int" if self.type is numbers.Integral else "a finite number"
        if self.left is None and self.right is None:
            return kind
        lo = "-inf" if self.left is None else f"{self.left:g}"
        hi = "inf" if self.right is None else f"{self.right:g}"
        lb = "[" if self.closed in ("both", "left") and self.left is not None else "("
        rb = "]" if self.closed in ("both", "right") and self.right is not None else ")"
        return f"{kind} in the range {lb}{lo}, {hi}{rb}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values of ``type``."""

    type: type
    options: frozenset = field(default_factory=frozenset)

    def __init__(self, type: type, options: Iterable[Any]) -> None:  # noqa: A002
        object.__setattr__(self, "type", type)
        object.__setattr__(self, "options", frozenset(options))

    def is_satisfied_by(self, value: Any) -> bool:
        if _is_bool(value) and self.type is not bool:
            return False
        try:
            return isinstance(value, self.type) and value in self.options
        except TypeError:  # unhashable
            return False

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(o) for o in sorted(self.options, key=repr))


class StrOptions(Options):
    """One of a fixed set of strings."""

    def __init__(self, options: Iterable[str]) -> None:
        super().__init__(str, options)


def _describe(constraint: Any) -> str:
    if constraint is None:
        return "None"
    if isinstance(constraint, str):
        return {
            "boolean": "a bool",
            "random_state": "None, a non-negative int, a numpy SeedSequence or Generator",
            "array-like": "an array-like",
            "callable": "a callable",
        }[constraint]
    if isinstance(constraint, type):
        return f"an instance of {constraint.__name__}"
    return str(constraint)


def _satisfies(value: Any, constraint: Any) -> bool:
    if constraint is None:
        return value is None
    if isinstance(constraint, str):
        if constraint == "boolean":
            return _is_bool(value)
        if constraint == "random_state":
            try:
                check_random_state(value)
            except InvalidParameterError:
                return False
            return True
        if constraint == "array-like":
            return hasattr(value, "__len__") or hasattr(value, "__array__")
        if constraint == "callable":
            return callable(value)
        raise ValueError(f"unknown constraint string {constraint!r}")
    if isinstance(constraint, type):
        if constraint in (int, float, numbers.Integral, numbers.Real) and _is_bool(value):
            return False
        return isinstance(value, constraint)
    return constraint.is_satisfied_by(value)


def validate_params(params: Mapping[str, Any], constraints: Mapping[str, list], caller: str | None = None) -> None:
    """Check every parameter in ``params`` that has constraints.

    Args:
        params: name -> value (e.g. ``estimator.get_params(deep=False)``).
        constraints: name -> list of accepted constraints (any one suffices), or the
            string ``"no_validation"``.
        caller: prefixed to the message (e.g. the class name).

    Raises:
        InvalidParameterError: a value satisfying none of its constraints.
    """
    for name, value in params.items():
        accepted = constraints.get(name)
        if accepted is None or accepted == "no_validation":
            continue
        if any(_satisfies(value, c) for c in accepted):
            continue
        described = [_describe(c) for c in accepted]
        allowed = described[0] if len(described) == 1 else ", ".join(described[:-1]) + " or " + described[-1]
        prefix = f"{caller}: " if caller else ""
        raise InvalidParameterError(f"{prefix}{name} must be {allowed}, got {value!r}")


def check_scalar(
    value: Any,
    name: str,
    target_type: type = numbers.Real,
    *,
    min_val: float | None = None,
    max_val: float | None = None,
    closed: str = "both",
    allow_none: bool = False,
    allow_inf: bool = False,
) -> Any:
    """Check one number and return it (as ``int`` or ``float``), or None if allowed.

    Args:
        value: the value to check.
        name: the parameter's name, used in the message.
        target_type: ``numbers.Integral`` or ``numbers.Real``.
        min_val, max_val, closed, allow_inf: as for :class:`Interval`.
        allow_none: accept None (returned unchanged).

    Raises:
        InvalidParameterError: naming ``name`` and quoting ``value``.
    """
    if value is None and allow_none:
        return None
    constraints: list = [Interval(target_type, min_val, max_val, closed=closed, allow_inf=allow_inf)]
    if allow_none:
        constraints.append(None)
    validate_params({name: value}, {name: constraints})
    return int(value) if target_type is numbers.Integral else float(value)


def check_bool(value: Any, name: str) -> bool:
    """Check a flag: only ``True``/``False`` (or numpy bools), never 0/1 or strings."""
    validate_params({name: value}, {name: ["boolean"]})
    return bool(value)


def check_random_state(random_state: Any, name: str = "random_state") -> np.random.Generator:
    """The one random-state coercer: None / int / SeedSequence / Generator -> Generator.

    A Generator is returned as is (and is advanced by its user); None gives fresh OS
    entropy; an int >= 0 or a SeedSequence seeds a new PCG64 generator.

    Raises:
        InvalidParameterError: a bool (surely a mistake), a negative int, a legacy
            ``RandomState`` or any other type.
    """
    if random_state is None:
        return np.random.default_rng()
    if isinstance(random_state, np.random.Generator):
        return random_state
    if isinstance(random_state, np.random.SeedSequence):
        return np.random.default_rng(random_state)
    if _is_number(random_state, numbers.Integral) and random_state >= 0:
        return np.random.default_rng(int(random_state))
    raise InvalidParameterError(
        f"{name} must be None, a non-negative int, a numpy SeedSequence or Generator, got {random_state!r}"
    )


def check_array(
    x: Any,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    min_rows: int = 0,
    finite: bool = True,
) -> np.ndarray:
    """Convert to a float64 array and check it; returns a new or the same array.

    Args:
        x: array-like of real numbers (complex, strings, objects are refused).
        name: used in messages.
        ndim: required number of dimensions.
        shape: required shape; None entries match any size (e.g. ``(None, 7)``).
        min_rows: minimum length of the first axis.
        finite: refuse NaN and ±inf (the first bad index is named).

    Raises:
        InvalidParameterError: naming ``name``, the expected and the actual form.
    """
    arr = np.asarray(x)
    if arr.dtype.kind == "c":
        raise InvalidParameterError(f"{name} must be real, got a complex array of dtype {arr.dtype}")
    if arr.dtype.kind not in "biuf":
        raise InvalidParameterError(f"{name} must be numeric, got an array of dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if ndim is not None and arr.ndim != ndim:
        raise InvalidParameterError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise InvalidParameterError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.ndim and arr.shape[0] < min_rows:
        raise InvalidParameterError(f"{name} must have at least {min_rows} rows, got {arr.shape[0]}")
    if finite:
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise InvalidParameterError(f"{name} must be finite, got {arr[idx].item()!r} at index {idx}")
    return arr
