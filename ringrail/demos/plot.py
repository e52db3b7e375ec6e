"""Figures of a DemoSet: paths in the rail's plane over the wire, and clearance over time.

matplotlib is imported on first use, with the non-interactive Agg backend unless a
backend was already chosen, so this works headless.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

from ringrail._atomic import atomic_path
from ringrail.demos.data import DemoSet
from ringrail.errors import InvalidParameterError

__all__ = ["rail_plane", "plot_demos"]


def rail_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best-fitting plane of a curve (principal components of its points).

    Args:
        points: Centreline points, shape (N, 3).

    Returns:
        ``(origin, basis)``: origin (3,) and orthonormal in-plane axes (2, 3), oriented so
        the plane's normal ``basis[0] x basis[1]`` points along world +z when possible.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise InvalidParameterError(
            f"points must have shape (N >= 3, 3), got shape {points.shape!r}"
        )
    origin = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - origin, full_matrices=False)
    basis = vt[:2].copy()
    if np.cross(basis[0], basis[1])[2] < 0:
        basis[1] = -basis[1]
    return origin, basis


def _project(p: np.ndarray, origin: np.ndarray, basis: np.ndarray) -> np.ndarray:
    return (np.asarray(p)[..., :3] - origin) @ basis.T


def plot_demos(
    demo_set: DemoSet,
    rail: Any = None,
    *,
    out: str | os.PathLike | None = None,
    title: str | None = None,
    max_legend: int = 10,
):
    """Draw every demonstration over the wire in the rail's plane, and its clearance.

    Left: ring-centre paths projected onto the rail's best-fitting plane, the wire drawn
    at its true width, contact steps as red dots. Right: clearance (mm) against time,
    contact steps in red, the contact threshold (0) dashed.

    Args:
        demo_set: The demonstrations.
        rail: A ``ringrail.geometry.Rail``; default rebuilt from ``demo_set.meta["rail_spec"]``.
        out: If given, save the figure there (atomically; format from the suffix).
        title: Figure title; default names the operator and the counts.
        max_legend: Legend entries shown at most.

    Returns:
        The matplotlib Figure.

    Raises:
        ValueError: if ``demo_set`` is empty, or there is no rail and no ``rail_spec``.
    """
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not isinstance(demo_set, DemoSet) or len(demo_set) == 0:
        raise InvalidParameterError(f"demo_set must be a non-empty DemoSet, got {demo_set!r}")
    if rail is None:
        spec = demo_set.meta.get("rail_spec")
        if spec is None:
            raise InvalidParameterError(
                "pass rail=..., demo_set.meta has no 'rail_spec' to rebuild it from"
            )
        from ringrail.geometry import Rail, RailSpec

        rail = Rail(RailSpec.from_dict(spec))

    s = np.linspace(0.0, float(rail.length), 800)
    centre = np.asarray(rail.point(s))
    origin, basis = rail_plane(centre)
    c2 = _project(centre, origin, basis)
    t2 = np.gradient(c2, axis=0)
    n2 = np.stack([-t2[:, 1], t2[:, 0]], axis=1)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    wire_r = float(getattr(getattr(rail, "spec", None), "wire_radius", 0.0) or 0.0)

    fig, (ax, axc) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.25, 1]})
    mm = 1000.0
    if wire_r > 0:
        band = np.concatenate([c2 + wire_r * n2, (c2 - wire_r * n2)[::-1]])
        ax.fill(band[:, 0] * mm, band[:, 1] * mm, color="0.55", alpha=0.8, lw=0, label="wire")
    else:
        ax.plot(c2[:, 0] * mm, c2[:, 1] * mm, color="0.55", lw=2, label="wire")
    ax.plot(c2[:, 0] * mm, c2[:, 1] * mm, color="0.3", lw=0.6, ls="--")
    colours = plt.get_cmap("tab10")
    for i, demo in enumerate(demo_set):
        p2 = _project(demo.pose, origin, basis) * mm
        colour = colours(i % 10)
        label = f"demo {i} ({'failed' if demo.failed else 'ok'})" if i < max_legend else None
        ax.plot(p2[:, 0], p2[:, 1], color=colour, lw=1.0, label=label)
        axc.plot(demo.t, demo.clearance * mm, color=colour, lw=1.0)
        if demo.failed:
            c = demo.contact
            ax.scatter(
                p2[c, 0],
                p2[c, 1],
                s=9,
                color="red",
                zorder=5,
                label="contact"
                if i == next(j for j, d in enumerate(demo_set) if d.failed)
                else None,
            )
            axc.scatter(demo.t[c], demo.clearance[c] * mm, s=6, color="red", zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("rail plane u (mm)")
    ax.set_ylabel("rail plane v (mm)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("ring-centre paths over the wire")
    axc.axhline(0.0, color="red", ls="--", lw=0.8)
    axc.set_xlabel("time (s)")
    axc.set_ylabel("clearance (mm)")
    axc.set_title("ring-to-wire clearance (<= 0: contact)")
    if title is None:
        op = demo_set.meta.get("operator", {}).get("name", "?")
        title = (
            f"operator {op}: {len(demo_set)} demonstrations, {len(demo_set.failures)} with contact"
        )
    fig.suptitle(title)
    fig.tight_layout()
    if out is not None:
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=130)
    return fig
