"""TLFSD baseline: Trajectory Learning from Failed and Successful Demonstrations
(Hertel & Ahmadzadeh, IROS 2021; reference code brenhertel/TLFSD), with analytic
gradients.

GMMs over (t, x) are fitted to the successful and to the failed demos; GMR gives at
every grid point n the means mu_s,n, mu_f,n and covariances S_s,n, S_f,n. With
w_n = |mu_s,n - mu_f,n| / max_m |mu_s,m - mu_f,m| the reproduction minimises::

    J = (1/T) sum_n [ a (x_n - mu_s,n)^T S_s,n^-1 (x_n - mu_s,n)
                      - w_n a c_n (x_n - mu_f,n)^T M_f,n (x_n - mu_f,n) ]
        + (K/2) (1/T) h^-2 sum_n |x_{n+1} - x_n|^2

with the first and last points fixed to the mean start and end of the successful
demos (of all demos when none succeeded). As in the reference code M_f is the failure
covariance itself (``failure_metric="covariance"``; ``"precision"`` uses its inverse).
The (1/T) and h^-2 factors make ``alpha`` and ``k_elastic`` independent of T (constant
rescalings of the reference's weights, in standardised units).

Deviations from the reference, both needed for a well-posed problem: the repulsive
term is concave, so when w_n M_f,n exceeds S_s,n^-1 in some direction the reference's
cost is unbounded below; c_n <= 1 caps it at 90 % of the attractive term
(c_n = min(1, 0.9 / (w_n lambda_max(S_s,n^{1/2} M_f,n S_s,n^{1/2})))). With no successful
demo, mu_s is the straight line between the endpoints (as in the reference) and S_s,n
is the failed demos' GMR covariance (the reference then drops the attractive term and
starts from random noise).

Other differences from the reference code, which are choices rather than needs: the
number of components of each mixture by BIC (:func:`ringrail.learners.gmm.fit_time_gmm`;
the reference's scripts fix 3-8 states by hand); the endpoints are hard constraints on
the mean start and end (the reference adds a 1e12 penalty on user-given constraint
points); ``k_elastic`` is a fixed hyper-parameter in standardised units (the
reference's scripts set K by hand, per task, in the data's units).

The reference minimises with scipy BFGS and finite-difference gradients
(``gradient="numeric"`` reproduces that, for comparison); the default uses the
analytic gradient and L-BFGS-B.
"""

from __future__ import annotations

import numbers
import time
from typing import Any, ClassVar

import numpy as np
from scipy.optimize import minimize

from ringrail._validation import Interval, StrOptions
from ringrail.errors import InvalidParameterError
from ringrail.learners.base import BaseLearner, register_learner
from ringrail.learners.gmm import GMM_CONSTRAINTS, fit_gmr
from ringrail.learners.objective import diff1, diff1_T

__all__ = ["TLFSDLearner", "TLFSDObjective"]

FAILURE_METRICS = ("covariance", "precision")
GRADIENTS = ("analytic", "numeric")


class TLFSDObjective:
    """The TLFSD cost over the interior points, with analytic gradient.

    Args:
        mu_s: (T, Q); prec_s: (T, Q, Q) success precisions.
        mu_f: (T, Q) or None; M_f: (T, Q, Q) or None; w: (T,) failure weights
            (already multiplied by the boundedness cap c_n).
        alpha, k_elastic: weights.
        start, end: (Q,) fixed endpoints.
    """

    def __init__(self, mu_s, prec_s, mu_f, M_f, w, alpha, k_elastic, start, end):
        self.mu_s, self.prec_s = mu_s, prec_s
        self.mu_f, self.M_f, self.w = mu_f, M_f, w
        self.alpha, self.k = alpha, k_elastic
        self.start, self.end = start, end
        self.T, self.Q = mu_s.shape
        self.h = 1.0 / (self.T - 1)

    def full(self, inner):
        """Interior (T-2)*Q vector -> full (T, Q) trajectory with the fixed endpoints."""
        return np.vstack([self.start, inner.reshape(self.T - 2, self.Q), self.end])

    def value_and_grad_full(self, X):
        """J and dJ/dX for a full trajectory X (T, Q)."""
        T, a = self.T, self.alpha
        ds = X - self.mu_s
        ps = np.einsum("tij,tj->ti", self.prec_s, ds)
        J = a * np.sum(ds * ps) / T
        G = 2.0 * a / T * ps
        if self.mu_f is not None:
            df = X - self.mu_f
            mf = np.einsum("tij,tj->ti", self.M_f, df)
            J -= a * np.sum(self.w * np.einsum("ti,ti->t", df, mf)) / T
            G -= 2.0 * a / T * self.w[:, None] * mf
        if self.k:
            d1 = diff1(X)
            c = 0.5 * self.k * self.h**-2 / T
            J += c * np.sum(d1 * d1)
            G += 2.0 * c * diff1_T(d1, T)
        return J, G

    def value_and_grad(self, inner):
        """J and its gradient w.r.t. the interior points (flat)."""
        J, G = self.value_and_grad_full(self.full(inner))
        return J, G[1:-1].ravel()

    def value(self, inner):
        """J only (for finite-difference optimisers)."""
        return self.value_and_grad(inner)[0]


