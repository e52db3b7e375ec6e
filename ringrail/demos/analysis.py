"""Where along the rail do demonstrations touch the wire?

Used to check (and report) that failures arise where the task is hard — tight bends and
narrow passages — rather than uniformly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ringrail.demos.data import DemoSet
from ringrail.errors import InvalidParameterError

__all__ = ["hard_mask", "contact_localisation"]

# Sampling of the task segment, metres.
_STEP = 5e-4


def hard_mask(
    rail: Any,
    curvature: float = 60.0,
    clearance_fraction: float = 0.85,
) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths of the task segment and whether each is a hard place.

    A place is hard if the wire bends tighter than ``curvature`` (1/m; 60/m is a radius
    of 16.7 mm, under 3x the ring's outer radius) or a perfectly centred, threaded ring
    there keeps less than ``clearance_fraction`` of the nominal clearance
    (``ring_inner_radius - wire_radius``): a narrow passage where another part of the
    wire comes close, or a bend so tight that the wire cuts across the ring's hole.

    Args:
        rail: A ``ringrail.geometry.Rail``.
        curvature: Curvature threshold, 1/m.
        clearance_fraction: Threshold on centred clearance / nominal clearance.

    Returns:
        ``(s, hard)``: arc lengths (N,) in metres and a bool mask (N,).
    """
    if not (np.isfinite(curvature) and curvature > 0):
        raise InvalidParameterError(f"curvature must be a positive number (1/m), got {curvature!r}")
    if not (0 < clearance_fraction <= 1):
        raise InvalidParameterError(
            f"clearance_fraction must be in (0, 1], got {clearance_fraction!r}"
        )
    s = np.arange(rail.s_start, rail.s_end, _STEP)
    nominal = rail.spec.ring_inner_radius - rail.spec.wire_radius
    centred = np.asarray(rail.clearance(rail.threaded_pose(s)))
    hard = (np.asarray(rail.curvature(s)) > curvature) | (centred < clearance_fraction * nominal)
    return s, hard


def contact_localisation(demo_set: DemoSet, rail: Any, **thresholds: float) -> dict[str, float]:
    """Contact rates in the hard and the easy parts of the rail.

    Each recorded step is placed at the arc length of the ring centre's closest
    centreline point and classified with :func:`hard_mask`.

    Args:
        demo_set: Demonstrations recorded on ``rail``.
        rail: The rail.
        **thresholds: ``curvature`` and/or ``clearance_fraction`` for :func:`hard_mask`.

    Returns:
        dict with ``hard_fraction`` (of the task segment's length), ``hard_steps`` and
        ``easy_steps`` (step counts), ``contact_rate_hard`` and ``contact_rate_easy``
        (fraction of steps in contact), ``share_in_hard`` (fraction of all contact
        steps that are in hard places; NaN if there is no contact), ``n_onsets`` (number
        of contact segments), ``onset_share_in_hard`` (fraction of segments that begin in
        a hard place; NaN if none) and ``ratio``
        (contact_rate_hard / contact_rate_easy; inf if no easy contact, NaN if none).
    """
    s_grid, hard = hard_mask(rail, **thresholds)
    if len(demo_set) == 0:
        raise InvalidParameterError("demo_set must hold at least one demonstration")
    pos = np.concatenate([d.pose[:, :3] for d in demo_set])
    contact = np.concatenate([d.contact for d in demo_set])
    s, _ = rail.closest(pos)
    idx = np.clip(np.round((np.asarray(s) - s_grid[0]) / _STEP).astype(int), 0, len(s_grid) - 1)
    h = hard[idx]
    # Contact onsets: the first step of every contact segment, i.e. where failures arise
    # (a ring may then drag along the wire past the hard place before it is freed).
    onset = np.concatenate(
        [d.contact & ~np.concatenate([[False], d.contact[:-1]]) for d in demo_set]
    )
    n_onsets = int(onset.sum())
    n_hard, n_easy = int(h.sum()), int((~h).sum())
    rate_h = float(contact[h].mean()) if n_hard else float("nan")
    rate_e = float(contact[~h].mean()) if n_easy else float("nan")
    total = int(contact.sum())
    if total == 0:
        ratio = float("nan")
    elif rate_e == 0:
        ratio = float("inf")
    else:
        ratio = rate_h / rate_e
    return {
        "hard_fraction": float(hard.mean()),
        "hard_steps": n_hard,
        "easy_steps": n_easy,
        "contact_rate_hard": rate_h,
        "contact_rate_easy": rate_e,
        "share_in_hard": float(contact[h].sum() / total) if total else float("nan"),
        "n_onsets": n_onsets,
        "onset_share_in_hard": float(onset[h].sum() / n_onsets) if n_onsets else float("nan"),
        "ratio": ratio,
    }
