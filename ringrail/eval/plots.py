"""Figures of an evaluation (matplotlib, Agg backend, written atomically as PNG).

* :func:`plot_paths` — ring-centre path of every learner over the demonstrations, in plan
  over the height profile (3-D rails lose nothing), with the failure regions (the
  study's Fig. 7);
* :func:`plot_quaternions` and :func:`plot_euler` — orientation over time as quaternion
  components and as roll/pitch/yaw (Figs. 8–11);
* :func:`plot_clearance` — ring-to-wire clearance over time;
* :func:`plot_success_rates` — success rate per learner with Wilson intervals.

Inputs are plain: demonstrations and rollouts are objects or mappings with ``t`` (T,),
``pose`` (T, 7), ``contact`` (T,) and ``clearance`` (T,).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ringrail._atomic import atomic_path

__all__ = [
    "LEARNER_COLOURS",
    "continuous_quaternions",
    "plot_clearance",
    "plot_euler",
    "plot_paths",
    "plot_quaternions",
    "plot_success_rates",
]

LEARNER_COLOURS = {"gmm": "tab:orange", "tlfsd": "tab:blue", "proposed": "tab:green"}
_EXTRA_COLOURS = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _get(obj, name):
    return obj[name] if isinstance(obj, Mapping) else getattr(obj, name)


def _colour(name: str, i: int) -> str:
    return LEARNER_COLOURS.get(name, _EXTRA_COLOURS[i % len(_EXTRA_COLOURS)])


def _save(fig, path) -> Path:
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    finally:  # a failed write must not leave the figure open in pyplot's registry
        _pyplot().close(fig)
    return Path(path)


def _draw_paths(ax, r2, demos2, rollouts2, corridor_halfwidth, legend: bool) -> None:
    """The plan view of the wire, its corridor, the demonstrations and the rollouts."""
    if corridor_halfwidth:
        # Disc-swept band in data units (a thick line's width would be in points).
        from matplotlib.collections import PatchCollection
        from matplotlib.patches import Circle

        step = max(1, len(r2) // 600)
        discs = [Circle(tuple(p), corridor_halfwidth) for p in r2[::step]]
        ax.add_collection(
            PatchCollection(discs, facecolor="#c8ecc8", edgecolor="none", alpha=0.6, zorder=0)
        )
        ax.fill([], [], color="#c8ecc8", label="safe corridor (no contact)")
    ax.plot(r2[:, 0], r2[:, 1], color="0.2", lw=1.0, ls="--", label="wire centreline", zorder=1)
    fail_label = "demo failure steps"
    for i, (p, c) in enumerate(demos2):
        ax.plot(
            p[:, 0],
            p[:, 1],
            color="0.55",
            lw=0.8,
            alpha=0.8,
            label="demonstrations" if i == 0 else None,
            zorder=2,
        )
        if c.any():
            ax.scatter(
                p[c, 0], p[c, 1], s=9, color="tab:red", alpha=0.7, label=fail_label, zorder=3
            )
            fail_label = None
    for i, (name, (p, c)) in enumerate(rollouts2.items()):
        col = _colour(name, i)
        ax.plot(p[:, 0], p[:, 1], color=col, lw=1.8, label=name, zorder=4)
        if c.any():
            ax.scatter(p[c, 0], p[c, 1], marker="x", s=22, color=col, zorder=5)
    ax.scatter(*r2[0], marker="o", color="k", zorder=6, label="wire start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=7)


def plot_paths(
    path,
    rail_points,
    demos: Sequence,
    rollouts: Mapping[str, object],
    corridor_halfwidth: float | None = None,
    title: str | None = None,
    focus=None,
) -> Path:
    """Ring-centre paths with the failure regions, in plan and in height profile.

    Both views are those of :class:`ringrail.geometry.plot.RailViews`: the plan (world
    x-y, left) over the height profile (z against the arc length s of the nearest wire
    point, below it), so a 3-D rail's climbs and dips are shown, not projected away.
    The safe corridor (ring centre within ``corridor_halfwidth`` of the wire's centreline,
    for a ring perpendicular to the wire) is shaded green; outside it the ring touches the
    wire. The demonstrations' contact-labelled steps, the failure regions the learners are
    given, are red; a learner's own contact steps are marked with crosses. The right panel
    zooms the plan on ``focus`` (default: the learners' point of smallest clearance).

    Args:
        path: the PNG to write.
        rail_points: shape (N, 3), the wire's centreline, in order.
        demos: demonstrations (``pose``, ``contact``).
        rollouts: learner name → rollout (``pose``, ``contact``, optionally ``clearance``).
        corridor_halfwidth: metres, e.g. ring inner radius minus wire radius.
        title: figure title.
        focus: shape (3,), world point to zoom on.
    """
    from ringrail.geometry.plot import RailViews

    plt = _pyplot()
    rail = np.asarray(rail_points, dtype=float)
    views = RailViews(rail)

    def both(obj):
        pose, contact = _get(obj, "pose")[:, :3], np.asarray(_get(obj, "contact"), bool)
        return (views.plan(pose), contact), (views.profile(pose), contact)

    demos_v = [both(d) for d in demos]
    rollouts_v = {n: both(r) for n, r in rollouts.items()}
    if focus is None:
        focus = _tightest_point(rollouts)
    fig = plt.figure(figsize=(13, 7.2))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], height_ratios=[3, 1])
    ax, az, ah = (
        fig.add_subplot(grid[0, 0]),
        fig.add_subplot(grid[0, 1]),
        fig.add_subplot(grid[1, :]),
    )
    r2 = views.plan(rail)
    demos2 = [d[0] for d in demos_v]
    rollouts2 = {n: r[0] for n, r in rollouts_v.items()}
    _draw_paths(ax, r2, demos2, rollouts2, corridor_halfwidth, legend=True)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_title("whole rail, plan")
    _draw_profile(ah, views, demos_v, rollouts_v, corridor_halfwidth)
    if focus is not None:
        c2 = views.plan(np.asarray(focus, dtype=float)[None, :])[0]
        half = 4.0 * (corridor_halfwidth or 0.003)
        _draw_paths(az, r2, demos2, rollouts2, corridor_halfwidth, legend=False)
        az.set_aspect("equal", adjustable="box")  # fixed limits: let the box, not the data, adapt
        az.set_xlim(c2[0] - half, c2[0] + half)
        az.set_ylim(c2[1] - half, c2[1] + half)
        az.set_title("zoom on the learners' smallest clearance (plan)")
        az.set_xlabel("X (m)")
        ax.add_patch(
            _pyplot().Rectangle(
                (c2[0] - half, c2[1] - half),
                2 * half,
                2 * half,
                fill=False,
                color="k",
                lw=0.8,
                zorder=7,
            )
        )
    else:
        az.set_visible(False)
    fig.suptitle(title or "Ring-centre paths: plan and height profile (x: learner contact steps)")
    fig.tight_layout()
    return _save(fig, path)


def _draw_profile(ax, views, demos_v, rollouts_v, corridor_halfwidth) -> None:
    """Heights z against the wire's arc length s: the wire, its corridor and the paths."""
    wire = views.profile(views.centreline)
    if corridor_halfwidth:
        ax.fill_between(
            wire[:, 0],
            wire[:, 1] - corridor_halfwidth,
            wire[:, 1] + corridor_halfwidth,
            color="#c8ecc8",
            alpha=0.6,
            lw=0,
        )
    ax.plot(wire[:, 0], wire[:, 1], color="0.2", lw=1.0, ls="--")
    for _, (p, c) in demos_v:
        ax.plot(p[:, 0], p[:, 1], color="0.55", lw=0.8, alpha=0.8)
        if c.any():
            ax.scatter(p[c, 0], p[c, 1], s=9, color="tab:red", alpha=0.7, zorder=3)
    for i, (name, (_, (p, c))) in enumerate(rollouts_v.items()):
        col = _colour(name, i)
        ax.plot(p[:, 0], p[:, 1], color=col, lw=1.5, zorder=4)
        if c.any():
            ax.scatter(p[c, 0], p[c, 1], marker="x", s=22, color=col, zorder=5)
    ax.set_xlim(0.0, views.length)
    ax.set_xlabel("arc length along the wire s (m)")
    ax.set_ylabel("Z (m)")
    ax.set_title("height profile", fontsize=9)
    ax.grid(alpha=0.3)


def _tightest_point(rollouts: Mapping[str, object]):
    best, where = np.inf, None
    for r in rollouts.values():
        try:
            clr = np.asarray(_get(r, "clearance"), dtype=float)
        except (KeyError, AttributeError):
            continue
        if clr.size and clr.min() < best:
            k = int(np.argmin(clr))
            best, where = float(clr[k]), np.asarray(_get(r, "pose"))[k, :3]
    return where


def continuous_quaternions(q, reference=None) -> np.ndarray:
    """Flip quaternion signs so that consecutive samples lie in the same hemisphere.

    Args:
        q: shape (T, 4), qw qx qy qz.
        reference: shape (4,); when given, the first sample is put on its side, so that
            several curves are comparable.

    Returns:
        shape (T, 4), the same rotations, sign-continuous.
    """
    q = np.array(q, dtype=float)
    if reference is not None and q.shape[0] and q[0] @ np.asarray(reference) < 0:
        q[0] *= -1
    for i in range(1, q.shape[0]):
        if q[i] @ q[i - 1] < 0:
            q[i] *= -1
    return q


def _time(obj) -> np.ndarray:
    return np.asarray(_get(obj, "t"), dtype=float)


def _plot_over_time(axes, demos: Sequence, rollouts: Mapping[str, object], series) -> None:
    """Column k of ``series(pose)`` against time on ``axes[k]``: demos grey, rollouts coloured.

    Args:
        axes: one axis per column of the series.
        demos, rollouts: as for :func:`plot_quaternions`.
        series: pose of shape (T, 7) -> shape (T, len(axes)).
    """
    for i, d in enumerate(demos):
        y = series(_get(d, "pose"))
        for k, ax in enumerate(axes):
            label = "demonstrations" if i == 0 and k == 0 else None
            ax.plot(_time(d), y[:, k], color="0.6", lw=0.7, label=label)
    for i, (name, r) in enumerate(rollouts.items()):
        y = series(_get(r, "pose"))
        for k, ax in enumerate(axes):
            label = name if k == 0 else None
            ax.plot(_time(r), y[:, k], color=_colour(name, i), lw=1.5, label=label)


def plot_quaternions(path, demos: Sequence, rollouts: Mapping[str, object]) -> Path:
    """Quaternion components of the ring orientation over time (the study's Fig. 8)."""
    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    ref = _get(demos[0], "pose")[0, 3:] if len(demos) else None
    names = ["qw", "qx", "qy", "qz"]
    _plot_over_time(axes, demos, rollouts, lambda pose: continuous_quaternions(pose[:, 3:], ref))
    for k, ax in enumerate(axes):
        ax.set_ylabel(names[k])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4, loc="best")
    axes[0].set_title("Ring orientation, quaternion components (executed)")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def euler_angles(q) -> np.ndarray:
    """Roll, pitch, yaw of the ring, with the ring's axis as the forward axis (radians).

    The ring's symmetry axis (local z) plays the part of a vehicle's forward axis:
    ``yaw`` is the heading of that axis about world Z, ``pitch`` its inclination (positive
    nose down, the aerospace Z-Y-X convention), ``roll`` the rotation of the ring about
    its own axis. For a ring threaded on a mostly horizontal wire this is far from the
    convention's singularity (axis vertical), unlike world x-y-z angles, whose pitch sits
    near ±90° here and makes roll and yaw jump. Angles are unwrapped over time.

    Args:
        q: shape (T, 4), qw qx qy qz.

    Returns:
        shape (T, 3): roll, pitch, yaw.
    """
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True)
    # Columns (ring z, ring x, ring y): the ring's axis becomes the frame's x axis.
    perm = Rotation.from_matrix(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    yaw_pitch_roll = (rot * perm).as_euler("ZYX")
    return np.unwrap(yaw_pitch_roll[:, ::-1], axis=0)


def plot_euler(path, demos: Sequence, rollouts: Mapping[str, object]) -> Path:
    """Roll, pitch and yaw over time (the study's Figs. 9–11), in degrees."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _plot_over_time(axes, demos, rollouts, lambda pose: np.degrees(euler_angles(pose[:, 3:])))
    for ax, lab in zip(axes, ["roll (deg)", "pitch (deg)", "yaw, about Z (deg)"]):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4, loc="best")
    axes[0].set_title(
        "Ring orientation: roll about the ring's axis, pitch and yaw of the axis (executed)"
    )
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_clearance(path, demos: Sequence, rollouts: Mapping[str, object]) -> Path:
    """Ring-to-wire clearance over time; below zero is contact."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, d in enumerate(demos):
        ax.plot(
            _time(d),
            1e3 * np.asarray(_get(d, "clearance")),
            color="0.6",
            lw=0.7,
            label="demonstrations" if i == 0 else None,
        )
    for i, (name, r) in enumerate(rollouts.items()):
        ax.plot(
            _time(r),
            1e3 * np.asarray(_get(r, "clearance")),
            color=_colour(name, i),
            lw=1.5,
            label=name,
        )
    ax.axhline(0.0, color="tab:red", lw=1.0, ls="--", label="contact")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("clearance (mm)")
    ax.set_title("Ring-to-wire clearance")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=3, loc="best")
    return _save(fig, path)


