"""Label models: the failure label as the rig observes it, not as the physics knows it.

The environment labels a step as a contact if the ring touches the wire during any of its
physics substeps (``Demonstration.contact``). On the study's rig the label came from an
overhead camera watching the trainer's LED, which is imperfect in four ways, each a
parameter of :class:`LabelModel` with ``model="camera"``:

- **frame rate** (``fps``): the LED is seen only at frame times ``phase + j / fps`` (the
  phase is uniform in one frame period per demonstration), so a touch shorter than a frame
  can be missed entirely and a label changes only once per frame;
- **detection latency** (``latency``, s): the verdict on frame j is known at
  ``phase + j / fps + latency``; until then the previous verdict holds;
- **misses** (``miss_rate``): a frame showing the LED lit is reported unlit with this
  probability, independently per frame;
- **false alarms** (``false_alarm_rate``): a frame showing it unlit is reported lit with
  this probability.

The observed label of control step k (covering ``(k dt, (k + 1) dt]``) is the latest
verdict known at the end of the step. Whether a frame shows the LED lit is, by default,
the physics label of the step the frame falls in; with ``pixels=True`` it is decided from
the rendered image of the LED geom itself (:class:`LedDetector`), so an LED hidden by the
instrument is missed as it would be on the rig.

The model draws from its own generator, spawned per demonstration from the collection
seed (:func:`label_seed`), so applying it after collection (:func:`apply_label_model`)
gives the same labels as collecting with it, and the demonstrations themselves are the
same whatever label model is chosen.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ringrail._validation import check_bool, check_scalar
from ringrail.demos.data import Demonstration, DemoSet
from ringrail.errors import InvalidParameterError

__all__ = [
    "LabelModel",
    "LedDetector",
    "camera_frames",
    "frame_step",
    "apply_label_model",
    "label_seed",
]

_MODELS = ("physics", "camera")


@dataclass(frozen=True)
class LabelModel:
    """How failure labels are observed; see the module docstring.

    Attributes:
        model: "physics" (the label is the contact itself) or "camera".
        fps: Camera frame rate, frames per second.
        latency: Detection latency, seconds (>= 0).
        miss_rate: Probability that a frame with the LED lit is reported unlit, [0, 1].
        false_alarm_rate: Probability that a frame with the LED unlit is reported lit, [0, 1].
        pixels: Decide "lit" from rendered pixels of the LED geom (needs an env with
            ``render_mode="rgb_array"`` at collection; cannot be applied afterwards).
    """

    model: str = "physics"
    fps: float = 30.0
    latency: float = 0.1
    miss_rate: float = 0.0
    false_alarm_rate: float = 0.0
    pixels: bool = False

    def __post_init__(self) -> None:
        if self.model not in _MODELS:
            raise InvalidParameterError(
                f"labels model must be one of {list(_MODELS)!r}, got {self.model!r}"
            )
        for name, high, closed in (
            ("fps", None, "neither"),
            ("latency", None, "left"),
            ("miss_rate", 1, "both"),
            ("false_alarm_rate", 1, "both"),
        ):
            check_scalar(getattr(self, name), name, min_val=0, max_val=high, closed=closed)
        check_bool(self.pixels, "pixels")
        if self.pixels and self.model != "camera":
            raise InvalidParameterError("pixels=True needs model='camera'")

    @classmethod
    def from_spec(cls, labels: str | Mapping[str, Any] | LabelModel) -> LabelModel:
        """A LabelModel from ``"physics"``, ``"camera"`` (default camera), a dict of fields,
        or a LabelModel.

        Raises:
            InvalidParameterError: for anything else, or unknown fields.
        """
        if isinstance(labels, LabelModel):
            return labels
        if isinstance(labels, str):
            return cls(model=labels)
        if isinstance(labels, Mapping):
            known = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(labels) - known)
            if unknown:
                raise InvalidParameterError(
                    f"unknown label model fields {unknown!r}; known: {sorted(known)!r}"
                )
            return cls(**dict(labels))
        raise InvalidParameterError(
            "labels must be 'physics', 'camera', a dict of LabelModel fields or a LabelModel, "
            f"got {labels!r}"
        )

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-able (stored as ``DemoSet.meta["labels"]``)."""
        return dataclasses.asdict(self)

    @property
    def is_physics(self) -> bool:
        return self.model == "physics"

    def observe(
        self, contact: Any, dt: float, rng: np.random.Generator, frame_lit: Any = None
    ) -> np.ndarray:
        """The observed label of every step, shape (T,), bool.

        Args:
            contact: Physics labels, shape (T,), bool.
            dt: Control period, seconds.
            rng: This demonstration's label generator.
            frame_lit: Whether each camera frame showed the LED lit, shape (F,) bool, as
                decided from pixels; default: the physics label of the frame's step.
        """
        contact = np.asarray(contact, dtype=bool)
        if self.is_physics:
            return contact.copy()
        frames = camera_frames(len(contact), dt, self.fps, rng)
        if frame_lit is None:
            frame_lit = contact[frames["step"]]
        frame_lit = np.asarray(frame_lit, dtype=bool)
        if frame_lit.shape != frames["time"].shape:
            raise InvalidParameterError(
                f"frame_lit must have shape {frames['time'].shape!r} (one per frame), got "
                f"{frame_lit.shape!r}"
            )
        u = rng.random(frame_lit.shape[0])
        verdict = np.where(frame_lit, u >= self.miss_rate, u < self.false_alarm_rate)
        # Latest verdict known at the end of each step: frames with time + latency <= t_k.
        t_end = dt * np.arange(1, len(contact) + 1)
        known = np.searchsorted(frames["time"] + self.latency, t_end + 1e-12 * dt, side="right") - 1
        return np.where(known >= 0, verdict[np.maximum(known, 0)], False)


