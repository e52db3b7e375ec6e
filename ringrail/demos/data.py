"""Demonstration records: one teleoperated run (:class:`Demonstration`) and a set of them
(:class:`DemoSet`).

Plain numpy arrays and JSON-able metadata only, so that learners can read demonstrations
without MuJoCo. Every array is validated on construction (shapes, dtypes, finiteness,
unit quaternions, increasing time), and metadata is normalised through a JSON round trip
so that what is held in memory is exactly what an HDF5 file can store and give back.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ringrail.errors import InvalidParameterError

__all__ = ["Demonstration", "DemoSet", "normalise_meta"]

# Unit-quaternion tolerance: poses come from MuJoCo (float64, renormalised every step),
# so anything further than this from 1 is a corrupted or hand-made record.
_QUAT_NORM_TOL = 1e-6
# Progress is a fraction of arc length; allow float round-off at the ends.
_PROGRESS_TOL = 1e-9


def _json_default(value: Any) -> Any:
    """Convert numpy scalars/arrays for ``json.dumps``; anything else is an error."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    # json.dumps expects a TypeError here (InvalidParameterError is one).
    raise InvalidParameterError(f"not JSON-serialisable: {value!r} of type {type(value).__name__}")


def normalise_meta(meta: Mapping[str, Any] | None, name: str = "meta") -> dict[str, Any]:
    """Return ``meta`` as a plain JSON-able dict (tuples become lists, numpy becomes Python).

    Doing this on construction makes an HDF5 round trip exact: the object that was saved
    compares equal to the one loaded.

    Args:
        meta: Mapping with string keys, or None for an empty dict.
        name: Argument name used in error messages.

    Raises:
        InvalidParameterError: if ``meta`` is not a mapping, has non-string keys, or holds
            values that cannot be written as JSON (including NaN and infinity).
    """
    if meta is None:
        return {}
    if not isinstance(meta, Mapping):
        raise InvalidParameterError(f"{name} must be a mapping (dict), got {meta!r}")
    for key in meta:
        if not isinstance(key, str):
            raise InvalidParameterError(f"{name} keys must be strings, got key {key!r}")
    try:
        text = json.dumps(dict(meta), default=_json_default, allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"{name} must be JSON-serialisable (no NaN/inf): {exc}"
        ) from None
    return json.loads(text)


