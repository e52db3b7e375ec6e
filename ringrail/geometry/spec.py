"""RailSpec: the plain, JSON-able description of a ring-and-rail scene's geometry."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ringrail.errors import SceneError
from ringrail.geometry import paths

# Height of the wire above the trainer's base plate (z = 0), metres. The wire's two
# ends bend down into the plate as vertical posts.
DEFAULT_WIRE_HEIGHT = 0.03
# Steepest allowed wire slope |t_z|: the trainer's wire is "mostly planar", and the PSM
# wrist (+-80 deg) must also absorb the shaft's tilt.
MAX_SLOPE = 0.5
# A perfectly centred ring must keep at least this fraction of its nominal clearance
# (ring_inner_radius - wire_radius), and at least MIN_THREADED_CLEARANCE, everywhere on
# the task segment; otherwise the rail is impossible (a bend tighter than the ring, or
# another part of the wire in the way).
MIN_THREADED_CLEARANCE_FRACTION = 0.25
MIN_THREADED_CLEARANCE = 5e-4


def _default_pieces() -> list[tuple[float, float]]:
    """The default wire, bent from arcs: its features are documented in docs/environment.md."""
    a, s = paths.arc, paths.straight
    return [
        s(0.015),
        a(0.040, 40),      # gentle left bend, R 40 mm
        a(0.025, -80),     # moderate right bend, R 25 mm
        a(0.010, 100),     # tight left bend, R 10 mm (2x the ring's core radius)
        s(0.010),
        a(0.030, -60),
        *paths.omega_loop(0.008, 0.014, 57),  # narrow passage: legs ~8.6 mm apart at the neck
        s(0.010),
        a(0.020, -70),
        a(0.035, 70),
        s(0.015),
    ]


def _planar_to_3d(xy: np.ndarray, height: float, bump: float, n_bumps: float) -> np.ndarray:
    """Centre a planar path on the origin and lift it with gentle vertical bumps."""
    xy = xy - 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    z = height + bump * np.sin(2.0 * np.pi * n_bumps * s / s[-1])
    return np.column_stack([xy, z])


def _check_positive(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number in metres, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or not (lo <= v <= hi):
        raise ValueError(f"{name} must be finite and within [{lo}, {hi}] m, got {value!r}")
    return v


@dataclass(frozen=True)
class RailSpec:
    """Geometry of one ring-and-rail scene; validated on construction.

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
        name: a label.

    Raises:
        ValueError: a field is malformed (naming the field).
        ringrail.errors.SceneError: the numbers are well formed but the rail is
            impossible (ring not larger than the wire, too steep, a bend tighter than the
            ring, another part of the wire blocking a centred ring).
    """

    control_points: tuple[tuple[float, float, float], ...]
    wire_radius: float = 0.001
    ring_inner_radius: float = 0.004
    ring_tube_radius: float = 0.001
    lead_length: float = 0.008
    name: str = "custom"
    # Cached validation summary (min threaded clearance etc.); not part of equality.
    _summary: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        try:
            pts = np.asarray(self.control_points, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"control_points must be an (M, 3) array of numbers, got {self.control_points!r}") from None
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 4:
            raise ValueError(f"control_points must have shape (M, 3) with M >= 4, got shape {pts.shape!r}")
        finite = np.isfinite(pts).all(axis=1)
        if not finite.all():
            i = int(np.argmin(finite))
            raise ValueError(f"control_points must be finite, got control_points[{i}] = {pts[i].tolist()!r}")
        gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(gaps < 1e-4):
            i = int(np.argmin(gaps))
            raise ValueError(f"control_points {i} and {i + 1} coincide (gap {gaps[i]!r} m < 0.1 mm)")
        object.__setattr__(self, "control_points", tuple(tuple(float(c) for c in p) for p in pts))
        wr = _check_positive("wire_radius", self.wire_radius, 1e-4, 0.005)
        ri = _check_positive("ring_inner_radius", self.ring_inner_radius, 1e-4, 0.03)
        rt = _check_positive("ring_tube_radius", self.ring_tube_radius, 1e-4, 0.005)
        lead = _check_positive("lead_length", self.lead_length, 0.0, 0.05)
        for name, v in (("wire_radius", wr), ("ring_inner_radius", ri), ("ring_tube_radius", rt), ("lead_length", lead)):
            object.__setattr__(self, name, v)
        if ri <= wr:
            raise SceneError(
                f"ring_inner_radius ({ri!r} m) must exceed wire_radius ({wr!r} m): the ring cannot thread the wire"
            )
        if lead < rt + wr + 0.0005:
            raise SceneError(
                f"lead_length ({lead!r} m) must be at least ring_tube_radius + wire_radius + 0.5 mm "
                f"({rt + wr + 0.0005!r} m) so the starting ring clears the end post"
            )
        low = float(pts[:, 2].min())
        if low < ri + 2 * rt + 0.005:
            raise SceneError(
                f"control_points must keep the wire at least ring outer radius + 5 mm above the base plate "
                f"(z >= {ri + 2 * rt + 0.005!r} m), lowest z is {low!r}"
            )
        # Geometric checks need the curve; Rail is imported here to avoid a cycle.
        from ringrail.geometry.rail import Rail

        rail = Rail(self)
        if rail.length < 2 * lead + 0.02:
            raise SceneError(f"control_points give a wire of {rail.length!r} m, shorter than 2*lead_length + 20 mm")
        slope = float(np.max(np.abs(rail._dense_tangent[:, 2])))
        if slope > MAX_SLOPE:
            raise SceneError(f"control_points give a wire slope |t_z| = {slope:.3f} > {MAX_SLOPE} (too steep)")
        s = np.arange(rail.s_start, rail.s_end, 0.0005)
        clear = rail.clearance(rail.threaded_pose(s))
        need = max(MIN_THREADED_CLEARANCE_FRACTION * (ri - wr), MIN_THREADED_CLEARANCE)
        worst = int(np.argmin(clear))
        if clear[worst] < need:
            raise SceneError(
                f"control_points give an impossible rail: a centred ring at s = {s[worst]:.4f} m has only "
                f"{clear[worst] * 1e3:.3f} mm clearance (< {need * 1e3:.3f} mm); a bend is too tight for the ring "
                "or another part of the wire is in the way"
            )
        # A fresh dict: dataclasses.replace() passes the old spec's one in.
        object.__setattr__(self, "_summary", dict(
            length=rail.length,
            min_threaded_clearance=float(clear[worst]),
            min_threaded_clearance_s=float(s[worst]),
            max_slope=slope,
            min_radius_of_curvature=float(1.0 / max(np.max(rail.curvature(s)), 1e-9)),
        ))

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

    @property
    def summary(self) -> dict:
        """Validation figures: length, min threaded clearance (and where), max slope, min bend radius."""
        return dict(self._summary)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def default(cls, **overrides: Any) -> "RailSpec":
        """The built-in rail: a mostly planar wire with bends of varying curvature.

        It contains a tight bend (an arc of nominal radius 10 mm) and a narrow passage
        (an Omega loop whose legs pass ~8.6 mm apart, so a centred ring on one leg has
        ~1.6 mm to the other). The spline through the arcs bends tighter where arcs of
        opposite curvature meet: its smallest radius of curvature, 6.5 mm, is at the
        Omega's 8 mm feet (``summary["min_radius_of_curvature"]``).
        Keyword overrides (e.g. ``ring_inner_radius=0.005``) replace fields.
        """
        xy = paths.turtle_path(_default_pieces())
        pts = _planar_to_3d(xy, DEFAULT_WIRE_HEIGHT, bump=0.003, n_bumps=1.5)
        kwargs: dict[str, Any] = {"control_points": tuple(map(tuple, pts)), "name": "default"}
        kwargs.update(overrides)
        return cls(**kwargs)

    @classmethod
    def random(cls, random_state: None | int | np.random.Generator = None, max_tries: int = 200, **overrides: Any) -> "RailSpec":
        """A random valid rail: arcs of random radius and turn, always with a tight bend.

        Heading stays within +-150 deg of the start (the PSM's instrument roll covers it),
        the wire is 0.15-0.30 m long, gently undulating in z, and half of the rails get
        an Omega-loop narrow passage whose legs pass 8.3-9.3 mm apart.

        Args:
            random_state: None, an int seed or a ``numpy.random.Generator``; the only
                source of randomness.
            max_tries: candidate rails drawn before giving up.
            **overrides: fields to set on every candidate (radii, lead_length, name).

        Raises:
            ringrail.errors.SceneError: no valid rail within ``max_tries`` draws.
        """
        rng = np.random.default_rng(random_state)
        last: Exception | None = None
        for _ in range(max_tries):
            pieces, heading, tight_done = [paths.straight(0.015)], 0.0, False
            target = rng.uniform(0.15, 0.30)
            total = 0.015
            omega = rng.random() < 0.5
            tight_at = rng.integers(1, 4)
            k = 0
            while total < target - 0.015:
                k += 1
                if omega and k == 3:
                    foot, bulb = rng.uniform(0.008, 0.010), rng.uniform(0.013, 0.016)
                    neck = paths.omega_neck_for_gap(foot, bulb, rng.uniform(0.0083, 0.0093))
                    pieces += paths.omega_loop(foot, bulb, neck)
                    total += sum(p[0] for p in pieces[-3:])
                    omega = False
                    continue
                if k == tight_at and not tight_done:
                    radius = rng.uniform(0.009, 0.013)
                    tight_done = True
                else:
                    radius = rng.uniform(0.015, 0.06)
                turn = rng.uniform(30, 110) * rng.choice([-1.0, 1.0])
                if abs(heading + turn) > 150:
                    turn = -turn
                heading += turn
                pieces.append(paths.arc(radius, turn))
                total += pieces[-1][0]
                if rng.random() < 0.3:
                    pieces.append(paths.straight(rng.uniform(0.005, 0.02)))
                    total += pieces[-1][0]
            pieces.append(paths.straight(0.015))
            xy = paths.turtle_path(pieces)
            ext = xy.max(axis=0) - xy.min(axis=0)
            if np.any(ext > 0.20):  # keep it on the trainer's plate and in the PSM's reach
                last = SceneError(f"rail extent {ext!r} m exceeds 0.20 m")
                continue
            pts = _planar_to_3d(xy, DEFAULT_WIRE_HEIGHT + rng.uniform(-0.005, 0.01),
                                bump=rng.uniform(0.0, 0.005), n_bumps=rng.uniform(0.5, 2.5))
            kwargs: dict[str, Any] = {"control_points": tuple(map(tuple, pts)), "name": "random"}
            kwargs.update(overrides)
            try:
                return cls(**kwargs)
            except SceneError as exc:  # e.g. the loop crosses itself: draw again
                last = exc
        raise SceneError(f"no valid random rail in max_tries={max_tries!r} draws; last problem: {last}")

    # ----------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (lists and floats) that :meth:`from_dict` turns back into an equal spec."""
        return {
            "name": self.name,
            "control_points": [list(p) for p in self.control_points],
            "wire_radius": self.wire_radius,
            "ring_inner_radius": self.ring_inner_radius,
            "ring_tube_radius": self.ring_tube_radius,
            "lead_length": self.lead_length,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RailSpec":
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        if not isinstance(d, dict):
            raise ValueError(f"d must be a dict from RailSpec.to_dict(), got {d!r}")
        allowed = {"name", "control_points", "wire_radius", "ring_inner_radius", "ring_tube_radius", "lead_length"}
        unknown = set(d) - allowed
        if unknown:
            raise ValueError(f"unknown RailSpec keys {sorted(unknown)!r}; allowed: {sorted(allowed)!r}")
        if "control_points" not in d:
            raise ValueError("d must contain 'control_points'")
        return cls(**{k: (tuple(map(tuple, v)) if k == "control_points" else v) for k, v in d.items()})
