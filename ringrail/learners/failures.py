"""Where the failures are: danger directions, the default margin and the avoidance terms.

A failure label says that, at that phase of the task, the state ``x_f`` was within
reach of the obstacle (for the ring: the wire touched the ring's rim). It does not say
"stay away from x_f in every direction": the obstacle lies *on the side the demo had
deviated to*, and the free side is the opposite one. This module turns every failed
sample into a half-space constraint at its phase::

    n_f . (X_t - p_f(t)) + margin <= 0

with ``n_f`` the unit direction in which the demo deviated when it failed (the danger
direction), ``p_f(t)`` the failure point transported to phase t along the prior and
``margin`` how far behind the failure point the reproduction must stay. The constraint
is one-sided (a failure on the far side of the successes never pulls the reproduction
towards it), its depth is the failure's own position (a deep failure constrains
nothing near the successes, whatever its size), and ``margin`` is a distance in the
data's units (for the ring, e.g. the nominal clearance of 3 mm) that does not scale with
how far the failures went.

**Danger direction.** Where non-failed samples exist at the failure's phase (from other
demos, or the same demo just before or after), and ``x_f`` lies clearly outside them,
``n_f`` points from their local mean (a Gaussian kernel in normalised time) to ``x_f``:
the failure deviated from what worked. "Clearly" is measured across the motion, along
that direction: farther than ``outlier`` (4) times the non-failed samples' spread in
that direction (their kernel covariance read along it). Demos at one phase differ mostly
*along* the path (one is a little ahead of another) and in the tool's roll; the total
spread (3.3 mm on the ring's `perturbed` sets, against 0.6 mm across the path in the
knocks' direction) hid every brief knock off a good path, the bend's inside was taken
instead, and it pointed the wrong way for 31-88 % of them (per set), pushing the
reproduction into the wire (development `perturbed` seeds 0-19: 8/20 with the total
spread and threshold 2, 20/20 with the directional spread and thresholds 2-5, 18/20 with
6; development `novice` seeds 0-39: 34/40 before, 31, 33, 35, 36, 37, 37 of 40 with
thresholds 2, 2.5, 3, 4, 5, 6). Where the failure lies within that spread (the novice's
near misses, cut by every demo) or every demo failed at once there is no such reference:
the learner then assumes the failures cut the bend (a lagging hand follows the inside of
a curve, the novice's corner cutting) and takes ``n_f`` as the principal normal of the
prior's path, towards the centre of its curvature; the free side is outside the bend.
For Q = 1 (a signal over time, no bend) the reference is the prior itself. Two
corrections follow (Q >= 2): the samples of a failed stretch (consecutive failed
samples of one demo: one touch) are
averaged within +-``stretch_window`` (0.03 in normalised time) of each other, and the
component along the prior's local direction of motion is removed (a contact is a
deviation across the path, not along it). On the ring's development sets (novice
operator, every demo failed) they bring the median angle between ``n_f`` and the true
offset of the ring from the wire from 38 to 18 degrees and the share pointing the wrong
way from 10 % to 5 %; without them a stronger avoidance term pushed the ring into the
wire. The average is windowed, not over the whole stretch: a novice's touch can slide
along the wire through an S-bend and change side, and one mean for the whole stretch
then pointed the wrong way on one half; the half-spaces of that half and of the other
demos (which failed on the right side) could not both hold, and the optimiser escaped
by moving the ring off the wire sideways-down or by turning it (development seeds 0-39,
``benchmarks/bench_danger_directions.py``: novice 23/40 with the whole-stretch mean,
34/40 with the 0.03 window; 0.01, 0.02 and 0.05 gave 16, 17 and 17 of seeds 0-19 vs 18).

**Default margin** (``margin=None``, :func:`default_margin`): half the median depth at
which the failed stretches begin and end, measured from the non-failed reference at the
same phase: where a demo crosses from success to failure it is at the edge of the safe
region, so this depends on where failures start, not on how deep they go. When the
failures lie within the spread of what worked (the ring's near misses in the bends) or
every demo failed at once, there is no such edge and the margin is the demos'
median spread about their mean; the data then cannot tell how wide the free side is, and
a margin in physical units (``margin=``) is the better choice (for the ring, about two
thirds of the 3 mm radial clearance).

Also here: the study's printed term (``avoid="paper"``) and the previous distance hinge
(``avoid="hinge"``), kept for comparison. Each term is an object with
``value_and_grad(X) -> (J, dJ/dX)`` in standardised units, summed into the objective.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import lfilter
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from ringrail._validation import check_scalar

__all__ = [
    "FailureSamples",
    "kernel_reference",
    "spread_along",
    "danger_directions",
    "bend_directions",
    "default_margin",
    "near_in_time",
    "SideAvoid",
    "HingeAvoid",
    "PaperAvoid",
]


@dataclass(frozen=True)
class FailureSamples:
    """The failed raw samples, standardised like the aligned demos.

    Attributes:
        t: shape (F,) normalised times they were aligned to.
        x: shape (F, Q) the samples.
        demo: shape (F,) index of the demo each comes from.
        index: shape (F,) index of each sample within its demo.
    """

    t: np.ndarray
    x: np.ndarray
    demo: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


def kernel_reference(Z, labels, t, width: float):
    """Local mean and covariance of the non-failed samples, and their share among all.

    Args:
        Z: shape (N, T, Q) aligned demos.
        labels: shape (N, T) bool.
        t: shape (T,) the grid.
        width: Gaussian kernel std in normalised time.

    Returns:
        (mean (T, Q), covariance (T, Q, Q), support (T,)): the kernel mean of the
        non-failed samples and their covariance about it (NaN where there is none within
        reach), and the kernel share of non-failed samples.
    """
    N, T, Q = Z.shape
    sigma = max(width * (T - 1), 0.5)
    ok = (~labels).astype(float)

    def smooth(a):
        return gaussian_filter1d(a, sigma, axis=0, mode="nearest")

    w_ok = smooth(ok.sum(axis=0))
    support = w_ok / smooth(np.full(T, float(N)))
    acc = smooth(np.einsum("nt,ntq->tq", ok, Z))
    acc2 = smooth(np.einsum("nt,ntq,ntr->tqr", ok, Z, Z))
    mean = np.full((T, Q), np.nan)
    cov = np.full((T, Q, Q), np.nan)
    has = w_ok > 1e-6 * N
    mean[has] = acc[has] / w_ok[has, None]
    cov[has] = acc2[has] / w_ok[has, None, None] - np.einsum("tq,tr->tqr", mean[has], mean[has])
    return mean, cov, support


def spread_along(cov, directions):
    """RMS spread ``sqrt(e^T C e)`` of samples with covariance C along unit directions e.

    Args:
        cov: shape (F, Q, Q) covariances (NaN: no samples).
        directions: shape (F, Q) unit vectors.

    Returns:
        shape (F,); inf where the covariance is NaN.
    """
    var = np.einsum("fq,fqr,fr->f", directions, cov, directions)
    return np.where(np.isnan(var), np.inf, np.sqrt(np.maximum(var, 0.0)))


def _interp_rows(x_t, t, values):
    """Linear interpolation of (T, Q) ``values`` at times ``x_t`` (F,) -> (F, Q)."""
    return np.stack([np.interp(x_t, t, values[:, q]) for q in range(values.shape[1])], axis=1)


def bend_directions(path, smoothing: float, memory: float):
    """Unit directions (T, Q) towards the inside of the path's recent bends.

    The curvature vector (towards the centre of curvature, magnitude 1 / radius) of the
    low-passed path is averaged causally with an exponential memory: a lagging hand is
    carried inside a bend and stays there for a while after the path has turned the
    other way, so the side it deviated to follows the curvature it has just been through.

    Args:
        path: shape (T, Q).
        smoothing: std, in samples, of the Gaussian low-pass before differentiating.
        memory: time constant, in samples, of the causal average (0 = none).

    Returns:
        shape (T, Q); rows are unit vectors (zero where the path is straight).
    """
    p = gaussian_filter1d(path, max(smoothing, 0.5), axis=0, mode="nearest")
    v = np.gradient(p, axis=0)
    a = np.gradient(v, axis=0)
    speed2 = np.maximum(np.einsum("tq,tq->t", v, v), 1e-300)
    curv = (a - (np.einsum("tq,tq->t", a, v) / speed2)[:, None] * v) / speed2[:, None]
    if memory > 0:
        decay = np.exp(-1.0 / memory)
        curv = lfilter([1.0 - decay], [1.0, -decay], curv, axis=0)
    norm = np.linalg.norm(curv, axis=1)
    return curv / np.maximum(norm, 1e-300)[:, None]


def danger_directions(
    failures: FailureSamples,
    Z,
    labels,
    t,
    prior,
    *,
    width: float = 0.01,
    min_support: float = 0.1,
    outlier: float = 4.0,
    memory: float = 0.02,
    per_stretch: bool = True,
    stretch_window: float | None = 0.03,
    across_motion: bool = True,
):
    """Unit danger direction of every failure sample (see the module doc).

    Args:
        failures: the failed samples.
        Z: shape (N, T, Q) aligned standardised demos.
        labels: shape (N, T) bool.
        t: shape (T,) grid.
        prior: shape (T, Q) the imitation prior (used for Q = 1 and for bends).
        width: kernel std (normalised time) of the non-failed reference.
        min_support: share of non-failed samples at a phase below which the reference
            is not trusted and the bend's inside is taken instead (Q >= 2).
        outlier: a failure tells its own direction only when it lies farther from the
            non-failed samples' local mean, across the motion, than ``outlier`` times
            their spread in that direction (default 4); one closer does not, and the
            bend's inside is taken (Q >= 2) unless the failure lies outside the bend
            relative to the reference by more than their spread along the bend's normal.
        memory: time constant (normalised time) of :func:`bend_directions`.
        per_stretch: give every failed stretch one direction, the mean of its samples'.
        stretch_window: with ``per_stretch``, average only the stretch's samples within
            this many units of normalised time of each sample (default 0.03; None: the
            whole stretch).
        across_motion: remove the component along the prior's local direction of motion
            from the final directions (a direction read from the reference is always
            measured across the motion; this affects the bend's and the stretch means').

    Returns:
        (normals (F, Q), referenced (F,) bool: the direction came from non-failed samples).
    """
    stretch_window = check_scalar(
        stretch_window, "stretch_window", min_val=0.0, closed="neither", allow_none=True
    )
    F, Q = failures.x.shape
    if F == 0:
        return np.zeros((0, Q)), np.zeros(0, dtype=bool)
    ref, cov, support = kernel_reference(Z, labels, t, width)
    if Q == 1:
        # A signal over time: deviation from the prior, which is built from what worked.
        off = failures.x - _interp_rows(failures.t, t, prior)
        normals = np.where(off >= 0, 1.0, -1.0)
        return normals, np.ones(F, dtype=bool)
    sup_f = np.interp(failures.t, t, support)
    filled = np.where(np.isnan(ref), prior, ref)
    motion = _motion(failures.t, t, prior)
    off = _without_motion(failures.x - _interp_rows(failures.t, t, filled), motion)
    dist = np.linalg.norm(off, axis=1)
    cov_f = _interp_rows(failures.t, t, cov.reshape(len(t), Q * Q)).reshape(F, Q, Q)
    bend = bend_directions(prior, 0.01 * (len(t) - 1), memory * (len(t) - 1))
    normals = _interp_rows(failures.t, t, bend)
    normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
    # The reference decides when the failure clearly left what worked, or when it lies
    # outside the bend relative to it by more than its spread (then the bend's inside is
    # not where it went). Both spreads are the non-failed samples' along the direction
    # in question, across the motion: demos at one phase differ mostly along the path
    # (one is a little ahead) and in the roll, and their total spread hid the brief,
    # clear departures of pushed demos (the `perturbed` operator).
    unit = off / np.maximum(dist, 1e-300)[:, None]
    outside = np.einsum("fq,fq->f", off, normals) < -spread_along(cov_f, normals)
    referenced = (sup_f >= min_support) & (dist > 1e-9)
    referenced &= (dist > outlier * spread_along(cov_f, unit)) | outside
    normals[referenced] = off[referenced] / dist[referenced, None]
    if per_stretch:
        normals = _stretch_means(failures, normals, stretch_window)
    if across_motion:
        normals = _across_motion(normals, motion)
    return normals, referenced


def _stretch_means(failures: FailureSamples, normals, window: float | None = None):
    """One direction per failed stretch (a run of consecutive failed samples of a demo).

    A stretch is one touch, on one side: the mean of its samples' estimates keeps the few
    samples where a bend's inside turns over (an S-bend) from pointing the other way.
    With ``window`` (normalised time), each sample takes the mean of its stretch's
    samples within +-window of it instead: a long stretch that slides along the wire
    through an S-bend changes side, and its whole mean points the wrong way on one half.
    """
    d, i = failures.demo, failures.index
    stretch = np.cumsum(np.r_[True, (d[1:] != d[:-1]) | (np.diff(i) != 1)]) - 1
    if window is None:
        acc = np.zeros((int(stretch[-1]) + 1, normals.shape[1]))
        np.add.at(acc, stretch, normals)
        mean = acc[stretch]
    else:
        # Box mean within the stretch by cumulative sums over the time-ordered samples
        # of each stretch (samples of a stretch are consecutive in ``failures``).
        csum = np.vstack([np.zeros((1, normals.shape[1])), np.cumsum(normals, axis=0)])
        # t in [0, 1]: a stretch spacing of 2 window + 2 sorts by stretch, then time,
        # and no window reaches into the next stretch.
        key = stretch * (2.0 * window + 2.0) + failures.t
        lo = np.searchsorted(key, key - window, side="left")
        hi = np.searchsorted(key, key + window, side="right")
        mean = csum[hi] - csum[lo]
    norm = np.linalg.norm(mean, axis=1)
    keep = norm > 1e-9  # opposite estimates that cancel exactly: keep the samples' own
    normals = normals.copy()
    normals[keep] = mean[keep] / norm[keep, None]
    return normals


def _motion(f_t, t, prior):
    """Unit directions (F, Q) of the low-passed prior's motion at times ``f_t``."""
    T = len(t)
    p = gaussian_filter1d(prior, max(0.01 * (T - 1), 0.5), axis=0, mode="nearest")
    v = _interp_rows(f_t, t, np.gradient(p, axis=0))
    return v / np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]


