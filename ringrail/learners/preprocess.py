"""Demonstration preprocessing: validation, DTW alignment, resampling, tangent space.

Pipeline used by every learner's ``fit``::

    demos (T_i, Q), labels (T_i,)  --validate-->  choose a reference demo
        --exact DTW (dtaidistance, C)-->  each demo mapped onto the reference's time
        --linear resampling on normalised time [0, 1]-->  (N, T, Q), labels (N, T)

When to warp (``align="auto"``, the learners' default): DTW for paths in Q >= 2
dimensions, linear resampling only for Q = 1. For a path in space DTW matches each
demo to the reference *along* the path, and a sideways deviation (the ring drifting
towards the wire) stays a deviation. A 1-D signal over time has no "sideways": DTW
explains part of every amplitude error by a time shift (a crest overshoot is matched
to the slope next to the crest), which hides exactly the failures the labels mark.

How the DTW reference is chosen (:func:`choose_reference`): among the successful demos
(no failure label), or among all demos when none succeeded, the one whose length is the
median length (the lower median, then the lowest index). The median-length demo has the
typical pace of the operator, so the other demos are stretched or compressed the
least. A DTW medoid would need all N(N-1)/2 pairwise DTW distances, several times the
cost of the alignment itself, for little gain on demos of one task.

Failure labels travel with the warp: a reference step is labelled failed when *any*
demo sample matched to it was failed, and resampling keeps every failed sample (a
failure is never lost by down-sampling). Besides, the failed raw samples themselves are
returned with the (normalised) reference time they were matched to
(``AlignedDemos.failure_t`` / ``failure_x``): the warp averages the samples matched to
one reference step, so an aligned value labelled failed may lie between a failure and a
good state, while avoidance must use the states where a failure was really observed.

Orientation: :func:`poses_to_features` maps (T, 7) poses ``x y z qw qx qy qz`` to
(T, 6) features ``[x, y, z, L * log(q_ref^-1 q)]`` about the mean rotation of all
demos, where the length ``L`` (metres per radian) puts rotations and positions on one
scale; :func:`features_to_poses` inverts it with the exponential map. The rotation
vectors of each demo are unwrapped in time (:func:`rotations.unwrap_rotvec`), so a
demo whose orientation passes 180 degrees from the mean stays continuous (the exp map
accepts any angle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ringrail._validation import StrOptions, check_scalar, validate_params
from ringrail.errors import DTWBackendError, InvalidParameterError
from ringrail.learners.rotations import (
    as_quaternions,
    mean_rotation,
    quat_exp,
    quat_log,
    unwrap_rotvec,
)

__all__ = [
    "DTWBackendError",
    "AlignedDemos",
    "check_dtw_backend",
    "validate_demos",
    "choose_reference",
    "dtw_path",
    "dtw_window",
    "warp_to_reference",
    "resample",
    "resample_labels",
    "uniform_in_time",
    "align_demos",
    "guard_mask",
    "register_warp",
    "apply_warp",
    "poses_to_features",
    "features_to_poses",
    "quat_log",
    "quat_exp",
    "mean_rotation",
]

ALIGN_METHODS = ("auto", "dtw", "linear")
DTW_BAND = 0.1
REGISTER_BASIS = 3
REGISTER_RIDGE = 0.01
REGISTER_GUARD = 0.5
MAX_SAMPLES = 10_000
"""Largest common time grid: every learner's cost grows with it (GMR, DMM modes and
failure pairs per grid point) and demonstrations sampled finer carry no more shape."""


_DTW_CHECKED = False


def check_dtw_backend() -> None:
    """Fail loudly unless dtaidistance's C extension loads.

    Raises:
        DTWBackendError: ``dtaidistance.dtw_cc`` cannot be imported.
    """
    global _DTW_CHECKED
    if _DTW_CHECKED:
        return
    from dtaidistance import dtw

    ok = dtw.try_import_c(verbose=False)
    try:
        from dtaidistance import dtw_cc  # noqa: F401  (the compiled extension itself)
    except ImportError:
        ok = False
    if not ok:
        raise DTWBackendError(
            "dtaidistance's C library (dtaidistance.dtw_cc) is not available; ringrail refuses "
            "the pure-Python DTW fallback (about 100x slower). Reinstall dtaidistance from a "
            'wheel, or run `python -c "from dtaidistance import dtw; '
            'dtw.try_import_c(verbose=True)"` '
            "for the build error. Use align='linear' to skip DTW."
        )
    _DTW_CHECKED = True


def validate_demos(X, labels=None, *, name_X: str = "X", name_labels: str = "labels"):
    """Check demonstrations and labels; return clean float / bool arrays.

    Args:
        X: a sequence of N >= 1 arrays, each of shape (T_i, Q) (a (T_i,) array is read
            as Q = 1), or one array of shape (N, T, Q). T_i >= 2, one Q for all.
        labels: None (every step successful) or a sequence of N arrays of shape (T_i,),
            True/1 where the step failed.
        name_X, name_labels: argument names used in error messages.

    Returns:
        (demos, labels): lists of N arrays, shapes (T_i, Q) float and (T_i,) bool.

    Raises:
        InvalidParameterError: empty input, wrong shapes, NaN/inf, mismatched Q or label lengths.
    """
    if X is None or isinstance(X, (str, bytes)):
        raise InvalidParameterError(f"{name_X} must be a sequence of (T_i, Q) arrays, got {X!r}")
    if isinstance(X, np.ndarray):
        if X.ndim == 3:
            items = list(X)
        elif X.ndim == 2 and X.dtype != object:
            raise InvalidParameterError(
                f"{name_X} must be a sequence of (T_i, Q) arrays or one (N, T, Q) array, got a "
                "single "
                f"array of shape {X.shape!r}; wrap one demo in a list: [{name_X}]"
            )
        else:
            items = list(X)
    else:
        try:
            items = list(X)
        except TypeError:
            raise InvalidParameterError(
                f"{name_X} must be a sequence of (T_i, Q) arrays, got {X!r}"
            ) from None
    if len(items) == 0:
        raise InvalidParameterError(f"{name_X} must contain at least one demonstration, got {X!r}")
    demos = []
    n_features = None
    for i, item in enumerate(items):
        if np.iscomplexobj(item):
            raise InvalidParameterError(
                f"{name_X}[{i}] must be real, got complex values: casting would drop the imaginary "
                "part"
            )
        try:
            arr = np.array(item, dtype=float)
        except (TypeError, ValueError):
            raise InvalidParameterError(f"{name_X}[{i}] is not a numeric array: {item!r}") from None
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2:
            raise InvalidParameterError(
                f"{name_X}[{i}] must have shape (T, Q), got shape {arr.shape!r}"
            )
        if arr.shape[0] < 2:
            raise InvalidParameterError(
                f"{name_X}[{i}] must have at least 2 time steps, got shape {arr.shape!r}"
            )
        if arr.shape[1] < 1:
            raise InvalidParameterError(
                f"{name_X}[{i}] must have Q >= 1 columns, got shape {arr.shape!r}"
            )
        bad = ~np.isfinite(arr)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise InvalidParameterError(
                f"{name_X}[{i}] contains {int(bad.sum())} NaN/inf value(s); first at "
                f"[{int(r)}, {int(c)}] = {arr[r, c]!r}"
            )
        if n_features is None:
            n_features = arr.shape[1]
        elif arr.shape[1] != n_features:
            raise InvalidParameterError(
                f"{name_X}[{i}] has Q = {arr.shape[1]!r} columns but {name_X}[0] has Q = "
                f"{n_features!r}; "
                "all demonstrations must have the same dimension"
            )
        demos.append(arr)
    if labels is None:
        return demos, [np.zeros(len(d), dtype=bool) for d in demos]
    if isinstance(labels, (str, bytes)):
        raise InvalidParameterError(
            f"{name_labels} must be None or a sequence of (T_i,) arrays, got {labels!r}"
        )
    try:
        lab_items = list(labels)
    except TypeError:
        raise InvalidParameterError(
            f"{name_labels} must be None or a sequence of (T_i,) arrays, got {labels!r}"
        ) from None
    if len(lab_items) != len(demos):
        raise InvalidParameterError(
            f"{name_labels} must have one array per demonstration ({len(demos)}), got "
            f"{len(lab_items)!r}"
        )
    out = []
    for i, (lab, d) in enumerate(zip(lab_items, demos)):
        arr = np.asarray(lab)
        if arr.ndim != 1 or arr.shape[0] != d.shape[0]:
            raise InvalidParameterError(
                f"{name_labels}[{i}] must have shape ({d.shape[0]},) to match {name_X}[{i}], "
                f"got shape {arr.shape!r}"
            )
        if arr.dtype != bool:
            try:
                num = arr.astype(float)
            except (TypeError, ValueError):
                raise InvalidParameterError(
                    f"{name_labels}[{i}] must be boolean, got {lab!r}"
                ) from None
            if not np.all(np.isin(num, (0.0, 1.0))):
                bad = num[~np.isin(num, (0.0, 1.0))][0]
                raise InvalidParameterError(
                    f"{name_labels}[{i}] must be boolean (or 0/1), found {bad!r}"
                )
            arr = num.astype(bool)
        out.append(arr.copy())
    return demos, out


def choose_reference(demos, labels) -> int:
    """Index of the DTW reference: the median-length successful demo (see module doc).

    Args:
        demos: list of (T_i, Q) arrays.
        labels: list of (T_i,) bool arrays.

    Returns:
        Index into ``demos``.
    """
    candidates = [i for i, lab in enumerate(labels) if not lab.any()] or list(range(len(demos)))
    lengths = np.array([len(demos[i]) for i in candidates])
    order = np.argsort(lengths, kind="stable")
    return int(candidates[order[(len(order) - 1) // 2]])


def dtw_window(n_ref: int, n_series: int, band: float | None) -> int | None:
    """The Sakoe-Chiba window (in samples) of a banded DTW, or None for exact DTW.

    ``band`` is a fraction of the longer series; the length difference is added, so
    the band always contains a path from (0, 0) to the last samples.
    """
    if band is None:
        return None
    return abs(n_ref - n_series) + max(2, int(np.ceil(band * max(n_ref, n_series))))


def dtw_path(reference: np.ndarray, series: np.ndarray, band: float | None = DTW_BAND):
    """Multivariate DTW path between two series with dtaidistance's C code.

    Args:
        reference: shape (T_r, Q).
        series: shape (T_s, Q).
        band: Sakoe-Chiba band as a fraction of the longer series (default 0.1,
            :func:`dtw_window`): the C code then keeps only the band of the cost matrix,
            memory and time O(T w) instead of O(T_r T_s); None = exact (unbanded) DTW.

    Returns:
        (i, j): int arrays of equal length L, monotone, i indexing ``reference`` and j
        ``series``, from (0, 0) to (T_r - 1, T_s - 1).
    """
    check_dtw_backend()
    from dtaidistance import dtw

    a = np.ascontiguousarray(reference, dtype=np.double)
    b = np.ascontiguousarray(series, dtype=np.double)
    if a.ndim == 2 and a.shape[1] == 1:
        # dtaidistance takes (T, 1) for a 1-D series but then runs its 1-D kernel on it.
        a, b = a[:, 0].copy(), b[:, 0].copy()
    window = dtw_window(len(a), len(b), band)
    # warping_path_fast runs the compiled ndim kernel on the compact (banded) cost
    # matrix and backtracks in C. (dtw_ndim.warping_path is ~100x slower.)
    kwargs = {} if window is None else {"window": window}
    path = np.asarray(dtw.warping_path_fast(a, b, **kwargs), dtype=int)
    return path[:, 0], path[:, 1]


def warp_to_reference(
    series: np.ndarray, labels: np.ndarray, i: np.ndarray, j: np.ndarray, n_ref: int
):
    """Map a series onto the reference's time axis along a DTW path.

    Samples matched to the same reference step are averaged; a reference step is
    failed when any matched sample failed.

    Args:
        series: shape (T_s, Q).
        labels: shape (T_s,) bool.
        i, j: the path from :func:`dtw_path`.
        n_ref: reference length T_r.

    Returns:
        (warped (T_r, Q), warped_labels (T_r,) bool).
    """
    counts = np.bincount(i, minlength=n_ref).astype(float)
    warped = np.zeros((n_ref, series.shape[1]))
    np.add.at(warped, i, series[j])
    warped /= counts[:, None]
    lab = np.zeros(n_ref, dtype=bool)
    np.logical_or.at(lab, i, labels[j])
    return warped, lab


def resample(series: np.ndarray, n_samples: int) -> np.ndarray:
    """Linear resampling of a (T, Q) series to n_samples points on normalised time [0, 1].

    Returns:
        shape (n_samples, Q).
    """
    series = np.asarray(series, dtype=float)
    t_old = np.linspace(0.0, 1.0, len(series))
    t_new = np.linspace(0.0, 1.0, n_samples)
    return np.stack([np.interp(t_new, t_old, series[:, q]) for q in range(series.shape[1])], axis=1)


def uniform_in_time(series: np.ndarray, labels: np.ndarray, t: np.ndarray):
    """Resample a series recorded at times t (increasing) to uniform time, same length.

    Args:
        series: shape (T, Q).
        labels: shape (T,) (bool-like; kept at the nearest original sample, and no
            failed sample is dropped).
        t: shape (T,) strictly increasing times.

    Returns:
        (series (T, Q), labels (T,) bool) on ``linspace(t[0], t[-1], T)``.
    """
    t = np.asarray(t, dtype=float)
    grid = np.linspace(t[0], t[-1], len(t))
    out = np.stack([np.interp(grid, t, series[:, q]) for q in range(series.shape[1])], axis=1)
    lab = np.asarray(labels).astype(bool)
    nearest = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    nearest = np.where(grid - t[nearest - 1] < t[nearest] - grid, nearest - 1, nearest)
    new_lab = lab[nearest]
    dt = (t[-1] - t[0]) / (len(t) - 1)
    new_lab[np.clip(np.rint((t[lab] - t[0]) / dt).astype(int), 0, len(t) - 1)] = True
    return out, new_lab


def resample_labels(labels: np.ndarray, n_samples: int) -> np.ndarray:
    """Resample (T,) bool labels to n_samples on normalised time, never dropping a failure.

    A new step is failed when its nearest old step failed, or when any failed old step
    has it as nearest new step (so down-sampling keeps isolated failures).

    Returns:
        shape (n_samples,) bool.
    """
    labels = np.asarray(labels, dtype=bool)
    n_old = len(labels)
    t_old = np.linspace(0.0, 1.0, n_old)
    t_new = np.linspace(0.0, 1.0, n_samples)
    out = labels[np.rint(t_new * (n_old - 1)).astype(int)].copy()
    out[np.rint(t_old[labels] * (n_samples - 1)).astype(int)] = True
    return out


@dataclass(frozen=True)
class AlignedDemos:
    """Demonstrations on one normalised time grid.

    Attributes:
        Y: shape (N, T, Q) aligned, resampled demos.
        labels: shape (N, T) bool failure labels.
        t: shape (T,) normalised time in [0, 1].
        reference: index of the DTW reference demo (-1 for linear alignment).
        failed: shape (N,) bool, demo contains any failure label.
        failure_t: shape (F,) normalised time at which each failed raw sample was
            matched (its mean matched reference time under DTW).
        failure_x: shape (F, Q) the failed raw samples themselves (not averaged by the
            warp: the states where failure was actually observed).
        failure_demo: shape (F,) index of the demo each failure sample comes from.
        failure_index: shape (F,) index of each failure sample within its demo.
    """

    Y: np.ndarray
    labels: np.ndarray
    t: np.ndarray
    reference: int
    failed: np.ndarray
    failure_t: np.ndarray
    failure_x: np.ndarray
    failure_demo: np.ndarray
    failure_index: np.ndarray


def align_demos(
    demos,
    labels,
    *,
    method: str = "dtw",
    n_samples: int | None = None,
    reference: int | None = None,
    dtw_band: float | None = DTW_BAND,
):
    """Align validated demos onto one time grid.

    Args:
        demos: list of N arrays (T_i, Q) (already validated, e.g. by :func:`validate_demos`).
        labels: list of N (T_i,) bool arrays.
        method: "dtw" (exact DTW to the reference, then resampling), "linear" (only
            resampling each demo on normalised time) or "auto" ("dtw" when Q >= 2,
            "linear" when Q = 1; see the module doc).
        n_samples: points of the output grid T (at most :data:`MAX_SAMPLES`); None uses
            the reference's length, capped at :data:`MAX_SAMPLES`.
        dtw_band: see :func:`dtw_path` (None = exact DTW).
        reference: reference index; None uses :func:`choose_reference`.

    Returns:
        :class:`AlignedDemos`.
    """
    validate_params({"align": method}, {"align": [StrOptions(ALIGN_METHODS)]})
    if method == "auto":
        method = "dtw" if demos[0].shape[1] >= 2 else "linear"
    ref = choose_reference(demos, labels) if reference is None else int(reference)
    if n_samples is None:
        n_samples = min(len(demos[ref]), MAX_SAMPLES)
    if method == "dtw":
        n_ref = len(demos[ref])
        # DTW is run on isotropically scaled data so that its cost is independent of
        # the units; isotropic scaling leaves the optimal path unchanged anyway.
        stacked = np.concatenate(demos, axis=0)
        scale = float(np.sqrt(np.mean(np.var(stacked, axis=0)))) or 1.0
        centre = stacked.mean(axis=0)
        ref_z = (demos[ref] - centre) / scale
        warped, warped_lab, f_times = [], [], []
        for k, (d, lab) in enumerate(zip(demos, labels)):
            if k == ref:
                w, wl = d, lab
                f_times.append(np.flatnonzero(lab) / (n_ref - 1))
            else:
                i, j = dtw_path(ref_z, (d - centre) / scale, band=dtw_band)
                w, wl = warp_to_reference(d, lab, i, j, n_ref)
                # Mean reference time matched to each demo sample j.
                t_of_j = np.bincount(j, weights=i, minlength=len(d)) / np.bincount(
                    j, minlength=len(d)
                )
                f_times.append(t_of_j[lab] / (n_ref - 1))
            warped.append(w)
            warped_lab.append(wl)
    else:
        warped, warped_lab = demos, labels
        f_times = [np.flatnonzero(lab) / (len(lab) - 1) for lab in labels]
        ref = -1 if reference is None else ref
    Y = np.stack([resample(w, n_samples) for w in warped])
    L = np.stack([resample_labels(lab, n_samples) for lab in warped_lab])
    Q = demos[0].shape[1]
    return AlignedDemos(
        Y=Y,
        labels=L,
        t=np.linspace(0.0, 1.0, n_samples),
        reference=ref,
        failed=np.asarray(L.any(axis=1)),
        failure_t=np.concatenate(f_times) if f_times else np.zeros(0),
        failure_x=np.concatenate([d[lab] for d, lab in zip(demos, labels)])
        if demos
        else np.zeros((0, Q)),
        failure_demo=np.concatenate(
            [np.full(int(lab.sum()), k) for k, lab in enumerate(labels)]
        ).astype(int),
        failure_index=np.concatenate([np.flatnonzero(lab) for lab in labels]).astype(int),
    )


def guard_mask(labels: np.ndarray, grow: float = REGISTER_GUARD) -> np.ndarray:
    """Steps usable for registration: not failed, and not beside a failed stretch.

    A failure label marks only where the deviation crossed the line; the deviation rises
    and falls on either side of the labelled stretch. Each stretch is therefore widened
    on both sides by ``grow`` times its own length (so the guard scales with the
    failure, not with a fixed time constant).

    Args:
        labels: shape (T,) bool.
        grow: widening of each failed stretch on each side, as a fraction of its length.

    Returns:
        shape (T,) bool, True where the sample may be used.
    """
    labels = np.asarray(labels, dtype=bool)
    bad = labels.copy()
    idx = np.flatnonzero(labels)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1)
        starts = np.r_[idx[0], idx[breaks + 1]]
        ends = np.r_[idx[breaks], idx[-1]]
        for a, b in zip(starts, ends):
            e = int(np.ceil(grow * (b - a + 1)))
            bad[max(0, a - e) : b + e + 1] = True
    return ~bad


def register_warp(
    reference: np.ndarray,
    series: np.ndarray,
    weights: np.ndarray,
    n_basis: int = REGISTER_BASIS,
    ridge: float = REGISTER_RIDGE,
) -> np.ndarray:
    """Smooth monotone time warp that maps a series onto a reference (curve registration).

    Both are sampled on the same normalised grid s = linspace(0, 1, T). The warp gives
    the reference time of each series sample::

        g(s) = s + sum_k c_k sin(k pi s) / (k pi),   k = 1 .. n_basis,

    so g(0) = 0, g(1) = 1, and g'(s) = 1 + sum_k c_k cos(k pi s) > 0 for
    |c_k| <= 0.8 / n_basis (monotone). The coefficients minimise
    sum_s w_s |x(s) - r(g(s))|^2 + ridge T sum_k c_k^2 (scipy least squares, analytic
    Jacobian): a low-dimensional warp can shift a demo's pace but cannot absorb a
    localised deviation the way DTW does, and the weights leave the failures out.

    Args:
        reference: shape (T, Q) the reference curve on the grid (smooth, e.g. a GMR mean).
        series: shape (T, Q) the series on the grid.
        weights: shape (T,) >= 0, e.g. :func:`guard_mask` of the series' labels.
        n_basis: number of sine terms.
        ridge: penalty on the coefficients (per sample), in squared data units.

    Returns:
        shape (T,) g(s), strictly increasing from 0 to 1 (the identity if fewer usable
        samples than coefficients).
    """
    from scipy.optimize import least_squares

    reference = np.asarray(reference, dtype=float)
    series = np.asarray(series, dtype=float)
    T, Q = series.shape
    s = np.linspace(0.0, 1.0, T)
    k = np.arange(1, n_basis + 1)
    basis = np.sin(np.pi * np.outer(s, k)) / (np.pi * k)  # (T, K)
    w = np.sqrt(np.clip(np.asarray(weights, dtype=float), 0.0, None))
    if np.count_nonzero(w) <= n_basis:
        return s
    slope = np.gradient(reference, s, axis=0)  # (T, Q)

    def at(g, values):
        return np.stack([np.interp(g, s, values[:, q]) for q in range(Q)], axis=1)

    def residuals(c):
        g = s + basis @ c
        fit = (w[:, None] * (series - at(g, reference))).ravel()
        return np.concatenate([fit, np.sqrt(ridge * T) * c])

    def jacobian(c):
        g = s + basis @ c
        d = -(w[:, None] * at(g, slope))[:, :, None] * basis[:, None, :]  # (T, Q, K)
        return np.vstack([d.reshape(T * Q, n_basis), np.sqrt(ridge * T) * np.eye(n_basis)])

    bound = 0.8 / n_basis
    res = least_squares(
        residuals, np.zeros(n_basis), jac=jacobian, bounds=(-bound, bound), method="trf"
    )
    return s + basis @ res.x


def apply_warp(series: np.ndarray, labels: np.ndarray, g: np.ndarray):
    """Resample a series onto the reference grid through the warp g of :func:`register_warp`.

    Args:
        series: shape (T, Q) on the grid s.
        labels: shape (T,) bool.
        g: shape (T,) increasing reference time of each sample.

    Returns:
        (warped (T, Q), warped_labels (T,) bool): the series at reference times
        linspace(0, 1, T); a reference step is failed when a series sample on either
        side of it failed, so no failure is lost.
    """
    T = len(g)
    grid = np.linspace(0.0, 1.0, T)
    pos = np.interp(grid, g, grid) * (T - 1)  # series index of each reference step
    warped = np.stack(
        [np.interp(pos, np.arange(T), series[:, q]) for q in range(series.shape[1])], axis=1
    )
    labels = np.asarray(labels, dtype=bool)
    lo = np.floor(pos).astype(int)
    out = labels[lo] | labels[np.minimum(lo + 1, T - 1)]
    # A failed sample whose neighbours on the reference grid both fall elsewhere (a
    # compressed stretch) still marks its nearest reference step.
    out[np.clip(np.rint(g[labels] * (T - 1)).astype(int), 0, T - 1)] = True
    return warped, out


def poses_to_features(poses, rotation_length: float = 0.01, q_ref=None):
    """Poses -> tangent-space features.

    Args:
        poses: list of N arrays of shape (T_i, 7): x y z qw qx qy qz.
        rotation_length: metres per radian applied to the rotation vectors (a rotation
            of theta rad about the ring centre moves points at this radius by about
            theta * rotation_length metres).
        q_ref: shape (4,) tangent point; None uses the mean rotation of all samples.

    Returns:
        (features, q_ref): list of (T_i, 6) arrays, and the (4,) tangent point.
    """
    rotation_length = check_scalar(rotation_length, "rotation_length", min_val=0, closed="neither")
    arrs = []
    for i, p in enumerate(poses):
        a = np.asarray(p, dtype=float)
        if a.ndim != 2 or a.shape[1] != 7:
            raise InvalidParameterError(f"pose[{i}] must have shape (T, 7), got shape {a.shape!r}")
        if not np.all(np.isfinite(a)):
            raise InvalidParameterError(f"pose[{i}] contains NaN/inf values")
        arrs.append(a)
    if not arrs:
        raise InvalidParameterError(f"poses must contain at least one demonstration, got {poses!r}")
    if q_ref is None:
        q_ref = mean_rotation(np.concatenate([a[:, 3:] for a in arrs]))
    q_ref = as_quaternions(q_ref, "q_ref")[0]
    # Each demo's rotation vectors are unwrapped along time, so orientations more than
    # 180 degrees from the mean (a ring carried round a sharp bend) stay continuous.
    feats = [
        np.hstack(
            [a[:, :3], rotation_length * unwrap_rotvec(quat_log(a[:, 3:], q_ref, warn=False))]
        )
        for a in arrs
    ]
    return feats, q_ref


def features_to_poses(features, q_ref, rotation_length: float = 0.01) -> np.ndarray:
    """Inverse of :func:`poses_to_features` for one trajectory.

    Args:
        features: shape (T, 6).
        q_ref: shape (4,).
        rotation_length: the value used by :func:`poses_to_features`.

    Returns:
        shape (T, 7) poses with unit quaternions (signs continuous in time).
    """
    rotation_length = check_scalar(rotation_length, "rotation_length", min_val=0, closed="neither")
    f = np.asarray(features, dtype=float)
    if f.ndim != 2 or f.shape[1] != 6:
        raise InvalidParameterError(f"features must have shape (T, 6), got shape {f.shape!r}")
    return np.hstack([f[:, :3], quat_exp(f[:, 3:] / rotation_length, q_ref)])
