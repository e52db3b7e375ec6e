"""Rail: the wire of a RailSpec built, measured and checked for feasibility.

``Rail(spec)`` interpolates the control points, samples the centreline densely, answers
closest-point and clearance queries, and refuses an infeasible rail with
:class:`ringrail.errors.SceneError`: too short, too steep, a bend tighter than the ring,
the wire coming back close to itself, or a centred ring with too little clearance
anywhere on the task segment. Its measurements are in :attr:`Rail.summary`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar
from scipy.spatial import cKDTree

from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry.rotations import mat_to_quat, quat_to_mat
from ringrail.geometry.spec import RailSpec

# Spacing of the dense centreline samples used for arc length, closest points and
# clearance, metres. The error of a sampled minimum distance is at most spacing^2 / (8 d),
# d the distance from the wire's centreline to the ring's core circle (>= 2 mm when they
# touch with the default sizes): 0.2 mm keeps the clearance within ~2.5 um of exact.
SAMPLE_SPACING = 2e-4
# World "up": the threaded ring's local x axis is up projected off the tangent (towards
# the PSM's jaws, which hold the ring at the top of its rim).
UP = np.array([0.0, 0.0, 1.0])
# Steepest allowed wire slope |t_z| (sin of the climb angle, 0.7 ~ 44 deg): the up vector
# must stay well defined off the tangent and the wrist (+-80 deg) must absorb the tilt.
MAX_SLOPE = 0.7
# A perfectly centred ring must keep at least this fraction of its nominal clearance
# (ring_inner_radius - wire_radius), and at least MIN_THREADED_CLEARANCE, everywhere on
# the task segment; otherwise the rail is impossible.
MIN_THREADED_CLEARANCE_FRACTION = 0.25
MIN_THREADED_CLEARANCE = 5e-4


class Rail:
    """The wire of a :class:`~ringrail.geometry.RailSpec`, as queryable geometry.

    Arc length ``s`` runs from 0 at the first control point to :attr:`length` at the
    last. The task segment is ``[s_start, s_end]`` (``lead_length`` in from each end
    post); :meth:`progress` measures the fraction of it passed.

    Feasibility is checked exactly, not on a coarse grid: the smallest bend radius (the
    refined maximum of the spline's curvature) must be at least the wire's radius; the
    wire's self-distance is the closest approach of non-neighbouring stretches (segment
    to segment on the 0.2 mm polyline, error < 1 um); the centred ring's clearance is
    evaluated every 0.2 mm and refined at its minimum.

    Args:
        spec: the rail description.

    Raises:
        ringrail.errors.InvalidParameterError: ``spec`` is not a RailSpec.
        ringrail.errors.SceneError: the rail is infeasible (the message says why and where).
    """

    def __init__(self, spec: RailSpec) -> None:
        if not isinstance(spec, RailSpec):
            raise InvalidParameterError(
                f"spec must be a RailSpec, got {type(spec).__name__}: {spec!r}"
            )
        self.spec = spec
        pts = np.asarray(spec.control_points, dtype=float)
        chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        u = np.concatenate([[0.0], np.cumsum(chord)])
        self._spline = CubicSpline(u, pts, bc_type="natural")
        self._dspline = self._spline.derivative(1)
        self._ddspline = self._spline.derivative(2)
        self._dddspline = self._spline.derivative(3)
        n = max(200, int(np.ceil(u[-1] / (0.5 * SAMPLE_SPACING))))
        ud = np.union1d(np.linspace(0.0, u[-1], n), u)
        xd = self._spline(ud)
        seg = np.linalg.norm(np.diff(xd, axis=0), axis=1)
        sd = np.concatenate([[0.0], np.cumsum(seg)])
        self._ud, self._sd = ud, sd
        # Resample at uniform arc length so that sample index * spacing ~ s.
        self.length = float(sd[-1])
        m = max(200, int(np.ceil(self.length / SAMPLE_SPACING)) + 1)
        self._s = np.linspace(0.0, self.length, m)
        self._x = self._spline(self._u_of_s(self._s))
        self._dense_tangent = self.tangent(self._s)
        self._tree = cKDTree(self._x)
        # Clearance also sees the two vertical end posts that carry the wire down into
        # the base plate (z = 0): the MuJoCo collision wire includes them.
        posts = []
        for end in (self._x[0], self._x[-1]):
            z = np.arange(end[2], 0.0, -SAMPLE_SPACING)
            posts.append(np.column_stack([np.full_like(z, end[0]), np.full_like(z, end[1]), z]))
        self._wire_samples = np.concatenate([self._x, *posts])
        self._wire_tree = cKDTree(self._wire_samples)
        lead = spec.lead_length
        self.s_start = float(min(lead, 0.5 * self.length))
        self.s_end = float(max(self.length - lead, self.s_start))
        self.wire_radius = spec.wire_radius
        self.ring_core_radius = spec.ring_core_radius
        self.ring_tube_radius = spec.ring_tube_radius
        self.post_points = np.stack([self._x[0], self._x[-1]])  # (2, 3) tops of the posts
        # Per-step search tables, built on first use (~50 ms).
        self._local: list[np.ndarray | None] | None = None
        self._summary = self._check_feasible()

    @property
    def summary(self) -> dict:
        """What the feasibility check measured (a copy).

        Keys: ``length`` (m), ``min_bend_radius`` (m) and ``min_bend_radius_s``,
        ``narrowest_gap`` (m, centreline distance of non-neighbouring stretches; inf if
        none within 12 mm) and ``narrowest_gap_s`` (the two arc lengths),
        ``min_threaded_clearance`` (m, a centred ring) and ``min_threaded_clearance_s``,
        ``max_slope`` (|t_z|), ``max_tilt_deg``, ``total_twist_deg`` (see
        :meth:`total_twist`), ``height_range`` (m).
        """
        return dict(self._summary)

    # ----------------------------------------------------------------- dense samples
    @property
    def dense_s(self) -> np.ndarray:
        """Arc lengths of the dense centreline samples, shape (M,), uniform ~0.2 mm (read-only)."""
        return _read_only(self._s)

    @property
    def dense_points(self) -> np.ndarray:
        """Dense centreline samples at :attr:`dense_s`, shape (M, 3), world frame (read-only)."""
        return _read_only(self._x)

    @property
    def dense_tangents(self) -> np.ndarray:
        """Unit tangents at :attr:`dense_s`, shape (M, 3) (read-only)."""
        return _read_only(self._dense_tangent)

    # ----------------------------------------------------------------- feasibility
    def _check_feasible(self) -> dict:
        """Measure the rail and raise SceneError if it cannot be done; returns the summary."""
        spec = self.spec
        lead = spec.lead_length
        if self.length < 2 * lead + 0.02:
            raise SceneError(
                f"rail {spec.name!r}: the wire is {self.length:.4f} m long, shorter than "
                f"2 * lead_length + 20 mm ({2 * lead + 0.02:.4f} m)"
            )
        slope = float(np.max(np.abs(self._dense_tangent[:, 2])))
        if slope > MAX_SLOPE:
            i = int(np.argmax(np.abs(self._dense_tangent[:, 2])))
            raise SceneError(
                f"rail {spec.name!r}: wire slope |t_z| = {slope:.3f} > {MAX_SLOPE} at "
                f"s = {self._s[i]:.4f} m (too steep)"
            )
        r_min, s_r = self.min_bend_radius()
        if r_min < spec.wire_radius:
            # A tube bent tighter than its own radius folds into itself on the inside.
            raise SceneError(
                f"rail {spec.name!r}: a bend of radius {r_min * 1e3:.3f} mm at s = {s_r:.4f} m is "
                f"tighter than the wire's own radius ({spec.wire_radius * 1e3:.3f} mm)"
            )
        gap, s_a, s_b = self.self_distance()
        need_gap = 2 * spec.wire_radius + 2 * spec.ring_tube_radius + 2 * MIN_THREADED_CLEARANCE
        if gap < need_gap:
            raise SceneError(
                f"rail {spec.name!r}: the wire comes back within {gap * 1e3:.3f} mm of itself "
                f"(s = {s_a:.4f} m and s = {s_b:.4f} m; centreline gap must be >= "
                f"{need_gap * 1e3:.3f} mm for the ring's tube to pass between)"
            )
        clear, s_c = self.min_threaded_clearance()
        need = max(MIN_THREADED_CLEARANCE_FRACTION * spec.nominal_clearance, MIN_THREADED_CLEARANCE)
        if clear < need:
            raise SceneError(
                f"rail {spec.name!r} is impossible: a centred ring at s = {s_c:.4f} m has only "
                f"{clear * 1e3:.3f} mm clearance (< {need * 1e3:.3f} mm); another part of the wire "
                "or an end post is in the way"
            )
        return {
            "length": self.length,
            "min_bend_radius": r_min,
            "min_bend_radius_s": s_r,
            "narrowest_gap": gap,
            "narrowest_gap_s": (s_a, s_b),
            "min_threaded_clearance": clear,
            "min_threaded_clearance_s": s_c,
            "max_slope": slope,
            "max_tilt_deg": float(np.degrees(np.arcsin(min(slope, 1.0)))),
            "total_twist_deg": self.total_twist(),
            "height_range": float(np.ptp(self._x[:, 2])),
        }

    def min_bend_radius(self) -> tuple[float, float]:
        """Smallest radius of curvature of the whole wire and where it is.

        The curvature is evaluated at every dense spline sample and knot, then the largest
        few local maxima are refined by a bounded 1-D search, so a hairpin narrower than
        the sampling is still found.

        Returns:
            ``(radius, s)``: metres and the arc length at which it occurs.
        """
        ud = self._ud
        k = self._curvature_u(ud)
        peaks = np.flatnonzero((k >= np.roll(k, 1)) & (k >= np.roll(k, -1)))
        peaks = (
            peaks[np.argsort(k[peaks])[::-1][:5]] if len(peaks) else np.array([int(np.argmax(k))])
        )
        best_k, best_u = float(k.max()), float(ud[int(np.argmax(k))])
        for i in peaks:
            lo, hi = ud[max(i - 1, 0)], ud[min(i + 1, len(ud) - 1)]
            if hi <= lo:
                continue
            res = minimize_scalar(
                lambda v: -self._curvature_u(np.array([v]))[0],
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-9},
            )
            if -res.fun > best_k:
                best_k, best_u = float(-res.fun), float(res.x)
        s = float(np.interp(best_u, ud, self._sd))
        return 1.0 / max(best_k, 1e-12), s

    def self_distance(self) -> tuple[float, float, float]:
        """Closest approach of two non-neighbouring stretches of the wire (posts included).

        Two points count as neighbours when the arc between them is shorter than
        ``pi / 2`` times their distance: for a wire whose bends are no tighter than half
        that distance, Schur's comparison theorem says a shorter arc cannot come back
        closer, so every pair beyond it is the wire returning (a narrow passage, a
        crossing, a hairpin). Pairs on both sides of a post's top within the lead (a
        kink, outside the task) are not counted. Distances are segment to segment on the
        0.2 mm polyline.

        Returns:
            ``(gap, s_a, s_b)``: the centreline distance (m; ``inf`` if no stretch comes
            within 12 mm) and the two arc lengths (m; posts have s < 0 or s > length).
        """
        pts, s = self._wire_polyline()
        reach = 0.012
        pairs = cKDTree(pts).query_pairs(reach + SAMPLE_SPACING, output_type="ndarray")
        if len(pairs) == 0:
            return float("inf"), float("nan"), float("nan")
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(pts[i] - pts[j], axis=1)
        far = np.abs(s[i] - s[j]) > 0.5 * np.pi * d + 2 * SAMPLE_SPACING
        # The corner where the wire meets a post is a kink, where the comparison does not
        # hold; pairs on either side of it within the lead are not a return of the wire
        # (the ring's clearance to the post is checked on the task segment).
        far &= ~(
            ((s[i] <= self.s_start) & (s[j] <= self.s_start))
            | ((s[i] >= self.s_end) & (s[j] >= self.s_end))
        )
        if not far.any():
            return float("inf"), float("nan"), float("nan")
        i, j = i[far], j[far]
        n = len(pts)
        best = (float("inf"), 0.0, 0.0)
        for a0 in (np.maximum(i - 1, 0), np.minimum(i, n - 2)):
            for b0 in (np.maximum(j - 1, 0), np.minimum(j, n - 2)):
                ok = (np.abs(s[a0 + 1] - s[a0]) < 2 * SAMPLE_SPACING) & (
                    np.abs(s[b0 + 1] - s[b0]) < 2 * SAMPLE_SPACING
                )
                dd, ta, tb = _segment_distances(pts[a0], pts[a0 + 1], pts[b0], pts[b0 + 1])
                dd = np.where(ok, dd, np.inf)
                k = int(np.argmin(dd))
                if dd[k] < best[0]:
                    sa = s[a0[k]] + ta[k] * (s[a0[k] + 1] - s[a0[k]])
                    sb = s[b0[k]] + tb[k] * (s[b0[k] + 1] - s[b0[k]])
                    best = (float(dd[k]), float(min(sa, sb)), float(max(sa, sb)))
        return best

    def _wire_polyline(self) -> tuple[np.ndarray, np.ndarray]:
        """The centreline with its posts as one polyline, shape (K, 3), and arc coordinates (K,).

        The first post's samples get negative arc length (depth below its top), the last
        post's ``length + depth``, so the coordinate runs continuously along the wire.
        """
        x = self._x
        z0, z1 = x[0, 2], x[-1, 2]
        d0 = np.arange(z0, 0.0, -SAMPLE_SPACING)[1:][::-1]
        d1 = np.arange(z1, 0.0, -SAMPLE_SPACING)[1:]
        p0 = np.column_stack([np.full_like(d0, x[0, 0]), np.full_like(d0, x[0, 1]), d0])
        p1 = np.column_stack([np.full_like(d1, x[-1, 0]), np.full_like(d1, x[-1, 1]), d1])
        pts = np.concatenate([p0, x, p1])
        s = np.concatenate([d0 - z0, self._s, self.length + (z1 - d1)])
        return pts, s

    def min_threaded_clearance(self) -> tuple[float, float]:
        """Smallest clearance of a centred, aligned ring over the task segment.

        Evaluated every 0.2 mm of arc length and refined around the smallest values.

        Returns:
            ``(clearance, s)``: metres and the arc length where it occurs.
        """
        s = np.arange(self.s_start, self.s_end, SAMPLE_SPACING)
        s = np.append(s, self.s_end)
        c = self.threaded_clearance(s)
        best_c, best_s = float(c.min()), float(s[int(np.argmin(c))])
        for i in np.argsort(c)[:3]:
            lo, hi = s[max(i - 1, 0)], s[min(i + 1, len(s) - 1)]
            if hi <= lo:
                continue
            res = minimize_scalar(
                lambda v: float(self.threaded_clearance(v)),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-6},
            )
            if res.fun < best_c:
                best_c, best_s = float(res.fun), float(res.x)
        return best_c, best_s

    def total_twist(self) -> float:
        """How far the threaded ring turns about the wire along the task segment, degrees.

        The threaded frame keeps its x axis up (towards the jaws); relative to a
        rotation-minimising (parallel-transported) frame it turns about the tangent as
        the wire climbs through bends (the wire's torsion and tilt). This integrates the
        absolute rate of that turn: 0 for a planar wire.
        """
        s = np.arange(self.s_start, self.s_end, 0.001)
        if len(s) < 3:
            return 0.0
        f = self.frames(s)
        x, t = f[:, :, 0], f[:, :, 2]
        # Parallel transport of x_i to s_{i+1}: remove the component along t_{i+1}.
        xp = x[:-1] - np.einsum("ij,ij->i", x[:-1], t[1:])[:, None] * t[1:]
        xp /= np.linalg.norm(xp, axis=1, keepdims=True)
        sin = np.einsum("ij,ij->i", np.cross(xp, x[1:]), t[1:])
        cos = np.einsum("ij,ij->i", xp, x[1:])
        return float(np.degrees(np.sum(np.abs(np.arctan2(sin, cos)))))

    def torsion(self, s):
        """Torsion of the centreline (1/m) at s; float or shape (N,). 0 where it is straight."""
        s, scalar = self._as_s(s)
        u = self._u_of_s(np.atleast_1d(s))
        d1, d2, d3 = self._dspline(u), self._ddspline(u), self._dddspline(u)
        c = np.cross(d1, d2)
        cc = np.einsum("ij,ij->i", c, c)
        tau = np.where(cc > 1e-18, np.einsum("ij,ij->i", c, d3) / np.maximum(cc, 1e-18), 0.0)
        return float(tau[0]) if scalar else tau

    def _u_of_s(self, s: np.ndarray) -> np.ndarray:
        """Spline parameter at arc length(s) s (a method, not a closure: a Rail pickles)."""
        return np.interp(s, self._sd, self._ud)

    def _curvature_u(self, u: np.ndarray) -> np.ndarray:
        d1, d2 = self._dspline(u), self._ddspline(u)
        return np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3

    # ----------------------------------------------------------------- curve queries
    def _as_s(self, s) -> tuple[np.ndarray, bool]:
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise InvalidParameterError(f"s must be finite arc lengths in metres, got {s!r}")
        return np.clip(arr, 0.0, self.length), arr.ndim == 0

    def point(self, s):
        """Centreline point(s).

        Args:
            s: float or shape (N,), arc length in metres (clipped to [0, length]).

        Returns:
            shape (3,) or (N, 3), world frame, metres.
        """
        s, scalar = self._as_s(s)
        x = self._spline(self._u_of_s(np.atleast_1d(s)))
        return x[0] if scalar else x

    def tangent(self, s):
        """Unit tangent(s) along increasing s; shapes as :meth:`point`."""
        s, scalar = self._as_s(s)
        d = self._dspline(self._u_of_s(np.atleast_1d(s)))
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        return d[0] if scalar else d

    def curvature(self, s):
        """Curvature (1/m) at s; float or shape (N,)."""
        s, scalar = self._as_s(s)
        k = self._curvature_u(self._u_of_s(np.atleast_1d(s)))
        return float(k[0]) if scalar else k

    def frames(self, s):
        """Threaded-ring frames: rotation matrices whose columns are the ring's x, y, z.

        z is the tangent, x is world up with its tangent component removed (towards the
        jaws), y = z cross x.

        Args:
            s: float or shape (N,).

        Returns:
            shape (3, 3) or (N, 3, 3).
        """
        s, scalar = self._as_s(s)
        t = self.tangent(np.atleast_1d(s))
        x = UP[None, :] - (t @ UP)[:, None] * t
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y = np.cross(t, x)
        r = np.stack([x, y, t], axis=2)
        return r[0] if scalar else r

    def threaded_pose(self, s):
        """Ring-centre pose that threads the wire at s: centred, axis along the tangent.

        Args:
            s: float or shape (N,), arc length in metres.

        Returns:
            shape (7,) or (N, 7): x y z qw qx qy qz, world frame.
        """
        s, scalar = self._as_s(s)
        s1 = np.atleast_1d(s)
        pose = np.concatenate([self.point(s1), mat_to_quat(self.frames(s1)).reshape(-1, 4)], axis=1)
        return pose[0] if scalar else pose

    def closest(self, points):
        """Closest centreline point to each query point.

        Args:
            points: shape (N, 3) or (3,), world frame.

        Returns:
            (s, distance): arc length (m) and distance (m) to the centreline, shapes (N,)
            (or floats for a single (3,) point).
        """
        p = np.asarray(points, dtype=float)
        scalar = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[1] != 3 or not np.all(np.isfinite(p)):
            raise InvalidParameterError(
                f"points must be finite with shape (N, 3), got shape {np.shape(points)!r}"
            )
        _, i = self._tree.query(p)
        best_s = self._s[i].copy()
        best_d = np.linalg.norm(p - self._x[i], axis=1)
        m = len(self._s)
        # Refine on the two sample segments around the nearest sample (projection).
        for j0 in (np.maximum(i - 1, 0), np.minimum(i, m - 2)):
            a, b = self._x[j0], self._x[j0 + 1]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
            q = a + t[:, None] * ab
            d = np.linalg.norm(p - q, axis=1)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_s = np.where(better, self._s[j0] + t * (self._s[j0 + 1] - self._s[j0]), best_s)
        if scalar:
            return float(best_s[0]), float(best_d[0])
        return best_s, best_d

    def closest_one(self, p, hint: int | None = None) -> tuple[float, float, int]:
        """Fast single-point :meth:`closest` for per-step use.

        Args:
            p: point, shape (3,).
            hint: dense-sample index returned by the previous call; the search then
                looks only within +-6.4 mm of arc length around it, falling back to the
                global search if the answer is on the window's edge or > 4 mm away.

        Returns:
            ``(s, distance, index)``: floats and the dense-sample index to pass back.
        """
        m = len(self._s)
        i = -1
        if hint is not None:
            lo, hi = max(hint - 32, 0), min(hint + 33, m)
            w = self._x[lo:hi] - p
            d2 = np.einsum("ij,ij->i", w, w)
            k = int(np.argmin(d2))
            i = lo + k
            if (k == 0 and lo > 0) or (k == hi - lo - 1 and hi < m) or d2[k] > 1.6e-5:
                i = -1
        if i < 0:
            _, i = self._tree.query(p)
            i = int(i)
        # Refine along the local tangent (samples are 0.2 mm apart, so one projection is
        # exact to well under a micrometre on any bend the ring can pass).
        r = p - self._x[i]
        t = self._dense_tangent[i]
        ds = self._s[1] - self._s[0]
        rt = float(r @ t)
        along = min(max(rt, -ds), ds)
        if not 0.0 <= float(self._s[i]) + along <= self.length:
            along = 0.0  # beyond an end of the wire: the end sample is the closest point
        best_s = float(self._s[i]) + along
        best_d2 = max(float(r @ r) - 2.0 * along * rt + along * along, 0.0)
        return best_s, float(np.sqrt(best_d2)), i

    def progress_of_s(self, s):
        """Progress (fraction of the task segment, in [0, 1]) at arc length(s) s."""
        span = max(self.s_end - self.s_start, 1e-12)
        return np.clip((np.asarray(s, dtype=float) - self.s_start) / span, 0.0, 1.0)

    def clearance_one(self, centre, axis, index: int | None = None) -> float:
        """Fast single-pose :meth:`clearance` from the ring centre (3,) and unit axis (3,).

        Args:
            centre: ring centre, shape (3,).
            axis: ring axis (its local z), unit, shape (3,).
            index: dense-sample index of the closest centreline point (from
                :meth:`closest_one`); with it only the wire within reach of that sample
                is examined (a precomputed stretch), instead of a ball search.
        """
        local = self._local if self._local is not None else self._prepare_local_search()
        m = self._query_matrix(centre, axis)
        if index is not None and float(np.sum((self._x[index] - centre) ** 2)) < 1.6e-5:
            idx = local[index]
            if idx is None:
                rn = self._reach_n
                return self._ring_clearance(self._features[max(index - rn, 0) : index + rn + 1] @ m)
            return self._ring_clearance(self._features[idx] @ m)
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        near = self._wire_tree.query_ball_point(centre, R + rt + rw + 0.005)
        if not near:
            d, _ = self._wire_tree.query(centre)
            return float(d - R - rt - rw)
        return self._ring_clearance(self._features[near] @ m)

    @staticmethod
    def _query_matrix(centre, axis) -> np.ndarray:
        """M (5, 2) with features @ M = (|w|^2, w . axis) per wire sample, w = sample - centre."""
        cx, cy, cz = centre.tolist()
        ax, ay, az = axis.tolist()
        m = (-2.0 * cx, ax, -2.0 * cy, ay, -2.0 * cz, az, 1.0, 0.0)
        tail = (cx * cx + cy * cy + cz * cz, -(cx * ax + cy * ay + cz * az))
        return np.array(m + tail).reshape(5, 2)

    def _ring_clearance(self, p: np.ndarray) -> float:
        """Clearance of the ring from ``features @ _query_matrix(...)`` of wire samples (K, 2)."""
        R = self.ring_core_radius
        ww, h = p[:, 0], p[:, 1]
        # Distance^2 to the ring's core circle: (rho - R)^2 + h^2 = |w|^2 + R^2 - 2 R rho.
        d2 = ww - (2.0 * R) * np.sqrt(np.maximum(ww - h * h, 0.0))
        c2 = float(d2[d2.argmin()]) + R * R
        return math.sqrt(max(c2, 0.0)) - self.ring_tube_radius - self.wire_radius

    def measure_one(self, centre, axis, hint: int | None = None) -> tuple[float, float, int, float]:
        """:meth:`closest_one` and :meth:`clearance_one` in one pass, for per-step use.

        With a hint the closest point is searched within ``_reach_n`` samples of it and
        the clearance taken over the wire within reach of that point: the same slice on
        a plain stretch, a precomputed set of samples near the wire's ends (with the
        post) and where another stretch of wire passes close (a neck). Only a ring that
        jumped far from the hint or from the wire takes the global tree searches. One
        small matrix product gives every sample's squared distance and height over the
        ring's plane (precomputed sample features; rounding ~1e-15 m).

        Args:
            centre: ring centre, shape (3,).
            axis: ring axis (unit), shape (3,).
            hint: dense-sample index from the previous call (None: search globally).

        Returns:
            ``(s, distance, index, clearance)``, as the two separate queries give them.
        """
        local = self._local if self._local is not None else self._prepare_local_search()
        n, rn = len(self._s), self._reach_n
        if hint is not None and 0 <= hint < n:
            cx, cy, cz = centre.tolist()
            m = self._query_matrix(centre, axis)
            lo = hint - rn if hint > rn else 0
            p = self._features[lo : hint + rn + 1].dot(m)
            ww = p[:, 0]
            k = int(ww.argmin())
            i = lo + k
            # The slice around the hint must also be the clearance slice around i: i may
            # move by a fifth of it (the local sets were computed with that margin).
            if abs(i - hint) <= rn // 5 and ww[k] < 1.6e-5:
                # Scalar Python on the samples' plain-list copies (no numpy scalars).
                x, y, z = self._x_list[i]
                tx, ty, tz = self._tangent_list[i]
                wx, wy, wz = x - cx, y - cy, z - cz
                rt = -(wx * tx + wy * ty + wz * tz)
                ds = self._ds
                along = -ds if -ds > rt else (ds if ds < rt else rt)  # clipped to +-ds
                s_i = self._s_list[i]
                s = s_i + along
                if not 0.0 <= s <= self.length:  # beyond an end: the end sample is closest
                    along, s = 0.0, s_i
                d2 = wx * wx + wy * wy + wz * wz - 2.0 * along * rt + along * along
                idx = local[i]
                if idx is not None:
                    p = self._features[idx].dot(m)
                return s, math.sqrt(0.0 if d2 < 0.0 else d2), i, self._ring_clearance(p)
        s, d, i = self.closest_one(centre, hint)
        return s, d, i, self.clearance_one(centre, axis, i)

    def _prepare_local_search(self) -> list[np.ndarray | None]:
        """For each dense sample, the wire samples a ring centred near it can reach.

        A ring whose centre is within 4 mm of sample i reaches only wire within ``near``
        of it. On a plain stretch those are all in the centreline slice of ``_reach_n``
        samples either side (None is stored: the per-step queries slice); near an end
        (the post) or where wire farther along the arc comes within reach (a neck,
        a narrow passage) their indices into the wire samples are stored.

        Returns:
            The table, length n_dense (also kept as ``_local``).
        """
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        near = R + rt + rw + 0.005 + 0.004
        ds = self._s[1] - self._s[0]
        self._reach_n = rn = int(np.ceil(1.6 * near / ds))
        n = len(self._s)
        # measure_one may centre its slice up to reach_n // 5 samples off the closest one.
        covered = rn - rn // 5 - 1
        pairs = cKDTree(self._x).sparse_distance_matrix(
            self._wire_tree, near, output_type="ndarray"
        )
        order = np.lexsort((pairs["j"], pairs["i"]))
        i, j = pairs["i"][order].astype(int), pairs["j"][order].astype(int)
        far = ((j < n) & (np.abs(j - i) > covered)) | (j >= n)  # beyond the slice, or a post
        special = np.bincount(i[far], minlength=n) > 0
        groups = np.split(j, np.searchsorted(i, np.arange(1, n)))
        local: list[np.ndarray | None] = [g if special[k] else None for k, g in enumerate(groups)]
        w = self._wire_samples
        self._features = np.column_stack([w, np.einsum("ij,ij->i", w, w), np.ones(len(w))])
        self._ds = float(ds)
        self._x_list = self._x.tolist()
        self._tangent_list = self._dense_tangent.tolist()
        self._s_list = self._s.tolist()
        self._local = local
        return local

    def progress(self, points):
        """Fraction of the task segment passed by the closest centreline point.

        Args:
            points: shape (N, 3) (or (3,)).

        Returns:
            shape (N,) (or float) in [0, 1].
        """
        s, _ = self.closest(points)
        return self.progress_of_s(s) if np.ndim(s) else float(self.progress_of_s(s))

    # ----------------------------------------------------------------- ring vs wire
    def clearance(self, poses):
        """Ring-to-wire surface distance of ring-centre poses (metres, <= 0 in contact).

        The ring is a torus (core radius ``ring_inner_radius + ring_tube_radius``,
        tube radius ``ring_tube_radius``) about its local z axis; the wire is a tube of
        ``wire_radius`` around the centreline plus the two end posts. Exact up to the
        0.2 mm sampling (which can overstate it by ~2.5 um at most) whenever the ring is
        within 5 mm of the wire; farther away it is a lower bound that is still > 5 mm.

        Args:
            poses: shape (7,) or (N, 7), x y z qw qx qy qz.

        Returns:
            float or shape (N,).
        """
        p = np.asarray(poses, dtype=float)
        scalar = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[1] != 7 or not np.all(np.isfinite(p)):
            raise InvalidParameterError(
                f"poses must be finite with shape (N, 7), got shape {np.shape(poses)!r}"
            )
        c = p[:, :3]
        axis = quat_to_mat(p[:, 3:])[:, :, 2]
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        reach = R + rt + rw + 0.005
        groups = self._wire_tree.query_ball_point(c, reach)
        counts = np.fromiter(map(len, groups), dtype=int, count=len(groups))
        out = np.empty(len(p))
        far = counts == 0
        if far.any():
            # Nothing within reach: the nearest sample bounds the distance from below.
            d, _ = self._wire_tree.query(c[far])
            out[far] = d - R - rt - rw
        near = np.flatnonzero(~far)
        if len(near):
            # All poses at once: every (pose, wire sample) pair in one array, then the
            # smallest distance per pose (reduceat over each pose's run of pairs).
            idx = np.concatenate([groups[k] for k in near])
            owner = np.repeat(near, counts[near])
            w = self._wire_samples[idx] - c[owner]
            h = np.einsum("ij,ij->i", w, axis[owner])
            rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", w, w) - h * h, 0.0))
            starts = np.concatenate([[0], np.cumsum(counts[near])[:-1]])
            out[near] = np.sqrt(np.minimum.reduceat((rho - R) ** 2 + h * h, starts)) - rt - rw
        return float(out[0]) if scalar else out

    def threaded_clearance(self, s):
        """Clearance of a perfectly threaded (centred, aligned) ring at arc length(s) s.

        On a straight or smoothly bent wire this is the nominal clearance
        ``ring_inner_radius - wire_radius`` (a bend of radius >= the ring's core radius
        never brings the wire closer to a centred ring); it is smaller only where another
        stretch of wire or an end post comes within the ring's reach. Such a stretch is
        what this package calls a *narrow passage*.

        Args:
            s: float or shape (N,), metres.

        Returns:
            float or shape (N,), metres.
        """
        return self.clearance(self.threaded_pose(s))

    def narrow_passages(self, margin: float = 1e-4) -> list[tuple[float, float]]:
        """Arc-length intervals of the task segment where a centred ring has less than the
        nominal clearance minus ``margin`` (another part of the wire is close).

        Returns:
            list of (s_from, s_to) in metres, in order.
        """
        s = np.arange(self.s_start, self.s_end, 2.5e-4)
        nominal = self.spec.ring_inner_radius - self.spec.wire_radius
        tight = self.threaded_clearance(s) < nominal - margin
        out = []
        i = 0
        while i < len(s):
            if tight[i]:
                j = i
                while j + 1 < len(s) and tight[j + 1]:
                    j += 1
                out.append((float(s[i]), float(s[j])))
                i = j + 1
            else:
                i += 1
        return out

    def __repr__(self) -> str:
        return f"Rail(name={self.spec.name!r}, length={self.length:.4f} m)"


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def _segment_distances(p0, p1, q0, q1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest distance between segments [p0, p1] and [q0, q1], each row a pair.

    Args:
        p0, p1, q0, q1: shape (N, 3).

    Returns:
        ``(distance, t, u)``: shape (N,) each; t and u in [0, 1] locate the closest points.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    den = a * e - b * b
    t = np.where(den > 1e-30, np.clip((b * f - c * e) / np.maximum(den, 1e-30), 0.0, 1.0), 0.0)
    u = (b * t + f) / e
    t = np.where(
        u < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(u > 1.0, np.clip((b - c) / a, 0.0, 1.0), t)
    )
    u = np.clip(u, 0.0, 1.0)
    diff = (p0 + t[:, None] * d1) - (q0 + u[:, None] * d2)
    return np.linalg.norm(diff, axis=1), t, u
