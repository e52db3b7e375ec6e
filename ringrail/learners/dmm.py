"""Donut Mixture Model (Grollman & Billard) over the failed demonstrations.

A donut is the difference of two Gaussians with one mean and scaled covariances::

    D(x) = gamma N(x | mu, S / r_a^2) - (gamma - 1) N(x | mu, S / r_b^2),  r_a < r_b, gamma > 1
    r(eps) = (1 - eps) (r(0) - r(1)) + r(1)        for r_a and r_b, eps in [0, 1]
    grad D(x) = S^-1 (x - mu) [ (gamma - 1) r_b^2 N_b(x) - gamma r_a^2 N_a(x) ]

(The study's eq. 9 prints this gradient with wrong signs and r^2 factors.) With
rho = r_b / r_a and Q the dimension, writing D as a function of the Mahalanobis
distance m (w.r.t. S) gives closed-form **validity conditions** for one donut:

* non-negative everywhere  <=>  rho^Q <= gamma / (gamma - 1)   (the ratio N_b / N_a is
  largest at mu, where it is rho^Q);
* a ring of maxima (not a peak at mu)  <=>  rho^(Q+2) > gamma / (gamma - 1);
* the ring's radius: m*^2 = 2 ln(rho^(Q+2) (gamma - 1) / gamma) / (r_b^2 - r_a^2).

Defaults: r_a(0) = r_b(0) = 1 (eps = 0 is exactly the Gaussian N(mu, S)), r_a(1) = 0.5,
r_b(1) = 1, and ``gamma=None`` chooses gamma / (gamma - 1) = rho(1)^(Q + 1/2), which
keeps D > 0 for every eps and makes the ring appear once rho(eps)^(Q+2) > rho(1)^(Q+1/2)
(eps > 0.59 for Q = 1, > 0.77 for Q = 3, > 0.86 for Q = 6: in high dimension a donut
needs a stronger "exploration"). The default eps = 1 gives a ring at m* = 1.66 for
every Q. These conditions are exact for a single donut; in a mixture, overlapping
components move the maxima.

**Time-indexed mode m_f(t).** A GMM over (t, x) is fitted to the failed demos (EM from
scikit-learn, K by BIC, :func:`ringrail.learners.gmm.fit_time_gmm`). At each time t the
conditional mixture (responsibilities h_k(t), means mu_k(t), covariances S_k from GMR)
defines a donut mixture p_t(x) = sum_k h_k(t) D_k(x). Its gradient vanishes at the
centre, so gradient ascent (on log p_t, preconditioned by the within-component
covariance, with backtracking and a trust region) starts from ``n_starts`` perturbed
points near the GMR mean. Where the failure labels give an escape direction v(t) --
from the failed towards the non-failed samples near t (:func:`escape_directions`) --
the ascent is projected on the ray mean + lambda v, lambda >= 0: a donut mixture's
highest ridge need not lie on the side away from the failures (overlapping, elongated
components often put it on the far side), and the study wants the exploration to
leave the failures behind; the donut then decides *how far* (through eps). Where no
direction is known the ascent is free, from random directions. The best local maximum
over the starts is kept per t. In one dimension both variants coincide.
"""

from __future__ import annotations

import numbers

import numpy as np

from ringrail._validation import Interval, check_random_state, validate_params
from ringrail.errors import InvalidParameterError
from ringrail.learners.gmm import GMMSettings, fit_gmr

__all__ = [
    "spread",
    "default_gamma",
    "donut_validity",
    "ring_radius",
    "DonutMixture",
    "DonutMixtureModel",
]

_LOG_2PI = np.log(2.0 * np.pi)


def spread(epsilon: float, r_at_0: float, r_at_1: float) -> float:
    """r(eps) = (1 - eps) (r(0) - r(1)) + r(1)."""
    return (1.0 - epsilon) * (r_at_0 - r_at_1) + r_at_1


def default_gamma(rho_max: float, n_dims: int) -> float:
    """gamma with gamma / (gamma - 1) = rho_max^(Q + 1/2) (valid for every rho <= rho_max)."""
    c = float(rho_max) ** (n_dims + 0.5)
    if c <= 1.0:
        return np.inf  # r_a == r_b: the donut is a Gaussian for any gamma
    return c / (c - 1.0)