def plot_success_rates(path, summary: Mapping[str, Mapping], title: str | None = None) -> Path:
    """Bar chart of success rates with their 95 % Wilson intervals."""
    plt = _pyplot()
    names = list(summary)
    rates = np.array([summary[n]["success_rate"]["rate"] for n in names])
    lo = np.array([summary[n]["success_rate"]["ci_low"] for n in names])
    hi = np.array([summary[n]["success_rate"]["ci_high"] for n in names])
    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 3.5))
    ax.bar(
        names,
        rates,
        color=[_colour(n, i) for i, n in enumerate(names)],
        yerr=np.clip(np.vstack([rates - lo, hi - rates]), 0.0, None),
        capsize=6,
    )
    n = summary[names[0]]["success_rate"]["n"] if names else 0
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(title or f"Success rate over {n} seeds (95 % Wilson CI)")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def save_all(
    out_dir: str | os.PathLike,
    rail_points,
    demos,
    rollouts,
    summary,
    corridor_halfwidth: float | None = None,
    prefix: str = "",
) -> list[str]:
    """Write every figure into ``out_dir``; returns their file names."""
    out = Path(out_dir)
    files = {
        f"{prefix}paths.png": lambda p: plot_paths(
            p, rail_points, demos, rollouts, corridor_halfwidth
        ),
        f"{prefix}quaternion.png": lambda p: plot_quaternions(p, demos, rollouts),
        f"{prefix}rpy.png": lambda p: plot_euler(p, demos, rollouts),
        f"{prefix}clearance.png": lambda p: plot_clearance(p, demos, rollouts),
        f"{prefix}success_rate.png": lambda p: plot_success_rates(p, summary),
    }
    for name, fn in files.items():
        fn(out / name)
    return list(files)
