"""Planar "turtle" paths built from straight runs and circular arcs.

The default rail and the random rails are drawn with these pieces (as a wire bender
would bend a real trainer's wire) and then stored as the control points of a smooth
spline (:class:`ringrail.geometry.RailSpec`), so the spec stays one general format.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ringrail.errors import InvalidParameterError


def turtle_path(pieces: Sequence[tuple[float, float]], step: float = 0.003) -> np.ndarray:
    """Sample a planar path made of arcs and straight runs.

    Args:
        pieces: sequence of ``(length, turn)`` in metres and radians: each piece is
            an arc of that arc length turning by ``turn`` (left positive); ``turn == 0``
            is a straight run. The radius of curvature of a piece is ``length / |turn|``.
        step: approximate spacing of the returned points, metres.

    Returns:
        Points, shape (N, 2), starting at the origin heading along +x.
    """
    pts = [np.zeros(2)]
    heading = 0.0
    pos = np.zeros(2)
    for length, turn in pieces:
        n = max(1, int(np.ceil(length / step)))
        ds = length / n
        dh = turn / n
        for _ in range(n):
            # Exact chord of an arc of length ds turning by dh: direction at the mid-heading.
            mid = heading + 0.5 * dh
            chord = ds if dh == 0 else 2.0 * (ds / dh) * np.sin(0.5 * dh)
            pos = pos + chord * np.array([np.cos(mid), np.sin(mid)])
            heading += dh
            pts.append(pos)
    return np.asarray(pts)


def arc(radius: float, turn_deg: float) -> tuple[float, float]:
    """An arc piece of the given radius (m) turning by ``turn_deg`` degrees (left positive)."""
    turn = np.deg2rad(turn_deg)
    return (abs(turn) * radius, turn)


def straight(length: float) -> tuple[float, float]:
    """A straight piece of the given length (m)."""
    return (length, 0.0)


def omega_loop(
    foot_radius: float, bulb_radius: float, neck_deg: float
) -> list[tuple[float, float]]:
    """An Omega-shaped loop whose two legs pass close together at its neck.

    The path turns left by ``90 + neck`` degrees on the foot radius, right by
    ``180 + 2 neck`` on the bulb radius and left again on the foot radius, so it leaves
    with the heading it arrived with. The centreline gap between the legs at the
    narrowest point is ``2 (R_b cos(neck) - r_f (1 - cos(neck)))``.
    """
    return [
        arc(foot_radius, 90 + neck_deg),
        arc(bulb_radius, -(180 + 2 * neck_deg)),
        arc(foot_radius, 90 + neck_deg),
    ]


def omega_neck_gap(foot_radius: float, bulb_radius: float, neck_deg: float) -> float:
    """Centreline distance between the two legs of :func:`omega_loop` at its neck, metres."""
    c = np.cos(np.deg2rad(neck_deg))
    return 2.0 * (bulb_radius * c - foot_radius * (1.0 - c))


def omega_neck_for_gap(foot_radius: float, bulb_radius: float, gap: float) -> float:
    """Neck angle (degrees) that gives an :func:`omega_loop` the requested neck gap (m)."""
    from scipy.optimize import brentq

    f = lambda deg: omega_neck_gap(foot_radius, bulb_radius, deg) - gap  # noqa: E731
    lo, hi = 0.0, 89.0
    if f(lo) < 0 or f(hi) > 0:
        raise InvalidParameterError(
            f"gap {gap!r} m is not reachable with foot_radius={foot_radius!r}, "
            f"bulb_radius={bulb_radius!r}"
        )
    return float(brentq(f, lo, hi))


def lift(
    xy: np.ndarray, height: float, bump=0.0, n_bumps=1.0, phase=0.0, level_ends: float = 0.0
) -> np.ndarray:
    """Centre a planar path on the origin and lift it with a sinusoidal height profile.

    Args:
        xy: planar path, shape (N, 2), metres.
        height: mean height above the base plate, metres.
        bump: amplitude of the height profile, metres; a sequence sums several
            sinusoids (``n_bumps`` and ``phase`` then give one value per sinusoid).
        n_bumps: periods of the profile over the path's length.
        phase: phase of the profile, radians.
        level_ends: arc length (m) over which the profile fades to level at each end,
            so the wire meets its vertical end posts at a right angle.

    Returns:
        shape (N, 3).
    """
    xy = xy - 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    amp, periods, phases = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, dtype=float)) for v in (bump, n_bumps, phase))
    )
    wave = np.sin(2.0 * np.pi * periods[None, :] * s[:, None] / s[-1] + phases[None, :]) @ amp
    if level_ends > 0:
        # Smoothstep of the distance to the nearer end: value and slope fade to zero.
        e = np.clip(np.minimum(s, s[-1] - s) / level_ends, 0.0, 1.0)
        # Level at the ends' own height, so the fade does not pull the wire down.
        w = e * e * (3.0 - 2.0 * e)
        z0 = np.where(s < 0.5 * s[-1], wave[0], wave[-1])
        wave = z0 + w * (wave - z0)
    z = height + wave
    return np.column_stack([xy, z])