def donut_validity(r_alpha: float, r_beta: float, gamma: float, n_dims: int) -> dict:
    """The closed-form conditions of the module doc for one donut.

    Returns:
        {"non_negative": bool, "ring": bool, "radius": float Mahalanobis radius of the
        maxima (0 when the maximum is the mean)}.
    """
    rho = r_beta / r_alpha
    c = gamma / (gamma - 1.0) if np.isfinite(gamma) else 1.0
    nonneg = rho**n_dims <= c * (1 + 1e-12)
    ring = rho ** (n_dims + 2) > c
    return {
        "non_negative": bool(nonneg),
        "ring": bool(ring),
        "radius": ring_radius(r_alpha, r_beta, gamma, n_dims),
    }


def ring_radius(r_alpha: float, r_beta: float, gamma: float, n_dims: int) -> float:
    """Mahalanobis radius m* of a single donut's ring of maxima (0 if unimodal)."""
    rho = r_beta / r_alpha
    c = gamma / (gamma - 1.0) if np.isfinite(gamma) else 1.0
    if rho ** (n_dims + 2) <= c or r_beta <= r_alpha:
        return 0.0
    return float(np.sqrt(2.0 * np.log(rho ** (n_dims + 2) / c) / (r_beta**2 - r_alpha**2)))