def _without_motion(vectors, motion):
    """Vectors (F, Q) minus their component along the unit ``motion`` (F, Q)."""
    return vectors - np.einsum("fq,fq->f", vectors, motion)[:, None] * motion


def _across_motion(normals, motion):
    """Remove from each direction its component along the prior's local ``motion``.

    Moving along the path is not what a contact penalises: a component along the motion
    makes the half-space hold the reproduction back or push it ahead in time, and the
    bend's inside (averaged over the recent past) and stretch means have one.
    """
    out = _without_motion(normals, motion)
    norm = np.linalg.norm(out, axis=1)
    keep = norm > 1e-9  # a direction along the motion only: leave it as it was
    out[~keep] = normals[~keep]
    out[keep] /= norm[keep, None]
    return out


def default_margin(
    failures: FailureSamples,
    normals,
    referenced,
    Z,
    labels,
    t,
    *,
    width: float = 0.01,
    min_edges: int = 5,
) -> float:
    """The data-driven margin (standardised units, see the module doc).

    Half the median depth, along the danger direction and from the non-failed reference
    at the same phase, of the first and last sample of every failed stretch whose
    direction came from that reference: a demo crossing from success to failure is at
    the edge of the safe region, so this is the middle of the band between what worked
    and where failure began, whatever depth the failures reached. With fewer than
    ``min_edges`` such edges (failures inside the spread of what worked, or every demo
    failing at once) it is the median over time of the demos' RMS spread about their
    mean (all Q coordinates, along the path too).
    """
    ref = kernel_reference(Z, labels, t, width)[0]
    depth = np.zeros(0)
    if len(failures) and referenced.any():
        # Edges of the stretches: the first and the last failed sample of every run of
        # consecutive failed samples of one demo.
        d, i = failures.demo, failures.index
        first = np.r_[True, (d[1:] != d[:-1]) | (np.diff(i) != 1)]
        last = np.r_[first[1:], True]
        edge = (first | last) & referenced
        at = _interp_rows(failures.t[edge], t, np.where(np.isnan(ref), 0.0, ref))
        depth = np.einsum("fq,fq->f", failures.x[edge] - at, normals[edge])
        depth = depth[depth > 0]
    if len(depth) >= min_edges:
        return 0.5 * float(np.median(depth))
    across = np.sqrt(np.mean(np.sum((Z - Z.mean(axis=0)) ** 2, axis=2), axis=0))
    return float(np.median(across))


