"""Gaussian mixture over (t, x) and Gaussian Mixture Regression (GMR); the ``gmm`` learner.

The mixture is fitted by scikit-learn's EM (:class:`sklearn.mixture.GaussianMixture`,
full covariances), initialised from equal slices of time (deterministic), ``tol=1e-3``
(``tol=1e-2`` during the K search).

Number of components K, searched on the grid K = 1 .. 6, then steps of ~25 % (8, 10, 13,
17, 22, 28, 35, 44, 55, 69, 87, ...) up to ``max_components`` (a cap, not a request),
each candidate scored on an evenly strided (in time) subsample of at most
``bic_samples`` points (default 2000) by one of three ``selection`` criteria:

``"reproduction"`` (the ``gmm`` learner's default)
    the held-out reproduction error: the demonstrations are split into two folds of
    alternating demos; a mixture with K components is fitted on each fold and its GMR
    mean is compared with the other fold's samples (mean squared distance, both folds
    summed). This is what a reproduction is judged by, and whole demos held out are the
    only honest test: neighbouring samples of one demo are nearly copies. The error
    falls steeply while a bend lacks components and then stays flat, so the grid is
    walked upwards until two grid points in a row improve the best score by less than
    1 %, and the lowest score wins. On the ring task's development sets it picks
    K ~ 44-63 on the default rail (34 cm of wire) and ~ 28-44 on the shorter
    development rails, against BIC's 17-28. Where the demos differ widely the
    error's floor (their spread) hides what a bend gains and the walk stops early
    (K = 8 on one 5-of-5-failed development set); with ``max_components=40`` it stops
    at the cap on the default rail, and did no better there than a fixed K = 40.
``"bic"`` (the default of the mixtures inside ``tlfsd`` and ``proposed``)
    the Bayesian information criterion on the subsample, searched coarse-to-fine: the
    roughly doubling grid points 1, 2, 4, 8, 17, 35 and the cap until BIC rises, then
    the better neighbour while BIC falls. A trajectory's samples are strongly
    correlated (consecutive samples, and each operator's smooth deviation from the
    mean path), so the likelihood gain of a finer mean path is small against the
    penalty, and BIC under-fits long winding paths: K ~ 22 on the default rail, whose
    GMR then cuts the bends (kinematic minimum clearance of the reproduction < 0 on
    29 of 54 development sets, against 21 of 54 with "reproduction"). An effective
    sample size would raise the penalty relative to the fit and pick even fewer.
``"heldout"``
    minus the log-likelihood of the held-out fold under the other fold's mixture. It
    punishes the narrow covariances that a fold of two or three demos gives a fine
    mixture, and picked K = 2-5 on the default rail's development sets (0/8 rollouts).

The held-out criteria need >= 2 demonstrations (``groups``), else BIC is used; their
cap is also bounded by the smaller fold (about d = Q + 1 samples per component).
Search fits stop after 50 EM iterations or at ``tol=1e-2``. The chosen K is refitted
(``tol=1e-3``, warm-started from the search fit) on at most 4000 (strided) samples when
the data have more samples than the subsample, or when the search fit had not
converged; otherwise (e.g. the 2-D study's 6 x 200 samples) the search fit is kept:
refitting those at ``tol=1e-3`` moved the 2-D study's mean RMSEs (seeds 0-7) by at most
0.0011 (``gmm`` on the sine, 0.0709 -> 0.0698). Each component is locally linear in t,
so a long, winding path needs many: a cap of 12 cut the default rail's bends enough to
touch the wire.

``reg_covar`` (default 1e-6, in the learner's standardised units: a standard deviation
of 0.1 % of the data's spread) is added to every covariance diagonal, *time included*.
It must stay far below a component's time variance (~(1/K)^2 / 12, 5e-5 for K = 40):
regularising S_tt shrinks every component's slope S_xt / S_tt, and 1e-4 flattened the
ring reproductions by millimetres.

GMR conditions the joint on time t, with the responsibilities h_k (not pi_k alone)::

    h_k(t)    = pi_k N(t | mu_t,k, S_tt,k) / sum_j pi_j N(t | mu_t,j, S_tt,j)   (in log space)
    mu_k(t)   = mu_x,k + S_xt,k S_tt,k^-1 (t - mu_t,k)
    S_k       = S_xx,k - S_xt,k S_tt,k^-1 S_tx,k
    mu(t)     = sum_k h_k(t) mu_k(t)
    Sigma(t)  = sum_k h_k(t) (S_k + mu_k(t) mu_k(t)^T) - mu(t) mu(t)^T

(the study's printed formula weights by pi_k and drops the spread of the means).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import numbers
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.special import logsumexp
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from ringrail._validation import Interval, StrOptions, check_scalar, validate_params
from ringrail.errors import InvalidParameterError
from ringrail.learners.base import BaseLearner, register_learner

__all__ = ["GMR", "GMMSettings", "fit_time_gmm", "fit_gmr", "GMMLearner"]


@dataclass(frozen=True)
class GMR:
    """Gaussian Mixture Regression of x on the first ``n_in`` columns of a joint GMM.

    Attributes:
        weights: shape (K,).
        means: shape (K, n_in + Q).
        covariances: shape (K, n_in + Q, n_in + Q).
        n_in: number of input dimensions (1 for time).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_in: int = 1

    @classmethod
    def from_mixture(cls, gm: GaussianMixture, n_in: int = 1) -> GMR:
        """Build from a fitted scikit-learn GaussianMixture (covariance_type="full")."""
        return cls(np.array(gm.weights_), np.array(gm.means_), np.array(gm.covariances_), n_in)

    @property
    def n_components(self) -> int:
        return len(self.weights)

    def components(self, t):
        """Per-component conditionals at the inputs t.

        Args:
            t: shape (n,) (n_in = 1) or (n, n_in).

        Returns:
            (log_h, mu_k, S_k): log responsibilities (n, K); conditional means
            (n, K, Q); conditional covariances (K, Q, Q) (independent of t).
        """
        t = np.asarray(t, dtype=float)
        if t.ndim == 1:
            t = t[:, None]
        i = self.n_in
        mu_in = self.means[:, :i]  # (K, i)
        mu_out = self.means[:, i:]  # (K, Q)
        S_ii = self.covariances[:, :i, :i]
        S_oi = self.covariances[:, i:, :i]
        S_oo = self.covariances[:, i:, i:]
        S_ii_inv = np.linalg.inv(S_ii)
        diff = t[:, None, :] - mu_in[None, :, :]  # (n, K, i)
        maha = np.einsum("nki,kij,nkj->nk", diff, S_ii_inv, diff)
        _, logdet = np.linalg.slogdet(S_ii)
        log_n = -0.5 * (maha + logdet[None, :] + i * np.log(2 * np.pi))
        log_w = np.log(self.weights)[None, :] + log_n
        log_h = log_w - logsumexp(log_w, axis=1, keepdims=True)
        gain = np.einsum("koi,kij->koj", S_oi, S_ii_inv)  # (K, Q, i)
        mu_k = mu_out[None, :, :] + np.einsum("koj,nkj->nko", gain, diff)
        S_k = S_oo - np.einsum("koj,kpj->kop", gain, S_oi)
        return log_h, mu_k, S_k

    def predict(self, t, return_cov: bool = False):
        """Conditional mean (and covariance) of x given t.

        Args:
            t: shape (n,) or (n, n_in).
            return_cov: also return the conditional covariance.

        Returns:
            mean (n, Q), and with ``return_cov`` cov (n, Q, Q).
        """
        log_h, mu_k, S_k = self.components(t)
        h = np.exp(log_h)
        mean = np.einsum("nk,nko->no", h, mu_k)
        if not return_cov:
            return mean
        second = np.einsum("nk,kop->nop", h, S_k) + np.einsum("nk,nko,nkp->nop", h, mu_k, mu_k)
        cov = second - np.einsum("no,np->nop", mean, mean)
        cov = 0.5 * (cov + np.transpose(cov, (0, 2, 1)))
        return mean, cov