@register_learner("tlfsd")
class TLFSDLearner(BaseLearner):
    """TLFSD baseline (see module doc).

    Args:
        alpha: weight of the success/failure terms (reference: 1.0).
        k_elastic: elastic weight K on the integral of |x'|^2 in standardised units
            (default 1e-2).
        failure_metric: "covariance" (reference, default) or "precision".
        max_repulsion: cap of the repulsive term relative to the attractive one
            (default 0.9; must be < 1 for a bounded cost).
        gradient: "analytic" (default, L-BFGS-B) or "numeric" (scipy BFGS with
            finite differences, like the reference; slow, for benchmarks).
        max_components, reg_covar, bic_samples: GMM settings (40, 1e-6, 2000).
        n_components: fix K of both mixtures instead of BIC (default None).
        max_iter: optimiser iteration cap (default 1000).
        align, dtw_band, n_samples, random_state: see :class:`BaseLearner`.

    Fitted attributes: ``trajectory_`` (T, Q) standardised, ``mu_s_``, ``mu_f_`` (data
    units or None), ``weights_`` (T,), ``n_iter_``, ``n_evaluations_``,
    ``optimize_seconds_`` (wall time of the optimisation alone).
    """

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **BaseLearner._parameter_constraints,
        **GMM_CONSTRAINTS,
        "alpha": [Interval(numbers.Real, 0, None, closed="neither")],
        "k_elastic": [Interval(numbers.Real, 0, None, closed="left")],
        "max_repulsion": [Interval(numbers.Real, 0, 1, closed="left")],
        "failure_metric": [StrOptions(FAILURE_METRICS)],
        "gradient": [StrOptions(GRADIENTS)],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
    }

    def __init__(
        self,
        alpha: float = 1.0,
        k_elastic: float = 1e-2,
        failure_metric: str = "covariance",
        max_repulsion: float = 0.9,
        gradient: str = "analytic",
        max_components: int = 40,
        reg_covar: float = 1e-6,
        bic_samples: int = 2000,
        n_components=None,
        max_iter: int = 1000,
        align: str = "auto",
        dtw_band: float | None = 0.1,
        n_samples=None,
        random_state=None,
    ):
        self.alpha = alpha
        self.k_elastic = k_elastic
        self.failure_metric = failure_metric
        self.max_repulsion = max_repulsion
        self.gradient = gradient
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.bic_samples = bic_samples
        self.n_components = n_components
        self.max_iter = max_iter
        self.align = align
        self.dtw_band = dtw_band
        self.n_samples = n_samples
        self.random_state = random_state

    def _fit_aligned(self, Z, aligned, rng):
        labels, t = aligned.labels, aligned.t
        N, T, Q = Z.shape
        failed = labels.any(axis=1)
        succ = ~failed
        tt = np.broadcast_to(t, (N, T))
        ends_from = Z[succ] if succ.any() else Z
        start, end = ends_from[:, 0].mean(axis=0), ends_from[:, -1].mean(axis=0)
        eye = np.eye(Q)
        settings = self.gmm_settings()

        def gmr_at_t(rows):
            return fit_gmr(settings, tt[rows].ravel(), Z[rows].reshape(-1, Q), rng)[0].predict(
                t, return_cov=True
            )

        mu_f = cov_f = None
        if failed.any():
            mu_f, cov_f = gmr_at_t(failed)
        if succ.any():
            mu_s, cov_s = gmr_at_t(succ)
        else:
            mu_s = start + t[:, None] * (end - start)  # straight-line prior
            if cov_f is None:  # every demo is failed or successful, so not reached
                raise InvalidParameterError("no demonstrations to fit")
            cov_s = cov_f
        cov_s = cov_s + self.reg_covar * eye  # GMR covariance floor before inverting
        prec_s = np.linalg.inv(cov_s)

        w = None
        M_f = None
        if mu_f is not None and cov_f is not None:  # set together above
            dist = np.linalg.norm(mu_s - mu_f, axis=1)
            w = dist / dist.max() if dist.max() > 0 else np.zeros(T)
            M_f = (
                cov_f
                if self.failure_metric == "covariance"
                else np.linalg.inv(cov_f + self.reg_covar * eye)
            )
            # Boundedness cap (module doc): largest eigenvalue of S_s^{1/2} M_f S_s^{1/2}.
            Ls = np.linalg.cholesky(cov_s)
            lam = np.linalg.eigvalsh(np.einsum("tji,tjk,tkl->til", Ls, M_f, Ls))[:, -1]
            wl = w * np.maximum(lam, 0.0)
            cap = np.where(
                wl > self.max_repulsion, self.max_repulsion / np.maximum(wl, 1e-300), 1.0
            )
            w = w * cap
        obj = TLFSDObjective(
            mu_s, prec_s, mu_f, M_f, w, float(self.alpha), float(self.k_elastic), start, end
        )
        x0 = mu_s[1:-1].ravel()
        t0 = time.perf_counter()
        if T == 2:
            X, nit, nfev = obj.full(np.zeros(0)), 0, 0
        elif self.gradient == "analytic":
            res = minimize(
                obj.value_and_grad,
                x0,
                jac=True,
                method="L-BFGS-B",
                options={"maxiter": self.max_iter, "ftol": 1e-12, "gtol": 1e-9},
            )
            X, nit, nfev = obj.full(res.x), res.nit, res.nfev
        else:
            # The reference: scipy's BFGS with forward-difference gradients, tol=1e-6.
            res = minimize(
                obj.value, x0, method="BFGS", tol=1e-6, options={"maxiter": self.max_iter}
            )
            X, nit, nfev = obj.full(res.x), res.nit, res.nfev
        self.optimize_seconds_ = time.perf_counter() - t0
        self.trajectory_ = X
        self.objective_ = obj
        self.n_iter_ = int(nit)
        self.n_evaluations_ = int(nfev)
        self.weights_ = np.zeros(T) if w is None else w
        self.mu_s_ = self._unscale(mu_s)
        self.mu_f_ = None if mu_f is None else self._unscale(mu_f)