def _float_array(value: Any, name: str, ndim: int, width: int | None = None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be a numeric array, got {value!r}") from None
    if arr.ndim != ndim or (width is not None and arr.shape[1] != width):
        want = "(T,)" if ndim == 1 else f"(T, {width if width is not None else 'k'})"
        raise InvalidParameterError(f"{name} must have shape {want}, got shape {arr.shape!r}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidParameterError(
            f"{name} must be finite; first bad entry at index {tuple(bad)!r}"
        )
    arr.setflags(write=False)
    return arr


def _bool_array(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "iub" or not np.isin(arr, (0, 1)).all():
            raise InvalidParameterError(f"{name} must be boolean (or 0/1), got {value!r}")
    arr = np.array(arr, dtype=bool, copy=True)
    if arr.ndim != 1:
        raise InvalidParameterError(f"{name} must have shape (T,), got shape {arr.shape!r}")
    arr.setflags(write=False)
    return arr


class Demonstration:
    """One demonstration: the ring's path along the rail, recorded at every control step.

    Row ``k`` of every array describes control step ``k``: the state reached at its end,
    the action that produced it, and whether the ring touched the wire during any physics
    substep of it (the trainer's LED).

    Attributes:
        t: Time of each row, seconds, strictly increasing, shape (T,).
        pose: Ring-centre pose x y z (m) qw qx qy qz (unit quaternion, world frame),
            shape (T, 7).
        qpos: PSM joint positions (rad, or m for the insertion joint), shape (T, J).
        action: Action sent to the environment at this step, shape (T, A).
        contact: Per-step failure label, shape (T,), bool.
        clearance: Ring-to-wire surface distance, metres, <= 0 in contact, shape (T,).
        progress: Fraction of the task segment (``rail.s_start`` to ``rail.s_end``) passed,
            in [0, 1], shape (T,).
        n_contacts: Number of ring-wire contacts at the end of the step, shape (T,), int64,
            or None if not recorded.
        external_wrench: Wrench applied to the instrument (force N, torque N·m) during the
            step, shape (T, 6), or None if not recorded.
        observed_contact: The failure label as an imperfect observer (the rig's overhead
            camera watching the LED, see :mod:`ringrail.demos.labels`) reported it, shape
            (T,), bool, or None if only the physics label was recorded. ``contact`` is
            always the physics label.
        meta: JSON-able dict (e.g. ``env_seed``, ``reset_options``, ``outcome``).

    Raises:
        ValueError: on any malformed array (wrong shape, non-finite values, non-unit
            quaternions, non-increasing time, progress outside [0, 1]) or non-JSON meta.
    """

    __slots__ = (
        "action",
        "clearance",
        "contact",
        "external_wrench",
        "meta",
        "n_contacts",
        "observed_contact",
        "pose",
        "progress",
        "qpos",
        "t",
    )

    ARRAY_FIELDS = ("t", "pose", "qpos", "action", "contact", "clearance", "progress")
    OPTIONAL_FIELDS = ("n_contacts", "external_wrench", "observed_contact")

    def __init__(
        self,
        t: Any,
        pose: Any,
        qpos: Any,
        action: Any,
        contact: Any,
        clearance: Any,
        progress: Any,
        *,
        n_contacts: Any = None,
        external_wrench: Any = None,
        observed_contact: Any = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        t = _float_array(t, "t", 1)
        n = t.shape[0]
        if n < 1:
            raise InvalidParameterError(
                f"a demonstration needs at least one step, got t of shape {t.shape!r}"
            )
        if n > 1 and not np.all(np.diff(t) > 0):
            k = int(np.argmin(np.diff(t) > 0))
            raise InvalidParameterError(
                f"t must be strictly increasing; t[{k}]={t[k]!r} >= t[{k + 1}]={t[k + 1]!r}"
            )
        pose = _float_array(pose, "pose", 2, 7)
        qpos = _float_array(qpos, "qpos", 2)
        action = _float_array(action, "action", 2)
        clearance = _float_array(clearance, "clearance", 1)
        progress = _float_array(progress, "progress", 1)
        contact_arr = _bool_array(contact, "contact")
        for name, arr in (
            ("pose", pose),
            ("qpos", qpos),
            ("action", action),
            ("contact", contact_arr),
            ("clearance", clearance),
            ("progress", progress),
        ):
            if arr.shape[0] != n:
                raise InvalidParameterError(
                    f"{name} has {arr.shape[0]} rows but t has {n}; all arrays need T rows"
                )
        norms = np.linalg.norm(pose[:, 3:], axis=1)
        if np.any(np.abs(norms - 1.0) > _QUAT_NORM_TOL):
            k = int(np.argmax(np.abs(norms - 1.0)))
            raise InvalidParameterError(
                f"pose quaternions must be unit; row {k} has norm {norms[k]!r}"
            )
        if np.any(progress < -_PROGRESS_TOL) or np.any(progress > 1.0 + _PROGRESS_TOL):
            k = int(np.argmax(np.maximum(-progress, progress - 1.0)))
            raise InvalidParameterError(f"progress must lie in [0, 1]; row {k} is {progress[k]!r}")
        if n_contacts is not None:
            nc = np.asarray(n_contacts)
            if nc.dtype.kind not in "iu" or nc.shape != (n,) or np.any(nc < 0):
                raise InvalidParameterError(
                    f"n_contacts must be non-negative integers of shape ({n},), got {n_contacts!r}"
                )
            n_contacts = np.array(nc, dtype=np.int64, copy=True)
            n_contacts.setflags(write=False)
        if external_wrench is not None:
            external_wrench = _float_array(external_wrench, "external_wrench", 2, 6)
            if external_wrench.shape[0] != n:
                raise InvalidParameterError(
                    f"external_wrench has {external_wrench.shape[0]} rows but t has {n}"
                )
        if observed_contact is not None:
            observed_contact = _bool_array(observed_contact, "observed_contact")
            if observed_contact.shape[0] != n:
                raise InvalidParameterError(
                    f"observed_contact has {observed_contact.shape[0]} rows but t has {n}"
                )
        self.t = t
        self.pose = pose
        self.qpos = qpos
        self.action = action
        self.contact = contact_arr
        self.clearance = clearance
        self.progress = progress
        self.n_contacts = n_contacts
        self.external_wrench = external_wrench
        self.observed_contact = observed_contact
        self.meta = normalise_meta(meta)

    # -- derived quantities -------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def failed(self) -> bool:
        """True if the ring touched the wire at any step (the demonstration is a failure)."""
        return bool(self.contact.any())

    @property
    def duration(self) -> float:
        """Seconds covered by the demonstration: ``t[-1]`` minus the start of the first step.

        The first row is recorded at the end of the first control step, so the start is
        ``t[0] - dt`` with ``dt`` the first time step (``t[0]`` itself for one row).
        """
        dt0 = float(self.t[1] - self.t[0]) if len(self) > 1 else float(self.t[0])
        return float(self.t[-1] - self.t[0] + dt0)

    @property
    def contact_fraction(self) -> float:
        """Fraction of steps labelled as contact."""
        return float(self.contact.mean())

    @property
    def min_clearance(self) -> float:
        """Smallest ring-to-wire clearance over the demonstration, metres."""
        return float(self.clearance.min())

    @property
    def completed(self) -> bool:
        """True if the run ended because the ring reached the rail's end (not the time limit)."""
        return self.meta.get("outcome") == "terminated"

    def contact_segments(self) -> list[tuple[int, int]]:
        """Maximal runs of contact steps as half-open row ranges ``[(start, stop), ...]``."""
        c = np.concatenate([[False], self.contact, [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(c))
        return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]

    def arrays(self) -> dict[str, np.ndarray]:
        """All recorded arrays by name (optional ones only when present)."""
        out = {name: getattr(self, name) for name in self.ARRAY_FIELDS}
        for name in self.OPTIONAL_FIELDS:
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Demonstration):
            return NotImplemented
        a, b = self.arrays(), other.arrays()
        if a.keys() != b.keys() or self.meta != other.meta:
            return False
        return all(a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]) for k in a)

    __hash__ = None  # mutable-looking container semantics; equality is by value

    def __repr__(self) -> str:
        return (
            f"Demonstration(T={len(self)}, duration={self.duration:.3g} s, failed={self.failed}, "
            f"contact_fraction={self.contact_fraction:.3g}, "
            f"min_clearance={self.min_clearance:.3g} m)"
        )


class DemoSet(Sequence):
    """An ordered collection of :class:`Demonstration` plus dataset-level metadata.

    ``meta`` conventionally carries ``env_id``, ``env_kwargs``, ``rail_spec`` (dict),
    ``operator`` (teleoperator parameters), ``seed`` and ``ringrail_version`` so that any
    file can rebuild the scene that made it.

    Indexing with an int gives a :class:`Demonstration`; with a slice, a new ``DemoSet``
    sharing the metadata.

    Raises:
        ValueError: if ``demos`` holds anything but Demonstrations, or meta is not JSON-able.
    """

    def __init__(
        self,
        demos: Sequence[Demonstration] | Iterator[Demonstration] = (),
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        demos = list(demos)
        for i, d in enumerate(demos):
            if not isinstance(d, Demonstration):
                raise InvalidParameterError(f"demos[{i}] must be a Demonstration, got {d!r}")
        self._demos = demos
        self.meta = normalise_meta(meta)

    def __len__(self) -> int:
        return len(self._demos)

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return DemoSet(self._demos[index], meta=self.meta)
        return self._demos[index]

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self._demos)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DemoSet):
            return NotImplemented
        return (
            self.meta == other.meta
            and len(self) == len(other)
            and all(a == b for a, b in zip(self._demos, other._demos))
        )

    __hash__ = None

    @property
    def successes(self) -> list[Demonstration]:
        """Demonstrations without any contact."""
        return [d for d in self._demos if not d.failed]

    @property
    def failures(self) -> list[Demonstration]:
        """Demonstrations with at least one contact step."""
        return [d for d in self._demos if d.failed]

    def with_observed_labels(self) -> DemoSet:
        """The set as a learner on the rig sees it: each ``contact`` replaced by its
        ``observed_contact`` (the physics label is dropped, ``observed_contact`` is None).

        ``meta["labels"]["contact_is_observed"]`` records the swap. Use it to fit learners
        on imperfect labels.

        Raises:
            ValueError: if a demonstration has no observed label.
        """
        out = []
        for i, d in enumerate(self._demos):
            if d.observed_contact is None:
                raise InvalidParameterError(
                    f"demos[{i}] has no observed_contact; collect with labels='camera'"
                )
            arrays = d.arrays()
            arrays["contact"] = arrays.pop("observed_contact")
            out.append(Demonstration(**arrays, meta=d.meta))
        labels = self.meta.get("labels")
        labels = dict(labels) if isinstance(labels, Mapping) else {}
        labels["contact_is_observed"] = True  # the physics labels were dropped
        return DemoSet(out, meta={**self.meta, "labels": labels})

    def summary(self) -> dict[str, Any]:
        """Counts and extremes used by ``ringrail info``.

        Returns:
            dict with ``n_demos``, ``lengths`` (steps per demo), ``durations`` (s),
            ``n_failed``, ``n_completed``, ``contact_fraction`` (over all steps),
            ``min_clearance`` (m, over all steps; NaN for an empty set).
        """
        lengths = [len(d) for d in self._demos]
        total = sum(lengths)
        contacts = sum(int(d.contact.sum()) for d in self._demos)
        return {
            "n_demos": len(self._demos),
            "lengths": lengths,
            "durations": [d.duration for d in self._demos],
            "n_failed": len(self.failures),
            "n_completed": sum(d.completed for d in self._demos),
            "contact_fraction": contacts / total if total else 0.0,
            "min_clearance": min((d.min_clearance for d in self._demos), default=math.nan),
        }

    def __repr__(self) -> str:
        return (
            f"DemoSet({len(self)} demos, {len(self.failures)} failed, meta "
            f"keys={sorted(self.meta)})"
        )
