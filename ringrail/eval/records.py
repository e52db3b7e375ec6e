"""Typed results of one task: what a worker returns and what the result store holds.

Every record is a frozen dataclass with ``to_dict()`` (JSON types only; NaN stays a float
NaN, written as the JSON extension ``NaN`` by the store so values round-trip exactly)
and ``from_dict()``. Per-step arrays kept for figures travel beside a record as
``arrays`` (a nested dict of numpy arrays) and are stored in a ``.npz`` file, not in JSON.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ringrail.errors import InvalidParameterError

__all__ = [
    "CellResult",
    "LearnerRecord",
    "SeedResult",
    "flatten_arrays",
    "record_from_dict",
    "unflatten_arrays",
]


def _float(x: Any) -> float:
    return float("nan") if x is None else float(x)


@dataclass(frozen=True)
class LearnerRecord:
    """One learner on one seed: its metrics or the error it raised.

    Attributes:
        learner: registered name.
        metrics: metric name → value (NaN where undefined; ``success`` 0/1).
        error: ``"Type: message"`` if fitting or the rollout raised, else None.
        traceback: the last frames of that error's traceback, else None.
        fit_time, rollout_time: wall-clock seconds (NaN when not reached).
    """

    learner: str
    metrics: dict[str, float]
    error: str | None = None
    traceback: str | None = None
    fit_time: float = float("nan")
    rollout_time: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "learner": self.learner,
            "metrics": {k: float(v) for k, v in self.metrics.items()},
            "error": self.error,
            "traceback": self.traceback,
            "fit_time": float(self.fit_time),
            "rollout_time": float(self.rollout_time),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LearnerRecord:
        return cls(
            learner=str(d["learner"]),
            metrics={k: _float(v) for k, v in d["metrics"].items()},
            error=d.get("error"),
            traceback=d.get("traceback"),
            fit_time=_float(d.get("fit_time")),
            rollout_time=_float(d.get("rollout_time")),
        )


@dataclass(frozen=True)
class SeedResult:
    """One (scenario, seed) task of ``evaluate``/``sweep``: demonstrations, fits, rollouts.

    Attributes:
        scenario: the scenario's label.
        seed: the evaluation seed.
        n_demos, n_failed_demos: size and failures of the demonstration set.
        mix: how a demo mix was assembled (:func:`ringrail.eval.demosets.mixed_demo_set`)
            or None.
        completion_threshold: progress fraction counted as the rail's end.
        records: one per learner, in the configuration's order.
        demo_time, total_time, cpu_time: seconds (wall-clock, not deterministic).
        arrays: per-step arrays for figures (not serialised by ``to_dict``), or None.
    """

    scenario: str
    seed: int
    n_demos: int
    n_failed_demos: int
    completion_threshold: float
    records: tuple[LearnerRecord, ...]
    mix: dict | None = None
    demo_time: float = float("nan")
    total_time: float = float("nan")
    cpu_time: float = float("nan")
    arrays: dict | None = field(default=None, compare=False, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "seed",
            "scenario": self.scenario,
            "seed": self.seed,
            "n_demos": self.n_demos,
            "n_failed_demos": self.n_failed_demos,
            "completion_threshold": self.completion_threshold,
            "records": [r.to_dict() for r in self.records],
            "mix": self.mix,
            "demo_time": self.demo_time,
            "total_time": self.total_time,
            "cpu_time": self.cpu_time,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], arrays: dict | None = None) -> SeedResult:
        return cls(
            scenario=str(d["scenario"]),
            seed=int(d["seed"]),
            n_demos=int(d["n_demos"]),
            n_failed_demos=int(d["n_failed_demos"]),
            completion_threshold=_float(d["completion_threshold"]),
            records=tuple(LearnerRecord.from_dict(r) for r in d["records"]),
            mix=d.get("mix"),
            demo_time=_float(d.get("demo_time")),
            total_time=_float(d.get("total_time")),
            cpu_time=_float(d.get("cpu_time")),
            arrays=arrays,
        )

    def deterministic(self) -> dict[str, Any]:
        """``to_dict()`` without wall-clock fields: equal across backends and job counts."""
        d = self.to_dict()
        for k in ("demo_time", "total_time", "cpu_time"):
            d.pop(k)
        for r in d["records"]:
            r.pop("fit_time")
            r.pop("rollout_time")
        return d


@dataclass(frozen=True)
class CellResult:
    """One learner fitted on one 2-D study scenario (:mod:`ringrail.eval.study2d_run`).

    Attributes:
        metrics: ``rmse``, ``violation``, ``max_excursion`` (NaN if the learner raised).
        error: ``"Type: message"`` or None.
        seconds: wall-clock seconds of fit and reproduction.
        arrays: ``{"Y": shape (n_steps, 1)}`` when the reproduction is kept, else None.
    """

    metrics: dict[str, float]
    error: str | None = None
    seconds: float = float("nan")
    arrays: dict | None = field(default=None, compare=False, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "cell",
            "metrics": {k: float(v) for k, v in self.metrics.items()},
            "error": self.error,
            "seconds": float(self.seconds),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], arrays: dict | None = None) -> CellResult:
        return cls(
            metrics={k: _float(v) for k, v in d["metrics"].items()},
            error=d.get("error"),
            seconds=_float(d.get("seconds")),
            arrays=arrays,
        )

    def deterministic(self) -> dict[str, Any]:
        d = self.to_dict()
        d.pop("seconds")
        return d


RECORD_TYPES = {"seed": SeedResult, "cell": CellResult}


def record_from_dict(d: Mapping[str, Any], arrays: dict | None = None):
    """The record a ``to_dict()`` came from (dispatching on its ``kind``)."""
    kind = d.get("kind")
    if kind not in RECORD_TYPES:
        raise InvalidParameterError(
            f"record kind must be one of {sorted(RECORD_TYPES)!r}, got {kind!r}"
        )
    return RECORD_TYPES[kind].from_dict(d, arrays)


# ------------------------------------------------------------------ arrays beside records


def flatten_arrays(tree: Any, prefix: str = "") -> dict[str, np.ndarray]:
    """A nested dict/list of arrays and numbers → ``{"a/0/b": array}`` for ``np.savez``.

    List positions are written as ``#i`` and dict keys as themselves, so that
    :func:`unflatten_arrays` can rebuild lists and dicts exactly. ``None`` leaves are
    stored as an empty float array marked ``~none``, empty lists and dicts as ``~emptylist``
    and ``~emptydict``.
    """
    out: dict[str, np.ndarray] = {}
    if isinstance(tree, Mapping):
        if not tree:
            out[f"{prefix}~emptydict"] = np.zeros(0)
        for k, v in tree.items():
            if "/" in str(k) or str(k).startswith(("#", "~")):
                raise InvalidParameterError(
                    f"array key {k!r} must not contain '/' or start with '#'/'~'"
                )
            out.update(flatten_arrays(v, f"{prefix}{k}/"))
    elif isinstance(tree, (list, tuple)):
        if not tree:
            out[f"{prefix}~emptylist"] = np.zeros(0)
        for i, v in enumerate(tree):
            out.update(flatten_arrays(v, f"{prefix}#{i}/"))
    elif tree is None:
        out[f"{prefix}~none"] = np.zeros(0)
    else:
        out[prefix.rstrip("/")] = np.asarray(tree)
    return out


def unflatten_arrays(flat: Mapping[str, np.ndarray]) -> Any:
    """Inverse of :func:`flatten_arrays`."""
    root: dict = {}
    for key in sorted(flat, key=_natural):
        parts = key.split("/")
        node = root
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = np.asarray(flat[key])
    return _rebuild(root)


def _natural(key: str) -> list:
    return [int(p[1:]) if p.startswith("#") and p[1:].isdigit() else p for p in key.split("/")]


def _rebuild(node: Any) -> Any:
    if not isinstance(node, dict):
        arr = node
        return arr.item() if arr.ndim == 0 and arr.dtype.kind in "fiub" else arr
    if "~none" in node:
        return None
    if "~emptylist" in node:
        return []
    if "~emptydict" in node:
        return {}
    if node and all(k.startswith("#") for k in node):
        return [_rebuild(node[k]) for k in sorted(node, key=lambda k: int(k[1:]))]
    return {k: _rebuild(v) for k, v in node.items()}