def camera_frames(
    n_steps: int, dt: float, fps: float, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Frame times of the overhead camera over ``n_steps`` control steps, and their steps.

    The first frame comes at a phase uniform in ``[0, 1 / fps)`` (one draw from ``rng``).

    Returns:
        dict with ``time`` (F,) seconds and ``step`` (F,) int, the control step whose
        interval ``(k dt, (k + 1) dt]`` contains the frame (frames at t = 0 belong to step 0).
    """
    period = 1.0 / float(fps)
    phase = float(rng.uniform(0.0, period))
    horizon = n_steps * dt
    times = phase + period * np.arange(int(math.floor((horizon - phase) / period)) + 1)
    times = times[times <= horizon]
    return {"time": times, "step": np.minimum(frame_step(times, dt), n_steps - 1)}


def frame_step(times: Any, dt: float) -> np.ndarray:
    """The control step whose interval ``(k dt, (k + 1) dt]`` holds each time (0 for t = 0)."""
    return np.maximum(np.ceil(np.asarray(times, dtype=float) / dt - 1e-9).astype(np.int64) - 1, 0)


def label_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The label model's seed for demonstration ``index`` of a set collected with ``seed``.

    The second child of the demonstration's seed sequence; the first drives the operator
    (see :func:`ringrail.demos.collect_demos`).
    """
    return np.random.SeedSequence(int(seed)).spawn(int(index) + 1)[int(index)].spawn(2)[1]


def apply_label_model(demo_set: DemoSet, labels: str | Mapping[str, Any] | LabelModel) -> DemoSet:
    """The same demonstrations with ``observed_contact`` drawn from a label model.

    Gives exactly the labels that collecting with ``labels=`` would have given (the same
    seed streams), so a label-model sweep needs each demonstration set only once.

    Args:
        demo_set: A set from :func:`~ringrail.demos.collect_demos` (``meta["seed"]``,
            ``meta["dt"]`` and each demo's ``meta["index"]`` are used).
        labels: The label model (``pixels=True`` cannot be applied afterwards).

    Returns:
        A new DemoSet; ``meta["labels"]`` records the model.

    Raises:
        InvalidParameterError: on a pixel model or a set without seed/dt/index metadata.
    """
    model = LabelModel.from_spec(labels)
    if model.pixels:
        raise InvalidParameterError(
            "a pixel label model needs the rendered frames; collect with it instead"
        )
    for key in ("seed", "dt"):
        if key not in demo_set.meta:
            raise InvalidParameterError(
                f"demo_set.meta has no {key!r}; was it made by collect_demos?"
            )
    out = []
    for i, d in enumerate(demo_set):
        if "index" not in d.meta:
            raise InvalidParameterError(f"demo_set[{i}].meta has no 'index'")
        arrays = d.arrays()
        arrays.pop("observed_contact", None)
        if not model.is_physics:
            rng = np.random.default_rng(label_seed(demo_set.meta["seed"], d.meta["index"]))
            arrays["observed_contact"] = model.observe(d.contact, float(demo_set.meta["dt"]), rng)
        out.append(Demonstration(**arrays, meta=d.meta))
    return DemoSet(out, meta={**demo_set.meta, "labels": model.to_dict()})


class LedDetector:
    """Decides from rendered frames whether the trainer's LED is lit.

    Calibrated like a rig's region of interest: one frame with the LED forced on and one
    with it off, at the episode's start; the pixels that differ are the LED. A frame shows
    it lit if the mean red-over-green excess in that region is nearer the "on" value.
    The instrument or ring passing in front of the LED hides it, as on the rig.

    Args:
        env: A RingRail env with ``render_mode="rgb_array"`` (``set_led`` and ``render``
            are used), already reset.

    Raises:
        InvalidParameterError: if the env does not render frames or the LED is not visible.
    """

    def __init__(self, env: Any) -> None:
        u = env.unwrapped
        if getattr(u, "render_mode", None) != "rgb_array":
            raise InvalidParameterError(
                "labels with pixels=True need an env made with render_mode='rgb_array'"
            )
        self._env = env
        u.set_led(True)
        on = np.asarray(env.render(), dtype=float)
        u.set_led(False)
        off = np.asarray(env.render(), dtype=float)
        diff = np.abs(on - off).sum(axis=2)
        self._roi = diff > 0.5 * diff.max() if diff.max() > 30 else None
        if self._roi is None:
            raise InvalidParameterError(
                "the LED is not visible from the env's camera; cannot label from pixels"
            )
        self._on = self._redness(on)
        self._off = self._redness(off)

    def _redness(self, frame: np.ndarray) -> float:
        roi = frame[self._roi]
        return float(np.mean(roi[:, 0] - roi[:, 1]))

    def lit(self) -> bool:
        """Render the current state and say whether the LED looks lit."""
        return self._redness(np.asarray(self._env.render(), dtype=float)) > 0.5 * (
            self._on + self._off
        )
