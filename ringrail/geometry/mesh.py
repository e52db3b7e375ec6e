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


def tube_mesh(points: np.ndarray, radius: float, n_sides: int = 12, closed: bool = False):
    """A watertight tube of constant radius around a polyline.

    Args:
        points: centreline, shape (N, 3), N >= 2, consecutive points distinct.
        radius: tube radius, metres.
        n_sides: vertices around the tube.
        closed: join the last point back to the first (a torus-like loop); otherwise
            the two ends are capped flat.

    Returns:
        ``trimesh.Trimesh`` with outward normals.
    """
    import trimesh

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
    faces = []
    last = m if closed else m - 1
    for i in range(last):
        i2 = (i + 1) % m
        for j in range(n_sides):
            j2 = (j + 1) % n_sides
            a, bq, c, d = i * n_sides + j, i * n_sides + j2, i2 * n_sides + j, i2 * n_sides + j2
            faces += [[a, c, bq], [bq, c, d]]
    if not closed:
        c0, c1 = len(verts), len(verts) + 1
        verts = np.vstack([verts, p[0], p[-1]])
        for j in range(n_sides):
            j2 = (j + 1) % n_sides
            faces.append([c0, j2, j])
            faces.append([c1, (m - 1) * n_sides + j, (m - 1) * n_sides + j2])
    mesh = trimesh.Trimesh(vertices=verts, faces=np.asarray(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    return mesh


def torus_mesh(core_radius: float, tube_radius: float, n_major: int = 48, n_minor: int = 12):
    """Ring (torus) about the local z axis, in the ring's own frame.

    Args:
        core_radius: radius of the tube's centreline, metres.
        tube_radius: radius of the cross-section, metres.

    Returns:
        ``trimesh.Trimesh``.
    """
    ang = np.linspace(0.0, 2.0 * np.pi, n_major, endpoint=False)
    loop = np.column_stack(
        [core_radius * np.cos(ang), core_radius * np.sin(ang), np.zeros_like(ang)]
    )
    return tube_mesh(loop, tube_radius, n_sides=n_minor, closed=True)
