"""Smooth visual meshes (trimesh) for the wire and the ring.

MuJoCo collides meshes as their convex hulls, so these are used for drawing only; the
collision shapes are capsule chains (:mod:`ringrail.geometry.pieces`).
"""

from __future__ import annotations

import numpy as np

from ringrail.errors import InvalidParameterError


def _transport_frames(points: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Normals/binormals along a polyline by parallel transport (no twisting flips)."""
    if closed:
        t = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    else:
        t = np.gradient(points, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.empty_like(points)
    n[0] = ref - (ref @ t[0]) * t[0]
    n[0] /= np.linalg.norm(n[0])
    for i in range(1, len(points)):
        v = n[i - 1] - (n[i - 1] @ t[i]) * t[i]
        n[i] = v / np.linalg.norm(v)
    b = np.cross(t, n)
    return n, b


def tube_arrays(
    points: np.ndarray, radius: float, n_sides: int = 12, closed: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward-facing triangles of a tube of constant radius around a polyline.

    Faces are wound counter-clockwise seen from outside, so the mesh needs no repair.

    Args:
        points: centreline, shape (N, 3), N >= 2, consecutive points distinct.
        radius: tube radius, metres.
        n_sides: vertices around the tube.
        closed: join the last point back to the first (a torus-like loop); otherwise
            the two ends are capped flat.

    Returns:
        ``(vertices, faces)``: shape (V, 3) float and (F, 3) int.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise InvalidParameterError(f"points must have shape (N, 3) with N >= 2, got {p.shape!r}")
    if not (np.isfinite(radius) and radius > 0):
        raise InvalidParameterError(f"radius must be positive, got {radius!r}")
    n, b = _transport_frames(p, closed)
    ang = np.linspace(0.0, 2.0 * np.pi, n_sides, endpoint=False)
    ring = np.cos(ang)[None, :, None] * n[:, None, :] + np.sin(ang)[None, :, None] * b[:, None, :]
    verts = (p[:, None, :] + radius * ring).reshape(-1, 3)
    m = len(p)
    i = np.arange(m if closed else m - 1)[:, None]
    j = np.arange(n_sides)[None, :]
    a, c = i * n_sides + j, (i + 1) % m * n_sides + j
    bq, d = i * n_sides + (j + 1) % n_sides, (i + 1) % m * n_sides + (j + 1) % n_sides
    # The angle runs from n towards b = t x n, so (b-side) x (next ring) points outwards.
    faces = np.stack([np.stack([a, bq, c], -1), np.stack([bq, d, c], -1)], axis=2).reshape(-1, 3)
    if not closed:
        c0, c1 = len(verts), len(verts) + 1
        verts = np.vstack([verts, p[0], p[-1]])
        jj = np.arange(n_sides)
        j2 = (jj + 1) % n_sides
        start = np.column_stack([np.full(n_sides, c0), j2, jj])
        last = (m - 1) * n_sides
        end = np.column_stack([np.full(n_sides, c1), last + jj, last + j2])
        faces = np.vstack([faces, np.stack([start, end], axis=1).reshape(-1, 3)])
    return verts, faces


def tube_mesh(points: np.ndarray, radius: float, n_sides: int = 12, closed: bool = False):
    """:func:`tube_arrays` as a watertight ``trimesh.Trimesh`` with outward normals."""
    import trimesh

    verts, faces = tube_arrays(points, radius, n_sides, closed)
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)


def torus_arrays(
    core_radius: float, tube_radius: float, n_major: int = 48, n_minor: int = 12
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and outward faces (F, 3) of a ring (torus) about the local z axis."""
    ang = np.linspace(0.0, 2.0 * np.pi, n_major, endpoint=False)
    loop = core_radius * np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    return tube_arrays(loop, tube_radius, n_sides=n_minor, closed=True)


def torus_mesh(core_radius: float, tube_radius: float, n_major: int = 48, n_minor: int = 12):
    """Ring (torus) about the local z axis, in the ring's own frame.

    Args:
        core_radius: radius of the tube's centreline, metres.
        tube_radius: radius of the cross-section, metres.

    Returns:
        ``trimesh.Trimesh`` with outward normals.
    """
    import trimesh

    verts, faces = torus_arrays(core_radius, tube_radius, n_major, n_minor)
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)
