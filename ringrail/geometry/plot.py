"""Pictures of rails and of paths along them: the plan over the developed height profile.

A 3-D wire, and any path that follows it, is drawn as two views that together show all
of it: the plan (world x, y as seen from above, like the trainer's overhead camera) and
the height profile z(s) developed along the wire's arc length s. :class:`RailViews` maps
points into both views; every path figure of the package (the rails' contact sheets, the
demonstrations' and the evaluation's path figures) draws with it, so none loses the
height of a spatial rail (a projection on the rail's best-fit plane would). In
:func:`draw_rail` the plan is coloured by height, narrow passages (where a centred ring
has less than its nominal clearance) are drawn red and the tightest bend is marked.
matplotlib is imported on first use (Agg unless pyplot is already loaded).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from ringrail._validation import check_array
from ringrail.geometry.rail import Rail

MM = 1000.0
# Spacing (metres) of the centreline samples a path's arc length is read from.
_VIEW_STEP = 2e-4


class RailViews:
    """Plan and developed-profile coordinates of points along one wire.

    ``plan(p)`` is the world (x, y) of each point; ``profile(p)`` is (s, z): the arc
    length of the centreline point nearest to it and its own height. A path along the
    wire is thus drawn at its true height over the wire's height profile z(s), whatever
    the wire's shape. The nearest point is searched over the whole centreline; for a
    threaded ring it is on the ring's own stretch of wire wherever two stretches pass
    more than twice its clearance apart (6 mm for the default sizes; the families'
    narrowest necks are 8.2 mm), since its centre is at most its clearance from that
    stretch.

    Args:
        rail: a :class:`~ringrail.geometry.Rail`, or its centreline as points in order,
            shape (N, 3), metres.
    """

    def __init__(self, rail: Rail | np.ndarray) -> None:
        from scipy.spatial import cKDTree

        if isinstance(rail, Rail):
            s = np.append(np.arange(0.0, rail.length, _VIEW_STEP), rail.length)
            centre = rail.point(s)
        else:
            pts = check_array(rail, "rail", ndim=2, shape=(None, 3), min_rows=2)
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
            s = np.append(np.arange(0.0, arc[-1], _VIEW_STEP), arc[-1])
            centre = np.column_stack([np.interp(s, arc, pts[:, k]) for k in range(3)])
        self.s = s  # shape (n,), arc length of each centreline sample
        self.centreline = centre  # shape (n, 3)
        self._tree = cKDTree(centre)

    @property
    def length(self) -> float:
        """The centreline's arc length, metres."""
        return float(self.s[-1])

    @staticmethod
    def plan(points: np.ndarray) -> np.ndarray:
        """World (x, y) of points shape (M, >= 3) (poses too): shape (M, 2), metres."""
        return np.asarray(points, dtype=float)[..., :2]

    def profile(self, points: np.ndarray) -> np.ndarray:
        """(s, z) of points shape (M, >= 3) (poses too): shape (M, 2), metres."""
        p = np.asarray(points, dtype=float)[..., :3]
        _, idx = self._tree.query(p.reshape(-1, 3))
        return np.column_stack([self.s[idx], p.reshape(-1, 3)[:, 2]]).reshape(*p.shape[:-1], 2)


def _pyplot():
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_rail(ax_plan: Any, ax_profile: Any, rail: Rail, title: str | None = None) -> Any:
    """Draw one rail on a plan axes and a profile axes.

    Args:
        ax_plan: matplotlib Axes for the plan view (x, y in mm, coloured by z).
        ax_profile: matplotlib Axes for the height profile (z in mm against s in mm).
        rail: the rail.
        title: the plan's title (default: the rail's name).

    Returns:
        The LineCollection of the plan (its colour scale is the height, mm).
    """
    from matplotlib.collections import LineCollection

    s = np.linspace(0.0, rail.length, 600)
    p = rail.point(s) * MM
    seg = np.stack([p[:-1, :2], p[1:, :2]], axis=1)
    lc = LineCollection(list(seg), cmap="viridis", linewidths=2.2)
    lc.set_array(0.5 * (p[:-1, 2] + p[1:, 2]))
    ax_plan.add_collection(lc)
    for passage in rail.narrow_passages():
        sp = np.linspace(*passage, 30)
        q = rail.point(sp) * MM
        ax_plan.plot(q[:, 0], q[:, 1], color="red", lw=3.0, solid_capstyle="round")
        ax_profile.plot(sp * MM, q[:, 2], color="red", lw=3.0)
    summary = rail.summary
    b = rail.point(summary["min_bend_radius_s"]) * MM
    ax_plan.plot(b[0], b[1], marker="o", mfc="none", mec="black", ms=9, mew=1.2)
    ends = rail.post_points * MM
    ax_plan.plot(ends[:, 0], ends[:, 1], ls="none", marker="s", color="0.3", ms=4)
    ax_plan.annotate("start", ends[0, :2], xytext=(4, 4), textcoords="offset points", fontsize=7)
    ax_plan.set_aspect("equal")
    ax_plan.autoscale_view()
    ax_plan.set_title(title or rail.spec.name, fontsize=9)
    ax_plan.tick_params(labelsize=7)
    ax_profile.plot(s * MM, p[:, 2], color="0.25", lw=1.2)
    ax_profile.axvspan(0, rail.s_start * MM, color="0.9")
    ax_profile.axvspan(rail.s_end * MM, rail.length * MM, color="0.9")
    ax_profile.set_xlim(0, rail.length * MM)
    lo, hi = p[:, 2].min(), p[:, 2].max()
    pad = max(2.0, 0.1 * (hi - lo))
    ax_profile.set_ylim(lo - pad, hi + pad)
    ax_profile.set_xlabel("s (mm)", fontsize=7)
    ax_profile.set_ylabel("z (mm)", fontsize=7)
    ax_profile.tick_params(labelsize=6)
    return lc


def contact_sheet(rails: Sequence[Rail], captions: Sequence[str] | None = None, columns: int = 4):
    """A figure with one plan + profile panel per rail.

    Args:
        rails: the rails, drawn in order, row by row.
        captions: one title per rail (default: names).
        columns: panels per row.

    Returns:
        The matplotlib Figure.
    """
    plt = _pyplot()
    n = len(rails)
    cols = max(1, min(columns, n))
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(3.6 * cols, 4.2 * rows), layout="constrained")
    grid = fig.add_gridspec(2 * rows, cols, height_ratios=[4, 1] * rows)
    for k, rail in enumerate(rails):
        r, c = divmod(k, cols)
        ax = fig.add_subplot(grid[2 * r, c])
        axp = fig.add_subplot(grid[2 * r + 1, c])
        lc = draw_rail(ax, axp, rail, captions[k] if captions else None)
        cb = fig.colorbar(lc, ax=ax, shrink=0.7, pad=0.01)
        cb.ax.tick_params(labelsize=6)
        cb.set_label("z (mm)", fontsize=7)
    fig.suptitle(
        "plan coloured by height (red: narrow passage, circle: tightest bend) "
        "over the height profile z(s)",
        fontsize=9,
    )
    return fig
