"""Rail: arc-length parametrised wire centreline with closest-point and clearance queries."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from ringrail.geometry.rotations import mat_to_quat, quat_to_mat

# Spacing of the dense centreline samples used for arc length, closest points and
# clearance, metres. 0.2 mm keeps the clearance's sampling error below 1 um for rings
# of a few mm (the error of a sampled minimum is ~ spacing^2 / (8 * radius)).
SAMPLE_SPACING = 2e-4
# World "up": the threaded ring's local x axis is up projected off the tangent (towards
# the PSM's jaws, which hold the ring at the top of its rim).
UP = np.array([0.0, 0.0, 1.0])


class Rail:
    """The wire of a :class:`~ringrail.geometry.RailSpec`, as queryable geometry.

    Arc length ``s`` runs from 0 at the first control point to :attr:`length` at the
    last. The task segment is ``[s_start, s_end]`` (``lead_length`` in from each end
    post); :meth:`progress` measures the fraction of it passed.

    Args:
        spec: the rail description.
    """

    def __init__(self, spec) -> None:
        from ringrail.geometry.spec import RailSpec

        if not isinstance(spec, RailSpec):
            raise ValueError(f"spec must be a RailSpec, got {type(spec).__name__}: {spec!r}")
        self.spec = spec
        pts = np.asarray(spec.control_points, dtype=float)
        chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        u = np.concatenate([[0.0], np.cumsum(chord)])
        self._spline = CubicSpline(u, pts, bc_type="natural")
        self._dspline = self._spline.derivative(1)
        self._ddspline = self._spline.derivative(2)
        n = max(200, int(np.ceil(u[-1] / (0.5 * SAMPLE_SPACING))))
        ud = np.linspace(0.0, u[-1], n)
        xd = self._spline(ud)
        seg = np.linalg.norm(np.diff(xd, axis=0), axis=1)
        sd = np.concatenate([[0.0], np.cumsum(seg)])
        # Resample at uniform arc length so that sample index * spacing ~ s.
        self.length = float(sd[-1])
        m = max(200, int(np.ceil(self.length / SAMPLE_SPACING)) + 1)
        self._s = np.linspace(0.0, self.length, m)
        self._u_of_s = lambda s: np.interp(s, sd, ud)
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
        self._crowded = None  # per-step search tables, built on first use (~50 ms)

    # ----------------------------------------------------------------- curve queries
    def _as_s(self, s) -> tuple[np.ndarray, bool]:
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"s must be finite arc lengths in metres, got {s!r}")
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
        u = self._u_of_s(np.atleast_1d(s))
        d1, d2 = self._dspline(u), self._ddspline(u)
        k = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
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
            raise ValueError(f"points must be finite with shape (N, 3), got shape {np.shape(points)!r}")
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
                :meth:`closest_one`); with it only the nearby stretch of wire is examined,
                plus a ball search where another part of the wire passes within reach.
        """
        if self._crowded is None:
            self._prepare_local_search()
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        if index is not None and not self._crowded[index] and float(np.sum((self._x[index] - centre) ** 2)) < 1.6e-5:
            lo, hi = max(index - self._reach_n, 0), min(index + self._reach_n + 1, len(self._s))
            w = self._x[lo:hi] - centre
            if hi - lo < 2 * self._reach_n + 1:  # near an end: include the post
                w = self._wire_samples[self._near_end_idx(index)] - centre
        else:
            idx = self._wire_tree.query_ball_point(centre, R + rt + rw + 0.005)
            if not idx:
                d, _ = self._wire_tree.query(centre)
                return float(d - R - rt - rw)
            w = self._wire_samples[idx] - centre
        h = w @ axis
        ww = np.einsum("ij,ij->i", w, w)
        # Distance^2 to the ring's core circle: (rho - R)^2 + h^2 = |w|^2 + R^2 - 2 R rho.
        d2 = ww - (2.0 * R) * np.sqrt(np.maximum(ww - h * h, 0.0))
        return float(np.sqrt(max(float(d2.min()) + R * R, 0.0)) - rt - rw)

    def measure_one(self, centre, axis, hint: int | None = None) -> tuple[float, float, int, float]:
        """:meth:`closest_one` and :meth:`clearance_one` in one pass, for per-step use.

        Args:
            centre: ring centre, shape (3,).
            axis: ring axis (unit), shape (3,).
            hint: dense-sample index from the previous call (None: search globally).

        Returns:
            ``(s, distance, index, clearance)``, identical to the two separate queries.
        """
        if self._crowded is None:
            self._prepare_local_search()
        n, rn = len(self._s), self._reach_n
        if hint is not None and rn <= hint < n - rn:
            lo = hint - rn
            w = self._x[lo:hint + rn + 1] - centre
            ww = np.einsum("ij,ij->i", w, w)
            k = int(ww.argmin())
            i = lo + k
            # The slice around the hint must also be the clearance slice around i: i may
            # move by a fifth of it (the crowded flags were computed with that margin).
            if abs(i - hint) <= rn // 5 and rn <= i < n - rn and ww[k] < 1.6e-5 and not self._crowded[i]:
                t = self._dense_tangent[i]
                rt = -float(w[k] @ t)
                ds = self._s[1] - self._s[0]
                along = min(max(rt, -ds), ds)
                s = float(self._s[i]) + along
                d2 = max(float(ww[k]) - 2.0 * along * rt + along * along, 0.0)
                R = self.ring_core_radius
                h = w @ axis
                c2 = ww - (2.0 * R) * np.sqrt(np.maximum(ww - h * h, 0.0))
                clear = float(np.sqrt(max(float(c2.min()) + R * R, 0.0))) - self.ring_tube_radius - self.wire_radius
                return s, float(np.sqrt(d2)), i, clear
        s, d, i = self.closest_one(centre, hint)
        return s, d, i, self.clearance_one(centre, axis, i)

    def _near_end_idx(self, index: int) -> np.ndarray:
        lo, hi = max(index - self._reach_n, 0), min(index + self._reach_n + 1, len(self._s))
        return np.concatenate([np.arange(lo, hi), self._post_idx])

    def _prepare_local_search(self) -> None:
        """Mark samples where wire farther along the arc is within reach (e.g. a neck)."""
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        # A ring whose centre is within 4 mm of sample i can reach wire points within
        # `near` of it; the local slice must hold all of them, else sample i is "crowded"
        # (another stretch of wire is near, e.g. at a narrow passage) and a ball search
        # is used there instead.
        near = R + rt + rw + 0.005 + 0.004
        ds = self._s[1] - self._s[0]
        self._reach_n = int(np.ceil(1.6 * near / ds))
        n = len(self._s)
        self._post_idx = np.arange(n, len(self._wire_samples))
        # measure_one may centre its slice up to reach_n // 5 samples off the closest one.
        covered = self._reach_n - self._reach_n // 5 - 1
        pairs = cKDTree(self._x).sparse_distance_matrix(self._wire_tree, near, output_type="ndarray")
        i, j = pairs["i"].astype(int), pairs["j"].astype(int)
        far = (j < n) & (np.abs(j - i) > covered)
        # Post samples are covered by the end slices (see clearance_one).
        far |= (j >= n) & (i >= self._reach_n) & (i <= n - 1 - self._reach_n)
        crowded = np.bincount(i[far], minlength=n) > 0
        self._crowded = crowded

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
        0.2 mm sampling (error < 1 um) whenever the ring is within 5 mm of the wire;
        farther away it is a lower bound that is still > 5 mm.

        Args:
            poses: shape (7,) or (N, 7), x y z qw qx qy qz.

        Returns:
            float or shape (N,).
        """
        p = np.asarray(poses, dtype=float)
        scalar = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[1] != 7 or not np.all(np.isfinite(p)):
            raise ValueError(f"poses must be finite with shape (N, 7), got shape {np.shape(poses)!r}")
        c = p[:, :3]
        axis = quat_to_mat(p[:, 3:])[:, :, 2]
        R, rt, rw = self.ring_core_radius, self.ring_tube_radius, self.wire_radius
        reach = R + rt + rw + 0.005
        groups = self._wire_tree.query_ball_point(c, reach)
        out = np.empty(len(p))
        for k, idx in enumerate(groups):
            if len(idx) == 0:
                # Nothing within reach: the nearest sample bounds the distance from below.
                d, _ = self._wire_tree.query(c[k])
                out[k] = d - R - rt - rw
                continue
            w = self._wire_samples[idx] - c[k]
            h = w @ axis[k]
            rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", w, w) - h * h, 0.0))
            out[k] = np.sqrt(np.min((rho - R) ** 2 + h * h)) - rt - rw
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