class DonutMixture:
    """A mixture of donuts, optionally batched (one mixture per query point).

    Args:
        weights: shape (K,) or (n, K), summing to 1 over K.
        means: shape (K, Q) or (n, K, Q).
        covariances: shape (K, Q, Q) base covariances S_k, or (n, K, Q, Q) per row.
        r_alpha, r_beta: spreads, 0 < r_alpha <= r_beta.
        gamma: > 1 (np.inf allowed only when r_alpha == r_beta).

    Raises:
        InvalidParameterError: parameters that make the density negative somewhere.
    """

    def __init__(self, weights, means, covariances, r_alpha: float, r_beta: float, gamma: float):
        self.weights = np.asarray(weights, dtype=float)
        self.means = np.asarray(means, dtype=float)
        self.covariances = np.asarray(covariances, dtype=float)
        Q = self.covariances.shape[-1]
        if not (0 < r_alpha <= r_beta):
            raise InvalidParameterError(
                f"need 0 < r_alpha <= r_beta, got r_alpha={r_alpha!r}, r_beta={r_beta!r}"
            )
        if not gamma > 1:
            raise InvalidParameterError(f"gamma must be > 1, got {gamma!r}")
        if not donut_validity(r_alpha, r_beta, gamma, Q)["non_negative"]:
            raise InvalidParameterError(
                f"donut with r_alpha={r_alpha!r}, r_beta={r_beta!r}, gamma={gamma!r} is negative "
                "near its "
                f"mean in Q={Q}: need (r_beta/r_alpha)^Q <= gamma/(gamma-1)"
            )
        self.r_alpha, self.r_beta, self.gamma = float(r_alpha), float(r_beta), float(gamma)
        # covariances (K, Q, Q) are shared by every query row; (n, K, Q, Q) are per row.
        chol = np.linalg.cholesky(self.covariances)
        self._prec = np.linalg.inv(self.covariances)
        self._logdet = 2.0 * np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(axis=-1)

    def _subset(self, idx):
        """The batched mixture restricted to query rows idx (unbatched mixtures are shared)."""
        if self.weights.ndim == 1 and self.means.ndim == 2 and self.covariances.ndim == 3:
            return self
        sub = object.__new__(DonutMixture)
        sub.__dict__.update(self.__dict__)
        if self.weights.ndim == 2:
            sub.weights = self.weights[idx]
        if self.means.ndim == 3:
            sub.means = self.means[idx]
        if self.covariances.ndim == 4:
            sub.covariances = self.covariances[idx]
            sub._prec = self._prec[idx]
            sub._logdet = self._logdet[idx]
        return sub

    @property
    def n_dims(self) -> int:
        return self.covariances.shape[-1]

    def _terms(self, x):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        Q = self.n_dims
        diff = x[:, None, :] - (
            self.means if self.means.ndim == 3 else self.means[None]
        )  # (n, K, Q)
        if self._prec.ndim == 4:
            pd = np.einsum("nkij,nkj->nki", self._prec, diff)  # S^-1 (x - mu)
            base = -0.5 * (Q * _LOG_2PI + self._logdet)
        else:
            pd = np.einsum("kij,nkj->nki", self._prec, diff)
            base = -0.5 * (Q * _LOG_2PI + self._logdet)[None, :]
        s = np.einsum("nki,nki->nk", diff, pd)
        ra, rb, g = self.r_alpha, self.r_beta, self.gamma
        log_na = base + Q * np.log(ra) - 0.5 * ra**2 * s
        log_nb = base + Q * np.log(rb) - 0.5 * rb**2 * s
        if np.isfinite(g):
            inner = g - (g - 1.0) * np.exp(log_nb - log_na)
            # Exact arithmetic gives inner >= 0 for valid parameters; clip round-off.
            log_d = log_na + np.log(np.maximum(inner, 1e-300))
        else:
            log_d = log_na
        w = self.weights if self.weights.ndim == 2 else self.weights[None, :]
        with np.errstate(divide="ignore"):
            log_w = np.log(w)
        a = log_w + log_d
        top = a.max(axis=1)
        top = np.where(np.isfinite(top), top, 0.0)
        log_p = top + np.log(np.exp(a - top[:, None]).sum(axis=1))
        return pd, log_w, log_na, log_nb, log_p

    def logpdf(self, x) -> np.ndarray:
        """log p(x), shape (n,) for x of shape (n, Q)."""
        return self._terms(x)[-1]

    def pdf(self, x) -> np.ndarray:
        """p(x), shape (n,)."""
        return np.exp(self.logpdf(x))

    def _coef(self, log_w, log_na, log_nb, ref):
        ra, rb, g = self.r_alpha, self.r_beta, self.gamma
        # N / p is bounded for valid parameters except where the density vanishes (a
        # donut with gamma at its bound, exactly at the centre): cap the exponent.
        ca = g * ra**2 * np.exp(np.minimum(log_w + log_na - ref[:, None], 700.0))
        if np.isfinite(g):
            cb = (g - 1.0) * rb**2 * np.exp(np.minimum(log_w + log_nb - ref[:, None], 700.0))
        else:
            cb = 0.0
        return cb - ca  # (n, K)

    def grad(self, x) -> np.ndarray:
        """Analytic gradient of p(x), shape (n, Q)."""
        pd, log_w, log_na, log_nb, _ = self._terms(x)
        coef = self._coef(log_w, log_na, log_nb, np.zeros(pd.shape[0]))
        return np.einsum("nk,nki->ni", coef, pd)

    def grad_logpdf(self, x) -> np.ndarray:
        """Analytic gradient of log p(x), shape (n, Q)."""
        pd, log_w, log_na, log_nb, log_p = self._terms(x)
        coef = self._coef(log_w, log_na, log_nb, log_p)
        return np.einsum("nk,nki->ni", coef, pd)

    def ascend(
        self,
        x0,
        metric=None,
        max_iter: int = 200,
        tol: float = 1e-6,
        ftol: float = 1e-6,
        max_step: float = 0.5,
        project=None,
    ):
        """Gradient ascent on log p from each row of x0, with per-point backtracking.

        A point stops when its accepted step is below ``tol`` or raises log p by less
        than ``ftol`` (along a nearly flat ring of maxima the ascent would otherwise
        crawl towards the exact maximum for hundreds of steps for a negligible gain).

        Args:
            x0: shape (n, Q) starts (must not sit exactly on a mean: grad = 0 there).
            metric: shape (n, Q, Q) or (Q, Q) SPD preconditioner (e.g. the local
                covariance), identity if None.
            max_iter: iteration cap.
            tol: stop when every accepted step is below tol (in the metric's units).
            ftol: stop a point when its log-density gain per step is below ftol.
            max_step: largest step, in the metric's units (Mahalanobis distance).
            project: optional ``project(rows, candidates) -> candidates`` applied to
                every proposed point (projected gradient ascent on a feasible set).

        Returns:
            (x, log_p): local maxima (n, Q) and their log densities (n,).
        """
        x = np.array(x0, dtype=float, copy=True)
        n, Q = x.shape
        if metric is None:
            metric = np.eye(Q)
        metric = np.broadcast_to(metric, (n, Q, Q))
        lp = self.logpdf(x)
        eta = np.full(n, 0.5)
        active = np.ones(n, dtype=bool)
        for _ in range(max_iter):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            sub = self._subset(idx)
            g = sub.grad_logpdf(x[idx])
            mg = np.einsum("nij,nj->ni", metric[idx], g)
            # Trust region: at most max_step in the metric's units per iteration. Near a
            # donut's centre |grad log p| is large, and an unbounded step can jump across
            # the hole to the far side of the ring, i.e. towards the failures.
            length = eta[idx] * np.sqrt(np.maximum(np.einsum("ni,ni->n", mg, g), 0.0))
            shrink = np.minimum(1.0, max_step / np.maximum(length, 1e-300))
            step = (eta[idx] * shrink)[:, None] * mg
            cand = x[idx] + step
            if project is not None:
                cand = project(idx, cand)
            lp_c = sub.logpdf(cand)
            ok = lp_c >= lp[idx]
            gain = np.where(ok, lp_c - lp[idx], np.inf)
            x[idx[ok]] = cand[ok]
            lp[idx[ok]] = lp_c[ok]
            eta[idx] = np.where(ok, np.minimum(eta[idx] * 1.5, 4.0), eta[idx] * 0.5)
            size = length * shrink
            done = (ok & ((size < tol) | (gain < ftol))) | (eta[idx] < 1e-10)
            active[idx[done]] = False
        return x, lp


