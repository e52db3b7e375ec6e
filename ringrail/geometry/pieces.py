"""Collision pieces: overlapping capsule chains for the wire and the ring.

Consecutive capsules share end points, so their spherical caps overlap and there is
no seam for a contact to leak through.
"""

from __future__ import annotations

import numpy as np

from ringrail.errors import InvalidParameterError

# Largest chord sag allowed between a capsule chain and the true curve, metres: the
# collision wire deviates from the analytic one (used for clearance) by at most this.
DEFAULT_SAG = 5e-5


def ring_capsules(core_radius: float, n: int = 24) -> np.ndarray:
    """Capsule end points approximating the ring's tube centreline circle.

    The polygon's vertices sit at ``core_radius / cos(pi / n)`` so that its edge
    mid-points lie on the circle: the capsule chain is never closer to the axis than
    the true torus (the inner surface is off by at most ``core_radius (1/cos(pi/n) - 1)``
    at the vertices, 0.04 mm for the default ring).

    Args:
        core_radius: metres.
        n: number of capsules.

    Returns:
        shape (n, 2, 3): start and end of each capsule in the ring frame (z = axis).
    """
    if n < 8:
        raise InvalidParameterError(f"n must be >= 8 capsules for a round ring, got {n!r}")
    r = core_radius / np.cos(np.pi / n)
    ang = np.linspace(0.0, 2.0 * np.pi, n + 1)
    v = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros(n + 1)])
    return np.stack([v[:-1], v[1:]], axis=1)


def wire_capsules(rail, sag: float = DEFAULT_SAG, max_length: float = 0.004) -> np.ndarray:
    """Capsule chain along the rail's centreline plus its two vertical end posts.

    Segment lengths adapt to curvature so that each chord's sag ``L^2 kappa / 8`` stays
    below ``sag``.

    Args:
        rail: :class:`ringrail.geometry.Rail`.
        sag: largest chord sag, metres.
        max_length: longest capsule, metres.

    Returns:
        shape (K, 2, 3) capsule end points, world frame.
    """
    s_dense = rail.dense_s
    kappa = rail.curvature(s_dense)
    # Local allowed length from the sag bound, smoothed by taking the minimum over a
    # window so that a segment starting before a tight bend does not cut across it.
    allowed = np.minimum(max_length, np.sqrt(8.0 * sag / np.maximum(kappa, 1e-9)))
    w = max(1, int(max_length / (s_dense[1] - s_dense[0])))
    # A running minimum over 2w + 1 samples, edges repeated (scipy.ndimage's
    # minimum_filter1d with mode="nearest", without importing scipy.ndimage: 0.3 s).
    window = np.lib.stride_tricks.sliding_window_view(np.pad(allowed, w, mode="edge"), 2 * w + 1)
    allowed = window.min(axis=1)
    knots = [0.0]
    while knots[-1] < rail.length:
        step = float(np.interp(knots[-1], s_dense, allowed))
        knots.append(min(rail.length, knots[-1] + step))
    pts = rail.point(np.asarray(knots))
    chain = np.stack([pts[:-1], pts[1:]], axis=1)
    posts = []
    for end in (pts[0], pts[-1]):
        posts.append([end, np.array([end[0], end[1], 0.0])])
    return np.concatenate([chain, np.asarray(posts)], axis=0)