def _time_binned_init(data: np.ndarray, k: int, reg_covar: float):
    """Initial parameters from k equal slices of time (column 0): deterministic, and a
    good start for trajectories, where each component should own a stretch of time."""
    order = np.argsort(data[:, 0], kind="stable")
    chunks = np.array_split(order, k)
    d = data.shape[1]
    weights = np.array([len(c) for c in chunks], dtype=float)
    weights /= weights.sum()
    means = np.stack([data[c].mean(axis=0) for c in chunks])
    precisions = np.empty((k, d, d))
    for n, c in enumerate(chunks):
        cov = np.cov(data[c], rowvar=False) if len(c) > 1 else np.zeros((d, d))
        cov = np.atleast_2d(cov) + reg_covar * np.eye(d)
        precisions[n] = np.linalg.inv(cov)
    return weights, means, precisions


def _grid_ks(k_max: int) -> list[int]:
    """The K grid: every K up to 6, then steps of about 25 % (8, 10, 13, 17, 22, 28,
    35, ...), always ending at the cap."""
    ks = []
    k = 1
    while k < k_max:
        ks.append(k)
        k = k + 1 if k < 6 else int(np.ceil(k * 1.25))
    ks.append(k_max)
    return ks


def _fold_masks(groups: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Two folds of alternating demonstrations: [(train, test), (test, train)] masks, or
    None with fewer than two demonstrations."""
    ids = np.unique(groups)
    if len(ids) < 2:
        return None
    test = np.isin(groups, ids[1::2])
    return [(~test, test), (test, ~test)]


def fit_time_gmm(
    t: np.ndarray,
    Z: np.ndarray,
    *,
    max_components: int = 40,
    reg_covar: float = 1e-6,
    bic_samples: int = 2000,
    n_components: int | None = None,
    seed: int = 0,
    max_iter: int = 100,
    max_fit_samples: int = 4000,
    selection: str = "bic",
    groups: np.ndarray | None = None,
) -> tuple[GaussianMixture, dict]:
    """Fit a full-covariance GMM on the joint samples (t, Z), K chosen by BIC, by
    held-out likelihood or by held-out reproduction error.

    Args:
        t: shape (n,) inputs (normalised time).
        Z: shape (n, Q) outputs.
        max_components: cap of the K search.
        reg_covar: added to covariance diagonals.
        bic_samples: size of the evenly strided (in time order) subsample the search
            scores K on.
        n_components: fixed K (skips the search) when not None.
        seed: integer seed for scikit-learn.
        max_iter: EM iteration limit.
        max_fit_samples: the final refit uses at most this many samples (evenly
            strided in time order; neighbouring samples of a trajectory carry almost
            the same information).
        selection: "bic"; "heldout": minus the log-likelihood of held-out
            demonstrations; or "reproduction": the mean squared distance of held-out
            demonstrations from the GMR mean of the others. Both held-out scores use
            two folds of alternating demos (``groups``), each scored by mixtures fitted
            on the other fold: neighbouring samples of one demo are nearly copies of
            each other, so only whole demos held out measure how well K generalises.
            Both need >= 2 groups, else BIC is used. See the module doc.
        groups: shape (n,) demo index of each sample (for the held-out selections).

    Returns:
        (mixture, info) where info has "bic" {K: score} (the selection's score, lower
        is better; with a fixed ``n_components`` only its BIC, or nothing for the
        held-out selections), "selection" (the one used) and "n_components".
    """
    if selection not in SELECTIONS:
        raise InvalidParameterError(f"selection must be one of {SELECTIONS!r}, got {selection!r}")
    data = np.column_stack([np.asarray(t, float), np.asarray(Z, float)])
    n, d = data.shape
    if groups is not None and np.shape(groups) != (n,):
        raise InvalidParameterError(
            f"groups must have shape ({n},) (one demo index per sample), got shape "
            f"{np.shape(groups)!r}"
        )
    order = np.argsort(data[:, 0], kind="stable")
    stride = max(1, int(np.ceil(n / bic_samples)))
    sub = data[order[::stride]]
    folds = None
    if selection != "bic" and groups is not None:
        folds = _fold_masks(np.asarray(groups)[order[::stride]])
    if folds is None:
        selection = "bic"
    # A full covariance in d = Q + 1 dimensions needs about d samples: more components
    # than that are unidentifiable. The search is capped there (max_components is a
    # cap, not a request), on the smaller training fold for the held-out selections;
    # a fixed n_components above it is refused.
    per_component = max(2, d)
    k_max_fixed = max(1, len(sub) // per_component)
    k_max_search = k_max_fixed
    if folds is not None:
        k_max_search = max(1, min(int(train.sum()) for train, _ in folds) // per_component)
    k_max = min(int(max_components), k_max_search)
    scores: dict[int, float] = {}
    fits: dict[int, GaussianMixture] = {}
    pairs = folds or []

    def em(rows, k):
        k_eff = min(k, len(rows))
        w0, m0, p0 = _time_binned_init(rows, k_eff, reg_covar)
        return GaussianMixture(
            n_components=k_eff,
            covariance_type="full",
            reg_covar=reg_covar,
            max_iter=search_iter,
            tol=search_tol,
            weights_init=w0,
            means_init=m0,
            precisions_init=p0,
            random_state=seed,
        ).fit(rows)

    def fitted(k: int) -> GaussianMixture:
        if k not in fits:
            fits[k] = em(sub, k)
        return fits[k]

    def evaluate(k: int) -> float:
        if k in scores:
            return scores[k]
        if selection == "bic":
            scores[k] = float(fitted(k).bic(sub))
        elif selection == "heldout":
            scores[k] = -sum(
                (float(em(sub[train], k).score_samples(sub[test]).sum()) for train, test in pairs),
                0.0,
            )
        else:  # "reproduction"
            err = 0.0
            for train, test in pairs:
                mean = GMR.from_mixture(em(sub[train], k)).predict(sub[test, 0])
                err += float(np.sum((sub[test, 1:] - mean) ** 2))
            scores[k] = err / len(sub)
        return scores[k]

    search_iter = min(max_iter, 50)
    search_tol = 1e-2

    # Every matrix is tiny (d x d): multi-threaded BLAS only adds synchronisation (the
    # learners' fit limits it too; this covers direct calls).
    with threadpool_limits(limits=1, user_api="blas"), warnings.catch_warnings():
        # EM on tiny or degenerate subsamples may stop at max_iter; the score still ranks it.
        warnings.simplefilter("ignore", ConvergenceWarning)
        if n_components is not None:
            best = int(n_components)
            if best > k_max_fixed:
                raise InvalidParameterError(
                    f"n_components={n_components!r} needs at least {best * per_component} "
                    f"samples (each full-covariance component needs about {per_component}), "
                    f"but the fit uses {len(sub)}; choose n_components <= {k_max_fixed} or "
                    "None (search)"
                )
            if selection == "bic":
                evaluate(best)  # its BIC is reported; the held-out scores would cost fits
        elif selection == "reproduction":
            best = _search_plateau(_grid_ks(k_max), evaluate)
        else:
            best = _search_minimum(_grid_ks(k_max), evaluate)
        start = fitted(best)
        fit_stride = max(1, int(np.ceil(n / max_fit_samples)))
        if fit_stride < stride or not start.converged_:
            full = GaussianMixture(
                n_components=start.n_components,
                covariance_type="full",
                reg_covar=reg_covar,
                max_iter=max_iter,
                tol=1e-3,
                weights_init=start.weights_,
                means_init=start.means_,
                precisions_init=start.precisions_,
                random_state=seed,
            ).fit(data[order[::fit_stride]])
        else:
            full = start
    return full, {"bic": scores, "selection": selection, "n_components": int(full.n_components)}


def _search_minimum(grid: list[int], evaluate) -> int:
    """K of the lowest score found by a coarse-to-fine search of ``grid``.

    A coarse pass on the roughly doubling grid points (1, 2, 4, 8, 17, 35, cap) until the
    score rises, then a local search around the coarse optimum: step to the better grid
    neighbour while the score keeps falling.
    """
    coarse = sorted(set([k for k in grid if k in (1, 2, 4)] + grid[6::3] + [grid[-1]]))
    found = coarse[0]
    evaluate(found)
    for k in coarse[1:]:
        if evaluate(k) >= evaluate(found):
            break
        found = k
    i = grid.index(found)
    for step in (-1, 1):
        j = i + step
        while 0 <= j < len(grid) and evaluate(grid[j]) < evaluate(found):
            found = grid[j]
            j += step
    return found


def _search_plateau(grid: list[int], evaluate) -> int:
    """K of the lowest score on ``grid``, walked upwards until the score has reached its
    plateau: stop once two grid points in a row fail to improve the best score by
    ``PLATEAU_RTOL`` (the reproduction error falls steeply while components are missing
    and then stays flat, so a long walk only costs time)."""
    best = grid[0]
    evaluate(best)
    stale = 0
    for k in grid[1:]:
        value = evaluate(k)
        if value < (1.0 - PLATEAU_RTOL) * evaluate(best):
            stale = 0
        else:
            stale += 1
        if value < evaluate(best):
            best = k
        if stale >= 2:
            break
    return best


# Relative improvement of the held-out reproduction error below which a larger K counts
# as the plateau (see _search_plateau).
PLATEAU_RTOL = 0.01


@dataclass(frozen=True)
class GMMSettings:
    """The GMM hyper-parameters the learners share (see the module doc).

    Attributes:
        max_components: cap of the component search.
        reg_covar: covariance regularisation (standardised units).
        bic_samples: subsample size of the search.
        n_components: fixed K, or None to search.
        selection: how the search scores K: "bic" (the default here, used by the
            mixtures inside ``tlfsd`` and ``proposed``), "heldout" or "reproduction"
            (the ``gmm`` learner's default), see :func:`fit_time_gmm`.
    """

    max_components: int = 40
    reg_covar: float = 1e-6
    bic_samples: int = 2000
    n_components: int | None = None
    selection: str = "bic"

    def validate(self) -> GMMSettings:
        """Raise InvalidParameterError naming the bad setting; returns self."""
        validate_params(dataclasses.asdict(self), {**GMM_CONSTRAINTS, **_SELECTION_CONSTRAINTS})
        return self


# Identical fits within one process are made once: tlfsd's success mixture is the
# proposed method's prior, and both fit the same failure mixture, when an evaluation
# fits the learners one after the other on the same demonstrations. The EM is
# deterministic (time-sliced initialisation; the seed does not change the result), so
# the key is the data and the settings.
_FIT_CACHE: OrderedDict = OrderedDict()
_FIT_CACHE_SIZE = 8


def _cache_key(t, Z, settings: GMMSettings, groups) -> str:
    h = hashlib.sha1()
    for a in (
        np.ascontiguousarray(t, float),
        np.ascontiguousarray(Z, float),
        np.asarray(groups, float),
    ):
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    h.update(repr(settings).encode())
    return h.hexdigest()


def fit_gmr(
    settings: GMMSettings,
    t: np.ndarray,
    Z: np.ndarray,
    rng: np.random.Generator,
    groups: np.ndarray | None = None,
) -> tuple[GMR, dict]:
    """:func:`fit_time_gmm` with the given settings, cached on data + settings.

    Args:
        settings: the GMM hyper-parameters.
        t: shape (n,) normalised times.
        Z: shape (n, Q) samples.
        rng: the fit's generator; one integer is drawn from it for scikit-learn (drawn
            on a cache hit too, so later draws do not depend on the cache).
        groups: shape (n,) demo index of each sample (the held-out selections).

    Returns:
        (gmr, info): the :class:`GMR` of the fitted mixture and ``fit_time_gmm``'s info.
    """
    seed = int(rng.integers(2**31 - 1))
    key = _cache_key(t, Z, settings, () if groups is None else groups)
    if key in _FIT_CACHE:
        _FIT_CACHE.move_to_end(key)
        gmr, info = _FIT_CACHE[key]
        return gmr, copy.deepcopy(info)
    gm, info = fit_time_gmm(
        t,
        Z,
        max_components=settings.max_components,
        reg_covar=settings.reg_covar,
        bic_samples=settings.bic_samples,
        n_components=settings.n_components,
        seed=seed,
        selection=settings.selection,
        groups=groups,
    )
    gmr = GMR.from_mixture(gm)
    _FIT_CACHE[key] = (gmr, copy.deepcopy(info))
    while len(_FIT_CACHE) > _FIT_CACHE_SIZE:
        _FIT_CACHE.popitem(last=False)
    return gmr, info


SELECTIONS = ("bic", "heldout", "reproduction")

# The GMM hyper-parameters every learner has; each adds them to its constraints.
GMM_CONSTRAINTS: dict[str, list] = {
    "max_components": [Interval(numbers.Integral, 1, None, closed="left")],
    "reg_covar": [Interval(numbers.Real, 0, None, closed="neither")],
    "bic_samples": [Interval(numbers.Integral, 10, None, closed="left")],
    "n_components": [Interval(numbers.Integral, 1, None, closed="left"), None],
}
_SELECTION_CONSTRAINTS: dict[str, list] = {"selection": [StrOptions(SELECTIONS)]}


@register_learner("gmm")
class GMMLearner(BaseLearner):
    """Baseline: one GMM over (t, x) on *all* demonstrations, failed ones included;
    the reproduction is the GMR conditional mean.

    Args:
        max_components: cap of the search over K (default 100; the search stops at
            the held-out error's plateau well below it, see the module doc).
        reg_covar: covariance regularisation in standardised units (default 1e-6).
        bic_samples: subsample size for the search (default 2000).
        n_components: fix K instead of choosing it (default None).
        selection: how K is chosen: "reproduction" (default: held-out GMR
            reproduction error), "bic" or "heldout" (held-out likelihood); see
            :func:`fit_time_gmm`. ``selection="bic", max_components=40`` is the
            previous default (and what ``tlfsd``/``proposed`` use for their mixtures).
        align: "auto" (default: "dtw" for Q >= 2, "linear" for Q = 1), "dtw" or "linear"
            (see :mod:`ringrail.learners.preprocess`).
        dtw_band: Sakoe-Chiba band of the DTW as a fraction of the longer demo (default
            0.1: memory and time O(T w)); None = exact DTW (memory O(T^2)).
        n_samples: length of the common time grid (at most 10,000); None = the
            reference demo's length (capped at 10,000).
        random_state: None, int or numpy Generator.

    Fitted attributes (besides :class:`BaseLearner`'s): ``gmr_`` (:class:`GMR` in
    standardised units), ``n_components_``, ``bic_`` ({K: score} of the selection,
    lower is better), ``selection_`` (the criterion used: "bic" when the held-out ones
    had fewer than two demos).
    """

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **BaseLearner._parameter_constraints,
        **GMM_CONSTRAINTS,
        **_SELECTION_CONSTRAINTS,
    }

    def __init__(
        self,
        max_components: int = 100,
        reg_covar: float = 1e-6,
        bic_samples: int = 2000,
        n_components: int | None = None,
        selection: str = "reproduction",
        align: str = "auto",
        dtw_band: float | None = 0.1,
        n_samples: int | None = None,
        random_state=None,
    ):
        self.selection = selection
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.bic_samples = bic_samples
        self.n_components = n_components
        self.align = align
        self.dtw_band = dtw_band
        self.n_samples = n_samples
        self.random_state = random_state

    def _fit_aligned(self, Z, aligned, rng):
        t = aligned.t  # the baseline ignores the labels
        N, T, Q = Z.shape
        self.gmr_, info = fit_gmr(
            self.gmm_settings(),
            np.tile(t, N),
            Z.reshape(N * T, Q),
            rng,
            groups=np.repeat(np.arange(N), T),
        )
        self.n_components_ = info["n_components"]
        self.bic_ = info["bic"]
        self.selection_ = info["selection"]

    def _predict_standardised(self, t):
        return self.gmr_.predict(t)

    def predict_distribution(self, n_steps: int):
        """GMR mean and covariance in the data's units.

        Args:
            n_steps: number of points on normalised time [0, 1] (>= 2).

        Returns:
            (mean (n_steps, Q), cov (n_steps, Q, Q)).
        """
        self._check_fitted()
        n_steps = check_scalar(n_steps, "n_steps", numbers.Integral, min_val=2)
        mean, cov = self.gmr_.predict(np.linspace(0.0, 1.0, n_steps), return_cov=True)
        return self._unscale(mean), cov * self.scale_**2