def escape_directions(Z, labels, time_window: float) -> np.ndarray:
    """Direction from the failed towards the non-failed samples near each time step.

    v(t) = (kernel mean of the non-failed samples) - (kernel mean of the failed ones),
    with a Gaussian kernel of width ``time_window`` in normalised time; where one kind
    has no sample within reach, the value of the nearest time that has one is used.
    (The direction "away from the failures" must be taken towards where the good data
    is: when every demo fails at the same place, the failed mean itself sits among the
    failures.)

    Args:
        Z: shape (N, T, Q) aligned demos (failed and successful).
        labels: shape (N, T) bool failure labels.
        time_window: kernel standard deviation in normalised time.

    Returns:
        shape (T, Q); zero rows where no failure or no good sample exists at all.
    """
    from scipy.ndimage import gaussian_filter1d

    N, T, Q = Z.shape
    sigma = max(time_window * (T - 1), 0.5)

    def kernel_mean(mask):
        w = mask.astype(float)
        tot = gaussian_filter1d(w.sum(axis=0), sigma, mode="nearest")
        acc = gaussian_filter1d(np.einsum("nt,ntq->tq", w, Z), sigma, axis=0, mode="nearest")
        ok = tot > 1e-9 * max(1.0, tot.max())
        if not ok.any():
            return None
        mean = np.zeros((T, Q))
        mean[ok] = acc[ok] / tot[ok, None]
        idx = np.flatnonzero(ok)
        nearest = idx[np.clip(np.searchsorted(idx, np.arange(T)), 0, len(idx) - 1)]
        left = idx[np.clip(np.searchsorted(idx, np.arange(T)) - 1, 0, len(idx) - 1)]
        pick = np.where(
            np.abs(left - np.arange(T)) <= np.abs(nearest - np.arange(T)), left, nearest
        )
        return mean[pick]

    good = kernel_mean(~labels)
    bad = kernel_mean(labels)
    if good is None or bad is None:
        return np.zeros((T, Q))
    return good - bad


_POSITIVE = Interval(numbers.Real, 0, None, closed="neither")
_DONUT_CONSTRAINTS = {
    "epsilon": [Interval(numbers.Real, 0, 1, closed="both")],
    "gamma": [Interval(numbers.Real, 1, None, closed="neither", allow_inf=True), None],
    "n_starts": [Interval(numbers.Integral, 1, None, closed="left")],
}


def _check_pair(value, name):
    if (
        not isinstance(value, (tuple, list))
        or len(value) != 2
        or not all(_POSITIVE.is_satisfied_by(v) for v in value)
    ):
        raise InvalidParameterError(
            f"{name} must be a pair (r(0), r(1)) of positive numbers, got {value!r}"
        )
    return float(value[0]), float(value[1])


def check_donut_params(epsilon, r_alpha, r_beta, gamma, n_starts):
    """Validate the DMM hyper-parameters; returns the (r(0), r(1)) pairs of r_alpha, r_beta.

    Raises:
        InvalidParameterError: naming the bad parameter.
    """
    validate_params({"epsilon": epsilon, "gamma": gamma, "n_starts": n_starts}, _DONUT_CONSTRAINTS)
    ra = _check_pair(r_alpha, "r_alpha")
    rb = _check_pair(r_beta, "r_beta")
    if ra[0] > rb[0] or ra[1] > rb[1]:
        raise InvalidParameterError(
            f"need r_alpha <= r_beta at eps = 0 and 1, got r_alpha={r_alpha!r}, r_beta={r_beta!r}"
        )
    return ra, rb


