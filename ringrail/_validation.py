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

import builtins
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

_CLOSED = ("both", "left", "right", "neither")
_NUMBER_TYPES = (int, float, complex, numbers.Number, numbers.Integral, numbers.Real)
_STRING_CONSTRAINTS = {
    "boolean": "a bool",
    "random_state": "None, a non-negative int, a numpy SeedSequence or Generator",
    "array-like": "an array-like",
    "callable": "a callable",
}


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _is_number(value: Any, kind: type) -> bool:
    return isinstance(value, kind) and not _is_bool(value)


def _format_bound(bound: float) -> str:
    # Whole numbers as integers (0, 1000000; not 0.0 or 1e+06), others in shortest repr.
    if isinstance(bound, numbers.Integral):
        return str(bound)
    value = float(bound)
    return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)


@dataclass(frozen=True)
class Interval:
    """Numbers of ``type`` (``numbers.Integral`` or ``numbers.Real``) between two bounds.

    Args:
        type: ``numbers.Integral`` (ints, numpy ints) or ``numbers.Real`` (also ints).
        left: lower bound, or None for unbounded.
        right: upper bound, or None for unbounded.
        closed: which bounds belong to the interval: "both", "left", "right" or "neither".
        allow_inf: accept ±inf on an unbounded side (Real only).

    Raises:
        InvalidParameterError: an unknown ``closed``, a ``type`` other than the two
            above, or ``left > right``.
    """

    type: type
    left: float | None
    right: float | None
    closed: str = "both"
    allow_inf: bool = False

    def __post_init__(self) -> None:
        if self.closed not in _CLOSED:
            raise InvalidParameterError(
                f"closed must be 'both', 'left', 'right' or 'neither', got {self.closed!r}"
            )
        if self.type not in (numbers.Integral, numbers.Real):
            raise InvalidParameterError(
                f"Interval type must be numbers.Integral or numbers.Real, got {self.type!r}"
            )
        if self.left is not None and self.right is not None and self.left > self.right:
            raise InvalidParameterError(
                f"Interval left bound {self.left!r} is above its right bound {self.right!r}"
            )

    def is_satisfied_by(self, value: Any) -> bool:
        """True if ``value`` is a number of this interval's type within its bounds."""
        if not _is_number(value, self.type):
            return False
        if isinstance(value, numbers.Integral):
            v: float = int(value)  # exact, even beyond float range
        else:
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
        lo = "-inf" if self.left is None else _format_bound(self.left)
        hi = "inf" if self.right is None else _format_bound(self.right)
        lb = "[" if self.closed in ("both", "left") and self.left is not None else "("
        rb = "]" if self.closed in ("both", "right") and self.right is not None else ")"
        return f"{kind} in the range {lb}{lo}, {hi}{rb}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values of ``type`` (``bool`` only if ``type`` is ``bool``)."""

    type: builtins.type
    options: frozenset = field(default_factory=frozenset)

    def __init__(self, type: builtins.type, options: Iterable[Any]) -> None:
        object.__setattr__(self, "type", type)
        object.__setattr__(self, "options", frozenset(options))

    def is_satisfied_by(self, value: Any) -> bool:
        """True if ``value`` is an instance of ``type`` and one of the options."""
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
        return _STRING_CONSTRAINTS[constraint]
    if isinstance(constraint, type):
        return f"an instance of {constraint.__name__}"
    return str(constraint)


def _is_array_like(value: Any) -> bool:
    # As scikit-learn's "array-like": sequences and arrays, but not strings or scalars.
    has_form = hasattr(value, "__len__") or hasattr(value, "shape") or hasattr(value, "__array__")
    return has_form and not isinstance(value, (str, bytes)) and not np.isscalar(value)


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
            return _is_array_like(value)
        if constraint == "callable":
            return callable(value)
    if isinstance(constraint, type):
        if constraint in _NUMBER_TYPES and _is_bool(value):
            return False
        return isinstance(value, constraint)
    return constraint.is_satisfied_by(value)


def _check_constraint(name: str, constraint: Any) -> None:
    """Refuse a malformed declaration at once, not only when a value happens to reach it."""
    if isinstance(constraint, str) and constraint not in _STRING_CONSTRAINTS:
        raise InvalidParameterError(
            f"unknown constraint {constraint!r} for parameter {name!r}; "
            f"known strings: {sorted(_STRING_CONSTRAINTS)!r}"
        )
    if not (
        constraint is None
        or isinstance(constraint, (str, type))
        or hasattr(constraint, "is_satisfied_by")
    ):
        raise InvalidParameterError(f"invalid constraint {constraint!r} for parameter {name!r}")


