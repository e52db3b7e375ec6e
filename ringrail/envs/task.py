"""The ring-and-rail task: the task half of RingRail (dm_control's Task).

:class:`RingRailTask` turns the ring's pose into what the task is about: where along the
wire the ring is (arc length, progress), how far it is from touching (clearance),
whether the wire still passes through it (threaded), the reward and the end of an
episode. It knows nothing of MuJoCo (see :mod:`ringrail.envs.arm`).

Threading is topological: the wire (its centreline, continued down the two end posts
into the base plate) must cross the disc bounded by the ring's core circle. A ring that
has left the wire — over a post, or pushed through it — is *derailed*: the episode ends
as a failure, so that leaving the wire can never pass for reaching its end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ringrail.geometry import Rail

# The episode ends when the ring's closest centreline point is this close to the end of
# the task segment, metres (a tracked trajectory ending exactly there reaches it).
GOAL_TOLERANCE = 5e-4
# Spacing of the wire polyline used by the threading test, metres.
THREAD_SPACING = 5e-4


@dataclass(slots=True)
class Measurement:
    """The ring relative to the wire at one instant.

    Attributes:
        s: arc length of the closest centreline point, metres.
        progress: fraction of the task segment passed, in [0, 1].
        clearance: ring-to-wire surface distance, metres (<= 0 in contact).
        threaded: the wire passes through the ring's disc.
        index: the rail's dense-sample index of the closest point (a search hint).
    """

    s: float
    progress: float
    clearance: float
    threaded: bool
    index: int


class RingRailTask:
    """Progress, clearance, threading, reward and termination on one rail.

    Args:
        rail: the wire.
        progress_scale: reward per unit of progress (a whole run earns this much).
        contact_penalty: reward subtracted per step with any contact.
        derail_penalty: reward subtracted on the step the ring leaves the wire.
    """

    def __init__(
        self,
        rail: Rail,
        progress_scale: float = 100.0,
        contact_penalty: float = 1.0,
        derail_penalty: float = 100.0,
    ) -> None:
        self.rail = rail
        self.progress_scale = float(progress_scale)
        self.contact_penalty = float(contact_penalty)
        self.derail_penalty = float(derail_penalty)
        self._span = rail.s_end - rail.s_start
        self._goal_s = rail.s_end - GOAL_TOLERANCE
        self._disc_radius = rail.ring_core_radius
        # Crossings this far inside the disc need no second look (a chord of the wire vs
        # the wire itself differs by < 0.02 mm on the tightest bends).
        self._fast_radius2 = (0.9 * rail.ring_core_radius) ** 2
        self._wire, self._wire_start, self._wire_ds = _wire_polyline(rail)
        self._wire_list = self._wire.tolist()  # for the scalar fast path
        # A crossing of a threaded ring's disc is within 2 core radii of the closest
        # point in space, so within ~pi core radii along the wire on any bend the ring
        # can pass; the window looks a little further.
        self._window = int(math.ceil((3.5 * rail.ring_core_radius + 1e-3) / THREAD_SPACING))

    def measure(self, centre: np.ndarray, axis: np.ndarray, hint: int | None = None) -> Measurement:
        """Measure a ring pose.

        Args:
            centre: ring centre, shape (3,).
            axis: ring axis (unit), shape (3,).
            hint: ``index`` of the previous measurement (None: search the whole rail).
        """
        rail = self.rail
        s, _, index, clearance = rail.measure_one(centre, axis, hint)
        progress = (s - rail.s_start) / self._span
        progress = 0.0 if progress < 0.0 else (1.0 if progress > 1.0 else progress)
        return Measurement(s, progress, clearance, self.threaded(centre, axis, s), index)

    def threaded(self, centre: np.ndarray, axis: np.ndarray, s: float) -> bool:
        """Whether the wire near arc length ``s`` passes through the ring's disc.

        Args:
            centre: ring centre, shape (3,).
            axis: ring axis (unit), shape (3,).
            s: arc length of the wire point closest to the centre, metres.
        """
        j = self._wire_start + int(round(s / self._wire_ds))
        # Fast path in scalar Python: the wire's 1 mm chord around the closest point
        # crosses the ring's plane well inside the disc (nearly every step of a threaded
        # ring). Otherwise the whole window decides.
        wire = self._wire
        if 0 < j < len(wire) - 1:
            cx, cy, cz = centre.tolist()
            nx, ny, nz = axis.tolist()
            ax, ay, az = self._wire_list[j - 1]
            bx, by, bz = self._wire_list[j + 1]
            ha = (ax - cx) * nx + (ay - cy) * ny + (az - cz) * nz
            hb = (bx - cx) * nx + (by - cy) * ny + (bz - cz) * nz
            if (ha <= 0.0) != (hb <= 0.0):
                f = ha / (ha - hb)
                px, py, pz = (
                    ax - cx + f * (bx - ax),
                    ay - cy + f * (by - ay),
                    az - cz + f * (bz - az),
                )
                if px * px + py * py + pz * pz < self._fast_radius2:
                    return True
        w = wire[max(j - self._window, 0) : j + self._window + 1] - centre
        h = w @ axis
        cross = np.flatnonzero((h[:-1] <= 0.0) != (h[1:] <= 0.0))  # sign changes
        if not len(cross):
            return False
        h0, h1 = h[cross], h[cross + 1]
        p = w[cross] + (h0 / (h0 - h1))[:, None] * (w[cross + 1] - w[cross])  # on the plane
        return bool((np.einsum("ij,ij->i", p, p) < self._disc_radius**2).any())

    def traversal_time(self, speed: float, bend_slowdown: float) -> float:
        """Seconds to pass the task segment at ``speed`` (m/s), slowed in bends to
        ``speed / (1 + bend_slowdown * curvature)`` (``bend_slowdown`` in metres), plus one
        second to settle."""
        rail = self.rail
        s = np.linspace(rail.s_start, rail.s_end, max(2, int(self._span / 1e-3) + 1))
        pace = (1.0 + bend_slowdown * np.asarray(rail.curvature(s))) / speed
        return float(np.sum(0.5 * (pace[1:] + pace[:-1]) * np.diff(s))) + 1.0

    def reward(self, progress_before: float, m: Measurement, contact: bool) -> float:
        """Progress gain times ``progress_scale``, minus the contact and derail penalties.

        A derailed ring earns no progress on the step it leaves the wire.
        """
        r = -self.contact_penalty * float(contact)
        if m.threaded:
            return r + self.progress_scale * (m.progress - progress_before)
        return r - self.derail_penalty

    def terminated(self, m: Measurement) -> bool:
        """The ring reached the end of the task segment threaded, or left the wire."""
        return not m.threaded or m.s >= self._goal_s

    def __getstate__(self) -> dict:
        # A Rail holds closures and search trees: pickle its spec and rebuild it.
        state = self.__dict__.copy()
        state["rail"] = self.rail.spec
        return state

    def __setstate__(self, state: dict) -> None:
        state["rail"] = Rail(state["rail"])
        self.__dict__.update(state)


def _wire_polyline(rail: Rail) -> tuple[np.ndarray, int, float]:
    """The wire as one polyline: first post bottom-up, centreline, last post top-down.

    Returns:
        ``(points, start, ds)``: shape (N, 3) every ~``THREAD_SPACING`` metres, the index
        of the centreline's first point and the centreline's spacing ds (arc length s is
        at index ``start + s / ds``).
    """
    n = max(1, int(round(rail.length / THREAD_SPACING)))
    line = rail.point(np.linspace(0.0, rail.length, n + 1))
    first, last = rail.post_points
    posts = []
    for top in (first, last):
        z = np.arange(top[2], -THREAD_SPACING, -THREAD_SPACING)[1:]  # below the top, to z <= 0
        posts.append(np.column_stack([np.full_like(z, top[0]), np.full_like(z, top[1]), z]))
    return np.vstack([posts[0][::-1], line, posts[1]]), len(posts[0]), rail.length / n
