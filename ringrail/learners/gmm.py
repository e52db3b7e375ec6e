"""Gaussian mixture over (t, x) and Gaussian Mixture Regression (GMR); the ``gmm`` learner.

The mixture is fitted by scikit-learn's EM (:class:`sklearn.mixture.GaussianMixture`,
full covariances), initialised from equal slices of time (deterministic), ``tol=1e-3``
(``tol=1e-2`` during the K search).

Number of components K: by BIC over K = 1 .. ``max_components`` (default cap 40; the
grid is 1..6, then steps of ~25 %: 8, 10, 13, 17, 22, 28, 35, 40), evaluated on an
evenly strided (in time) subsample of at most ``bic_samples`` points (default 2000).
The search is coarse-to-fine: first the roughly doubling grid points 1, 2, 4, 8, 17,
35 and the cap, until BIC rises, then a local search on the grid around the coarse
optimum (step to the better neighbour while BIC falls); the lowest BIC wins. Search
fits stop after 50 EM iterations or at ``tol=1e-2``. Neighbouring samples of a
trajectory are strongly correlated, so BIC on every raw sample over-counts the
evidence and runs to the cap; the subsample bounds both that and the cost. The chosen
K is refitted (``tol=1e-3``, warm-started from the search fit) on at most 4000
(strided) samples when the data have more samples than the BIC subsample, or when the
search fit had not converged; otherwise (e.g. the 2-D study's 6 x 200 samples) the
search fit is kept: refitting those at ``tol=1e-3`` moved the 2-D study's mean RMSEs
(seeds 0-7) by at most 0.0011 (``gmm`` on the sine, 0.0709 -> 0.0698).
Each component is locally linear in t, so a long, winding path needs many: on the
default rail (34 cm of wire, sub-millimetre clearance, ~400-step demos) BIC picks
K ~ 20-30, and a cap of 12 cut the bends enough to touch the wire.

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

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from ringrail.learners.base import BaseLearner, check_number, register_learner

__all__ = ["GMR", "fit_time_gmm", "fit_gmr", "GMMLearner"]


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
    def from_mixture(cls, gm: GaussianMixture, n_in: int = 1) -> "GMR":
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
) -> tuple[GaussianMixture, dict]:
    """Fit a full-covariance GMM on the joint samples (t, Z), K chosen by BIC.

    Args:
        t: shape (n,) inputs (normalised time).
        Z: shape (n, Q) outputs.
        max_components: cap of the BIC search.
        reg_covar: added to covariance diagonals.
        bic_samples: size of the evenly strided (in time order) subsample used for BIC.
        n_components: fixed K (skips the BIC search) when not None.
        seed: integer seed for scikit-learn.
        max_iter: EM iteration limit.
        max_fit_samples: the final refit uses at most this many samples (evenly
            strided in time order; neighbouring samples of a trajectory carry almost
            the same information).

    Returns:
        (mixture, info) where info has "bic" {K: value} and "n_components".
    """
    data = np.column_stack([np.asarray(t, float), np.asarray(Z, float)])
    n = len(data)
    order = np.argsort(data[:, 0], kind="stable")
    stride = max(1, int(np.ceil(n / bic_samples)))
    sub = data[order[::stride]]
    k_max = max(1, min(int(max_components), len(sub) // max(2, data.shape[1])))
    bics: dict[int, float] = {}
    fits: dict[int, GaussianMixture] = {}

    def evaluate(k: int) -> float:
        if k not in bics:
            k_eff = min(k, len(sub))
            w0, m0, p0 = _time_binned_init(sub, k_eff, reg_covar)
            gm = GaussianMixture(
                n_components=k_eff,
                covariance_type="full",
                reg_covar=reg_covar,
                max_iter=search_iter,
                tol=search_tol,
                weights_init=w0,
                means_init=m0,
                precisions_init=p0,
                random_state=seed,
            ).fit(sub)
            fits[k] = gm
            bics[k] = float(gm.bic(sub))
        return bics[k]

    search_iter = min(max_iter, 50)
    search_tol = 1e-2

    with warnings.catch_warnings():
        # EM on tiny or degenerate subsamples may stop at max_iter; the BIC still ranks it.
        warnings.simplefilter("ignore", ConvergenceWarning)
        if n_components is not None:
            best = int(n_components)
            evaluate(best)
        else:
            # Coarse pass on the doubling points of the grid (1, 2, 4, 8, 17, 35, cap)
            # until BIC rises; then a local search on the grid around the coarse
            # optimum: step to the better grid neighbour while BIC keeps falling.
            grid = _grid_ks(k_max)
            coarse = sorted(set([k for k in grid if k in (1, 2, 4)] + grid[6::3] + [k_max]))
            best = None
            for k in coarse:
                value = evaluate(k)
                if best is not None and value >= bics[best]:
                    break
                best = k
            i = grid.index(best)
            for step in (-1, 1):
                j = i + step
                while 0 <= j < len(grid) and evaluate(grid[j]) < bics[best]:
                    best = grid[j]
                    j += step
            best = min(bics, key=bics.get)
        start = fits[best]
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
    return full, {"bic": bics, "n_components": int(full.n_components)}


def fit_gmr(estimator, t: np.ndarray, Z: np.ndarray, rng: np.random.Generator) -> tuple[GMR, dict]:
    """:func:`fit_time_gmm` with a learner's GMM hyper-parameters, seeded from its generator.

    Args:
        estimator: object with ``max_components``, ``reg_covar``, ``bic_samples`` and
            ``n_components`` attributes (the learners' shared GMM settings).
        t: shape (n,) normalised times.
        Z: shape (n, Q) samples.
        rng: the fit's generator; one integer is drawn from it for scikit-learn.

    Returns:
        (gmr, info): the :class:`GMR` of the fitted mixture and ``fit_time_gmm``'s info.
    """
    gm, info = fit_time_gmm(
        t,
        Z,
        max_components=estimator.max_components,
        reg_covar=estimator.reg_covar,
        bic_samples=estimator.bic_samples,
        n_components=estimator.n_components,
        seed=int(rng.integers(2**31 - 1)),
    )
    return GMR.from_mixture(gm), info


def _check_int(value, name: str, low: int):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def check_gmm_params(max_components, reg_covar, bic_samples, n_components):
    """Validate the GMM hyper-parameters shared by the learners (raises ValueError)."""
    _check_int(max_components, "max_components", 1)
    check_number(reg_covar, "reg_covar", allow_zero=False)
    _check_int(bic_samples, "bic_samples", 10)
    if n_components is not None:
        _check_int(n_components, "n_components", 1)


@register_learner("gmm")
class GMMLearner(BaseLearner):
    """Baseline: one GMM over (t, x) on *all* demonstrations, failed ones included;
    the reproduction is the GMR conditional mean.

    Args:
        max_components: cap of the BIC search over K (default 40).
        reg_covar: covariance regularisation in standardised units (default 1e-6).
        bic_samples: subsample size for the BIC search (default 2000).
        n_components: fix K instead of choosing it by BIC (default None).
        align: "auto" (default: "dtw" for Q >= 2, "linear" for Q = 1), "dtw" or "linear"
            (see :mod:`ringrail.learners.preprocess`).
        n_samples: length of the common time grid; None = the reference demo's length.
        random_state: None, int or numpy Generator.

    Fitted attributes (besides :class:`BaseLearner`'s): ``gmr_`` (:class:`GMR` in
    standardised units), ``n_components_``, ``bic_`` ({K: BIC}).
    """

    def __init__(
        self,
        max_components: int = 40,
        reg_covar: float = 1e-6,
        bic_samples: int = 2000,
        n_components: int | None = None,
        align: str = "auto",
        n_samples: int | None = None,
        random_state=None,
    ):
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.bic_samples = bic_samples
        self.n_components = n_components
        self.align = align
        self.n_samples = n_samples
        self.random_state = random_state

    def _validate_params(self):
        super()._validate_params()
        check_gmm_params(self.max_components, self.reg_covar, self.bic_samples, self.n_components)

    def _fit_aligned(self, Z, labels, t, rng):
        N, T, Q = Z.shape
        self.gmr_, info = fit_gmr(self, np.tile(t, N), Z.reshape(N * T, Q), rng)
        self.n_components_ = info["n_components"]
        self.bic_ = info["bic"]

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
        n_steps = self._check_n_steps(n_steps)
        mean, cov = self.gmr_.predict(np.linspace(0.0, 1.0, n_steps), return_cov=True)
        return self._unscale(mean), cov * self.scale_**2