def validate_params(
    params: Mapping[str, Any], constraints: Mapping[str, Any], caller: str | None = None
) -> None:
    """Check every parameter in ``params`` that has constraints.

    Parameters without an entry in ``constraints`` are not checked (as scikit-learn).

    Args:
        params: name -> value (e.g. ``estimator.get_params(deep=False)``).
        constraints: name -> list of accepted constraints (any one suffices), or the
            string ``"no_validation"``.
        caller: prefixed to the message (e.g. the class name).

    Raises:
        InvalidParameterError: a value satisfying none of its constraints (naming the
            parameter, quoting the value, listing what is accepted), or a malformed
            constraint declaration.
    """
    for name, value in params.items():
        accepted = constraints.get(name)
        if accepted is None or (isinstance(accepted, str) and accepted == "no_validation"):
            continue
        if not isinstance(accepted, (list, tuple)):
            raise InvalidParameterError(
                f"constraints of {name!r} must be a list of constraints, got {accepted!r}"
            )
        for c in accepted:
            _check_constraint(name, c)
        if any(_satisfies(value, c) for c in accepted):
            continue
        described = [_describe(c) for c in accepted]
        if len(described) == 1:
            allowed = described[0]
        else:
            allowed = ", ".join(described[:-1]) + " or " + described[-1]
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

    Returns:
        ``int(value)`` for ``numbers.Integral``, else ``float(value)``; or None.

    Raises:
        InvalidParameterError: naming ``name`` and quoting ``value``.
    """
    if value is None and allow_none:
        return None
    interval = Interval(target_type, min_val, max_val, closed=closed, allow_inf=allow_inf)
    constraints: list = [interval, None] if allow_none else [interval]
    validate_params({name: value}, {name: constraints})
    return int(value) if target_type is numbers.Integral else float(value)


def check_bool(value: Any, name: str) -> bool:
    """Check a flag: only ``True``/``False`` (or numpy bools), never 0/1 or strings.

    Raises:
        InvalidParameterError: naming ``name`` and quoting ``value``.
    """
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
        f"{name} must be None, a non-negative int, a numpy SeedSequence or Generator, "
        f"got {random_state!r}"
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
    """Convert to a float64 array and check it.

    The result may share memory with ``x`` (an ``x`` already of dtype float64 is
    returned as is): copy before writing to it.

    Args:
        x: array-like of real numbers (complex, strings and non-numeric objects are
            refused; bools and object arrays of numbers are converted).
        name: used in messages.
        ndim: required number of dimensions.
        shape: required shape; None entries match any size (e.g. ``(None, 7)``).
        min_rows: minimum length of the first axis (a 0-d value has no rows).
        finite: refuse NaN and ±inf (the first bad index is named).

    Returns:
        The array, dtype float64.

    Raises:
        InvalidParameterError: naming ``name``, the expected and the actual form.
    """
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as exc:  # ragged nested sequences
        raise InvalidParameterError(f"{name} must be a rectangular array, got {x!r}") from exc
    if arr.dtype.kind == "c":
        raise InvalidParameterError(
            f"{name} must be real, got a complex array of dtype {arr.dtype}"
        )
    if arr.dtype.kind == "O":
        # numpy would turn None into NaN; accept only real numbers.
        if not all(isinstance(v, numbers.Real) for v in arr.flat):
            raise InvalidParameterError(
                f"{name} must be numeric, got an array of dtype object: {x!r}"
            )
        arr = arr.astype(np.float64)
    if arr.dtype.kind not in "biuf":
        raise InvalidParameterError(f"{name} must be numeric, got an array of dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if ndim is not None and arr.ndim != ndim:
        raise InvalidParameterError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if shape is not None:
        fits = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not fits:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise InvalidParameterError(f"{name} must have shape {want}, got {arr.shape}")
    if min_rows:
        rows = arr.shape[0] if arr.ndim else 0
        if rows < min_rows:
            raise InvalidParameterError(
                f"{name} must have at least {min_rows} rows, got {rows} (shape {arr.shape})"
            )
    if finite:
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise InvalidParameterError(
                f"{name} must be finite, got {arr[idx].item()!r} at index {idx}"
            )
    return arr