def near_in_time(f_t, t, window: float, n_near: int) -> np.ndarray:
    """(T, n_near) indices of failure samples within ``window`` of each t (F pads).

    The neighbours come from a scipy cKDTree over the failure times. When more than
    n_near are in the window, an evenly spaced subset (in time order) is kept, so every
    demo and the whole window stay represented.
    """
    F = len(f_t)
    tree = cKDTree(np.asarray(f_t, float)[:, None])
    lists = tree.query_ball_point(np.asarray(t, float)[:, None], r=window)
    near = np.full((len(t), n_near), F, dtype=np.intp)
    for i, idx in enumerate(lists):
        if not idx:
            continue
        idx = np.asarray(idx, dtype=np.intp)
        idx = idx[np.argsort(f_t[idx], kind="stable")]
        if len(idx) > n_near:
            idx = idx[(np.arange(n_near) * len(idx)) // n_near]
        near[i, : len(idx)] = idx
    return near


def transported(failures: FailureSamples, near, t, prior):
    """Failure points as seen from each grid time: p = prior(t) + (x_f - prior(t_f)).

    Args:
        near: shape (T, k) indices from :func:`near_in_time`.

    Returns:
        shape (T, k, Q); padded pairs hold an arbitrary failure (their weight is 0).
    """
    safe = np.minimum(near, len(failures) - 1)
    offset = failures.x - _interp_rows(failures.t, t, prior)
    return prior[:, None, :] + offset[safe]


class SideAvoid:
    """One-sided half-space term ``sum_t sum_k w_tk max(0, n_tk . (X_t - p_tk) + margin)^2``.

    Args:
        points: shape (T, k, Q) transported failure points.
        normals: shape (T, k, Q) unit danger directions.
        weights: shape (T, k) pair weights (0 for padding), including alpha3 / T.
        margin: standardised units, >= 0.
    """

    def __init__(self, points, normals, weights, margin: float):
        self.points = np.asarray(points, float)
        self.normals = np.asarray(normals, float)
        self.weights = np.asarray(weights, float)
        self.margin = float(margin)
        # n . p is fixed: precompute the offset of each half-space.
        self._offset = np.einsum("tkq,tkq->tk", self.normals, self.points) - self.margin

    def value_and_grad(self, X):
        s = np.einsum("tkq,tq->tk", self.normals, X) - self._offset
        v = np.maximum(s, 0.0)
        J = float(np.sum(self.weights * v * v))
        G = np.einsum("tk,tkq->tq", 2.0 * self.weights * v, self.normals)
        return J, G


class HingeAvoid:
    """The previous default: ``sum_t sum_k w_tk max(0, d_max - d_tk)^2`` with the
    space-time distance ``d^2 = |X_t - p_tk|^2 + (d_max lag_tk)^2``.

    Args:
        points: shape (T, k, Q) transported failure points.
        lag: shape (T, k) time offsets over the window.
        weights: shape (T, k) pair weights (0 for padding), including alpha3 / T.
        d_max: standardised units.
    """

    def __init__(self, points, lag, weights, d_max: float):
        self.points = np.asarray(points, float)
        self.weights = np.asarray(weights, float)
        self.d_max = float(d_max)
        self.lag2 = np.where(self.weights > 0, (self.d_max * np.asarray(lag, float)) ** 2, 0.0)

    def value_and_grad(self, X):
        diff = X[:, None, :] - self.points
        d = np.sqrt(np.einsum("tkq,tkq->tk", diff, diff) + self.lag2)
        v = np.maximum(self.d_max - d, 0.0)
        J = float(np.sum(self.weights * v * v))
        coef = -2.0 * self.weights * v / np.maximum(d, 1e-12)
        return J, np.einsum("tk,tkq->tq", coef, diff)


class PaperAvoid:
    """The study's printed term: ``c sum_t sum_f (|X_t - x_f| - d_max)^2`` over every
    failure point (c includes alpha3 / (T F))."""

    def __init__(self, failures, d_max: float, weight: float):
        self.failures = np.asarray(failures, float)
        self.d_max = float(d_max)
        self.weight = float(weight)

    def value_and_grad(self, X):
        d = cdist(X, self.failures)
        r = d - self.d_max
        J = self.weight * float(np.sum(r * r))
        W = 2.0 * self.weight * r / np.maximum(d, 1e-12)
        return J, W.sum(axis=1)[:, None] * X - W @ self.failures
