"""RailSpec: the plain, JSON-able description of a ring-and-rail scene's geometry.

A spec only checks its own fields (shapes, ranges, the ring larger than the wire, the
wire above the base plate). Whether the curve they describe is a feasible rail (bends,
slope, the wire coming back near itself) is measured by :class:`ringrail.geometry.Rail`,
which raises :class:`ringrail.errors.SceneError` for an infeasible one. This module
never imports :mod:`ringrail.geometry.rail`.
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from ringrail._validation import check_array, check_scalar
from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry import paths

# Height of the wire above the trainer's base plate (z = 0), metres. The wire's two
# ends bend down into the plate as vertical posts.
DEFAULT_WIRE_HEIGHT = 0.03
FIELDS = (
    "name",
    "control_points",
    "wire_radius",
    "ring_inner_radius",
    "ring_tube_radius",
    "lead_length",
)


def _default_pieces() -> list[tuple[float, float]]:
    """The default wire, bent from arcs (features documented in docs/environment.md)."""
    a, s = paths.arc, paths.straight
    return [
        s(0.015),
        a(0.040, 40),  # gentle left bend, R 40 mm
        a(0.025, -80),  # moderate right bend, R 25 mm
        a(0.010, 100),  # tight left bend, R 10 mm (2x the ring's core radius)
        s(0.010),
        a(0.030, -60),
        *paths.omega_loop(0.008, 0.014, 57),  # narrow passage: legs ~8.6 mm apart at the neck
        s(0.010),
        a(0.020, -70),
        a(0.035, 70),
        s(0.015),
    ]


@functools.lru_cache(maxsize=1)
def _default_control_points() -> tuple[tuple[float, float, float], ...]:
    xy = paths.turtle_path(_default_pieces())
    pts = paths.lift(xy, DEFAULT_WIRE_HEIGHT, bump=0.003, n_bumps=1.5)
    return tuple((float(x), float(y), float(z)) for x, y, z in pts)


@functools.lru_cache(maxsize=1)
def _default_spec() -> RailSpec:
    return RailSpec(control_points=_default_control_points(), name="default")


@dataclass(frozen=True)
class RailSpec:
    """Geometry of one ring-and-rail scene: a value, validated field by field.

    Attributes:
        control_points: wire centreline control points, shape (M, 3), world frame,
            metres, M >= 4; interpolated by a chord-length cubic spline. The base
            plate is the plane z = 0 and the wire's ends bend down into it as posts.
        wire_radius: radius of the wire, metres (default 1 mm: a 2 mm wire).
        ring_inner_radius: radius of the ring's hole, metres (default 4 mm).
        ring_tube_radius: radius of the ring's cross-section, metres (default 1 mm).
        lead_length: arc length at each end of the wire that is not part of the task
            (the ring starts ``lead_length`` after the first post and finishes
            ``lead_length`` before the last one), metres.
        name: a label (sampled rails carry their ``"family:difficulty:seed"`` name).

    Raises:
        ringrail.errors.InvalidParameterError: a field is malformed (naming the field).
        ringrail.errors.SceneError: the fields are well formed but contradict each other
            (ring not larger than the wire, lead too short for the ring to clear the
            post, wire too low over the base plate).
    """

    control_points: tuple[tuple[float, float, float], ...]
    wire_radius: float = 0.001
    ring_inner_radius: float = 0.004
    ring_tube_radius: float = 0.001
    lead_length: float = 0.008
    name: str = "custom"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidParameterError(f"name must be a non-empty string, got {self.name!r}")
        if isinstance(self.control_points, (str, bytes)):
            raise InvalidParameterError(
                f"control_points must be an (M, 3) array of numbers, got {self.control_points!r}"
            )
        pts = check_array(self.control_points, "control_points", shape=(None, 3), min_rows=4)
        gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(gaps < 1e-4):
            i = int(np.argmin(gaps))
            raise InvalidParameterError(
                f"control_points {i} and {i + 1} coincide (gap {float(gaps[i])!r} m < 0.1 mm)"
            )
        object.__setattr__(self, "control_points", tuple(tuple(float(c) for c in p) for p in pts))
        limits = {
            "wire_radius": (1e-4, 0.005),
            "ring_inner_radius": (1e-4, 0.03),
            "ring_tube_radius": (1e-4, 0.005),
            "lead_length": (1e-4, 0.05),
        }
        for name, (lo, hi) in limits.items():
            value = check_scalar(getattr(self, name), name, numbers.Real, min_val=lo, max_val=hi)
            object.__setattr__(self, name, value)
        wr, ri, rt, lead = (
            self.wire_radius,
            self.ring_inner_radius,
            self.ring_tube_radius,
            self.lead_length,
        )
        if ri <= wr:
            raise SceneError(
                f"ring_inner_radius ({ri!r} m) must exceed wire_radius ({wr!r} m): "
                "the ring cannot thread the wire"
            )
        if lead < rt + wr + 0.0005:
            raise SceneError(
                f"lead_length ({lead!r} m) must be at least ring_tube_radius + wire_radius "
                f"+ 0.5 mm ({rt + wr + 0.0005!r} m) so the starting ring clears the end post"
            )
        low = float(pts[:, 2].min())
        if low < ri + 2 * rt + 0.005:
            raise SceneError(
                "control_points must keep the wire at least ring outer radius + 5 mm above the "
                f"base plate (z >= {ri + 2 * rt + 0.005!r} m), lowest z is {low!r}"
            )

    # ----------------------------------------------------------------- derived sizes
    @property
    def ring_core_radius(self) -> float:
        """Radius of the ring's tube centreline, metres."""
        return self.ring_inner_radius + self.ring_tube_radius

    @property
    def ring_outer_radius(self) -> float:
        """Outer radius of the ring, metres."""
        return self.ring_inner_radius + 2.0 * self.ring_tube_radius

    @property
    def nominal_clearance(self) -> float:
        """Ring-to-wire clearance of a centred ring on a straight wire, metres."""
        return self.ring_inner_radius - self.wire_radius

    # ----------------------------------------------------------------- constructors
    @classmethod
    def default(cls, **overrides: Any) -> RailSpec:
        """The built-in rail: a mostly planar wire with bends of varying curvature.

        It contains a tight bend (an arc of nominal radius 10 mm) and a narrow passage
        (an Omega loop whose legs pass ~8.6 mm apart, so a centred ring on one leg has
        ~1.6 mm to the other). The spline through the arcs bends tighter where arcs of
        opposite curvature meet: its smallest radius of curvature, 6.5 mm, is at the
        Omega's 8 mm feet (``Rail(spec).summary["min_bend_radius"]``).
        Keyword overrides (e.g. ``ring_inner_radius=0.005``) replace fields.
        """
        if not overrides and cls is RailSpec:
            return _default_spec()  # a frozen value: every caller may share one
        kwargs: dict[str, Any] = {"control_points": _default_control_points(), "name": "default"}
        kwargs.update(overrides)
        return cls(**kwargs)

    @classmethod
    def sample(
        cls,
        family: str,
        difficulty: str | float = "medium",
        random_state: int | np.random.Generator | None = None,
        **overrides: Any,
    ) -> RailSpec:
        """A usable rail of a named family; see :func:`ringrail.geometry.sample_rail`.

        The factory lives with the families (``ringrail.geometry.families``), which
        measure candidates with :class:`~ringrail.geometry.Rail` and check the arm's
        reach; it is imported on call so that this module stays a plain value.
        """
        from ringrail.geometry.catalog import sample_rail

        return sample_rail(family, difficulty, random_state, **overrides)

    @classmethod
    def random(
        cls, random_state: int | np.random.Generator | None = None, **overrides: Any
    ) -> RailSpec:
        """A usable ``planar`` rail of medium difficulty: ``sample("planar", "medium", ...)``."""
        return cls.sample("planar", "medium", random_state, **overrides)

    # ----------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (lists and floats); :meth:`from_dict` turns it back into an equal spec."""
        return {
            "name": self.name,
            "control_points": [list(p) for p in self.control_points],
            "wire_radius": self.wire_radius,
            "ring_inner_radius": self.ring_inner_radius,
            "ring_tube_radius": self.ring_tube_radius,
            "lead_length": self.lead_length,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RailSpec:
        """Inverse of :meth:`to_dict`; unknown keys raise ``InvalidParameterError``."""
        if not isinstance(d, dict):
            raise InvalidParameterError(f"d must be a dict from RailSpec.to_dict(), got {d!r}")
        unknown = set(d) - set(FIELDS)
        if unknown:
            raise InvalidParameterError(
                f"unknown RailSpec keys {sorted(unknown)!r}; allowed: {sorted(FIELDS)!r}"
            )
        if "control_points" not in d:
            raise InvalidParameterError("d must contain 'control_points'")
        fields: dict[str, Any] = {
            k: (tuple(map(tuple, v)) if k == "control_points" else v) for k, v in d.items()
        }
        return cls(**fields)