class DonutMixtureModel:
    """GMM of failed demos over (t, x) turned into a time-indexed donut mixture.

    Args:
        epsilon: exploration in [0, 1] (default 1.0, see module doc).
        r_alpha: (r_a(0), r_a(1)), default (1.0, 0.5).
        r_beta: (r_b(0), r_b(1)), default (1.0, 1.0).
        gamma: None (default, see :func:`default_gamma`) or a number > 1.
        n_starts: perturbed starts per time step (default 4).
        start_radius: spacing, in Mahalanobis units, of the starts along the escape
            ray (and radius of the free starts) (default 0.5).
        max_components, reg_covar, bic_samples, n_components: GMM settings
            (:func:`ringrail.learners.gmm.fit_time_gmm`).
        time_window: time-kernel bandwidth (normalised time) used to find the failures
            near t that set the direction of the starts (default 0.05).
        random_state: None, int, SeedSequence or Generator: the EM seed and the
            perturbed starts of :meth:`mode_trajectory`.

    Fitted attributes: ``gmr_``, ``r_alpha_``, ``r_beta_``, ``gamma_``, ``validity_``.
    """

    def __init__(
        self,
        epsilon: float = 1.0,
        r_alpha=(1.0, 0.5),
        r_beta=(1.0, 1.0),
        gamma=None,
        n_starts: int = 4,
        start_radius: float = 0.5,
        max_components: int = 40,
        reg_covar: float = 1e-6,
        bic_samples: int = 2000,
        n_components=None,
        time_window: float = 0.05,
        random_state=None,
    ):
        self.epsilon = epsilon
        self.r_alpha = r_alpha
        self.r_beta = r_beta
        self.gamma = gamma
        self.n_starts = n_starts
        self.start_radius = start_radius
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.bic_samples = bic_samples
        self.n_components = n_components
        self.time_window = time_window
        self.random_state = random_state

    def fit(self, t, Z):
        """Fit the failed-demo GMM.

        Args:
            t: shape (n,) normalised times of the failed demos' samples.
            Z: shape (n, Q) samples.

        Returns:
            self.
        """
        ra, rb = check_donut_params(
            self.epsilon, self.r_alpha, self.r_beta, self.gamma, self.n_starts
        )
        settings = GMMSettings(
            self.max_components, self.reg_covar, self.bic_samples, self.n_components
        ).validate()
        # One generator per fit, used for the EM seed and then for the ascent's starts.
        self._rng = check_random_state(self.random_state)
        Z = np.asarray(Z, dtype=float)
        Q = Z.shape[1]
        self.gmr_ = fit_gmr(settings, t, Z, self._rng)[0]
        self.r_alpha_ = spread(self.epsilon, *ra)
        self.r_beta_ = spread(self.epsilon, *rb)
        rho_max = max(rb[0] / ra[0], rb[1] / ra[1])
        self.gamma_ = float(self.gamma) if self.gamma is not None else default_gamma(rho_max, Q)
        if not np.isfinite(self.gamma_):
            self.gamma_ = 2.0  # r_a == r_b everywhere: D == N whatever gamma
        self.validity_ = donut_validity(self.r_alpha_, self.r_beta_, self.gamma_, Q)
        if not self.validity_["non_negative"]:
            raise InvalidParameterError(
                f"gamma={self.gamma_!r} with r_alpha={self.r_alpha_:.4g}, "
                f"r_beta={self.r_beta_:.4g} gives a "
                f"negative density in Q={Q}; need (r_beta/r_alpha)^Q <= gamma/(gamma-1)"
            )
        return self

    def conditional(self, t) -> DonutMixture:
        """The donut mixture p_t(x) at each time (batched over t of shape (n,))."""
        log_h, mu_k, S_k = self.gmr_.components(t)
        return DonutMixture(np.exp(log_h), mu_k, S_k, self.r_alpha_, self.r_beta_, self.gamma_)

    def mode_trajectory(self, t, directions=None, rng=None):
        """Time-indexed mode m_f(t) by gradient ascent from perturbed starts.

        Args:
            t: shape (T,) normalised times.
            directions: shape (T, Q) preferred escape direction at each t (e.g. from
                :func:`escape_directions`), or None for random starts.
            rng: numpy Generator for the perturbations (default: the one the model was
                fitted with, from its ``random_state``).

        Returns:
            shape (T, Q).
        """
        rng = self._rng if rng is None else rng
        t = np.asarray(t, dtype=float)
        mean = self.gmr_.predict(t)
        T, Q = mean.shape
        log_h, mu_k, S_k = self.gmr_.components(t)
        h = np.exp(log_h)
        # Preconditioner: the within-component covariance sum_k h_k S_k, the donut's own
        # length scale (the GMR covariance also holds the spread of the means).
        metric = np.einsum("nk,kij->nij", h, S_k)
        # Escape direction scaled to unit Mahalanobis length under that metric.
        if directions is None:
            v = np.zeros((T, Q))
        else:
            v = np.asarray(directions, dtype=float).reshape(T, Q)
        mlen = np.sqrt(
            np.maximum(
                np.einsum("ni,ni->n", v, np.linalg.solve(metric, v[:, :, None])[:, :, 0]), 0.0
            )
        )
        ray = mlen > 1e-12
        d = np.where(ray[:, None], v / np.maximum(mlen, 1e-300)[:, None], 0.0)
        S = self.n_starts
        # Ray rows: projected ascent along +d (metric d d^T, lambda >= 0) from starts
        # spread over lambda = start_radius * (1 .. S) (jittered), so that some start
        # beyond the holes of the components near the mean. Free rows (no direction
        # known): full ascent from random directions.
        lam0 = (
            self.start_radius
            * np.arange(1, S + 1)[:, None]
            * np.exp(0.2 * rng.standard_normal((S, T)))
        )
        xi = rng.standard_normal((S, T, Q))
        xi /= np.maximum(np.linalg.norm(xi, axis=2, keepdims=True), 1e-300)
        chol_m = np.linalg.cholesky(metric)
        free_start = mean[None] + self.start_radius * np.einsum("nij,snj->sni", chol_m, xi)
        ray_start = mean[None] + lam0[:, :, None] * d[None]
        x0 = np.where(ray[None, :, None], ray_start, free_start).reshape(S * T, Q)
        rank1 = np.einsum("ni,nj->nij", d, d)
        row_metric = np.tile(np.where(ray[:, None, None], rank1, metric), (S, 1, 1))
        # lambda of a point along its row's ray: d^T M^-1 (x - mean) (d has unit length).
        dual = np.tile(np.linalg.solve(metric, d[:, :, None])[:, :, 0], (S, 1))
        base = np.tile(mean, (S, 1))
        dirs = np.tile(d, (S, 1))
        on_ray = np.tile(ray, S)

        def project(rows, cand):
            lam = np.einsum("nq,nq->n", cand - base[rows], dual[rows])
            clamped = base[rows] + np.maximum(lam, 0.0)[:, None] * dirs[rows]
            return np.where(on_ray[rows, None], clamped, cand)

        # Only the few components with non-negligible responsibility matter at a given t
        # (time-localised mixtures): keep the k largest per row, k = the most any row
        # needs above a 1e-8 relative responsibility; this makes the ascent ~K/k cheaper.
        k = int(max(1, (h > 1e-8 * h.max(axis=1, keepdims=True)).sum(axis=1).max()))
        top = np.argsort(-h, axis=1, kind="stable")[:, :k]
        h_top = np.take_along_axis(h, top, axis=1)
        h_top /= h_top.sum(axis=1, keepdims=True)
        mu_top = np.take_along_axis(mu_k, top[:, :, None], axis=1)
        S_top = S_k[top]
        mixture = DonutMixture(
            np.tile(h_top, (S, 1)),
            np.tile(mu_top, (S, 1, 1)),
            np.tile(S_top, (S, 1, 1, 1)),
            self.r_alpha_,
            self.r_beta_,
            self.gamma_,
        )
        x, lp = mixture.ascend(x0, metric=row_metric, project=project)
        lam = np.einsum("nq,nq->n", x - base, dual).reshape(S, T)
        x = x.reshape(S, T, Q)
        lp = lp.reshape(S, T)
        # A ray result counts only if it escaped (lambda > 0); if no start did, m_f is
        # the mean (the mixture offers no maximum on the escape side).
        escaped = lam > 1e-6
        lp = np.where(ray[None, :] & ~escaped, -np.inf, lp)
        x = np.where((ray[None, :] & ~escaped)[:, :, None], mean[None], x)
        best = np.argmax(lp, axis=0)
        best_x = x[best, np.arange(T)]
        return best_x
