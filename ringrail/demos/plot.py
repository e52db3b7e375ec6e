"""Figures of a DemoSet: paths over the wire in plan and height profile, clearance over time.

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

__all__ = ["plot_demos"]


def plot_demos(
    demo_set: DemoSet,
    rail: Any = None,
    *,
    out: str | os.PathLike | None = None,
    title: str | None = None,
    max_legend: int = 10,
):
    """Draw every demonstration over the wire, in 3-D, and its clearance.

    Left: ring-centre paths in the two views of :class:`ringrail.geometry.plot.RailViews`
    (the plan, world x-y, with the wire at its true width, over the height profile
    z against the wire's arc length s), contact steps as red dots. Right: clearance (mm)
    against time, contact steps in red, the contact threshold (0) dashed.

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

    from ringrail.geometry.plot import RailViews

    s = np.linspace(0.0, float(rail.length), 800)
    centre = np.asarray(rail.point(s))
    views = RailViews(centre)
    c2 = views.plan(centre)
    t2 = np.gradient(c2, axis=0)
    n2 = np.stack([-t2[:, 1], t2[:, 0]], axis=1)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    wire_r = float(getattr(getattr(rail, "spec", None), "wire_radius", 0.0) or 0.0)

    fig = plt.figure(figsize=(13, 6.4))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1], height_ratios=[3, 1])
    ax = fig.add_subplot(grid[0, 0])
    axc = fig.add_subplot(grid[:, 1])
    axz = fig.add_subplot(grid[1, 0])
    mm = 1000.0
    if wire_r > 0:
        band = np.concatenate([c2 + wire_r * n2, (c2 - wire_r * n2)[::-1]])
        ax.fill(band[:, 0] * mm, band[:, 1] * mm, color="0.55", alpha=0.8, lw=0, label="wire")
    else:
        ax.plot(c2[:, 0] * mm, c2[:, 1] * mm, color="0.55", lw=2, label="wire")
    ax.plot(c2[:, 0] * mm, c2[:, 1] * mm, color="0.3", lw=0.6, ls="--")
    wire_z = views.profile(centre) * mm
    axz.plot(wire_z[:, 0], wire_z[:, 1], color="0.3", lw=0.8, ls="--", label="wire")
    colours = plt.get_cmap("tab10")
    first_failed = next((j for j, d in enumerate(demo_set) if d.failed), None)
    for i, demo in enumerate(demo_set):
        p2 = views.plan(demo.pose) * mm
        pz = views.profile(demo.pose) * mm
        colour = colours(i % 10)
        label = f"demo {i} ({'failed' if demo.failed else 'ok'})" if i < max_legend else None
        ax.plot(p2[:, 0], p2[:, 1], color=colour, lw=1.0, label=label)
        axz.plot(pz[:, 0], pz[:, 1], color=colour, lw=0.8)
        axc.plot(demo.t, demo.clearance * mm, color=colour, lw=1.0)
        if demo.failed:
            c = demo.contact
            label = "contact" if i == first_failed else None
            ax.scatter(p2[c, 0], p2[c, 1], s=9, color="red", zorder=5, label=label)
            axz.scatter(pz[c, 0], pz[c, 1], s=6, color="red", zorder=5)
            axc.scatter(demo.t[c], demo.clearance[c] * mm, s=6, color="red", zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("ring-centre paths over the wire: plan")
    axz.set_xlabel("arc length along the wire s (mm)")
    axz.set_ylabel("z (mm)")
    axz.set_title("height profile", fontsize=9)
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
